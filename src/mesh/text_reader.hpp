// hybridmodal — strict line/token reading shared by the mesh readers.
//
// Everything here produces one-line messages of the form "<path>:<line>: <what>";
// nothing throws.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "hybridmodal/status.hpp"

namespace hm::detail {

/// Reads a whole regular file into memory. Error: "<path>: cannot open (<reason>)".
Result<std::string> read_file_text(const std::string& path);

/// Parses a whole token as a base-10 integer (optional sign). Rejects empty
/// tokens, trailing junk and values outside int64.
bool parse_int(std::string_view token, int64_t& out);

/// Parses a whole token as a finite double (optional sign). Rejects trailing
/// junk, NaN, Inf, hex floats and values outside the double range.
bool parse_double(std::string_view token, double& out);

/// `s` made safe for a one-line message: control and non-ASCII bytes become
/// '?', and it is cut to `max_len` characters ("..." appended).
std::string printable(std::string_view s, std::size_t max_len = 40);

/// Formats a double for messages with 3 significant digits ("-1.2e-06").
std::string format_number(double v);

/// Walks an in-memory text line by line and splits each line into
/// whitespace-separated tokens. Blank lines (and, with a comment character,
/// everything from that character to the end of the line) are skipped.
/// Not copyable or movable: tokens point into the owned text.
class LineReader {
public:
    /// `path` is used in messages only. `comment` = 0 means no comments.
    LineReader(std::string path, std::string text, char comment = '\0');
    LineReader(const LineReader&) = delete;
    LineReader& operator=(const LineReader&) = delete;

    /// Advances to the next line with at least one token; false at the end.
    bool next();
    /// Number of tokens on the current line.
    [[nodiscard]] std::size_t size() const { return tokens_.size(); }
    /// Token `i` of the current line (i < size()).
    [[nodiscard]] std::string_view operator[](std::size_t i) const { return tokens_[i]; }
    /// 1-based number of the current line (after the end: the last line).
    [[nodiscard]] int64_t line() const { return line_; }
    [[nodiscard]] const std::string& path() const { return path_; }
    /// Bytes not yet read; an upper bound for how many records can follow.
    [[nodiscard]] std::size_t bytes_left() const { return text_.size() - pos_; }
    /// Offset of the next unread byte from the start of the file (after next(): the
    /// byte after the current line's newline).
    [[nodiscard]] std::size_t offset() const { return pos_; }
    /// Binary payloads (binary .msh): the next `n` raw bytes from offset(), which
    /// then moves past them (the newlines among them are counted as lines, so
    /// line() still numbers the file's lines). False, taking nothing, when fewer
    /// than `n` bytes are left. The view stays valid while the reader lives.
    bool take_bytes(std::size_t n, std::string_view& out);

    /// "<path>:<line>: <what>" for the current line.
    [[nodiscard]] Status error(std::string_view what) const;
    /// Error for running out of lines: "<path>:<line>: unexpected end of file, <expected>".
    [[nodiscard]] Status eof(std::string_view expected) const;
    /// Error unless the current line has exactly `n` tokens.
    [[nodiscard]] Status expect_size(std::size_t n, std::string_view what) const;
    /// Parses token `i` as an integer in [lo, hi]; error names `what`.
    [[nodiscard]] Status get_int(std::size_t i, int64_t& out, std::string_view what,
                                 int64_t lo = INT64_MIN, int64_t hi = INT64_MAX) const;
    /// Parses token `i` as a finite double; error names `what`.
    [[nodiscard]] Status get_double(std::size_t i, double& out, std::string_view what) const;

private:
    std::string path_;
    std::string text_;
    std::size_t pos_ = 0;
    int64_t line_ = 0;
    char comment_;
    std::vector<std::string_view> tokens_;
};

/// Caps a count read from a header before it is used to reserve memory.
inline std::size_t reserve_cap(int64_t count, std::size_t bytes_left) {
    const auto c = static_cast<std::size_t>(count < 0 ? 0 : count);
    return c < bytes_left / 2 ? c : bytes_left / 2;
}

}  // namespace hm::detail
