// hybridmodal — the offscreen renderer (src/render) and `hybridmodal render`, on
// whatever Vulkan device the machine has (Mesa lavapipe without a GPU), validation
// layers on. Property checks rather than golden images:
//  * every scene in scenes/*.json (globbed at run time) draws a body that covers a
//    good part of the image (against the same frame with the mesh hidden), and whose
//    silhouette moves between frame 0 and frame N; the dragon's jaws get a close-up;
//  * the CPU backend (host vertices uploaded) and the Vulkan backend (compute output
//    bound as vertex buffers) give the same image;
//  * the 2D overlay lands where it is told; Camera::fit keeps a box in the frustum;
//  * the CLI writes the PNGs and fails with one line + exit 1 on bad arguments.
// Every renderer test ends with zero validation errors and warnings.
// Built only with the renderer (HM_WITH_VULKAN and HM_BUILD_TOOLS: HM_HAS_RENDER).
#include <doctest/doctest.h>
#ifdef HM_HAS_RENDER
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tool_runner.hpp"
#include "cli/render_session.cpp"  // NOLINT(bugprone-suspicious-include): the tool's session, as the CLI runs it
#include "cli/scene_actions.cpp"   // NOLINT(bugprone-suspicious-include)

namespace {

namespace fs = std::filesystem;
using hm::cli::RenderSession;
using hm::cli::RenderSessionOptions;
using hm::render::Image;

constexpr int kW = 160, kH = 90;  // small: lavapipe + validation per pixel work
constexpr int kModeCap = 0;       // bake as shipped (a capped armadillo_leg is unstable)
constexpr int kFrames = 30;       // frame N of the motion check

/// Pixels whose colour differs from `ref` by more than `tol` (sum over r, g, b).
std::vector<uint8_t> diff_mask(const Image& a, const Image& ref, int tol = 24) {
    REQUIRE(a.width == ref.width);
    REQUIRE(a.height == ref.height);
    std::vector<uint8_t> m(size_t(a.width) * size_t(a.height));
    for (size_t i = 0; i < m.size(); ++i) {
        int d = 0;
        for (int c = 0; c < 3; ++c) d += std::abs(int(a.rgba[4 * i + c]) - int(ref.rgba[4 * i + c]));
        m[i] = d > tol;
    }
    return m;
}
size_t count(const std::vector<uint8_t>& m) { return size_t(std::count(m.begin(), m.end(), uint8_t(1))); }

/// The frame, and the same frame with the mesh hidden (ground, shadow, background only).
struct Shot {
    Image with, without;
    std::vector<uint8_t> body;  ///< pixels the body covers
};
Shot shoot(RenderSession& s) {
    Shot r;
    auto a = s.draw();
    REQUIRE_MESSAGE(a, a.message());
    // Every body (one mesh slot per scene instance) hidden: the mask is all the bodies.
    for (int i = 0; i < s.body_count(); ++i) s.renderer().set_visible(i, false);
    auto b = s.draw();
    for (int i = 0; i < s.body_count(); ++i) s.renderer().set_visible(i, true);
    REQUIRE_MESSAGE(b, b.message());
    r.with = std::move(*a);
    r.without = std::move(*b);
    r.body = diff_mask(r.with, r.without);
    return r;
}

std::vector<std::string> scene_files() {
    std::vector<std::string> v;
    for (const auto& e : fs::directory_iterator(HM_SCENE_DIR))
        if (e.path().extension() == ".json") v.push_back(e.path().string());
    std::sort(v.begin(), v.end());
    return v;
}

RenderSessionOptions options(const std::string& scene, const hm::ModelPtr& model, const std::string& backend) {
    RenderSessionOptions o;
    o.scene = scene;
    o.model = model;
    o.backend = backend;
    o.width = kW;
    o.height = kH;
    o.samples = 4;
    o.validation = true;
    o.planned_frames = kFrames;
    return o;
}

using hmtest::run_tool;  // tests/tool_runner.hpp
std::string tmp_dir(const std::string& name) {
    const auto d = fs::temp_directory_path() / name;
    fs::remove_all(d);
    return d.string();
}

}  // namespace

