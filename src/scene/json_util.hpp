// hybridmodal — JSON helpers for the scene parser (internal; see scene_json.cpp).
//
// parse_json() reads strict JSON text into a nlohmann::json DOM without throwing:
// syntax errors come back as "<source>:<line>:<column>: JSON syntax error: ...",
// duplicate keys and absurd nesting as "<source>: <json path>: ...".
// Obj and the typed readers check a DOM node against what the scene format
// expects and throw scene_json::Error{path, what}; parse_scene() catches it, so
// nothing thrown here ever leaves the public API.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace hm::scene_json {

using json = nlohmann::json;

/// A scene error: the JSON path of the offending value and what is wrong with it.
struct Error {
    std::string path;
    std::string what;
};

[[noreturn]] inline void fail(std::string path, std::string what) {
    throw Error{std::move(path), std::move(what)};
}

/// `s` with control characters escaped, so that a message stays on one line.
inline std::string printable(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    for (const char c : s) {
        const auto u = static_cast<unsigned char>(c);
        if (u < 0x20 || u == 0x7f) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\x%02x", u);
            out += buf;
        } else {
            out += c;
        }
    }
    return out;
}

inline std::string squote(std::string_view s) { return "'" + printable(s) + "'"; }

inline std::string child_path(const std::string& path, std::string_view key) {
    return path.empty() ? printable(key) : path + "." + printable(key);
}
inline std::string item_path(const std::string& path, size_t i) {
    return path + "[" + std::to_string(i) + "]";
}

/// A number for a message: shortest form that reads back the same.
inline std::string fmt(double v) {
    char buf[40];
    for (int prec = 6; prec <= 17; ++prec) {
        std::snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (std::strtod(buf, nullptr) == v) break;
    }
    return buf;
}

// ---- text -> DOM ---------------------------------------------------------------

/// SAX handler that builds the DOM, rejects duplicate keys and deep nesting, and
/// keeps the byte position of a syntax error instead of throwing.
class DomBuilder final : public nlohmann::json_sax<json> {
public:
    static constexpr size_t kMaxDepth = 64;

    json root;
    std::optional<size_t> error_byte;  ///< set on a syntax error (chars read, 1-based)
    std::string error;                 ///< the syntax error text, or the structural error
    std::string error_path;            ///< JSON path of a structural error

    bool null() override { return put(json(nullptr)); }
    bool boolean(bool v) override { return put(json(v)); }
    bool number_integer(number_integer_t v) override { return put(json(v)); }
    bool number_unsigned(number_unsigned_t v) override { return put(json(v)); }
    bool number_float(number_float_t v, const string_t& /*text*/) override { return put(json(v)); }
    bool string(string_t& v) override { return put(json(std::move(v))); }
    bool binary(binary_t& /*v*/) override { return false; }  // never produced by JSON text
    bool start_object(size_t /*n*/) override { return open(json::object()); }
    bool start_array(size_t /*n*/) override { return open(json::array()); }
    bool end_object() override { return close(); }
    bool end_array() override { return close(); }

    bool key(string_t& k) override {
        Frame& f = stack_.back();
        if (f.node->contains(k)) {
            error_path = path(false);
            error = "duplicate key " + squote(k);
            return false;
        }
        f.key = k;
        slot_ = &(*f.node)[k];
        return true;
    }

    bool parse_error(size_t position, const std::string& /*last_token*/,
                     const nlohmann::json::exception& ex) override {
        error_byte = position;
        error = describe(ex.what());
        return false;
    }

private:
    struct Frame {
        json* node;
        std::string key;  // current key when node is an object
    };
    std::vector<Frame> stack_;
    json* slot_ = nullptr;  // where the next value goes when the top is an object

