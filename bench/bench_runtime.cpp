// bench_runtime — per-frame cost on the CPU: world.step(dt) (reduced solve,
// boundary constraints, gravity projection) + reconstruction of the tet nodes
// (CPU backend, positions) + reconstruction of the render mesh with normals
// (world.render_vertices, CPU backend).
//
//   bench_runtime                        the paper's models + hybrid bar2 + 16 armadillos
//   bench_runtime --mesh PATH --modes K  one mesh
//   options: --frames N (600), --warmup-seconds S (1), --json OUT, --hires,
//            --bodies N (16), --skip-multi, --skip-hybrid
//
// Every model: one deformable region, E 1e6 Pa, nu 0.45, rho 1000, anchored at
// one end (nodes in the lowest 5% of the bounding box along its longest axis),
// gravity (0, -9.81, 0), backward Euler, dt 1/60. The render mesh is the
// tet-mesh boundary; with --hires it is X_hires.obj when that exists next to
// the mesh (armadillo, bunny, spot), embedded in the tets.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include <time.h>

#include "hybridmodal/bake.hpp"
#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/mesh.hpp"
#include "hybridmodal/world.hpp"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// CPU time of the calling thread [ms]: robust against other processes on a shared machine.
double thread_cpu_ms() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

double quantile(std::vector<double> v, double q) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const double pos = q * static_cast<double>(v.size() - 1);
    const size_t i = static_cast<size_t>(pos);
    const double f = pos - static_cast<double>(i);
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}
double median(const std::vector<double>& v) { return quantile(v, 0.5); }

std::string fmt(double x, int prec = 3) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", prec, x);
    return buf;
}

std::string surface_for(const std::string& mesh_path) {
    const fs::path p(mesh_path);
    const fs::path hires = p.parent_path() / (p.stem().string() + "_hires.obj");
    return fs::exists(hires) ? hires.string() : std::string();
}

struct Case {
    std::string name;
    std::string mesh;
    int modes = 0;
    double paper_fps = 0;  // the paper's CPU FPS (0: none)
    bool hybrid = false;   // rigid region: tets with centroid x > 0.3
};

