#pragma once
// Errors as values: every fallible function in core/ returns Result<T> or
// Status. Messages say what was wrong and, where possible, what to do.
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

namespace cairn {

struct Error {
  std::string message;
  // The operation may succeed if retried unchanged (a lost database
  // connection); a caller such as the server answers UNAVAILABLE then.
  bool retryable = false;
};

// E: the error type; a richer one than Error (e.g. one that says which
// input was at fault) must be constructible from Error and carry `message`.
template <class T, class E = Error>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design
  Result(E error) : v_(std::move(error)) {}  // NOLINT
  template <class G = E>
  requires(!std::is_same_v<G, Error>) Result(Error error) : v_(E(std::move(error))) {}  // NOLINT

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  const std::string& error() const { return std::get<1>(v_).message; }
  const E& failure() const { return std::get<1>(v_); }
  bool retryable() const {
    if constexpr (requires(const E& e) { e.retryable; }) return !ok() && std::get<1>(v_).retryable;
    return false;
  }

 private:
  std::variant<T, E> v_;
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error e) : error_(std::move(e.message)), ok_(false), retryable_(e.retryable) {}  // NOLINT
  static Status Ok() { return {}; }
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const std::string& error() const { return error_; }
  bool retryable() const { return retryable_; }

 private:
  std::string error_;
  bool ok_ = true;
  bool retryable_ = false;
};

inline Error MakeError(std::string message) { return Error{std::move(message)}; }
inline Error MakeRetryableError(std::string message) { return Error{std::move(message), true}; }

}  // namespace cairn
