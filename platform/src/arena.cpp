#include "s2d/platform/arena.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace s2d::platform {

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;

std::size_t page_size() noexcept {
  const long size = sysconf(_SC_PAGESIZE);
  return size > 0 ? static_cast<std::size_t>(size) : 4096;
}
}  // namespace

Expected<Arena, InitError> Arena::create(std::size_t capacity_bytes) {
  if (capacity_bytes == 0) return unexpected(InitError{"arena: capacity must be greater than zero"});
  // Large arenas are placed on 2 MiB boundaries and offered to transparent huge pages: the
  // kernels stream several maps of tens of MB at once, far beyond what the TLB covers in
  // 4 KiB pages, so every 4 KiB of every stream was a TLB miss and a page walk.
  const std::size_t page = capacity_bytes >= kHugePage ? kHugePage : page_size();
  const std::size_t rounded = (capacity_bytes + page - 1) / page * page;
  const std::size_t slack = page > page_size() ? page : 0;
  void* mapped = mmap(nullptr, rounded + slack, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (mapped == MAP_FAILED) {
    return unexpected(InitError{"arena: cannot map " + std::to_string(rounded) + " bytes: " + std::strerror(errno)});
  }
  auto* base = static_cast<std::byte*>(mapped);
  if (slack > 0) {
    const auto address = reinterpret_cast<std::uintptr_t>(mapped);
    const std::size_t head = ((address + page - 1) & ~(page - 1)) - address;
    if (head > 0) munmap(base, head);
    munmap(base + head + rounded, slack - head);  // head < page = slack: a tail is always left
    base += head;
    // Advice only: where THP is off the arena stays on small pages and works the same.
    (void)madvise(base, rounded, MADV_HUGEPAGE);
  }
  // Writing each page backs it with real memory now, so the cycle never faults one in.
  for (std::size_t offset = 0; offset < rounded; offset += page_size()) base[offset] = std::byte{0};
  return Arena(base, rounded);
}

Arena::Arena(Arena&& other) noexcept
    : base_(std::exchange(other.base_, nullptr)),
      capacity_(std::exchange(other.capacity_, 0)),
      used_(std::exchange(other.used_, 0)),
      failed_(std::exchange(other.failed_, 0)),
      coloured_(std::exchange(other.coloured_, 0)),
      sealed_(std::exchange(other.sealed_, false)) {}

Arena& Arena::operator=(Arena&& other) noexcept {
  if (this != &other) {
    unmap();
    base_ = std::exchange(other.base_, nullptr);
    capacity_ = std::exchange(other.capacity_, 0);
    used_ = std::exchange(other.used_, 0);
    failed_ = std::exchange(other.failed_, 0);
    coloured_ = std::exchange(other.coloured_, 0);
    sealed_ = std::exchange(other.sealed_, false);
  }
  return *this;
}

Arena::~Arena() { unmap(); }

void Arena::unmap() noexcept {
  if (base_ != nullptr) munmap(base_, capacity_);
  base_ = nullptr;
}

void* Arena::allocate(std::size_t bytes, std::size_t alignment) noexcept {
  if (sealed_ || alignment == 0 || (alignment & (alignment - 1)) != 0) {
    failed_ += 1;
    return nullptr;
  }
  // Align the address, not the offset, so alignments above the page size hold too.
  const auto address = reinterpret_cast<std::uintptr_t>(base_) + used_;
  const std::size_t aligned = used_ + (((address + alignment - 1) & ~(alignment - 1)) - address);
  std::size_t start = aligned;
  if (bytes >= kColouredFrom && alignment <= kColourStep) {
    // The next colour's page offset, rounded down to the alignment, at or after `aligned`.
    const std::size_t colour = coloured_ * kColourStep % kColourPeriod / alignment * alignment;
    const std::uintptr_t at = reinterpret_cast<std::uintptr_t>(base_) + aligned;
    const std::size_t coloured = aligned + ((colour - at % kColourPeriod) & (kColourPeriod - 1));
    if (coloured <= capacity_ && bytes <= capacity_ - coloured) {
      start = coloured;
      coloured_ += 1;
    }
  }
  if (start > capacity_ || bytes > capacity_ - start) {
    failed_ += 1;
    return nullptr;
  }
  used_ = start + bytes;
  return base_ + start;
}

}  // namespace s2d::platform
