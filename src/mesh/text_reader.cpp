#include "mesh/text_reader.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>

namespace hm::detail {

Result<std::string> read_file_text(const std::string& path) {
    try {
        std::error_code ec;
        const auto st = std::filesystem::status(path, ec);
        if (ec || !std::filesystem::exists(st)) {
            return Result<std::string>::failure(printable(path, 400) + ": cannot open (no such file)");
        }
        if (!std::filesystem::is_regular_file(st)) {
            return Result<std::string>::failure(printable(path, 400) + ": cannot open (not a regular file)");
        }
        std::ifstream in(path, std::ios::binary);
        if (!in) {
            return Result<std::string>::failure(printable(path, 400) + ": cannot open (" +
                                                printable(std::strerror(errno), 80) + ")");
        }
        std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        if (in.bad()) return Result<std::string>::failure(printable(path, 400) + ": read error");
        return text;
    } catch (const std::exception& e) {
        return Result<std::string>::failure(printable(path, 400) + ": cannot read (" + printable(e.what(), 80) +
                                            ")");
    }
}

namespace {
std::string_view strip_plus(std::string_view t) {
    if (t.size() > 1 && t[0] == '+' && t[1] != '-' && t[1] != '+') t.remove_prefix(1);
    return t;
}
}  // namespace

bool parse_int(std::string_view token, int64_t& out) {
    token = strip_plus(token);
    if (token.empty()) return false;
    int64_t v = 0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || ptr != token.data() + token.size()) return false;
    out = v;
    return true;
}

bool parse_double(std::string_view token, double& out) {
    token = strip_plus(token);
    if (token.empty()) return false;
    double v = 0;
    const auto [ptr, ec] =
        std::from_chars(token.data(), token.data() + token.size(), v, std::chars_format::general);
    if (ec != std::errc() || ptr != token.data() + token.size() || !std::isfinite(v)) return false;
    out = v;
    return true;
}

std::string printable(std::string_view s, std::size_t max_len) {
    std::string r;
    const bool cut = s.size() > max_len;
    if (cut) s = s.substr(0, max_len);
    r.reserve(s.size() + 3);
    for (const char c : s) {
        const auto u = static_cast<unsigned char>(c);
        r.push_back(u >= 0x20 && u < 0x7f ? c : '?');
    }
    if (cut) r += "...";
    return r;
}

std::string format_number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

LineReader::LineReader(std::string path, std::string text, char comment)
    : path_(printable(path, 400)), text_(std::move(text)), comment_(comment) {}

bool LineReader::next() {
    tokens_.clear();
    while (pos_ < text_.size()) {
        const std::size_t nl = text_.find('\n', pos_);
        const std::size_t end = nl == std::string::npos ? text_.size() : nl;
        std::string_view ln(text_.data() + pos_, end - pos_);
        pos_ = nl == std::string::npos ? text_.size() : nl + 1;
        ++line_;
        if (comment_ != '\0') {
            const std::size_t c = ln.find(comment_);
            if (c != std::string_view::npos) ln = ln.substr(0, c);
        }
        std::size_t i = 0;
        const auto is_space = [](char ch) {
            return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\v' || ch == '\f';
        };
        while (i < ln.size()) {
            while (i < ln.size() && is_space(ln[i])) ++i;
            const std::size_t b = i;
            while (i < ln.size() && !is_space(ln[i])) ++i;
            if (i > b) tokens_.push_back(ln.substr(b, i - b));
        }
        if (!tokens_.empty()) return true;
    }
    return false;
}

bool LineReader::take_bytes(std::size_t n, std::string_view& out) {
    if (n > text_.size() - pos_) return false;
    out = std::string_view(text_.data() + pos_, n);
    pos_ += n;
    line_ += static_cast<int64_t>(std::count(out.begin(), out.end(), '\n'));
    tokens_.clear();
    return true;
}

Status LineReader::error(std::string_view what) const {
    return Status::error(path_ + ":" + std::to_string(std::max<int64_t>(line_, 1)) + ": " + std::string(what));
}

Status LineReader::eof(std::string_view expected) const {
    return error("unexpected end of file, " + std::string(expected));
}

Status LineReader::expect_size(std::size_t n, std::string_view what) const {
    if (tokens_.size() == n) return Status::ok();
    return error(std::string(what) + ": expected " + std::to_string(n) + " values, got " +
                 std::to_string(tokens_.size()));
}

Status LineReader::get_int(std::size_t i, int64_t& out, std::string_view what, int64_t lo, int64_t hi) const {
    int64_t v = 0;
    if (i >= tokens_.size() || !parse_int(tokens_[i], v)) {
        return error("bad " + std::string(what) + " '" + printable(i < tokens_.size() ? tokens_[i] : "") +
                     "' (expected an integer)");
    }
    if (v < lo || v > hi) {
        const std::string range = hi == INT64_MAX   ? "must be at least " + std::to_string(lo)
                                  : lo == INT64_MIN ? "must be at most " + std::to_string(hi)
                                                    : std::to_string(lo) + ".." + std::to_string(hi);
        return error(std::string(what) + " " + std::to_string(v) + " out of range (" + range + ")");
    }
    out = v;
    return Status::ok();
}

Status LineReader::get_double(std::size_t i, double& out, std::string_view what) const {
    if (i >= tokens_.size() || !parse_double(tokens_[i], out)) {
        return error("bad " + std::string(what) + " '" + printable(i < tokens_.size() ? tokens_[i] : "") +
                     "' (expected a finite number)");
    }
    return Status::ok();
}

}  // namespace hm::detail
