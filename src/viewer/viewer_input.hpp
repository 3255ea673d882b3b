// hybridmodal viewer — input. GLFW callbacks and the test script both turn into
// InputEvents in one queue; the viewer handles every event with the same code
// (ViewerApp::handle_event), so a script drives exactly what a mouse does.
//
// Key and button codes are GLFW's (GLFW_KEY_*, GLFW_MOUSE_BUTTON_*, GLFW_MOD_*).
#pragma once
#include <deque>
#include <string>
#include <vector>

#include "hybridmodal/status.hpp"

struct GLFWwindow;

namespace hm::viewer {

struct InputEvent {
    enum class Type { CursorPos, MouseButton, Scroll, Key } type = Type::CursorPos;
    double x = 0, y = 0;  ///< CursorPos: window pixels (y down); Scroll: offsets
    int button = 0;       ///< MouseButton: GLFW_MOUSE_BUTTON_*
    int key = 0;          ///< Key: GLFW_KEY_*
    bool press = false;   ///< MouseButton / Key: press (true) or release
    int mods = 0;         ///< GLFW_MOD_* at the time of the event
};

using EventQueue = std::deque<InputEvent>;

/// Installs the GLFW callbacks of `window` that append to `queue` (kept by pointer)
/// and set `*resized` on a framebuffer size change.
void install_glfw_callbacks(GLFWwindow* window, EventQueue* queue, bool* resized);

// ---- scripts ------------------------------------------------------------------------

/// One parsed script line (docs/VIEWER.md lists the commands).
struct ScriptCommand {
    enum class Op { Wait, Move, Press, Release, Drag, Scroll, Key, Screenshot, WaitBake, Resize, Quit } op = Op::Wait;
    double v[4] = {0, 0, 0, 0};  ///< normalised window coordinates (Move: x y; Drag: x0 y0 x1 y1); Scroll: dy
    int frames = 0;              ///< Wait / Drag / WaitBake (max frames)
    int width = 0, height = 0;   ///< Resize [pixels]
    int button = 0;              ///< Press / Release / Drag
    int mods = 0;                ///< Press / Drag (shift for a pan)
    int key = 0;                 ///< Key
    bool hold = false;           ///< Drag: keep the button down at the end (release later)
    std::string path;            ///< Screenshot
    int line = 0;                ///< 1-based source line
};

struct Script {
    std::string source;  ///< file name or "--script-inline"
    std::vector<ScriptCommand> commands;
};

/// Parses script text: one command per line (or ';'-separated), '#' starts a
/// comment. Errors: "SOURCE:LINE: what is wrong".
Result<Script> parse_script(const std::string& text, const std::string& source);
/// Reads and parses a script file.
Result<Script> load_script(const std::string& path);

/// GLFW key code of a key name ("space", "n", "plus", "escape" ...), 0 if unknown.
int key_from_name(const std::string& name);

/// What a script asks the viewer to do this frame besides input events.
struct ScriptRequests {
    std::vector<std::string> screenshots;  ///< read this frame back and write PNGs
    int resize_width = 0, resize_height = 0;  ///< > 0: resize the window (glfwSetWindowSize)
    bool quit = false;
};

/// Plays a script, one tick per drawn frame: appends this frame's events to the
/// queue the GLFW callbacks fill.
class ScriptPlayer {
public:
    explicit ScriptPlayer(Script s) : script_(std::move(s)) {}
    /// width/height: window size in pixels (for the normalised coordinates);
    /// baking: a background rebake is running (for wait_bake).
    void tick(double width, double height, bool baking, EventQueue& queue, ScriptRequests& req);
    [[nodiscard]] bool done() const { return pc_ >= script_.commands.size(); }
    /// The line being played (for messages), 0 when done.
    [[nodiscard]] int line() const { return done() ? 0 : script_.commands[pc_].line; }

private:
    Script script_;
    size_t pc_ = 0;
    int step_ = 0;  ///< frames spent in the current command
};

}  // namespace hm::viewer
