#pragma once
// Messages in flight toward one receiver: a fixed pool of slots, each holding a message and
// its emulated arrival time. Built at init; acquire/commit/take never allocate. Single
// threaded: the owner (the receiver's cycle thread, or the lockstep driver) does all calls.
//
// Overflow policy: acquire() returns null when every slot is in flight; the caller drops the
// new message and counts it. An emulated link that holds more than its capacity of messages
// is configured wrongly (capacity should exceed the latency bound times the message rate).

#include <cstddef>
#include <cstdint>
#include <memory>

#include "s2d/platform/clock.hpp"

namespace s2d::drivers::v2x {

template <class T>
class DelayLine {
 public:
  explicit DelayLine(std::size_t capacity)
      : capacity_(capacity), items_(std::make_unique<T[]>(capacity)), slots_(std::make_unique<Slot[]>(capacity)) {}
  DelayLine(const DelayLine&) = delete;
  DelayLine& operator=(const DelayLine&) = delete;

  // A free slot to fill, or null when all are in flight.
  [[nodiscard]] T* acquire() noexcept {
    for (std::size_t i = 0; i < capacity_; ++i) {
      if (slots_[i].state == State::kFree) {
        slots_[i].state = State::kFilling;
        return &items_[i];
      }
    }
    return nullptr;
  }
  // Puts an acquired slot in flight until `arrival`.
  void commit(T* item, platform::TimePoint arrival) noexcept {
    Slot& s = slots_[index_of(item)];
    s.state = State::kInFlight;
    s.arrival = arrival;
    s.order = next_order_++;
  }
  // Gives an acquired slot back unused.
  void release(T* item) noexcept { slots_[index_of(item)].state = State::kFree; }

  // The in-flight message due first at `now` (earliest arrival, then publication order),
  // or null. The caller reads it, then calls release().
  [[nodiscard]] T* take_due(platform::TimePoint now, platform::TimePoint& arrival) noexcept {
    std::size_t best = capacity_;
    for (std::size_t i = 0; i < capacity_; ++i) {
      const Slot& s = slots_[i];
      if (s.state != State::kInFlight || s.arrival > now) continue;
      if (best == capacity_ || s.arrival < slots_[best].arrival ||
          (s.arrival == slots_[best].arrival && s.order < slots_[best].order)) {
        best = i;
      }
    }
    if (best == capacity_) return nullptr;
    slots_[best].state = State::kFilling;
    arrival = slots_[best].arrival;
    return &items_[best];
  }

  [[nodiscard]] std::size_t in_flight() const noexcept {
    std::size_t n = 0;
    for (std::size_t i = 0; i < capacity_; ++i) n += slots_[i].state == State::kInFlight ? 1 : 0;
    return n;
  }
  [[nodiscard]] std::size_t capacity() const noexcept { return capacity_; }

 private:
  enum class State : std::uint8_t { kFree, kFilling, kInFlight };
  struct Slot {
    State state = State::kFree;
    platform::TimePoint arrival{};
    std::uint64_t order = 0;
  };
  std::size_t index_of(const T* item) const noexcept { return static_cast<std::size_t>(item - items_.get()); }

  std::size_t capacity_;
  std::unique_ptr<T[]> items_;
  std::unique_ptr<Slot[]> slots_;
  std::uint64_t next_order_ = 0;
};

}  // namespace s2d::drivers::v2x