    json* put_ptr(json&& v) {
        if (stack_.empty()) {
            root = std::move(v);
            return &root;
        }
        json& top = *stack_.back().node;
        if (top.is_array()) {
            top.push_back(std::move(v));
            return &top.back();
        }
        *slot_ = std::move(v);
        return slot_;
    }
    bool put(json&& v) {
        put_ptr(std::move(v));
        return true;
    }
    bool open(json&& v) {
        if (stack_.size() >= kMaxDepth) {
            error_path = path(true);
            error = "nesting deeper than " + std::to_string(kMaxDepth) + " levels";
            return false;
        }
        json* p = put_ptr(std::move(v));
        stack_.push_back({p, {}});
        return true;
    }
    bool close() {
        stack_.pop_back();
        return true;
    }
    // Path of the innermost open container, or with `pending` of the value about
    // to be added to it.
    [[nodiscard]] std::string path(bool pending) const {
        std::string p;
        for (size_t i = 0; i < stack_.size(); ++i) {
            const bool last = i + 1 == stack_.size();
            if (last && !pending) break;
            const json& n = *stack_[i].node;
            if (n.is_array())
                p = item_path(p, last ? n.size() : n.size() - 1);
            else
                p = child_path(p, stack_[i].key);
        }
        return p;
    }
    // "[json.exception.parse_error.101] parse error at line 1, column 2: syntax
    // error while parsing value - ..." -> "... (while parsing value)".
    static std::string describe(std::string_view what) {
        if (what.substr(0, 1) == "[") {
            const size_t e = what.find("] ");
            if (e != std::string_view::npos) what.remove_prefix(e + 2);
        }
        if (what.substr(0, 11) == "parse error") {
            const size_t c = what.find(": ");
            if (c != std::string_view::npos) what.remove_prefix(c + 2);
        }
        // "syntax error while parsing value - X" -> "X (while parsing value)"
        constexpr std::string_view lead = "syntax error while ";
        if (what.substr(0, lead.size()) == lead) {
            const size_t dash = what.find(" - ");
            if (dash != std::string_view::npos)
                return printable(what.substr(dash + 3)) + " (" + printable(what.substr(13, dash - 13)) + ")";
        }
        return printable(what);
    }
};

/// 1-based line and column (in bytes) of the character nlohmann reported after
/// reading `chars_read` characters (the offending one is the last read).
inline std::pair<size_t, size_t> line_column(std::string_view text, size_t chars_read) {
    const size_t at = std::min(chars_read > 0 ? chars_read - 1 : 0, text.size());
    size_t line = 1, line_start = 0;
    for (size_t i = 0; i < at; ++i)
        if (text[i] == '\n') {
            ++line;
            line_start = i + 1;
        }
    return {line, at - line_start + 1};
}

/// Parses strict JSON (no comments, no trailing data). Returns the error message
/// (prefixed with `source`) or nullopt and fills `out`.
inline std::optional<std::string> parse_json(const std::string& text, const std::string& source, json& out) {
    DomBuilder b;
    const bool ok = json::sax_parse(text, &b, json::input_format_t::json, /*strict=*/true);
    if (ok) {
        out = std::move(b.root);
        return std::nullopt;
    }
    if (b.error_byte) {
        const auto [line, col] = line_column(text, *b.error_byte);
        return source + ":" + std::to_string(line) + ":" + std::to_string(col) +
               ": JSON syntax error: " + b.error;
    }
    if (b.error.empty()) b.error = "JSON parse failed";
    return source + ": " + (b.error_path.empty() ? "" : b.error_path + ": ") + b.error;
}

// ---- DOM checks ------------------------------------------------------------------

/// A JSON value and its path in the document.
struct Value {
    const json* j;
    std::string path;
    const json& operator*() const { return *j; }
    const json* operator->() const { return j; }
};

[[noreturn]] inline void wrong_type(const Value& v, std::string_view expected) {
    fail(v.path, "expected " + std::string(expected) + ", got " + v->type_name());
}

inline size_t edit_distance(std::string_view a, std::string_view b) {
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t diag = row[0];
        row[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            const size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diag = up;
        }
    }
    return row[b.size()];
}

