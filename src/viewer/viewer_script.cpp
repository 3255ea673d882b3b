// The viewer's script language (docs/VIEWER.md): parsing only.
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "viewer/viewer_input.hpp"

namespace hm::viewer {
namespace {

const char* kCommands =
    "wait N | move X Y | press left|right|middle [shift] | release left|right|middle | "
    "drag|rdrag|mdrag|sdrag X0 Y0 X1 Y1 N [hold] | scroll DY | key NAME | screenshot FILE.png | wait_bake [N] | resize W H | quit";

std::vector<std::string> split_words(const std::string& s) {
    std::istringstream in(s);
    std::vector<std::string> w;
    for (std::string t; in >> t;) w.push_back(t);
    return w;
}

bool parse_double(const std::string& s, double& out) {
    if (s.empty()) return false;
    errno = 0;
    char* end = nullptr;
    out = std::strtod(s.c_str(), &end);
    return end == s.c_str() + s.size() && errno == 0 && std::isfinite(out);
}

bool parse_int(const std::string& s, int& out) {
    if (s.empty()) return false;
    errno = 0;
    char* end = nullptr;
    const long v = std::strtol(s.c_str(), &end, 10);
    if (end != s.c_str() + s.size() || errno != 0 || v < 0 || v > 1000000) return false;
    out = static_cast<int>(v);
    return true;
}

int button_from_name(const std::string& s) {
    if (s == "left") return GLFW_MOUSE_BUTTON_LEFT;
    if (s == "right") return GLFW_MOUSE_BUTTON_RIGHT;
    if (s == "middle") return GLFW_MOUSE_BUTTON_MIDDLE;
    return -1;
}

}  // namespace

int key_from_name(const std::string& n) {
    if (n.size() == 1) {
        const char c = static_cast<char>(std::tolower(static_cast<unsigned char>(n[0])));
        if (c >= 'a' && c <= 'z') return GLFW_KEY_A + (c - 'a');
        if (c >= '0' && c <= '9') return GLFW_KEY_0 + (c - '0');
        if (c == '+') return GLFW_KEY_KP_ADD;
        if (c == '-') return GLFW_KEY_MINUS;
        if (c == '=') return GLFW_KEY_EQUAL;
    }
    if (n == "space") return GLFW_KEY_SPACE;
    if (n == "escape" || n == "esc") return GLFW_KEY_ESCAPE;
    if (n == "plus") return GLFW_KEY_KP_ADD;
    if (n == "minus") return GLFW_KEY_MINUS;
    if (n == "enter") return GLFW_KEY_ENTER;
    if (n == "tab") return GLFW_KEY_TAB;
    return 0;
}

Result<Script> parse_script(const std::string& text, const std::string& source) {
    Script s;
    s.source = source;
    std::istringstream in(text);
    std::string raw;
    int line = 0;
    while (std::getline(in, raw)) {
        ++line;
        if (auto h = raw.find('#'); h != std::string::npos) raw.resize(h);
        std::istringstream parts(raw);
        for (std::string piece; std::getline(parts, piece, ';');) {
            const auto w = split_words(piece);
            if (w.empty()) continue;
            auto fail = [&](const std::string& what) {
                return Result<Script>::failure(source + ":" + std::to_string(line) + ": " + what);
            };
            ScriptCommand c;
            c.line = line;
            const std::string& op = w[0];
            auto want = [&](size_t lo, size_t hi) { return w.size() - 1 >= lo && w.size() - 1 <= hi; };
            auto coord = [&](size_t i, double& out) {
                return parse_double(w[i], out) && out >= 0.0 && out <= 1.0;
            };
            if (op == "wait") {
                if (!want(1, 1) || !parse_int(w[1], c.frames)) return fail("usage: wait FRAMES (an integer >= 0)");
                c.op = ScriptCommand::Op::Wait;
            } else if (op == "move") {
                if (!want(2, 2) || !coord(1, c.v[0]) || !coord(2, c.v[1]))
                    return fail("usage: move X Y (normalised window coordinates in [0, 1])");
                c.op = ScriptCommand::Op::Move;
            } else if (op == "press" || op == "release") {
                if (!want(1, 2) || (c.button = button_from_name(w[1])) < 0 || (w.size() == 3 && w[2] != "shift"))
                    return fail("usage: " + op + " left|right|middle [shift]");
                if (w.size() == 3) c.mods = GLFW_MOD_SHIFT;
                c.op = op == "press" ? ScriptCommand::Op::Press : ScriptCommand::Op::Release;
            } else if (op == "drag" || op == "rdrag" || op == "mdrag" || op == "sdrag") {
                if (!want(5, 6) || !coord(1, c.v[0]) || !coord(2, c.v[1]) || !coord(3, c.v[2]) || !coord(4, c.v[3]) ||
                    !parse_int(w[5], c.frames) || c.frames < 1 || (w.size() == 7 && w[6] != "hold"))
                    return fail("usage: " + op + " X0 Y0 X1 Y1 FRAMES [hold] (coordinates in [0, 1], FRAMES >= 1)");
                c.hold = w.size() == 7;
                c.op = ScriptCommand::Op::Drag;
                c.button = op == "rdrag" ? GLFW_MOUSE_BUTTON_RIGHT
                                         : op == "mdrag" ? GLFW_MOUSE_BUTTON_MIDDLE : GLFW_MOUSE_BUTTON_LEFT;
                if (op == "sdrag") c.mods = GLFW_MOD_SHIFT;
            } else if (op == "scroll") {
                if (!want(1, 1) || !parse_double(w[1], c.v[0])) return fail("usage: scroll DY (a number; > 0 zooms in)");
                c.op = ScriptCommand::Op::Scroll;
            } else if (op == "key") {
                if (!want(1, 1) || (c.key = key_from_name(w[1])) == 0)
                    return fail("usage: key NAME (a-z, 0-9, space, escape, plus, minus, enter, tab)");
                c.op = ScriptCommand::Op::Key;
            } else if (op == "screenshot") {
                if (!want(1, 1)) return fail("usage: screenshot FILE.png");
                c.path = w[1];
                c.op = ScriptCommand::Op::Screenshot;
            } else if (op == "wait_bake") {
                c.frames = 3000;
                if (!want(0, 1) || (w.size() == 2 && !parse_int(w[1], c.frames)))
                    return fail("usage: wait_bake [MAX_FRAMES]");
                c.op = ScriptCommand::Op::WaitBake;
            } else if (op == "resize") {
                if (!want(2, 2) || !parse_int(w[1], c.width) || !parse_int(w[2], c.height) || c.width < 16 ||
                    c.height < 16 || c.width > 16384 || c.height > 16384)
                    return fail("usage: resize WIDTH HEIGHT (pixels, 16..16384)");
                c.op = ScriptCommand::Op::Resize;
            } else if (op == "quit") {
                if (!want(0, 0)) return fail("usage: quit");
                c.op = ScriptCommand::Op::Quit;
            } else {
                return fail("unknown command '" + op + "' (commands: " + kCommands + ")");
            }
            s.commands.push_back(std::move(c));
        }
    }
    return s;
}

Result<Script> load_script(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) return Result<Script>::failure(path + ": cannot open the script");
    std::ostringstream ss;
    ss << f.rdbuf();
    return parse_script(ss.str(), path);
}

}  // namespace hm::viewer
