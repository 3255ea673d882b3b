// hybridmodal viewer — `hybridmodal view SCENE.json`: a GLFW window showing the
// scene's body simulated in real time, with mouse manipulation (docs/VIEWER.md).
#pragma once
#include <string>

namespace hm::viewer {

struct ViewOptions {
    std::string scene;
    std::string model;              ///< pre-baked .hmodel (default: bake the scene)
    std::string backend = "vulkan"; ///< vulkan | cpu (reconstruction; drawing is always Vulkan)
    std::string script;             ///< script file
    std::string script_inline;      ///< script text ("cmd; cmd; ...")
    int frames = 0;                 ///< > 0: quit after this many drawn frames
    int width = 960, height = 640;  ///< window size
    bool validation = false;        ///< Vulkan validation layers (count reported on exit)
    int steps_per_frame = -1;       ///< >= 0: exactly this many steps per frame; -1: real time
    int max_steps_per_frame = 4;    ///< real-time catch-up cap
    bool soft = false;              ///< mouse drags start soft
    int device = -1;                ///< Vulkan device index
};

/// Runs the viewer. Prints a one-line JSON summary to stdout on a clean exit;
/// errors go to stderr as one line. Returns the exit status (0, or 1 on error).
int run_view(const ViewOptions& options);

/// The controls, as `view --help` and the H overlay show them.
const char* controls_text();

}  // namespace hm::viewer
