// `hybridmodal bench [--mesh PATH --modes K]... [--frames N] [--json OUT] [--backend cpu|vulkan|all] [--data DIR]
//                   [--threads T] [--instances N]`:
// the paper's runtime table. Per model: one deformable region (E 1e6, nu 0.45,
// rho 1000) anchored on the lowest 5% of the longest bbox axis, gravity,
// dt 1/60; bake once, then time frames of N bodies of the model in one world:
// World::step (reduced solve + constraints, all bodies) + their render meshes with
// normals (World::render_vertices for one body, World::reconstruct_model_batch for
// several), through the world's backend: CPU, and Vulkan when built and a device exists.
// fps = timed frames / wall time of the timed loop; median and p99 frame times beside it.
//
// Also registers the other subcommands of this work (trade_commands.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <cstring>
#include <random>
#include <thread>
#include <sstream>

#include "cli/commands.hpp"
#include "hybridmodal/evaluation.hpp"
#include "cli/trade_commands.hpp"
#include "hybridmodal/hybridmodal.hpp"
#ifdef HM_HAS_VULKAN
#include "hybridmodal/vulkan_backend.hpp"
#endif

namespace hm::cli {
using namespace hm::eval;  // the evaluation harness (library hybridmodal::reference)
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

struct BenchArgs {
    std::vector<std::string> meshes;
    std::vector<int> modes;
    std::string data = "data/meshes", json, backend = "all", surface = "tet";
    int frames = 300, warmup = 20, threads = 1, instances = 1;
    bool validation = false;
    bool stream = false;   ///< also measure the machine's copy bandwidth
    bool no_fuse = false;  ///< the step makes its own basis pass (the backend hides its fused projection)
};

/// A backend that forwards to another but does not offer the fused projection: with it the
/// step streams the basis itself (two passes per frame instead of one), for before/after rows.
class NoFuse final : public ReconstructionBackend {
public:
    explicit NoFuse(std::unique_ptr<ReconstructionBackend> b) : b_(std::move(b)) {}
    [[nodiscard]] std::string name() const override { return b_->name(); }
    Status reconstruct(const ReconstructBatch& batch, HostVertices* out) override { return b_->reconstruct(batch, out); }

private:
    std::unique_ptr<ReconstructionBackend> b_;
};

/// STREAM-like copy bandwidth of this machine [GB/s, bytes read + written], best of 5 copies
/// of 256 MiB on `threads` threads (the reference for the basis pass's rate).
double stream_copy_gbps(int threads) {
    const size_t n = (256u << 20) / sizeof(float);
    std::vector<float> a(n, 1.0f), b(n, 0.0f);
    double best = 0;
    for (int rep = 0; rep < 5; ++rep) {
        const auto t0 = Clock::now();
        std::vector<std::thread> pool;
        for (int t = 0; t < threads; ++t)
            pool.emplace_back([&, t] {
                const size_t lo = n * t / threads, hi = n * (t + 1) / threads;
                std::memcpy(b.data() + lo, a.data() + lo, (hi - lo) * sizeof(float));
            });
        for (auto& th : pool) th.join();
        const double s = ms_since(t0) / 1000;
        best = std::max(best, 2.0 * n * sizeof(float) / s / 1e9);
        a[rep] = b[n - 1 - rep];  // keep the copies observable
    }
    return best;
}

struct Paper {
    int tets, modes;
    double cpu, gpu;
};
const std::map<std::string, Paper> kPaper = {{"bar1", {323, 100, 269.1, 845.2}},
                                             {"bar2", {5372, 200, 31.9, 89.2}},
                                             {"gargoyle", {10000, 50, 20.3, 64.9}},
                                             {"armadillo", {13852, 100, 14.3, 43.6}},
                                             {"dragon", {32959, 50, 10.3, 35.6}}};

struct Timing {
    bool ok = false;
    std::string why;
    std::string device;
    double step_ms = 0, recon_ms = 0, frame_ms = 0, p99_ms = 0, fps = 0;
    double reused = 0;  ///< fraction of the bodies whose last step took the projection from the render pass
};

struct BenchRow {
    std::string name, path;
    int nodes = 0, tets = 0, modes = 0, render_vertices = 0;
    double basis_bytes = 0;  ///< the CPU pass's float basis (one stream of it)
    double bake_s = 0;
    Timing cpu, vk;
    std::string error;
};

Timing time_frames(const ModelPtr& model, std::unique_ptr<ReconstructionBackend> backend, const BenchArgs& a) {
    Timing t;
    WorldDesc wd;
    wd.gravity = {0, -9.81, 0};
    wd.threads = a.threads;
    // The paper's table has no contact: instances stand side by side on a grid, apart, and
    // body-body contact is off (it would only test their swept boxes for overlap).
    wd.contact.body_body = false;
    World world(wd);
    t.device = backend->name();
    world.set_backend(std::move(backend));
    std::vector<BodyId> bodies;
    std::mt19937_64 rng(1234);  // fixed: every run times the same states
    std::normal_distribution<double> nd(0, 1);
    const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(a.instances))));
    for (int i = 0; i < a.instances; ++i) {
        BodyDesc d;
        d.transform.translation() = 1.5 * model->bbox_diagonal * Eigen::Vector3d(i % side, 0, i / side);
        auto body = world.create_body(model, d);
        if (!body) {
            t.why = body.message();
            return t;
        }
        if (a.instances > 1) {  // different states per instance (a small random deflection)
            Eigen::VectorXd q(model->total_modes), v = Eigen::VectorXd::Zero(model->total_modes);
            for (int j = 0; j < q.size(); ++j) q[j] = 1e-3 * nd(rng) / std::sqrt(1.0 + j);
            if (auto st = world.set_state(*body, q, v); !st) {
                t.why = st.message();
                return t;
            }
        }
        bodies.push_back(*body);
    }
    const double dt = 1.0 / 60.0;
    HostVertices hv;
    std::vector<double> step, recon, frame;
    int reused = 0;
    Clock::time_point loop0 = Clock::now();
    for (int f = 0; f < a.warmup + a.frames; ++f) {
        if (f == a.warmup) loop0 = Clock::now();
        const auto c0 = Clock::now();
        if (auto st = world.step(dt); !st) {
            t.why = "step: " + st.message();
            return t;
        }
        const auto c1 = Clock::now();
        const Status st = bodies.size() == 1 ? world.render_vertices(bodies[0], hv)
                                             : world.reconstruct_model_batch(model, ReconstructTarget::Render, &hv);
        if (!st) {
            t.why = "render: " + st.message();
            return t;
        }
        const double s = std::chrono::duration<double, std::milli>(c1 - c0).count(), r = ms_since(c1);
        if (f < a.warmup) continue;
        step.push_back(s);
        recon.push_back(r);
        frame.push_back(s + r);
    }
    const double wall_ms = ms_since(loop0);
    for (auto id : bodies) reused += world.stats(id)->projection_reused ? 1 : 0;  // the last step (stats cost a pass)
    for (float p : hv.positions)
        if (!std::isfinite(p)) {
            t.why = "non-finite vertices";
            return t;
        }
    t.ok = true;
    t.step_ms = median(step);
    t.recon_ms = median(recon);
    t.frame_ms = median(frame);
    std::vector<double> sorted = frame;
    std::sort(sorted.begin(), sorted.end());
    t.p99_ms = sorted[std::min(sorted.size() - 1, static_cast<size_t>(0.99 * static_cast<double>(sorted.size())))];
    t.fps = wall_ms > 0 ? 1000.0 * a.frames / wall_ms : 0;
    t.reused = static_cast<double>(reused) / a.instances;
    return t;
}