TEST_CASE("render: every shipped scene draws a visible body that moves (lavapipe, validation on)") {
    const auto scenes = scene_files();
    REQUIRE(!scenes.empty());
    for (const auto& path : scenes) {
        CAPTURE(path);
        auto scene = hm::load_scene(path);
        REQUIRE_MESSAGE(scene, scene.message());
        auto model = RenderSession::bake(*scene, kModeCap);
        REQUIRE_MESSAGE(model, model.message());
        auto s = RenderSession::create(options(path, *model, "vulkan"));
        REQUIRE_MESSAGE(s, s.message());
        const Shot first = shoot(**s);
        for (int f = 0; f < kFrames; ++f) REQUIRE((*s)->advance());
        const Shot last = shoot(**s);
        const size_t pixels = size_t(kW) * kH;
        const size_t body0 = count(first.body), bodyN = count(last.body);
        // Not blank: the body covers a good part of the image (the camera is fitted to it)
        // and the picture is more than one colour.
        CHECK(body0 >= pixels / 40);
        CHECK(bodyN >= pixels / 80);
        const auto bg = diff_mask(first.without, Image{kW, kH, std::vector<uint8_t>(first.without.rgba.size(), 0)}, 0);
        CHECK(count(bg) == pixels);  // nothing left at the clear colour
        // The silhouette moved.
        size_t moved = 0;
        for (size_t i = 0; i < pixels; ++i) moved += first.body[i] != last.body[i];
        MESSAGE(fs::path(path).filename().string() << ": body " << body0 << " -> " << bodyN << " px of " << pixels
                                                   << ", silhouette changed on " << moved << " px"
                                                   << std::string((*s)->close_up() ? ", close-up" : ""));
        CHECK(moved >= std::max<size_t>(12, pixels / 500));
        // The camera frames what the actions move when it is small: the dragon's jaws fill
        // the frame (their opening changes 1/25 of it); scenes without actions are whole.
        if (scene->actions.empty()) CHECK(!(*s)->close_up());
        if (fs::path(path).filename() == "dragon_jaws.json") {
            CHECK((*s)->close_up());
            CHECK(moved >= pixels / 25);
        }
        CHECK((*s)->validation_messages() == 0);
    }
}

TEST_CASE("render: CPU and Vulkan backends draw the same image") {
    const std::string path = std::string(HM_SCENE_DIR) + "/bar_hybrid.json";
    auto scene = hm::load_scene(path);
    REQUIRE(scene);
    auto model = RenderSession::bake(*scene, kModeCap);
    REQUIRE_MESSAGE(model, model.message());
    std::map<std::string, Image> img;
    for (const char* backend : {"cpu", "vulkan"}) {
        auto s = RenderSession::create(options(path, *model, backend));
        REQUIRE_MESSAGE(s, s.message());
        for (int f = 0; f < 20; ++f) REQUIRE((*s)->advance());
        auto im = (*s)->draw();
        REQUIRE_MESSAGE(im, im.message());
        img[backend] = std::move(*im);
        CHECK((*s)->validation_messages() == 0);
    }
    size_t off = 0, worst = 0;
    const auto& a = img["cpu"].rgba;
    const auto& b = img["vulkan"].rgba;
    REQUIRE(a.size() == b.size());
    for (size_t i = 0; i < a.size() / 4; ++i) {
        int d = 0;
        for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(int(a[4 * i + c]) - int(b[4 * i + c])));
        off += d > 4;
        worst = std::max<size_t>(worst, size_t(d));
    }
    MESSAGE("cpu vs vulkan: " << off << " of " << a.size() / 4 << " pixels differ by more than 4 levels (max " << worst
                              << ")");
    CHECK(off * 100 < a.size() / 4);  // < 1 %
}

