// See model_cache.hpp.
#include "cli/model_cache.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace hm::cli {
namespace {

// Bump when the bake's output changes for the same inputs (invalidates every entry).
constexpr const char* kBakeRevision = "bake-2026-12-14-attachment-sleeve";

struct Fnv {
    uint64_t h = 1469598103934665603ull;
    void add(const void* p, size_t n) {
        const auto* b = static_cast<const unsigned char*>(p);
        for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
    }
    void add(const std::string& s) {
        const uint64_t n = s.size();
        add(&n, sizeof n);
        add(s.data(), s.size());
    }
    void add(double d) { add(&d, sizeof d); }
    void add(int64_t i) { add(&i, sizeof i); }
};

Status add_file(Fnv& f, const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Status::error("cannot read " + path);
    std::ostringstream ss;
    ss << in.rdbuf();
    f.add(ss.str());
    return Status::ok();
}

std::filesystem::path cache_dir(std::string* why) {
    if (const char* d = std::getenv("HM_CACHE_DIR")) {
        if (std::string(d) == "off") {
            *why = "HM_CACHE_DIR=off";
            return {};
        }
        return d;
    }
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::filesystem::path(x) / "hybridmodal";
    if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".cache" / "hybridmodal";
    *why = "no HOME";
    return {};
}

}  // namespace

Result<std::string> bake_cache_key(const SceneDesc& s) {
    Fnv f;
    f.add(std::string(kBakeRevision));
    if (auto st = add_file(f, s.mesh); !st) return st;
    if (s.mesh.size() > 5 && s.mesh.substr(s.mesh.size() - 5) == ".node") {  // TetGen: the .ele too
        if (auto st = add_file(f, s.mesh.substr(0, s.mesh.size() - 5) + ".ele"); !st) return st;
    }
    f.add(s.surface);
    f.add(int64_t(s.surface_weld));
    if (!s.surface.empty())
        if (auto st = add_file(f, s.surface); !st) return st;
    for (const auto& [name, m] : s.materials) {
        f.add(name);
        f.add(m.E), f.add(m.nu), f.add(m.rho);
    }
    f.add(int64_t(s.lumped_mass));
    for (const auto& r : s.regions) {
        f.add(r.name), f.add(r.material);
        f.add(int64_t(r.kind)), f.add(int64_t(r.modes)), f.add(int64_t(r.all_modes));
        f.add(int64_t(r.select.type)), f.add(int64_t(r.select.attribute));
        for (int a = 0; a < 3; ++a) f.add(r.select.box.lo[a]), f.add(r.select.box.hi[a]);
        // only when set, so the keys of scenes without it stay as they were
        if (r.modal_derivatives != -1) f.add(std::string("modal_derivatives")), f.add(int64_t(r.modal_derivatives));
    }
    // the default modal derivatives depend on it (RegionDesc::modal_derivatives)
    if (s.simulation.nonlinear) f.add(std::string("nonlinear"));
    for (const auto& b : s.anchors)
        for (int a = 0; a < 3; ++a) f.add(b.lo[a]), f.add(b.hi[a]);
    f.add(int64_t(s.max_constrained_nodes));
    f.add(int64_t(s.attachment_modes));
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(f.h));
    return std::string(hex);
}

Result<Model> bake_scene_cached(const SceneDesc& scene, std::string* note) {
    auto say = [&](const std::string& s) {
        if (note) *note = s;
    };
    std::string why;
    const auto dir = cache_dir(&why);
    auto key = bake_cache_key(scene);
    if (dir.empty() || !key) {
        say("baked (no cache: " + (dir.empty() ? why : key.message()) + ")");
        return bake_scene(scene);
    }
    const std::string stem = std::filesystem::path(scene.path.empty() ? "scene" : scene.path).stem().string();
    const auto file = dir / (stem + "-" + *key + ".hmodel");
    std::error_code ec;
    if (std::filesystem::exists(file, ec)) {
        auto m = load_model(file.string());
        if (m) {
            say("cache hit " + file.string());
            return m;
        }
        std::filesystem::remove(file, ec);  // corrupt or from another format: rebake
    }
    auto m = bake_scene(scene);
    if (!m) return m;
    std::filesystem::create_directories(dir, ec);
    const auto tmp = file.string() + ".tmp" + std::to_string(std::rand());
    if (!ec && save_model(*m, tmp)) {
        std::filesystem::rename(tmp, file, ec);  // atomic: concurrent tools never read half a file
        say(ec ? "baked (cache not written: " + ec.message() + ")" : "baked, cached at " + file.string());
        if (ec) std::filesystem::remove(tmp, ec);
    } else {
        std::filesystem::remove(tmp, ec);
        say("baked (cache folder " + dir.string() + " not writable)");
    }
    return m;
}

}  // namespace hm::cli
