#pragma once
// Init-time memory. One block is mapped and prefaulted when the process starts, sized from
// the configuration; every buffer of the cycle is carved from it by bumping an offset.
// After seal(), the arena refuses further requests (and counts them): a late request is a
// bug on the cycle path, and refusing it makes the bug visible instead of silently growing.

#include <cstddef>
#include <cstdint>
#include <new>
#include <span>
#include <type_traits>

#include "s2d/platform/status.hpp"

namespace s2d::platform {

class Arena {
 public:
  // Maps `capacity_bytes` of anonymous memory and touches every page, so no page fault
  // happens later on the cycle path. From 2 MiB on, the capacity is rounded to 2 MiB, the
  // base is 2 MiB-aligned and the memory is advised to transparent huge pages.
  [[nodiscard]] static Expected<Arena, InitError> create(std::size_t capacity_bytes);

  Arena(Arena&& other) noexcept;
  Arena& operator=(Arena&& other) noexcept;
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;
  ~Arena();

  // Returns nullptr when exhausted or sealed; the failure is counted. Requests of
  // kColouredFrom bytes or more (with an alignment up to kColourStep) start at a page offset
  // of their own, where it fits: see kColourStep.
  [[nodiscard]] void* allocate(std::size_t bytes, std::size_t alignment) noexcept;

  // Large buffers are "coloured": the n-th starts at page offset n * kColourStep mod
  // kColourPeriod, as slab colouring and jemalloc's cache-oblivious large allocations do.
  // Bumped one after another, maps whose size is a multiple of the page would all start at
  // the same page offset, so the same cell of every map would fall into the same L1 sets
  // (whose index is address bits 6-11), and a kernel reading five maps side by side would
  // evict its own lines: the attention over five 28 MB maps ran about 15 % slower that way
  // (Zen 5, docs/architecture.md, "Memory"). 13 lines is coprime with the 64 lines of a
  // page, so all 64 offsets come before one repeats. The cost: under a page per large buffer.
  static constexpr std::size_t kColourPeriod = 4096;
  static constexpr std::size_t kColourStep = 13 * 64;
  static constexpr std::size_t kColouredFrom = std::size_t{64} << 10;

  // Value-initialised array of n elements (zeroed for arithmetic types); empty on failure.
  template <class T>
  [[nodiscard]] std::span<T> allocate_array(std::size_t n) noexcept {
    static_assert(std::is_trivially_destructible_v<T>, "the arena never runs destructors");
    static_assert(std::is_nothrow_default_constructible_v<T>);
    if (n > max_size() / sizeof(T)) {
      failed_ += 1;
      return {};
    }
    void* memory = allocate(n * sizeof(T), alignof(T) < 64 ? 64 : alignof(T));
    if (memory == nullptr) return {};
    T* first = static_cast<T*>(memory);
    for (std::size_t i = 0; i < n; ++i) new (first + i) T();
    return {first, n};
  }

  void seal() noexcept { sealed_ = true; }

  [[nodiscard]] bool sealed() const noexcept { return sealed_; }
  [[nodiscard]] std::size_t capacity() const noexcept { return capacity_; }
  [[nodiscard]] std::size_t used() const noexcept { return used_; }
  [[nodiscard]] std::size_t remaining() const noexcept { return capacity_ - used_; }
  [[nodiscard]] std::uint64_t failed_allocations() const noexcept { return failed_; }

 private:
  Arena(std::byte* base, std::size_t capacity) noexcept : base_(base), capacity_(capacity) {}
  static constexpr std::size_t max_size() noexcept { return SIZE_MAX / 2; }
  void unmap() noexcept;

  std::byte* base_ = nullptr;
  std::size_t capacity_ = 0;
  std::size_t used_ = 0;
  std::uint64_t failed_ = 0;
  std::size_t coloured_ = 0;  // large buffers placed so far
  bool sealed_ = false;
};

// A fixed set of N objects handed out and returned in O(1), for things that come and go
// during operation (message buffers, sweep buffers). Storage and the free list come from an
// Arena; the pool is owned by one thread. An empty pool refuses and counts.
template <class T>
class FixedPool {
 public:
  [[nodiscard]] static Expected<FixedPool, InitError> create(Arena& arena, std::size_t capacity) {
    FixedPool pool;
    pool.objects_ = arena.allocate_array<T>(capacity);
    pool.free_ = arena.allocate_array<std::uint32_t>(capacity);
    if (capacity > UINT32_MAX || pool.objects_.size() != capacity || pool.free_.size() != capacity) {
      return unexpected(InitError{"arena too small for a pool of " + std::to_string(capacity) + " objects of " +
                                  std::to_string(sizeof(T)) + " bytes"});
    }
    for (std::size_t i = 0; i < capacity; ++i) pool.free_[i] = static_cast<std::uint32_t>(capacity - 1 - i);
    pool.free_count_ = capacity;
    return pool;
  }

  [[nodiscard]] T* acquire() noexcept {
    if (free_count_ == 0) {
      exhausted_ += 1;
      return nullptr;
    }
    return &objects_[free_[--free_count_]];
  }

  // `object` must come from this pool's acquire() and not be released twice.
  [[nodiscard]] Status release(T* object) noexcept {
    if (object < objects_.data() || object >= objects_.data() + objects_.size()) {
      return Status(Errc::kInvalidArgument, "pool: object does not belong to this pool");
    }
    if (free_count_ == free_.size()) return Status(Errc::kInvalidArgument, "pool: more releases than acquires");
    free_[free_count_++] = static_cast<std::uint32_t>(object - objects_.data());
    return Status::ok();
  }

  [[nodiscard]] std::size_t capacity() const noexcept { return objects_.size(); }
  [[nodiscard]] std::size_t available() const noexcept { return free_count_; }
  [[nodiscard]] std::uint64_t exhausted() const noexcept { return exhausted_; }

 private:
  FixedPool() = default;

  std::span<T> objects_;
  std::span<std::uint32_t> free_;
  std::size_t free_count_ = 0;
  std::uint64_t exhausted_ = 0;
};

}  // namespace s2d::platform