/// A JSON object whose keys are checked against an allowed list up front.
class Obj {
public:
    /// `what` names the object in messages, e.g. "a region".
    Obj(const Value& v, std::initializer_list<std::string_view> allowed, std::string_view what = {})
        : j_(v.j), path_(v.path) {
        if (!v->is_object())
            wrong_type(v, what.empty() ? std::string("an object") : "an object (" + std::string(what) + ")");
        for (const auto& item : j_->items()) {
            const std::string& k = item.key();
            if (std::find(allowed.begin(), allowed.end(), k) != allowed.end()) continue;
            std::string msg = "unknown key " + squote(k);
            std::string_view best;
            size_t best_d = std::max<size_t>(1, k.size() / 3) + 1;  // suggest only close spellings
            for (const auto a : allowed)
                if (const size_t d = edit_distance(k, a); d < best_d) best_d = d, best = a;
            if (!best.empty()) {
                msg += " (did you mean " + squote(best) + "?)";
            } else {
                msg += what.empty() ? " (expected one of: " : " (" + std::string(what) + " takes: ";
                bool first = true;
                for (const auto a : allowed) msg += (first ? "" : ", ") + std::string(a), first = false;
                msg += ")";
            }
            fail(path_, msg);
        }
    }
    [[nodiscard]] const std::string& path() const { return path_; }
    [[nodiscard]] std::optional<Value> get(std::string_view key) const {
        const auto it = j_->find(key);
        if (it == j_->end()) return std::nullopt;
        return Value{&*it, child_path(path_, key)};
    }
    [[nodiscard]] Value need(std::string_view key) const {
        auto v = get(key);
        if (!v) fail(path_, "missing required key " + squote(key));
        return *v;
    }

private:
    const json* j_;
    std::string path_;
};

inline double number(const Value& v) {
    if (!v->is_number()) wrong_type(v, "a number");
    const double d = v->get<double>();
    if (!std::isfinite(d)) fail(v.path, "must be a finite number");
    return d;
}

/// An integer in [lo, hi]; integral floats such as 50.0 are accepted.
inline int integer(const Value& v, int lo, int hi) {
    if (!v->is_number()) wrong_type(v, "an integer");
    const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    if (v->is_number_unsigned()) {
        const auto u = v->get<uint64_t>();
        if (u > static_cast<uint64_t>(hi) || (lo > 0 && u < static_cast<uint64_t>(lo)))
            fail(v.path, "must be in " + range + ", got " + v->dump());
        return static_cast<int>(u);
    }
    if (v->is_number_integer()) {
        const auto i = v->get<int64_t>();
        if (i < lo || i > hi) fail(v.path, "must be in " + range + ", got " + v->dump());
        return static_cast<int>(i);
    }
    const double d = v->get<double>();
    if (!std::isfinite(d) || d != std::floor(d)) fail(v.path, "expected an integer, got " + fmt(d));
    if (d < lo || d > hi) fail(v.path, "must be in " + range + ", got " + fmt(d));
    return static_cast<int>(d);
}

inline bool boolean(const Value& v) {
    if (!v->is_boolean()) wrong_type(v, "true or false");
    return v->get<bool>();
}

inline const std::string& string(const Value& v) {
    if (!v->is_string()) wrong_type(v, "a string");
    return v->get_ref<const std::string&>();
}

inline std::string nonempty_string(const Value& v) {
    const std::string& s = string(v);
    if (s.empty()) fail(v.path, "must not be empty");
    return s;
}

/// An array's elements with their paths. `min_size` elements at least.
inline std::vector<Value> array(const Value& v, size_t min_size = 0, std::string_view what = "an array") {
    if (!v->is_array()) wrong_type(v, what);
    if (v->size() < min_size)
        fail(v.path,
             "must have at least " + std::to_string(min_size) + (min_size == 1 ? " element" : " elements"));
    std::vector<Value> out;
    out.reserve(v->size());
    for (size_t i = 0; i < v->size(); ++i) out.push_back({&(*v)[i], item_path(v.path, i)});
    return out;
}

/// An array of exactly n finite numbers.
inline std::vector<double> numbers(const Value& v, size_t n, std::string_view what) {
    if (!v->is_array() || v->size() != n) {
        if (v->is_array())
            fail(v.path, "expected " + std::string(what) + ", got an array of " + std::to_string(v->size()));
        wrong_type(v, what);
    }
    std::vector<double> out;
    for (const Value& e : array(v)) out.push_back(number(e));
    return out;
}

}  // namespace hm::scene_json
