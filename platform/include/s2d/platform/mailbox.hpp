#pragma once
// Latest-value mailbox between one writer and one reader: a triple buffer. The writer always
// has a slot of its own to fill, the reader always has a slot of its own to read, and the
// third slot is exchanged between them through one atomic byte. Neither side ever waits and
// neither ever sees a half-written value.
//
// Overflow policy: a write that replaces a value the reader has not taken yet drops that
// older value (drop oldest) and counts it in `overwritten()`.

#include <array>
#include <atomic>
#include <cstdint>
#include <type_traits>

#include "s2d/platform/cache_line.hpp"

namespace s2d::platform {

template <class T>
class Mailbox {
  static_assert(std::is_nothrow_copy_assignable_v<T>, "values are copied on the cycle path");

 public:
  Mailbox() = default;
  Mailbox(const Mailbox&) = delete;
  Mailbox& operator=(const Mailbox&) = delete;

  // Writer side.
  void write(const T& value) noexcept {
    slots_[writer_slot_] = value;
    publish();
  }
  // Writer side: fill the writer's slot in place, then publish it.
  template <class Fill>
  void write_with(Fill&& fill) noexcept {
    fill(slots_[writer_slot_]);
    publish();
  }

  // Reader side. Takes the newest published value if there is one; returns true then.
  // `value()` keeps returning the last value taken until the next successful refresh.
  [[nodiscard]] bool refresh() noexcept {
    // relaxed: only a hint. Only the reader clears kFresh, so if it is set now it stays set
    // until our exchange below, which does the synchronisation.
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    // acq_rel: acquire pairs with the writer's release in publish(), making the new slot's
    // contents visible; release hands our old slot back after our last read of it.
    const std::uint8_t previous = middle_.exchange(reader_slot_, std::memory_order_acq_rel);
    reader_slot_ = previous & kIndexMask;
    has_value_ = true;
    reads_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  [[nodiscard]] bool has_value() const noexcept { return has_value_; }
  [[nodiscard]] const T& value() const noexcept { return slots_[reader_slot_]; }

  [[nodiscard]] std::uint64_t writes() const noexcept { return writes_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint64_t reads() const noexcept { return reads_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint64_t overwritten() const noexcept { return overwritten_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::uint8_t kFresh = 0x4;
  static constexpr std::uint8_t kIndexMask = 0x3;

  void publish() noexcept {
    // acq_rel: release publishes the slot just written; acquire makes the reader's earlier
    // reads of the slot we get back happen-before our next write into it.
    const std::uint8_t previous =
        middle_.exchange(static_cast<std::uint8_t>(writer_slot_ | kFresh), std::memory_order_acq_rel);
    writer_slot_ = previous & kIndexMask;
    // relaxed: statistics only.
    writes_.fetch_add(1, std::memory_order_relaxed);
    if ((previous & kFresh) != 0) overwritten_.fetch_add(1, std::memory_order_relaxed);
  }

  // Slot roles start as writer = 0, middle = 1, reader = 2.
  alignas(kCacheLine) std::uint8_t writer_slot_ = 0;
  std::atomic<std::uint64_t> writes_{0};
  std::atomic<std::uint64_t> overwritten_{0};
  alignas(kCacheLine) std::atomic<std::uint8_t> middle_{1};
  alignas(kCacheLine) std::uint8_t reader_slot_ = 2;
  bool has_value_ = false;
  std::atomic<std::uint64_t> reads_{0};
  alignas(kCacheLine) std::array<T, 3> slots_{};
};

}  // namespace s2d::platform
