// Result<T, E>: a value or an error, shaped as a strict subset of C++23 std::expected so the
// move to it later is a rename (docs/architecture.md: errors are values). No exceptions: value() on
// an error and error() on a value are programmer errors and abort.
#pragma once

#include <cstdlib>
#include <type_traits>
#include <utility>
#include <variant>

namespace tvs {

/// Wraps an error for construction: `return Unexpected(LinkError::kTimeout);`.
template <typename E>
class Unexpected {
 public:
  constexpr explicit Unexpected(E e) : error_(std::move(e)) {}
  constexpr const E& error() const { return error_; }

 private:
  E error_;
};

template <typename T, typename E>
class [[nodiscard]] Result {
 public:
  using value_type = T;
  using error_type = E;

  constexpr Result() requires std::is_default_constructible_v<T>
      : storage_(std::in_place_index<0>) {}
  constexpr Result(const T& v) : storage_(std::in_place_index<0>, v) {}        // NOLINT(implicit)
  constexpr Result(T&& v) : storage_(std::in_place_index<0>, std::move(v)) {}  // NOLINT
  template <typename G>
  constexpr Result(const Unexpected<G>& u)  // NOLINT(implicit)
      : storage_(std::in_place_index<1>, u.error()) {}

  constexpr bool has_value() const { return storage_.index() == 0; }
  constexpr explicit operator bool() const { return has_value(); }

  constexpr T& value() & {
    Check(has_value());
    return std::get<0>(storage_);
  }
  constexpr const T& value() const& {
    Check(has_value());
    return std::get<0>(storage_);
  }
  constexpr T&& value() && {
    Check(has_value());
    return std::get<0>(std::move(storage_));
  }
  constexpr const E& error() const {
    Check(!has_value());
    return std::get<1>(storage_);
  }
  template <typename U>
  constexpr T value_or(U&& fallback) const& {
    return has_value() ? std::get<0>(storage_) : static_cast<T>(std::forward<U>(fallback));
  }
  constexpr T* operator->() { return &value(); }
  constexpr const T* operator->() const { return &value(); }
  constexpr T& operator*() & { return value(); }
  constexpr const T& operator*() const& { return value(); }

 private:
  static constexpr void Check(bool ok) {
    if (!ok)
      std::abort();
  }
  std::variant<T, E> storage_;
};

/// Result<void, E>: success carries nothing.
template <typename E>
class [[nodiscard]] Result<void, E> {
 public:
  using value_type = void;
  using error_type = E;

  constexpr Result() = default;
  template <typename G>
  constexpr Result(const Unexpected<G>& u)  // NOLINT(implicit)
      : has_error_(true), error_(u.error()) {}

  constexpr bool has_value() const { return !has_error_; }
  constexpr explicit operator bool() const { return has_value(); }
  constexpr void value() const {
    if (has_error_)
      std::abort();
  }
  constexpr const E& error() const {
    if (!has_error_)
      std::abort();
    return error_;
  }

 private:
  bool has_error_ = false;
  E error_{};
};

}  // namespace tvs

#define GW_CONCAT_INNER_(a, b) a##b
#define GW_CONCAT_(a, b) GW_CONCAT_INNER_(a, b)

/// Returns the error of `expr` (a Result) from the enclosing function, which must return a
/// Result with the same error type.
#define GW_TRY(expr)                                    \
  do {                                                  \
    auto&& gw_try_result_ = (expr);                     \
    if (!gw_try_result_.has_value()) {                  \
      return ::tvs::Unexpected(gw_try_result_.error()); \
    }                                                   \
  } while (false)

/// `GW_TRY_ASSIGN(auto x, Foo());` declares/assigns x from Foo()'s value or returns its error.
#define GW_TRY_ASSIGN(lhs, expr) GW_TRY_ASSIGN_IMPL_(GW_CONCAT_(gw_try_tmp_, __LINE__), lhs, expr)
#define GW_TRY_ASSIGN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                        \
  if (!tmp.has_value()) {                   \
    return ::tvs::Unexpected(tmp.error());  \
  }                                         \
  lhs = std::move(tmp).value()

/// Fatal check for broken invariants (programmer errors), never for bad input.
#define GW_CHECK(cond)                                         \
  do {                                                         \
    if (!(cond)) {                                             \
      ::tvs::internal::CheckFailed(#cond, __FILE__, __LINE__); \
    }                                                          \
  } while (false)

namespace tvs::internal {
[[noreturn]] void CheckFailed(const char* expr, const char* file, int line);
}  // namespace tvs::internal
