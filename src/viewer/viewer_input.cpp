// GLFW callbacks -> InputEvent queue, and the script player feeding the same queue.
#include "viewer/viewer_input.hpp"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

namespace hm::viewer {
namespace {

struct CallbackTarget {
    EventQueue* queue = nullptr;
    bool* resized = nullptr;
};

CallbackTarget* target_of(GLFWwindow* w) { return static_cast<CallbackTarget*>(glfwGetWindowUserPointer(w)); }

void push(GLFWwindow* w, const InputEvent& e) {
    if (auto* t = target_of(w); t && t->queue) t->queue->push_back(e);
}

int current_mods(GLFWwindow* w) {
    int mods = 0;
    if (glfwGetKey(w, GLFW_KEY_LEFT_SHIFT) == GLFW_PRESS || glfwGetKey(w, GLFW_KEY_RIGHT_SHIFT) == GLFW_PRESS)
        mods |= GLFW_MOD_SHIFT;
    if (glfwGetKey(w, GLFW_KEY_LEFT_CONTROL) == GLFW_PRESS || glfwGetKey(w, GLFW_KEY_RIGHT_CONTROL) == GLFW_PRESS)
        mods |= GLFW_MOD_CONTROL;
    return mods;
}

}  // namespace

void install_glfw_callbacks(GLFWwindow* window, EventQueue* queue, bool* resized) {
    // One target per window, alive as long as the window (freed with it by the caller's
    // glfwDestroyWindow -> we keep it static per process: the viewer has one window).
    static CallbackTarget target;
    target.queue = queue;
    target.resized = resized;
    glfwSetWindowUserPointer(window, &target);
    glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
        InputEvent e;
        e.type = InputEvent::Type::CursorPos;
        e.x = x;
        e.y = y;
        e.mods = current_mods(w);
        push(w, e);
    });
    glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int mods) {
        InputEvent e;
        e.type = InputEvent::Type::MouseButton;
        e.button = button;
        e.press = action == GLFW_PRESS;
        e.mods = mods;
        glfwGetCursorPos(w, &e.x, &e.y);
        push(w, e);
    });
    glfwSetScrollCallback(window, [](GLFWwindow* w, double dx, double dy) {
        InputEvent e;
        e.type = InputEvent::Type::Scroll;
        e.x = dx;
        e.y = dy;
        push(w, e);
    });
    glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int /*scancode*/, int action, int mods) {
        if (action == GLFW_REPEAT) return;
        InputEvent e;
        e.type = InputEvent::Type::Key;
        e.key = key;
        e.press = action == GLFW_PRESS;
        e.mods = mods;
        push(w, e);
    });
    glfwSetFramebufferSizeCallback(window, [](GLFWwindow* w, int, int) {
        if (auto* t = target_of(w); t && t->resized) *t->resized = true;
    });
}

void ScriptPlayer::tick(double width, double height, bool baking, EventQueue& queue, ScriptRequests& req) {
    auto cursor = [&](double nx, double ny, int mods) {
        InputEvent e;
        e.type = InputEvent::Type::CursorPos;
        e.x = nx * width;
        e.y = ny * height;
        e.mods = mods;
        queue.push_back(e);
    };
    auto button = [&](int b, bool press, int mods) {
        InputEvent e;
        e.type = InputEvent::Type::MouseButton;
        e.button = b;
        e.press = press;
        e.mods = mods;
        queue.push_back(e);
    };
    while (pc_ < script_.commands.size()) {
        const ScriptCommand& c = script_.commands[pc_];
        using Op = ScriptCommand::Op;
        switch (c.op) {
            case Op::Wait:
                if (step_ < c.frames) {
                    ++step_;
                    return;
                }
                break;
            case Op::WaitBake:
                // At least one frame: a key event queued this frame starts the bake when handled.
                if (step_ == 0 || (baking && step_ < c.frames)) {
                    ++step_;
                    return;
                }
                break;
            case Op::Move: cursor(c.v[0], c.v[1], c.mods); break;
            case Op::Press: button(c.button, true, c.mods); break;
            case Op::Release: button(c.button, false, c.mods); break;
            case Op::Scroll: {
                InputEvent e;
                e.type = InputEvent::Type::Scroll;
                e.y = c.v[0];
                queue.push_back(e);
                break;
            }
            case Op::Key: {
                InputEvent e;
                e.type = InputEvent::Type::Key;
                e.key = c.key;
                e.mods = c.mods;
                e.press = true;
                queue.push_back(e);
                e.press = false;
                queue.push_back(e);
                break;
            }
            case Op::Drag: {
                // frame 0: cursor at the start, press; frames 1..N: cursor along the line; release at N.
                if (step_ == 0) {
                    cursor(c.v[0], c.v[1], c.mods);
                    button(c.button, true, c.mods);
                    ++step_;
                    return;
                }
                const double s = static_cast<double>(step_) / c.frames;
                cursor(c.v[0] + s * (c.v[2] - c.v[0]), c.v[1] + s * (c.v[3] - c.v[1]), c.mods);
                if (step_ < c.frames) {
                    ++step_;
                    return;
                }
                if (!c.hold) button(c.button, false, c.mods);
                break;
            }
            case Op::Screenshot:
                req.screenshots.push_back(c.path);
                step_ = 0;
                ++pc_;
                return;  // one frame per screenshot
            case Op::Resize:
                req.resize_width = c.width;
                req.resize_height = c.height;
                step_ = 0;
                ++pc_;
                return;  // the new size arrives with the next events
            case Op::Quit: req.quit = true; return;
        }
        step_ = 0;
        ++pc_;
    }
}

}  // namespace hm::viewer
