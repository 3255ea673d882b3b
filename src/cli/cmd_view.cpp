// `hybridmodal view SCENE.json`: the interactive viewer (src/viewer, docs/VIEWER.md).
// Built only with Vulkan, the tools and GLFW (HM_HAS_VIEWER); otherwise `view`
// says so and exits 1.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "cli/commands.hpp"
#include "cli/scene_options.hpp"
#ifdef HM_HAS_VIEWER
#include "viewer/viewer_app.hpp"
#endif

namespace hm::cli {

void add_view(CLI::App& app, int& rc) {
    struct Args : SceneOptions {
        std::string script, script_inline, size = "960x640";
        int frames = 0, steps_per_frame = -1, max_steps = 4;
        bool soft = false;
    };
    auto a = std::make_shared<Args>();
    auto* c = app.add_subcommand("view", "interactive viewer: simulate a scene in a window and drag it with the mouse");
    add_scene_options(c, *a, "reconstruction: vulkan (compute, drawn in place) | cpu (host vertices uploaded)",
                      "Vulkan validation layers; the count of messages is in the summary");
    c->add_option("--script", a->script, "play a script of input events (docs/VIEWER.md)");
    c->add_option("--script-inline", a->script_inline, "the same, as text: \"wait 5; drag 0.5 0.5 0.6 0.4 20; quit\"");
    c->add_option("--frames", a->frames, "quit after N frames");
    c->add_option("--size", a->size, "window size WxH in pixels");
    c->add_option("--steps-per-frame", a->steps_per_frame,
                  "exactly N simulation steps per drawn frame (deterministic; default: real time)");
    c->add_option("--max-steps-per-frame", a->max_steps, "real-time mode: most steps per frame before slowing down");
    c->add_flag("--soft", a->soft, "mouse drags start as soft springs (S toggles)");
#ifdef HM_HAS_VIEWER
    c->footer(std::string("Controls:\n") + hm::viewer::controls_text() +
              "\n\nOn exit a one-line JSON summary goes to stdout. Scripts: docs/VIEWER.md.");
#endif
    c->callback([a, &rc] {
#ifdef HM_HAS_VIEWER
        hm::viewer::ViewOptions o;
        o.scene = a->scene;
        o.model = a->model;
        o.backend = a->backend;
        o.script = a->script;
        o.script_inline = a->script_inline;
        o.frames = a->frames;
        o.steps_per_frame = a->steps_per_frame;
        o.max_steps_per_frame = a->max_steps;
        o.validation = a->validation;
        o.soft = a->soft;
        o.device = a->device;
        int w = 0, h = 0;
        char x = 0, extra = 0;
        if (std::sscanf(a->size.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X') || w < 16 ||
            h < 16 || w > 16384 || h > 16384) {
            std::cerr << "hybridmodal view: --size must be WxH (16..16384), got '" << a->size << "'\n";
            rc = 1;
            return;
        }
        if (a->frames < 0 || a->max_steps < 1) {
            std::cerr << "hybridmodal view: --frames must be >= 0 and --max-steps-per-frame >= 1\n";
            rc = 1;
            return;
        }
        o.width = w;
        o.height = h;
        rc = hm::viewer::run_view(o);
#else
        std::cerr << "hybridmodal view: this build has no viewer (built without GLFW"
#ifndef HM_HAS_VULKAN
                     " and without Vulkan"
#endif
                     "; install libglfw3-dev and reconfigure)\n";
        rc = 1;
#endif
    });
}

}  // namespace hm::cli
