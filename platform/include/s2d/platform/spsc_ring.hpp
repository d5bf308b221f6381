#pragma once
// Bounded lock-free single-producer single-consumer FIFO.
//
// Ownership: `head_` (next slot to write) is written only by the producer, `tail_` (next
// slot to read) only by the consumer. Each side keeps a private copy of the other side's
// index and re-reads the shared one only when the copy says full/empty, so in steady state
// a push or pop touches one shared cache line, not two.
//
// Overflow policy: reject the newest element and count it (`overflows()`). Dropping the
// oldest instead would need the producer to move the consumer's index, i.e. two writers on
// one variable and a race on the slot being read; where only the newest value matters, use
// `Mailbox` (which overwrites by design) instead of a ring.
//
// Indices are 64-bit and increase forever (wrap after ~5e11 years at 1 GHz), so full and
// empty are `head - tail == N` and `head == tail` without a sacrificed slot.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "s2d/platform/cache_line.hpp"

namespace s2d::platform {

template <class T, std::size_t Capacity>
class SpscRing {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "capacity must be a power of two");
  static_assert(std::is_nothrow_copy_assignable_v<T> || std::is_nothrow_move_assignable_v<T>,
                "elements are assigned on the cycle path and must not throw");

 public:
  static constexpr std::size_t kCapacity = Capacity;

  SpscRing() = default;
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  // Producer side. Returns false (and counts an overflow) when the ring is full.
  [[nodiscard]] bool try_push(const T& value) noexcept {
    return emplace_with([&](T& slot) noexcept { slot = value; });
  }

  // Producer side: fills the slot in place (avoids a temporary for large elements).
  template <class Fill>
  [[nodiscard]] bool emplace_with(Fill&& fill) noexcept {
    // relaxed: head_ is written only by this thread, so it sees its own last store.
    const std::uint64_t head = head_.load(std::memory_order_relaxed);
    if (head - producer_cached_tail_ == Capacity) {
      // acquire: pairs with the consumer's release store of tail_, so the consumer's read
      // of the slot we are about to overwrite happens-before our write to it.
      producer_cached_tail_ = tail_.load(std::memory_order_acquire);
      if (head - producer_cached_tail_ == Capacity) {
        // relaxed: a statistic; no other data is published through it.
        overflows_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
    }
    fill(slots_[head & kMask]);
    // release: the slot contents written above become visible to a consumer that
    // acquire-loads the new head.
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer side. Returns false when the ring is empty.
  [[nodiscard]] bool try_pop(T& out) noexcept {
    return consume_with([&](T& slot) noexcept { out = std::move(slot); });
  }

  // Consumer side: reads the front slot in place, then frees it.
  template <class Read>
  [[nodiscard]] bool consume_with(Read&& read) noexcept {
    // relaxed: tail_ is written only by this thread.
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == consumer_cached_head_) {
      // acquire: pairs with the producer's release store of head_, making the slot
      // contents written before it visible here.
      consumer_cached_head_ = head_.load(std::memory_order_acquire);
      if (tail == consumer_cached_head_) return false;
    }
    read(slots_[tail & kMask]);
    // release: our reads of the slot happen-before the producer's next write to it.
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  // Approximate from either side (the other side may move concurrently); exact when quiet.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    return head >= tail ? static_cast<std::size_t>(head - tail) : 0;
  }
  [[nodiscard]] std::uint64_t pushed() const noexcept { return head_.load(std::memory_order_acquire); }
  [[nodiscard]] std::uint64_t popped() const noexcept { return tail_.load(std::memory_order_acquire); }
  [[nodiscard]] std::uint64_t overflows() const noexcept { return overflows_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::uint64_t kMask = Capacity - 1;

  // Producer's cache line: its index, its view of the consumer, its overflow counter.
  alignas(kCacheLine) std::atomic<std::uint64_t> head_{0};
  std::uint64_t producer_cached_tail_ = 0;
  std::atomic<std::uint64_t> overflows_{0};
  // Consumer's cache line.
  alignas(kCacheLine) std::atomic<std::uint64_t> tail_{0};
  std::uint64_t consumer_cached_head_ = 0;
  // Slots start on their own line so the first element does not share with the indices.
  alignas(kCacheLine) std::array<T, Capacity> slots_{};
};

}  // namespace s2d::platform