TEST_CASE("render: overlay triangles land at their pixel coordinates; Camera::fit frames a box") {
    hm::render::GpuContextDesc cd;
    cd.validation = true;
    auto ctx = hm::render::GpuContext::create(cd);
    REQUIRE_MESSAGE(ctx, ctx.message());
    auto r = hm::render::SceneRenderer::create(**ctx, {});
    REQUIRE_MESSAGE(r, r.message());
    auto t = hm::render::OffscreenTarget::create(**ctx, 64, 48);
    REQUIRE_MESSAGE(t, t.message());
    // a pure red rectangle over pixels [8, 24) x [4, 12), as two triangles (R in the low byte)
    const uint32_t red = 0xff0000ffu;
    const std::vector<hm::render::OverlayVertex> quad = {{8, 4, red}, {24, 4, red}, {24, 12, red},
                                                         {8, 4, red}, {24, 12, red}, {8, 12, red}};
    (*r)->begin_frame(0);
    REQUIRE((*r)->set_overlay(quad));
    const auto cam = hm::render::Camera::fit({-1, -0.2f, -0.2f}, {1, 0.2f, 0.2f}, 64.f / 48.f);
    auto img = (*t)->render(**r, cam);
    REQUIRE_MESSAGE(img, img.message());
    auto px = [&](int x, int y) { return img->pixel(x, y); };
    CHECK(px(16, 8)[0] == 255);
    CHECK(px(16, 8)[1] == 0);
    CHECK(px(16, 8)[2] == 0);
    CHECK(px(40, 30)[1] > 100);  // outside: the scene (not red)
    CHECK((*ctx)->validation_messages() == 0);

    // every corner of the box inside the frustum, and the box not tiny
    const Eigen::Matrix4f vp = cam.view_projection(64.f / 48.f);
    float extent_x = 0;
    for (int i = 0; i < 8; ++i) {
        const Eigen::Vector4f p((i & 1) ? 1.f : -1.f, (i & 2) ? 0.2f : -0.2f, (i & 4) ? 0.2f : -0.2f, 1.f);
        const Eigen::Vector4f c = vp * p;
        CHECK(c.w() > 0);
        CHECK(std::abs(c.x() / c.w()) <= 1.f);
        CHECK(std::abs(c.y() / c.w()) <= 1.f);
        CHECK(c.z() / c.w() >= 0.f);
        CHECK(c.z() / c.w() <= 1.f);
        extent_x = std::max(extent_x, std::abs(c.x() / c.w()));
    }
    CHECK(extent_x > 0.6f);
}

TEST_CASE("render: the CLI writes frame PNGs and a timing summary") {
    const std::string dir = tmp_dir("hm_render_cli");
    auto r = run_tool("render " + std::string(HM_SCENE_DIR) + "/bar_cantilever.json --frames 4 --every 2 --width 64 "
                      "--height 36 --modes 6 --validation --png-dir " + dir + " --mp4 " + dir + "/out.mp4");
    REQUIRE_MESSAGE(r.status == 0, r.out);
    for (const char* f : {"frame_0000.png", "frame_0002.png", "frame_0004.png"}) CHECK(fs::exists(fs::path(dir) / f));
    CHECK(!fs::exists(fs::path(dir) / "frame_0001.png"));
    const auto j = nlohmann::json::parse(r.out.substr(r.out.find('{'), r.out.rfind('}') - r.out.find('{') + 1));
    CHECK(j["images"] == 3);
    CHECK(j["validation_messages"] == 0);
    for (const char* k : {"step", "reconstruct", "draw_readback", "png_write"}) CHECK(j["median_ms"].contains(k));
    // ffmpeg: an MP4 if installed, otherwise a note and still exit 0
    CHECK((j["mp4"]["status"] == "written" || j["mp4"]["status"] == "ffmpeg not found"));
    if (j["mp4"]["status"] == "written") CHECK(fs::exists(fs::path(dir) / "out.mp4"));
}

TEST_CASE("render: bad arguments give one line on stderr and exit 1") {
    const std::string scene = std::string(HM_SCENE_DIR) + "/bar_cantilever.json";
    const std::string dir = tmp_dir("hm_render_bad");
    auto one_line = [](const hmtest::ToolRun& r) {
        CAPTURE(r.out);
        CHECK(r.status == 1);
        CHECK(r.out.rfind("hybridmodal render: ", 0) == 0);
        CHECK(std::count(r.out.begin(), r.out.end(), '\n') == 1);
    };
    one_line(run_tool("render " + scene + " --frames 2 --png-dir " + dir + " --width 0"));
    one_line(run_tool("render " + scene + " --frames 2 --png-dir " + dir + " --height -5"));
    one_line(run_tool("render /nonexistent/scene.json --frames 2 --png-dir " + dir));
    one_line(run_tool("render " + scene + " --frames 2 --png-dir " + dir + " --backend metal"));
    one_line(run_tool("render " + scene + " --frames 2 --png-dir " + dir + " --every 0"));
    // the png dir is a file
    const std::string file = fs::path(dir).string() + "_file";
    { FILE* f = std::fopen(file.c_str(), "w"); REQUIRE(f); std::fclose(f); }
    one_line(run_tool("render " + scene + " --frames 2 --png-dir " + file));
    fs::remove(file);
}

#endif  // HM_HAS_RENDER
