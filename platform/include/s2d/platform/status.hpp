#pragma once
// Errors as values. `Status` is the cycle-path error: two words, no allocation, a static
// message. `InitError` carries a composed message for configuration and weight loading,
// where allocation is allowed. `Expected<T, E>` holds either a value or an error.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

namespace s2d::platform {

enum class Errc : std::uint16_t {
  kOk = 0,
  kInvalidArgument,
  kOutOfRange,
  kCapacityExceeded,
  kNotFound,
  kCorrupt,
  kUnavailable,
  kStale,
  kEndOfStream,
  kDeadlineMissed,
  kIoError,
  kPermissionDenied,
  kInternal,
};

[[nodiscard]] const char* errc_name(Errc code) noexcept;

class [[nodiscard]] Status {
 public:
  constexpr Status() noexcept = default;
  // `what` must outlive every copy of the status: pass a string literal.
  constexpr Status(Errc code, const char* what) noexcept : code_(code), what_(what) {}

  [[nodiscard]] static constexpr Status ok() noexcept { return Status(); }

  [[nodiscard]] constexpr bool is_ok() const noexcept { return code_ == Errc::kOk; }
  [[nodiscard]] constexpr Errc code() const noexcept { return code_; }
  [[nodiscard]] constexpr const char* what() const noexcept { return what_; }

  friend constexpr bool operator==(const Status& a, const Status& b) noexcept { return a.code_ == b.code_; }

 private:
  Errc code_ = Errc::kOk;
  const char* what_ = "ok";
};

struct InitError {
  std::string message;
};

template <class E>
struct Unexpected {
  E error;
};

template <class E>
[[nodiscard]] Unexpected<std::decay_t<E>> unexpected(E&& error) {
  return {std::forward<E>(error)};
}

[[noreturn]] inline void contract_violation(const char* what) noexcept {
  std::fprintf(stderr, "s2d: contract violation: %s\n", what);
  std::abort();
}

template <class T, class E = Status>
class [[nodiscard]] Expected {
 public:
  Expected(T value) noexcept(std::is_nothrow_move_constructible_v<T>)  // NOLINT(google-explicit-constructor)
      : state_(std::in_place_index<0>, std::move(value)) {}
  template <class G>
  Expected(Unexpected<G> error) noexcept(std::is_nothrow_constructible_v<E, G&&>)  // NOLINT
      : state_(std::in_place_index<1>, std::move(error.error)) {}

  [[nodiscard]] bool has_value() const noexcept { return state_.index() == 0; }
  explicit operator bool() const noexcept { return has_value(); }

  // Reading the value of an error (or the error of a value) is a programming error, not a
  // runtime condition: it stops the process instead of throwing.
  [[nodiscard]] T& value() & noexcept { return *checked_value(); }
  [[nodiscard]] const T& value() const& noexcept { return *const_cast<Expected*>(this)->checked_value(); }
  [[nodiscard]] T&& value() && noexcept { return std::move(*checked_value()); }
  [[nodiscard]] T& operator*() & noexcept { return value(); }
  [[nodiscard]] const T& operator*() const& noexcept { return value(); }
  [[nodiscard]] T* operator->() noexcept { return checked_value(); }
  [[nodiscard]] const T* operator->() const noexcept { return const_cast<Expected*>(this)->checked_value(); }

  [[nodiscard]] const E& error() const& noexcept {
    if (has_value()) contract_violation("Expected::error() on a value");
    return *std::get_if<1>(&state_);
  }

 private:
  T* checked_value() noexcept {
    if (!has_value()) contract_violation("Expected::value() on an error");
    return std::get_if<0>(&state_);
  }

  std::variant<T, E> state_;
};

// Success without a value, or an error.
template <class E>
class [[nodiscard]] Expected<void, E> {
 public:
  Expected() noexcept = default;
  template <class G>
  Expected(Unexpected<G> error) noexcept(std::is_nothrow_constructible_v<E, G&&>)  // NOLINT
      : error_(std::move(error.error)) {}

  [[nodiscard]] bool has_value() const noexcept { return !error_.has_value(); }
  explicit operator bool() const noexcept { return has_value(); }

  [[nodiscard]] const E& error() const& noexcept {
    if (has_value()) contract_violation("Expected::error() on a value");
    return *error_;
  }

 private:
  std::optional<E> error_;
};

}  // namespace s2d::platform
