// hybridmodal — result and error types used across the public API.
// No exceptions cross the public API: functions return Status or Result<T>.
#pragma once
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace hm {

/// Outcome of an operation: ok, or an error with a one-line message that says
/// what went wrong and where (file:line, element, key path, handle ...).
/// [[nodiscard]]: a Status that is dropped is a failure nobody sees; where ignoring one is
/// right, the call says so with (void) and a comment.
class [[nodiscard]] Status {
public:
    Status() = default;
    static Status ok() { return {}; }
    static Status error(std::string message) {
        Status s;
        s.message_ = std::move(message);
        s.ok_ = false;
        return s;
    }
    [[nodiscard]] bool is_ok() const { return ok_; }
    explicit operator bool() const { return ok_; }
    [[nodiscard]] const std::string& message() const { return message_; }

private:
    bool ok_ = true;
    std::string message_;
};

/// A value or an error message ([[nodiscard]] like Status).
template <class T>
class [[nodiscard]] Result {
public:
    Result(T value) : v_(std::move(value)) {}  // NOLINT(implicit)
    Result(Status error) : v_(std::move(error)) {}  // NOLINT(implicit); must be an error
    static Result failure(std::string message) { return Result(Status::error(std::move(message))); }
    [[nodiscard]] bool is_ok() const { return std::holds_alternative<T>(v_); }
    explicit operator bool() const { return is_ok(); }
    T& value() & { return std::get<T>(v_); }
    const T& value() const& { return std::get<T>(v_); }
    T&& value() && { return std::get<T>(std::move(v_)); }
    T* operator->() { return &std::get<T>(v_); }
    const T* operator->() const { return &std::get<T>(v_); }
    T& operator*() & { return std::get<T>(v_); }
    const T& operator*() const& { return std::get<T>(v_); }
    [[nodiscard]] const std::string& message() const {
        static const std::string empty;
        return is_ok() ? empty : std::get<Status>(v_).message();
    }
    [[nodiscard]] Status status() const { return is_ok() ? Status::ok() : std::get<Status>(v_); }

private:
    std::variant<T, Status> v_;
};

}  // namespace hm
