// hybridmodal — fixed-size binary values read from a LineReader's text (binary .msh).
//
// Values are read in the file's byte order: `swap` reverses each value's bytes
// (the file was written on a machine of the other endianness). Messages have the
// form "<path>: <section> (binary, byte <offset>): <what>", the offset being that
// of the value (or record) that is wrong; nothing throws.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "mesh/text_reader.hpp"

namespace hm::detail {

class BinaryValues {
public:
    explicit BinaryValues(LineReader& r) : r_(r) {}

    void set_swap(bool swap) { swap_ = swap; }
    [[nodiscard]] bool swap() const { return swap_; }
    /// Names the section in messages ("$Nodes") and marks where it starts.
    void begin(std::string section) {
        section_ = std::move(section);
        at_ = r_.offset();
    }

    /// Error at the last value read (or the section start).
    [[nodiscard]] Status error(std::string_view what) const { return error_at(at_, what); }
    /// Error at byte `offset` of the file (the start of a record).
    [[nodiscard]] Status error_at(std::size_t offset, std::string_view what) const {
        return Status::error(r_.path() + ": " + section_ + " (binary, byte " + std::to_string(offset) +
                             "): " + std::string(what));
    }

    /// Refuses (before anything is allocated for them) `count` records of at least
    /// `bytes_each` bytes when fewer bytes are left in the file.
    [[nodiscard]] Status need(int64_t count, int64_t bytes_each, std::string_view what) {
        at_ = r_.offset();
        const auto left = static_cast<int64_t>(r_.bytes_left());
        if (count > 0 && bytes_each > 0 && count > left / bytes_each) {
            return error(
                "unexpected end of file, " + std::to_string(count) + " " + std::string(what) + " need " +
                (count > INT64_MAX / bytes_each ? std::string("more") : std::to_string(count * bytes_each)) +
                " bytes, " + std::to_string(left) + " left");
        }
        return Status::ok();
    }

    /// A 4-byte int in [lo, hi].
    [[nodiscard]] Status i32(int64_t& out, std::string_view what, int64_t lo = INT32_MIN,
                             int64_t hi = INT32_MAX) {
        int32_t v = 0;
        if (!raw(&v, sizeof v)) return eof(what);
        return in_range(v, out, what, lo, hi);
    }

    /// An 8-byte unsigned size (size_t in the file) in [lo, hi] (hi <= INT64_MAX).
    [[nodiscard]] Status u64(int64_t& out, std::string_view what, int64_t lo = 0, int64_t hi = INT64_MAX) {
        uint64_t v = 0;
        if (!raw(&v, sizeof v)) return eof(what);
        if (v > static_cast<uint64_t>(INT64_MAX)) {
            return error(std::string(what) + " " + std::to_string(v) + " out of range (" + range(lo, hi) +
                         ")");
        }
        return in_range(static_cast<int64_t>(v), out, what, lo, hi);
    }

    /// An 8-byte IEEE double that must be finite.
    [[nodiscard]] Status f64(double& out, std::string_view what) {
        double v = 0;
        if (!raw(&v, sizeof v)) return eof(what);
        if (!std::isfinite(v)) return error("bad " + std::string(what) + " (not a finite number)");
        out = v;
        return Status::ok();
    }

    /// The raw bytes of one value in native order; false (nothing read) at the end.
    bool raw(void* dst, std::size_t n) {
        at_ = r_.offset();
        std::string_view b;
        if (!r_.take_bytes(n, b)) return false;
        char buf[8];
        std::memcpy(buf, b.data(), n);
        if (swap_) std::reverse(buf, buf + n);
        std::memcpy(dst, buf, n);
        return true;
    }

private:
    static std::string range(int64_t lo, int64_t hi) {
        return hi == INT64_MAX ? "must be at least " + std::to_string(lo)
                               : std::to_string(lo) + ".." + std::to_string(hi);
    }
    Status eof(std::string_view what) const {
        return error("unexpected end of file, expected " + std::string(what));
    }
    Status in_range(int64_t v, int64_t& out, std::string_view what, int64_t lo, int64_t hi) const {
        if (v < lo || v > hi)
            return error(std::string(what) + " " + std::to_string(v) + " out of range (" + range(lo, hi) +
                         ")");
        out = v;
        return Status::ok();
    }

    LineReader& r_;
    bool swap_ = false;
    std::string section_;
    std::size_t at_ = 0;
};

}  // namespace hm::detail