// Anchor box: the lowest 5% of the bounding box along the longest axis.
hm::Box anchor_box(const hm::TetMesh& mesh, int* axis_out) {
    Eigen::Vector3d lo = mesh.nodes[0], hi = mesh.nodes[0];
    for (const auto& p : mesh.nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const Eigen::Vector3d ext = hi - lo;
    int axis = 0;
    ext.maxCoeff(&axis);
    hm::Box b;
    const double eps = 1e-9 * ext.maxCoeff();
    b.lo = lo.array() - eps;
    b.hi = hi.array() + eps;
    b.hi[axis] = lo[axis] + 0.05 * ext[axis];
    if (axis_out) *axis_out = axis;
    return b;
}

hm::SceneDesc make_scene(const hm::TetMesh& mesh, const Case& c, int* axis) {
    hm::SceneDesc s;
    s.materials["soft"] = hm::Material{1e6, 0.45, 1000};
    if (c.hybrid) {
        s.materials["hard"] = hm::Material{1e6, 0.45, 1000};
        hm::RegionDesc r;
        r.name = "rigid";
        r.kind = hm::RegionKind::Rigid;
        r.material = "hard";
        r.select.type = hm::RegionSelect::Type::Box;
        r.select.box.lo = Eigen::Vector3d(0.3, -1e9, -1e9);
        r.select.box.hi = Eigen::Vector3d(1e9, 1e9, 1e9);
        s.regions.push_back(r);
    }
    hm::RegionDesc d;
    d.name = "body";
    d.kind = hm::RegionKind::Deformable;
    d.material = "soft";
    d.modes = c.modes;
    d.select.type = hm::RegionSelect::Type::Rest;
    s.regions.push_back(d);
    s.anchors.push_back(anchor_box(mesh, axis));
    return s;
}

struct Timing {
    std::vector<double> step, nodes, render, total, cpu;  // wall [ms]; cpu: thread CPU time of the frame [ms]
};

struct CaseResult {
    std::string name;
    int tets = 0, nodes = 0, render_vertices = 0, modes = 0, boundary_rank = 0, free_dofs = 0;
    bool hires = false, hybrid = false;
    double paper_fps = 0, bake_s = 0;
    double max_disp = 0, max_boundary_dev = 0, bbox_diag = 0;
    Timing t;
};

std::optional<hm::Model> bake_case(const Case& c, bool use_surface, CaseResult& res) {
    auto mesh = hm::read_tet_mesh(c.mesh);
    if (!mesh) {
        std::cerr << "bench_runtime: " << mesh.message() << "\n";
        return std::nullopt;
    }
    std::optional<hm::SurfaceMesh> surf;
    const std::string sp = use_surface ? surface_for(c.mesh) : std::string();
    if (!sp.empty()) {
        auto s = hm::read_surface(sp);
        if (!s) {
            std::cerr << "bench_runtime: " << s.message() << "\n";
            return std::nullopt;
        }
        surf = std::move(s.value());
    }
    int axis = 0;
    const hm::SceneDesc scene = make_scene(*mesh, c, &axis);
    auto model = hm::bake(*mesh, surf ? &*surf : nullptr, scene);
    if (!model) {
        std::cerr << "bench_runtime: " << c.name << ": " << model.message() << "\n";
        return std::nullopt;
    }
    for (const auto& w : model->info.warnings) std::cerr << "  [" << c.name << "] warning: " << w << "\n";
    res.name = c.name;
    res.tets = static_cast<int>(mesh->tets.size());
    res.nodes = static_cast<int>(mesh->nodes.size());
    res.render_vertices = static_cast<int>(model->render.rest.size());
    res.modes = model->total_modes;
    res.boundary_rank = model->boundary_rank;
    res.free_dofs = model->free_dofs();
    res.hires = surf.has_value();
    res.hybrid = c.hybrid;
    res.paper_fps = c.paper_fps;
    res.bake_s = model->info.total_seconds;
    res.bbox_diag = model->bbox_diagonal;
    std::cerr << "  " << c.name << ": baked in " << fmt(res.bake_s) << " s, anchor axis " << "xyz"[axis] << ", "
              << res.modes << " modes, G rank " << res.boundary_rank << "\n";
    return std::move(model.value());
}

// One body: per frame step + tet nodes + render mesh (with normals).
bool run_single(const hm::ModelPtr& model, int warmup_frames, int frames, double dt, CaseResult& res) {
    hm::WorldDesc wd;
    wd.threads = 1;
    hm::World world(wd);
    auto id = world.create_body(model);
    if (!id) {
        std::cerr << "bench_runtime: " << id.message() << "\n";
        return false;
    }
    hm::HostVertices nodes_out, render_out;
    Eigen::VectorXd q, v;
    hm::ReconstructBatch nb;
    nb.model = model.get();
    nb.target = hm::ReconstructTarget::TetNodes;
    nb.normals = false;
    nb.bodies = 1;
    for (int f = 0; f < warmup_frames + frames; ++f) {
        const double c0 = thread_cpu_ms();
        const auto t0 = Clock::now();
        if (auto s = world.step(dt); !s) {
            std::cerr << "bench_runtime: step: " << s.message() << "\n";
            return false;
        }
        const auto t1 = Clock::now();
        // Tet nodes through the CPU backend (the world's backend).
        if (auto s = world.get_state(*id, q, v); !s) {
            std::cerr << "bench_runtime: get_state: " << s.message() << "\n";
            return false;
        }
        nb.q = q.data();
        if (auto s = world.backend().reconstruct(nb, &nodes_out); !s) {
            std::cerr << "bench_runtime: reconstruct: " << s.message() << "\n";
            return false;
        }
        const auto t2 = Clock::now();
        if (auto s = world.render_vertices(*id, render_out); !s) {
            std::cerr << "bench_runtime: render_vertices: " << s.message() << "\n";
            return false;
        }
        const auto t3 = Clock::now();
        const double c1 = thread_cpu_ms();
        if (f >= warmup_frames) {
            res.t.cpu.push_back(c1 - c0);
            const double a = std::chrono::duration<double, std::milli>(t1 - t0).count();
            const double b = std::chrono::duration<double, std::milli>(t2 - t1).count();
            const double c = std::chrono::duration<double, std::milli>(t3 - t2).count();
            res.t.step.push_back(a);
            res.t.nodes.push_back(b);
            res.t.render.push_back(c);
            res.t.total.push_back(a + b + c);
            // Motion check (untimed): max node displacement; interface deviation for hybrids.
            if (f % 10 == 0) {
                for (int i = 0; i < nodes_out.vertices; ++i) {
                    const Eigen::Vector3d x(nodes_out.positions[3 * i], nodes_out.positions[3 * i + 1],
                                            nodes_out.positions[3 * i + 2]);
                    res.max_disp = std::max(res.max_disp, (x - model->rest_positions[i]).norm());
                }
                if (res.hybrid) {
                    auto st = world.stats(*id);
                    if (st) res.max_boundary_dev = std::max(res.max_boundary_dev, st->boundary_deviation);
                }
            }
        }
    }
    return true;
}

struct Multi {
    int bodies = 0, threads = 2;
    std::vector<double> step, recon, total;
};

bool run_multi(const hm::ModelPtr& model, int bodies, int warmup_frames, int frames, double dt, Multi& out) {
    hm::WorldDesc wd;
    wd.threads = 2;
    hm::World world(wd);
    world.set_backend(hm::make_cpu_backend(2));
    const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(bodies))));
    for (int b = 0; b < bodies; ++b) {
        hm::BodyDesc bd;
        bd.transform = Eigen::Isometry3d::Identity();
        bd.transform.translation() = Eigen::Vector3d(1.5 * (b % side), 0, 1.5 * (b / side));
        if (!world.create_body(model, bd)) return false;
    }
    hm::HostVertices outv;
    out.bodies = bodies;
    out.threads = 2;
    for (int f = 0; f < warmup_frames + frames; ++f) {
        const auto t0 = Clock::now();
        if (auto s = world.step(dt); !s) {
            std::cerr << "bench_runtime: multi step: " << s.message() << "\n";
            return false;
        }
        const auto t1 = Clock::now();
        if (auto s = world.reconstruct_model_batch(model, hm::ReconstructTarget::Render, &outv); !s) {
            std::cerr << "bench_runtime: multi reconstruct: " << s.message() << "\n";
            return false;
        }
        const auto t2 = Clock::now();
        if (f >= warmup_frames) {
            const double a = std::chrono::duration<double, std::milli>(t1 - t0).count();
            const double b = std::chrono::duration<double, std::milli>(t2 - t1).count();
            out.step.push_back(a);
            out.recon.push_back(b);
            out.total.push_back(a + b);
        }
    }
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    std::string mesh_arg, json_out;
    int modes_arg = 0, frames = 600, nbodies = 16;
    double warmup_s = 1.0;
    bool use_surface = false, skip_multi = false, skip_hybrid = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::cerr << "bench_runtime: " << a << " needs a value\n";
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--mesh") mesh_arg = next();
        else if (a == "--modes") modes_arg = std::atoi(next().c_str());
        else if (a == "--frames") frames = std::max(1, std::atoi(next().c_str()));
        else if (a == "--warmup-seconds") warmup_s = std::max(0.0, std::atof(next().c_str()));
        else if (a == "--bodies") nbodies = std::max(1, std::atoi(next().c_str()));
        else if (a == "--json") json_out = next();
        else if (a == "--hires") use_surface = true;
        else if (a == "--no-surface") use_surface = false;
        else if (a == "--skip-multi") skip_multi = true;
        else if (a == "--skip-hybrid") skip_hybrid = true;
        else if (a == "--help" || a == "-h") {
            std::cout << "usage: bench_runtime [--mesh PATH --modes K] [--frames N] [--warmup-seconds S]\n"
                         "                     [--bodies N] [--skip-multi] [--skip-hybrid] [--hires] [--json OUT]\n";
            return 0;
        } else {
            std::cerr << "bench_runtime: unknown option " << a << "\n";
            return 2;
        }
    }
    const double dt = 1.0 / 60.0;
    const int warmup_frames = static_cast<int>(std::lround(warmup_s / dt));
    const std::string D = HM_MESH_DATA;

    std::vector<Case> cases;
    if (!mesh_arg.empty()) {
        if (modes_arg <= 0) {
            std::cerr << "bench_runtime: --mesh needs --modes K\n";
            return 2;
        }
        // The paper's CPU FPS when the mesh is one of its models with its mode count.
        const std::string stem = fs::path(mesh_arg).stem().string();
        const std::vector<std::tuple<std::string, int, double>> paper{
            {"bar1", 100, 269.1}, {"bar2", 200, 31.9}, {"gargoyle", 50, 20.3}, {"armadillo", 100, 14.3}, {"dragon", 50, 10.3}};
        double pf = 0;
        for (const auto& [n, k, f] : paper)
            if (n == stem && k == modes_arg) pf = f;
        cases.push_back({stem, mesh_arg, modes_arg, pf, false});
        skip_multi = true;
        skip_hybrid = true;
    } else {
        cases = {{"bar1", D + "/bar1.node", 100, 269.1, false},
                 {"bar2", D + "/bar2.node", 200, 31.9, false},
                 {"gargoyle", D + "/gargoyle.node", 50, 20.3, false},
                 {"armadillo", D + "/armadillo.node", 100, 14.3, false},
                 {"dragon", D + "/dragon.node", 50, 10.3, false}};
        if (!skip_hybrid) cases.push_back({"bar2 hybrid (rigid x>0.3)", D + "/bar2.node", 50, 0.0, true});
    }

    std::vector<CaseResult> results;
    hm::ModelPtr armadillo;
    for (const auto& c : cases) {
        CaseResult r;
        auto m = bake_case(c, use_surface, r);
        if (!m) return 1;
        auto model = std::make_shared<const hm::Model>(std::move(*m));
        if (c.name == "armadillo") armadillo = model;
        if (!run_single(model, warmup_frames, frames, dt, r)) return 1;
        std::cerr << "  " << c.name << ": median " << fmt(median(r.t.total)) << " ms/frame, max displacement "
                  << fmt(r.max_disp, 4) << " m\n";
        results.push_back(std::move(r));
    }
    std::optional<Multi> multi;
    if (!skip_multi && armadillo) {
        Multi mu;
        if (!run_multi(armadillo, nbodies, warmup_frames, frames, dt, mu)) return 1;
        multi = std::move(mu);
    }

    // ---- tables --------------------------------------------------------------
    std::cout << "\nPer frame (dt 1/60, " << frames << " frames after " << warmup_frames
              << " warm-up): step + tet nodes + render mesh with normals, CPU backend, 1 thread\n\n";
    std::cout << "| model | tets | modes | render verts | median ms | p99 ms | FPS | paper CPU FPS | ratio | CPU-time median ms |\n"
                 "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& r : results) {
        if (r.hybrid) continue;
        const double med = median(r.t.total);
        const double fps = 1000.0 / med;
        std::cout << "| " << r.name << " | " << r.tets << " | " << r.modes << " | " << r.render_vertices
                  << (r.hires ? " (hires)" : " (tet bdry)") << " | " << fmt(med) << " | " << fmt(quantile(r.t.total, 0.99))
                  << " | " << fmt(fps, 0) << " | " << (r.paper_fps > 0 ? fmt(r.paper_fps, 1) : "-") << " | "
                  << (r.paper_fps > 0 ? fmt(fps / r.paper_fps, 1) + "x" : "-") << " | " << fmt(median(r.t.cpu)) << " |\n";
    }
    std::cout << "\nSplit (medians, ms): step = reduced solve + boundary constraints + gravity projection\n\n";
    std::cout << "| model | step | step p99 | tet nodes | render + normals | sum of medians |\n"
                 "|---|---:|---:|---:|---:|---:|\n";
    for (const auto& r : results) {
        const double a = median(r.t.step), b = median(r.t.nodes), c = median(r.t.render);
        std::cout << "| " << r.name << " | " << fmt(a) << " | " << fmt(quantile(r.t.step, 0.99)) << " | " << fmt(b) << " | "
                  << fmt(c) << " | " << fmt(a + b + c) << " |\n";
    }
    for (const auto& r : results) {
        if (!r.hybrid) continue;
        std::cout << "\nHybrid " << r.name << ": " << r.modes << " reduced DOFs (deformable 50 + rigid 6), boundary G rank "
                  << r.boundary_rank << ", free DOFs " << r.free_dofs << "; step median " << fmt(median(r.t.step))
                  << " ms (p99 " << fmt(quantile(r.t.step, 0.99)) << "), full frame median " << fmt(median(r.t.total))
                  << " ms (" << fmt(1000.0 / median(r.t.total), 0) << " FPS); max boundary deviation "
                  << r.max_boundary_dev << " m (" << fmt(100.0 * r.max_boundary_dev / r.bbox_diag, 3)
                  << "% of the bbox diagonal), max displacement " << fmt(r.max_disp, 4) << " m\n";
    }
    if (multi) {
        const double med = median(multi->total);
        std::cout << "\nMulti-body: " << multi->bodies << " armadillo bodies sharing one model, World(threads=2) + CPU backend(2 threads), "
                  << multi->total.size() << " frames: step " << fmt(median(multi->step)) << " ms + render batch "
                  << fmt(median(multi->recon)) << " ms = " << fmt(med) << " ms median (p99 " << fmt(quantile(multi->total, 0.99))
                  << ") -> " << fmt(1000.0 / med, 1) << " frames/s for all " << multi->bodies << " ("
                  << fmt(multi->bodies * 1000.0 / med, 0) << " body-frames/s; step only "
                  << fmt(1000.0 / median(multi->step), 1) << " frames/s)\n";
    }
    for (const auto& r : results)
        std::cerr << "  " << r.name << ": max node displacement over the run " << fmt(r.max_disp, 4) << " m\n";

    if (!json_out.empty()) {
        std::ofstream o(json_out);
        o << "{\n  \"frames\": " << frames << ", \"warmup_frames\": " << warmup_frames << ", \"dt\": " << dt << ",\n  \"models\": [\n";
        for (size_t i = 0; i < results.size(); ++i) {
            const auto& r = results[i];
            o << "    {\"model\": \"" << r.name << "\", \"tets\": " << r.tets << ", \"modes\": " << r.modes
              << ", \"render_vertices\": " << r.render_vertices << ", \"hybrid\": " << (r.hybrid ? "true" : "false")
              << ", \"median_ms\": " << median(r.t.total) << ", \"p99_ms\": " << quantile(r.t.total, 0.99)
              << ", \"fps\": " << 1000.0 / median(r.t.total) << ", \"cpu_median_ms\": " << median(r.t.cpu) << ", \"paper_cpu_fps\": " << r.paper_fps
              << ", \"step_median_ms\": " << median(r.t.step) << ", \"step_p99_ms\": " << quantile(r.t.step, 0.99)
              << ", \"nodes_median_ms\": " << median(r.t.nodes) << ", \"render_median_ms\": " << median(r.t.render)
              << ", \"boundary_rank\": " << r.boundary_rank << ", \"free_dofs\": " << r.free_dofs
              << ", \"max_boundary_deviation_m\": " << r.max_boundary_dev << ", \"max_displacement_m\": " << r.max_disp
              << "}" << (i + 1 < results.size() ? "," : "") << "\n";
        }
        o << "  ]";
        if (multi)
            o << ",\n  \"multi\": {\"bodies\": " << multi->bodies << ", \"threads\": 2, \"step_median_ms\": " << median(multi->step)
              << ", \"render_median_ms\": " << median(multi->recon) << ", \"median_ms\": " << median(multi->total)
              << ", \"p99_ms\": " << quantile(multi->total, 0.99) << ", \"fps\": " << 1000.0 / median(multi->total) << "}";
        o << "\n}\n";
    }
    return 0;
}