std::string resolve_mesh(const std::string& m, const std::string& data) {
    namespace fs = std::filesystem;
    if (fs::exists(m)) return m;
    const fs::path p = fs::path(data) / m;
    if (fs::exists(p)) return p.string();
    if (fs::exists(p.string() + ".node")) return p.string() + ".node";
    return m;
}

std::string f2(double v, int prec = 1) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(prec) << v;
    return s.str();
}

int run_bench(const BenchArgs& a) {
    std::vector<std::pair<std::string, int>> list;
    if (a.meshes.empty()) {
        for (const char* n : {"bar1", "bar2", "gargoyle", "armadillo", "dragon"}) list.emplace_back(n, kPaper.at(n).modes);
    } else {
        for (size_t i = 0; i < a.meshes.size(); ++i) {
            int k = i < a.modes.size() ? a.modes[i] : (a.modes.empty() ? -1 : a.modes.back());
            const std::string stem = std::filesystem::path(a.meshes[i]).stem().string();
            if (k <= 0) k = kPaper.count(stem) ? kPaper.at(stem).modes : 50;
            list.emplace_back(a.meshes[i], k);
        }
    }
    if (a.frames <= 0 || a.warmup < 0) {
        std::cerr << "hybridmodal bench: --frames must be positive\n";
        return 1;
    }
    if (a.instances < 1 || a.instances > 100000 || a.threads < 1 || a.threads > 1024) {
        std::cerr << "hybridmodal bench: --instances must be in [1, 100000] and --threads in [1, 1024]\n";
        return 2;
    }
    const bool want_cpu = a.backend == "cpu" || a.backend == "all";
    const bool want_vk = a.backend == "vulkan" || a.backend == "all";
    if (!want_cpu && !want_vk) {
        std::cerr << "hybridmodal bench: --backend must be cpu, vulkan or all\n";
        return 2;
    }
    std::string vk_unavailable;
#ifdef HM_HAS_VULKAN
    if (want_vk) {
        auto devs = list_vulkan_devices();
        if (!devs) vk_unavailable = devs.message();
        else if (devs->empty()) vk_unavailable = "no Vulkan device";
        else {
            bool any = false;
            for (const auto& d : *devs) any = any || d.has_compute;
            if (!any) vk_unavailable = "no Vulkan 1.2 device with a compute queue";
        }
    }
#else
    vk_unavailable = "built without Vulkan (HM_WITH_VULKAN=OFF)";
#endif
    if (want_vk && !vk_unavailable.empty()) std::cout << "vulkan: unavailable (" << vk_unavailable << ")\n";

    std::vector<BenchRow> rows;
    for (const auto& [mesh_arg, k] : list) {
        BenchRow row;
        row.path = resolve_mesh(mesh_arg, a.data);
        row.name = std::filesystem::path(row.path).stem().string();
        row.modes = k;
        std::cerr << "[bench] " << row.name << " (" << row.path << "), " << k << " modes: baking ...\n";
        SceneDesc scene;
        scene.mesh = row.path;
        if (a.surface == "hires") {
            const auto hi = std::filesystem::path(row.path).replace_filename(row.name + "_hires.obj");
            if (std::filesystem::exists(hi)) scene.surface = hi.string();
        }
        scene.materials["m"] = Material{1e6, 0.45, 1000};
        RegionDesc r;
        r.name = "body";
        r.material = "m";
        r.modes = k;
        scene.regions.push_back(r);
        if (!std::filesystem::exists(row.path)) {
            row.error = "mesh '" + mesh_arg + "' not found (looked for it as a path and in '" + a.data +
                        "'; run from the source tree or pass --data DIR)";
            std::cerr << "[bench] " << row.error << "\n";
            rows.push_back(row);
            continue;
        }
        auto mesh = read_tet_mesh(row.path);
        if (!mesh) {
            row.error = mesh.message();
            std::cerr << "[bench] " << row.error << "\n";
            rows.push_back(row);
            continue;
        }
        Eigen::Vector3d lo = mesh->nodes[0], hi = lo;
        for (const auto& p : mesh->nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
        int axis = 0;
        (hi - lo).maxCoeff(&axis);
        const double tol = 1e-9 * (hi - lo).norm();
        Box anchor;
        anchor.lo = lo - Eigen::Vector3d::Constant(tol);
        anchor.hi = hi + Eigen::Vector3d::Constant(tol);
        anchor.hi[axis] = lo[axis] + 0.05 * (hi[axis] - lo[axis]);
        scene.anchors.push_back(anchor);
        scene.simulation.dt = 1.0 / 60.0;
        const auto tb = Clock::now();
        std::optional<SurfaceMesh> surface;
        if (!scene.surface.empty()) {
            auto s = read_surface(scene.surface);
            if (s) surface = std::move(s.value());
        }
        auto model = bake(*mesh, surface ? &*surface : nullptr, scene);
        row.bake_s = ms_since(tb) / 1000;
        if (!model) {
            row.error = model.message();
            std::cerr << "[bench] " << row.error << "\n";
            rows.push_back(row);
            continue;
        }
        auto shared = std::make_shared<const Model>(std::move(model.value()));
        row.nodes = static_cast<int>(shared->rest_positions.size());
        row.tets = static_cast<int>(shared->tets.size());
        row.render_vertices = static_cast<int>(shared->render.rest.size());
        row.modes = shared->total_modes;
        if (want_cpu) {
            std::cerr << "[bench] " << row.name << ": cpu ...\n";
            auto be = make_cpu_backend(a.threads);
            if (a.no_fuse) be = std::make_unique<NoFuse>(std::move(be));
            row.cpu = time_frames(shared, std::move(be), a);
            for (const auto& R : shared->regions) row.basis_bytes += static_cast<double>(R.basis_f.size()) * sizeof(float);
        }
#ifdef HM_HAS_VULKAN
        if (want_vk && vk_unavailable.empty()) {
            std::cerr << "[bench] " << row.name << ": vulkan ...\n";
            VulkanBackendDesc vd;
            vd.validation = a.validation;
            auto vb = make_vulkan_backend(vd);
            if (!vb) {
                row.vk.why = vb.message();
            } else {
                const std::string dev = (*vb)->device_info().name;
                row.vk = time_frames(shared, std::move(vb.value()), a);
                row.vk.device = dev;
            }
        }
#endif
        if (want_vk && !vk_unavailable.empty()) row.vk.why = vk_unavailable;
        rows.push_back(row);
    }

    double stream = 0;
    if (a.stream) {
        stream = stream_copy_gbps(a.threads);
        std::cout << "# STREAM-like copy bandwidth, " << a.threads << " thread(s): " << f2(stream, 1) << " GB/s\n";
    }
    // ---- table ----
    std::cout << "# bench: frame = World::step (reduced solve + constraints) + World::render_vertices (render mesh "
                 "with normals, read back to the host); dt 1/60 s, gravity, E 1e6 nu 0.45 rho 1000, anchored on the lowest "
                 "5% of the longest axis; FPS = "
              << a.frames << " timed frames / their wall time, after " << a.warmup << " warm-up; world threads " << a.threads
              << "; " << a.instances << " bod" << (a.instances == 1 ? "y" : "ies") << " of the model per frame; CPU vector path "
              << cpu_vector_path() << "\n";
    std::string vkdev;
    for (const auto& r : rows)
        if (r.vk.ok) vkdev = r.vk.device;
    if (!vkdev.empty()) std::cout << "# vulkan device: " << vkdev << "\n";
    std::cout << "\n| model | tets | nodes | render verts | modes | CPU FPS | Vulkan FPS | paper CPU/GPU FPS | CPU / paper CPU | "
                 "Vulkan / paper GPU | CPU step + recon [ms] | Vulkan step + recon [ms] | bake [s] |\n";
    std::cout << "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& r : rows) {
        if (!r.error.empty()) {
            std::cout << "| " << r.name << " | - | - | - | " << r.modes << " | failed: " << r.error << " |\n";
            continue;
        }
        const auto pit = kPaper.find(r.name);
        std::cout << "| " << r.name << " | " << r.tets << " | " << r.nodes << " | " << r.render_vertices << " | " << r.modes
                  << " | " << (r.cpu.ok ? f2(r.cpu.fps) : "-") << " | " << (r.vk.ok ? f2(r.vk.fps) : "-") << " | "
                  << (pit != kPaper.end() ? f2(pit->second.cpu) + " / " + f2(pit->second.gpu) : "-") << " | "
                  << (pit != kPaper.end() && r.cpu.ok ? f2(r.cpu.fps / pit->second.cpu, 2) + "x" : "-") << " | "
                  << (pit != kPaper.end() && r.vk.ok ? f2(r.vk.fps / pit->second.gpu, 2) + "x" : "-") << " | "
                  << (r.cpu.ok ? f2(r.cpu.step_ms, 3) + " + " + f2(r.cpu.recon_ms, 3) : "-") << " | "
                  << (r.vk.ok ? f2(r.vk.step_ms, 3) + " + " + f2(r.vk.recon_ms, 3) : "-") << " | " << f2(r.bake_s, 2)
                  << " |\n";
        if (!r.cpu.ok && want_cpu) std::cout << "  cpu: " << r.cpu.why << "\n";
        if (!r.vk.ok && want_vk && vk_unavailable.empty()) std::cout << "  vulkan: unavailable (" << r.vk.why << ")\n";
    }
    if (!a.json.empty()) {
        nlohmann::json j;
        j["frames"] = a.frames;
        j["warmup"] = a.warmup;
        j["dt"] = 1.0 / 60.0;
        j["threads"] = a.threads;
        j["instances"] = a.instances;
        j["cpu_simd"] = cpu_vector_path();
        j["fused"] = !a.no_fuse;
        if (stream > 0) j["stream_copy_gb_per_s"] = stream;
        if (!vk_unavailable.empty()) j["vulkan_unavailable"] = vk_unavailable;
        j["rows"] = nlohmann::json::array();
        for (const auto& r : rows) {
            nlohmann::json x;
            x["model"] = r.name;
            x["mesh"] = r.path;
            if (!r.error.empty()) x["error"] = r.error;
            x["tets"] = r.tets;
            x["nodes"] = r.nodes;
            x["render_vertices"] = r.render_vertices;
            x["modes"] = r.modes;
            x["instances"] = a.instances;
            x["bake_seconds"] = r.bake_s;
            if (r.cpu.ok) x["cpu_body_frames_per_s"] = r.cpu.fps * a.instances;
            x["basis_mb"] = r.basis_bytes / 1e6;
            // basis streams per frame: 1 fused (the render pass projects), 2 when the step makes its own
            if (r.cpu.ok && r.cpu.frame_ms > 0)
                x["cpu_basis_gb_per_s"] = r.basis_bytes * (a.no_fuse ? 2 : 1) / (r.cpu.frame_ms * 1e6);
            auto tj = [](const Timing& t) {
                nlohmann::json o;
                o["ok"] = t.ok;
                if (!t.ok) o["why"] = t.why;
                o["device"] = t.device;
                o["fps"] = t.fps;
                o["frame_ms"] = t.frame_ms;
                o["median_ms"] = t.frame_ms;
                o["p99_ms"] = t.p99_ms;
                o["projection_reused"] = t.reused;
                o["step_ms"] = t.step_ms;
                o["reconstruct_ms"] = t.recon_ms;
                return o;
            };
            x["cpu"] = tj(r.cpu);
            x["vulkan"] = tj(r.vk);
            if (auto pit = kPaper.find(r.name); pit != kPaper.end()) {
                x["paper"] = {{"tets", pit->second.tets}, {"modes", pit->second.modes}, {"cpu_fps", pit->second.cpu},
                              {"gpu_fps", pit->second.gpu}};
                if (r.cpu.ok) x["cpu_ratio"] = r.cpu.fps / pit->second.cpu;
                if (r.vk.ok) x["vulkan_ratio"] = r.vk.fps / pit->second.gpu;
            }
            j["rows"].push_back(x);
        }
        std::ofstream f(a.json);
        if (!f) {
            std::cerr << "hybridmodal bench: cannot write " << a.json << "\n";
            return 1;
        }
        f << j.dump(2) << "\n";
    }
    for (const auto& r : rows)
        if (!r.error.empty() || (want_cpu && !r.cpu.ok)) return 1;
    return 0;
}

}  // namespace

