// The viewer's on-screen text: timings, modes, warping, backend, twist warning, help.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "viewer/viewer_state.hpp"

namespace hm::viewer {
namespace {

std::string fmt(const char* f, double a) {
    char b[64];
    std::snprintf(b, sizeof b, f, a);
    return b;
}

}  // namespace

void ViewerApp::build_overlay() {
    overlay.clear();
    const VkExtent2D ext = swapchain->extent();
    overlay.set_scale(std::max(1.f, std::floor(static_cast<float>(ext.width) / 640.f)));  // 2x from 1280 px
    const float s = overlay.scale();
    const float margin = 4.f * s;
    const auto stats = sim->world().stats(sim->body());
    std::string t;
    t += fmt("FPS %.1f", timing.fps) + fmt("   t %.2f s", sim->time()) + (paused ? "   PAUSED" : "") + "\n";
    t += fmt("step %.2f ms", timing.step_ms) + fmt("  recon %.2f ms", timing.recon_ms) +
         fmt("  draw %.2f ms", timing.draw_ms) + "\n";
    t += "modes " + std::to_string(sim->deformable_modes()) + " (" + std::to_string(sim->total_modes()) + " total)" +
         "   warping " + (sim->warping() ? "on" : "off") + "\n";
    t += std::string("backend ") + (vk_backend ? "vulkan" : "cpu") + " on " + ctx->properties.deviceName + "\n";
    t += std::string("drag ") + (soft_drag ? "soft" : "hard") + "   actions " +
         (sim->has_actions() ? (sim->actions_playing() ? "playing" : "stopped") : "none");
    float y = margin;
    y += overlay.text_block(margin, y, t) + margin;
    if (stats) {
        if (stats->large_twist)
            y += overlay.text_block(margin, y,
                                    fmt("LARGE TWIST: max |w| %.2f rad > pi/2, warping is inaccurate", stats->max_modal_rotation),
                                    rgba(255, 150, 60)) +
                 margin;
        else
            y += overlay.text_block(margin, y, fmt("max |w| %.3f rad", stats->max_modal_rotation)) + margin;
    }
    if (!bake_note.empty()) y += overlay.text_block(margin, y, bake_note, rgba(255, 230, 90)) + margin;
    if (!flash_text.empty() && std::chrono::steady_clock::now() < flash_until)
        y += overlay.text_block(margin, y, flash_text, rgba(150, 220, 255)) + margin;
    if (show_help) {
        const std::string help = controls_text();
        const float hw = overlay.text_width(help), hh = overlay.text_height(help);
        const float x0 = std::max(margin, 0.5f * (static_cast<float>(ext.width) - hw));
        const float y0 = std::max(y, 0.5f * (static_cast<float>(ext.height) - hh));
        overlay.text_block(x0, y0, help);
    } else {
        const std::string hint = "H: help";
        overlay.text_block(static_cast<float>(ext.width) - margin, static_cast<float>(ext.height) - margin - overlay.text_height(hint) - 6.f * s,
                           hint, 0xffffffffu, true);
    }
}

}  // namespace hm::viewer
