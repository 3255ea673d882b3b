// `hybridmodal render SCENE.json --frames N --png-dir DIR`: simulate the scene and
// draw frames offscreen (Vulkan, lavapipe without a GPU) to PNG files, optionally an
// MP4 through ffmpeg. docs/RENDERING.md.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/commands.hpp"
#include "cli/scene_options.hpp"
#ifdef HM_HAS_RENDER
#include "cli/render_session.hpp"
#endif

namespace hm::cli {
namespace {

struct RenderArgs : SceneOptions {
    std::string png_dir, mp4;
    int frames = 0, every = 1, width = 640, height = 360, msaa = 4, modes = 0;
};

#ifdef HM_HAS_RENDER
double median_of(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// The first executable `name` on PATH, or "".
std::string find_on_path(const std::string& name) {
    const char* path = std::getenv("PATH");
    if (!path) return {};
    std::stringstream ss(path);
    std::string dir;
    while (std::getline(ss, dir, ':')) {
        if (dir.empty()) continue;
        std::error_code ec;
        const auto p = std::filesystem::path(dir) / name;
        if (std::filesystem::is_regular_file(p, ec)) {
            const auto perms = std::filesystem::status(p, ec).permissions();
            if ((perms & std::filesystem::perms::others_exec) != std::filesystem::perms::none ||
                (perms & std::filesystem::perms::owner_exec) != std::filesystem::perms::none)
                return p.string();
        }
    }
    return {};
}

std::string shell_quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

int run_render(const RenderArgs& a) {
    const char* P = "hybridmodal render: ";
    auto fail = [&](const std::string& msg) {
        std::cerr << P << msg << "\n";
        return 1;
    };
    if (a.frames < 0) return fail("--frames must be >= 0");
    if (a.every <= 0) return fail("--every must be positive");
    if (a.width <= 0 || a.height <= 0)
        return fail("--width and --height must be positive (got " + std::to_string(a.width) + "x" +
                    std::to_string(a.height) + ")");
    if (a.width > 16384 || a.height > 16384) return fail("--width and --height must be at most 16384");
    if (a.backend != "cpu" && a.backend != "vulkan") return fail("--backend must be cpu or vulkan");
    if (a.png_dir.empty()) return fail("--png-dir is required");
    if (!std::filesystem::exists(a.scene)) return fail("scene file " + a.scene + " not found");
    {
        std::error_code ec;
        std::filesystem::create_directories(a.png_dir, ec);
        if (ec || !std::filesystem::is_directory(a.png_dir))
            return fail("cannot create the directory " + a.png_dir + (ec ? ": " + ec.message() : ": not a directory"));
    }

    RenderSessionOptions o;
    o.scene = a.scene;
    o.model_path = a.model;
    o.mode_cap = a.modes;
    o.backend = a.backend;
    o.width = a.width;
    o.height = a.height;
    o.samples = a.msaa;
    o.validation = a.validation;
    o.device_index = a.device;
    o.planned_frames = a.frames;
    auto session = RenderSession::create(o);
    if (!session) return fail(session.message());
    RenderSession& s = **session;

    std::vector<double> png_ms;
    int images = 0;
    auto emit = [&]() -> Status {
        auto img = s.draw();
        if (!img) return img.status();
        char name[32];
        std::snprintf(name, sizeof name, "frame_%04d.png", s.frame());
        const auto t0 = std::chrono::steady_clock::now();
        if (auto st = render::write_png((std::filesystem::path(a.png_dir) / name).string(), *img); !st) return st;
        png_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        ++images;
        return Status::ok();
    };
    if (auto st = emit(); !st) return fail(st.message());
    for (int f = 1; f <= a.frames; ++f) {
        if (auto st = s.advance(); !st) return fail(st.message());
        if (f % a.every == 0)
            if (auto st = emit(); !st) return fail(st.message());
    }

    std::string mp4_status = "not requested";
    if (!a.mp4.empty()) {
        const std::string ffmpeg = find_on_path("ffmpeg");
        if (ffmpeg.empty()) {
            std::cerr << P << "ffmpeg is not on PATH: no MP4 written (the PNGs are in " << a.png_dir
                      << "; Debian: apt-get install ffmpeg)\n";
            mp4_status = "ffmpeg not found";
        } else {
            const double fps = 1.0 / (s.dt() * a.every);
            std::ostringstream cmd;
            cmd << shell_quote(ffmpeg) << " -y -loglevel error -framerate " << fps << " -pattern_type glob -i "
                << shell_quote((std::filesystem::path(a.png_dir) / "frame_*.png").string())
                << " -c:v libx264 -pix_fmt yuv420p -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' " << shell_quote(a.mp4);
            const int rc = std::system(cmd.str().c_str());
            if (rc != 0) {
                std::cerr << P << "ffmpeg failed (status " << rc << "): no MP4 written\n";
                mp4_status = "ffmpeg failed";
            } else {
                mp4_status = "written";
            }
        }
    }
    const uint64_t messages = s.validation_messages();
    nlohmann::json out;
    out["scene"] = a.scene;
    out["frames"] = a.frames;
    out["images"] = images;
    out["png_dir"] = a.png_dir;
    out["size"] = {a.width, a.height};
    out["msaa"] = a.msaa;
    out["backend"] = s.backend_name();
    out["device"] = s.context().properties.deviceName;
    out["render_vertices"] = s.model()->render.rest.size();
    out["render_triangles"] = s.model()->render.triangles.size();
    out["camera"] = s.close_up() ? "close-up" : "whole scene";
    out["median_ms"] = {{"step", median_of(s.step_ms)},
                        {"reconstruct", median_of(s.recon_ms)},
                        {"draw_readback", median_of(s.draw_ms)},
                        {"png_write", median_of(png_ms)}};
    if (a.validation) out["validation_messages"] = messages;
    if (!a.mp4.empty()) out["mp4"] = {{"path", a.mp4}, {"status", mp4_status}};
    std::cout << out.dump(2) << "\n";
    if (a.validation && messages > 0) return fail(std::to_string(messages) + " Vulkan validation messages (see above)");
    return 0;
}
#endif

}  // namespace

void add_render(CLI::App& app, int& rc) {
    auto a = std::make_shared<RenderArgs>();
    auto* c = app.add_subcommand("render", "simulate a scene and draw its frames offscreen to PNG (and MP4 with ffmpeg)");
    add_scene_options(c, *a,
                      "reconstruction: vulkan (compute output drawn in place, default) | cpu (host vertices uploaded)",
                      "Vulkan validation layers; any message fails the run (exit 1)");
    c->add_option("--frames", a->frames, "frames to simulate at the scene's dt (frame 0, the start, is drawn too)")
        ->required();
    c->add_option("--png-dir", a->png_dir, "directory for frame_NNNN.png (NNNN = frame number)")->required();
    c->add_option("--every", a->every, "draw every Kth frame (default 1)");
    c->add_option("--width", a->width, "image width in pixels (default 640)");
    c->add_option("--height", a->height, "image height in pixels (default 360)");
    c->add_option("--mp4", a->mp4, "also encode the PNGs to this MP4 with ffmpeg (skipped with a note if not installed)");
    c->add_option("--msaa", a->msaa, "samples per pixel: 1 or 4 (default 4)");
    c->add_option("--modes", a->modes, "bake with at most K modes per deformable region (quick previews)");
    c->callback([a, &rc] {
#ifdef HM_HAS_RENDER
        rc = run_render(*a);
#else
        std::cerr << "hybridmodal render: this build has no renderer (needs HM_WITH_VULKAN and HM_BUILD_TOOLS)\n";
        rc = 1;
#endif
    });
}

}  // namespace hm::cli