void add_bench(CLI::App& app, int& rc) {
    auto a = std::make_shared<BenchArgs>();
    auto* c = app.add_subcommand("bench", "the paper's runtime table: FPS per model on the CPU and Vulkan backends");
    c->add_option("--mesh", a->meshes, "tet mesh (path, or a name in --data); repeatable, pairs with --modes");
    c->add_option("--modes", a->modes, "modes per --mesh (repeatable)");
    c->add_option("--frames", a->frames, "timed frames per model (default 300)");
    c->add_option("--warmup", a->warmup, "untimed frames first (default 20)");
    c->add_option("--json", a->json, "write the table as JSON");
    c->add_option("--backend", a->backend, "cpu | vulkan | all (default all)");
    c->add_option("--data", a->data, "folder of the default meshes (default data/meshes, relative to the current directory)");
    c->add_option("--surface", a->surface, "render mesh: tet (tet-mesh boundary, default) | hires (X_hires.obj when present)");
    c->add_option("--threads", a->threads, "world and CPU backend threads (default 1)");
    c->add_option("--instances", a->instances, "bodies of each model in one world, all stepped and rendered per frame (default 1)");
    c->add_flag("--validation", a->validation, "Vulkan validation layers on");
    c->add_flag("--no-fuse", a->no_fuse, "CPU: the step makes its own basis pass (hide the render pass's fused projection)");
    c->add_flag("--stream", a->stream, "also measure the machine's copy bandwidth (STREAM-like, 256 MiB)");
    c->callback([a, &rc] { rc = run_bench(*a); });
    add_tradeoff(app, rc);
    add_autobake(app, rc);
    add_atlas(app, rc);
}

}  // namespace hm::cli
