// Accuracy of the reduced model against the full-space co-rotational reference
// (docs/ACCURACY.md): an anchored rubber cantilever under gravity and a tip
// force, run with k modes (warping on and off) and with CorotationalFem.
//
//   bench_accuracy [--steps N] [--dt H] [--tip FY] [--gravity G] [--alpha A] [--modes 10,20,50,100]
//                  [--mesh box|bar1|bar2] [--length L] [--width W] [--cells nx,ny,nz] [--reps R]
//   (box: nx x ny x nz cells of 6 tets, default 12 x 2 x 2, size L x W x W, default 1.0 x 0.2 x 0.2)
//
// Prints a Markdown table: error over the run relative to the rest bbox
// diagonal (RMS over nodes, mean and max over frames; worst node; tip node),
// the tip deflection, the volume change, and time per frame (best of R runs:
// World::step + node_positions for the reduced model, step() for the references).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "hybridmodal/hybridmodal.hpp"
#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"

using namespace hm;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Setup {
    TetMesh mesh;
    SceneDesc scene;
    std::vector<int> tip_nodes;  // nodes that carry the tip force
    int tip = 0;                 // node whose trajectory is reported
    double L = 1;                // bar length along x
};

}  // namespace

int main(int argc, char** argv) {
    int steps = 100, reps = 5;
    double dt = 0.01, tip_force = -20.0, gravity = 9.81, alpha = 0.5;
    double length = 1.0, width = 0.2;
    int cells[3] = {12, 2, 2};
    std::string mesh_kind = "box";
    std::vector<int> modes{10, 20, 50, 100};
    for (int i = 1; i < argc; ++i) {
        auto next = [&]() -> const char* {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "missing value after %s\n", argv[i]);
                std::exit(2);
            }
            return argv[++i];
        };
        if (!std::strcmp(argv[i], "--steps"))
            steps = std::atoi(next());
        else if (!std::strcmp(argv[i], "--dt"))
            dt = std::atof(next());
        else if (!std::strcmp(argv[i], "--reps"))
            reps = std::max(1, std::atoi(next()));
        else if (!std::strcmp(argv[i], "--tip"))
            tip_force = std::atof(next());
        else if (!std::strcmp(argv[i], "--gravity"))
            gravity = std::atof(next());
        else if (!std::strcmp(argv[i], "--alpha"))
            alpha = std::atof(next());
        else if (!std::strcmp(argv[i], "--mesh"))
            mesh_kind = next();
        else if (!std::strcmp(argv[i], "--length"))
            length = std::atof(next());
        else if (!std::strcmp(argv[i], "--width"))
            width = std::atof(next());
        else if (!std::strcmp(argv[i], "--cells")) {
            if (std::sscanf(next(), "%d,%d,%d", &cells[0], &cells[1], &cells[2]) != 3) return 2;
        } else if (!std::strcmp(argv[i], "--modes")) {
            modes.clear();
            std::stringstream ss(next());
            std::string tok;
            while (std::getline(ss, tok, ',')) modes.push_back(std::atoi(tok.c_str()));
        } else {
            std::fprintf(
                stderr,
                "usage: %s [--steps N] [--dt H] [--tip FY] [--gravity G] [--alpha A] [--modes a,b,..] "
                "[--mesh box|bar1|bar2] [--length L] [--width W] [--cells nx,ny,nz] [--reps R]\n",
                argv[0]);
            return 2;
        }
    }

    Setup S;
    if (mesh_kind != "box") {  // a TetGen mesh of data/meshes, e.g. bar1, bar2 (long axis x)
        auto m = read_tet_mesh(std::string(HM_MESH_DATA) + "/" + mesh_kind + ".node");
        if (!m) {
            std::fprintf(stderr, "%s\n", m.message().c_str());
            return 1;
        }
        S.mesh = std::move(m.value());
    } else {
        auto m = make_box_tet_mesh(cells[0], cells[1], cells[2], Eigen::Vector3d(length, width, width));
        if (!m) {
            std::fprintf(stderr, "%s\n", m.message().c_str());
            return 2;
        }
        S.mesh = std::move(m.value());
    }
    Eigen::Vector3d lo = S.mesh.nodes[0], hi = lo;
    for (const auto& p : S.mesh.nodes) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    S.L = hi.x() - lo.x();
    const double tol = 1e-6 * (hi - lo).norm();
    S.scene.materials["rubber"] = Material{1e5, 0.4, 1000};
    RegionDesc r;
    r.name = "bar";
    r.material = "rubber";
    S.scene.regions.push_back(r);
    S.scene.anchors.push_back(
        {lo - Eigen::Vector3d::Constant(tol), Eigen::Vector3d(lo.x() + tol, hi.y() + tol, hi.z() + tol)});
    S.scene.simulation.alpha = alpha;
    const Eigen::Vector3d mid(hi.x(), 0.5 * (lo.y() + hi.y()), 0.5 * (lo.z() + hi.z()));
    double best = 1e300;
    for (int i = 0; i < static_cast<int>(S.mesh.nodes.size()); ++i) {
        if (S.mesh.nodes[i].x() > hi.x() - tol) S.tip_nodes.push_back(i);
        const double d = (S.mesh.nodes[i] - mid).norm();
        if (d < best) {
            best = d;
            S.tip = i;
        }
    }
    const Eigen::Vector3d g(0, -gravity, 0);
    const Eigen::Vector3d per_tip(0, tip_force / S.tip_nodes.size(), 0);
    const double diag = metrics::bbox_diagonal(S.mesh.nodes);
    const int n = static_cast<int>(S.mesh.nodes.size());

    // Reference.
    std::vector<int32_t> tet_region(S.mesh.tets.size(), 0);
    auto desc = reference::CorotationalFem::from_scene(S.mesh, S.scene, tet_region);
    if (!desc) {
        std::fprintf(stderr, "%s\n", desc.message().c_str());
        return 1;
    }
    // Reference run, repeated `reps` times for the timing (the trajectory is the same every time).
    metrics::Trajectory ref_traj;
    double ref_ms = 1e300;
    Eigen::VectorXd f(3 * n);
    for (int rep = 0; rep < reps; ++rep) {
        reference::CorotationalFem ref(S.mesh, *desc);
        if (!ref.status()) {
            std::fprintf(stderr, "%s\n", ref.status().message().c_str());
            return 1;
        }
        for (int i = 0; i < n; ++i) f.segment<3>(3 * i) = ref.lumped_mass()[i] * g;
        for (int i : S.tip_nodes) f.segment<3>(3 * i) += per_tip;
        ref_traj.clear();
        double t = 0;
        for (int s = 0; s < steps; ++s) {
            const auto t0 = Clock::now();
            if (auto st = ref.step(dt, f); !st) {
                std::fprintf(stderr, "%s\n", st.message().c_str());
                return 1;
            }
            t += seconds(t0);
            ref_traj.push_back(ref.node_positions());
        }
        ref_ms = std::min(ref_ms, 1e3 * t / steps);
    }

    // Linear full-space reference (same mesh, no rotations): isolates the modal truncation error.
    reference::LinearFem::Desc ld;
    ld.E = desc->E;
    ld.nu = desc->nu;
    ld.rho = desc->rho;
    ld.anchored = desc->anchored;
    ld.lumped = desc->lumped;
    ld.alpha = desc->alpha;
    ld.beta = desc->beta;
    reference::LinearFem lin(S.mesh, ld);
    metrics::Trajectory lin_traj;
    double lin_s = 0;
    for (int s = 0; s < steps; ++s) {
        const auto t0 = Clock::now();
        lin.step(dt, f);
        lin_s += seconds(t0);
        metrics::Frame fr(n);
        for (int i = 0; i < n; ++i) fr[i] = S.mesh.nodes[i] + lin.displacement().segment<3>(3 * i);
        lin_traj.push_back(std::move(fr));
    }
    const double lin_ms = 1e3 * lin_s / steps;  // includes the one factorisation
    const auto lin_vs_ref = metrics::trajectory_error(lin_traj, ref_traj, diag);
    double max_defl = 0;
    for (const auto& fr : ref_traj) max_defl = std::max(max_defl, (fr[S.tip] - S.mesh.nodes[S.tip]).norm());

    std::printf("# bench_accuracy: %s mesh, %d nodes, %zu tets, L = %.3g m, bbox diagonal %.4g m\n",
                mesh_kind.c_str(), n, S.mesh.tets.size(), S.L, diag);
    std::printf(
        "# rubber E 1e5 nu 0.4 rho 1000, gravity %.3g, tip force %.3g N (on %zu nodes), dt %.3g, %d steps, "
        "alpha %.3g\n",
        gravity, tip_force, S.tip_nodes.size(), dt, steps, alpha);
    std::printf(
        "# errors: fractions of the bbox diagonal; RMS over nodes per frame, then mean / max over frames\n");
    std::printf(
        "# reference (CorotationalFem): %.3f ms/frame, max tip displacement %.3f m (%.0f%% of L), final "
        "volume change %.2e\n",
        ref_ms, max_defl, 100 * max_defl / S.L,
        metrics::volume_change(S.mesh.nodes, ref_traj.back(), S.mesh.tets));
    std::printf(
        "# full-space LinearFem: %.3f ms/frame; its error vs the reference: RMS mean %.3e, max %.3e\n",
        lin_ms, lin_vs_ref->mean_rms, lin_vs_ref->max_rms);
    std::printf(
        "\n| modes | warping | RMS err mean | RMS err max | worst node err | tip err max | volume change "
        "(end) | truncation RMS mean | bake [s] | step [ms/frame] |\n");
    std::printf("|---:|:---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");

    for (int k : modes) {
        SceneDesc sc = S.scene;
        sc.regions[0].modes = k;
        auto tb = Clock::now();
        auto model = bake(S.mesh, nullptr, sc);
        const double bake_s = seconds(tb);
        if (!model) {
            std::printf("| %d | - | bake failed: %s |\n", k, model.message().c_str());
            continue;
        }
        const auto shared = std::make_shared<const Model>(std::move(model.value()));
        for (bool warping : {true, false}) {
            metrics::Trajectory traj;
            double step_ms = 1e300;
            for (int rep = 0; rep < reps; ++rep) {
                WorldDesc wd;
                wd.gravity = g;
                wd.threads = 1;
                World world(wd);
                BodyDesc bd;
                bd.alpha = alpha;
                bd.warping = warping;
                auto body = world.create_body(shared, bd);
                if (!body) {
                    std::fprintf(stderr, "%s\n", body.message().c_str());
                    return 1;
                }
                traj.clear();
                std::vector<Eigen::Vector3d> x;
                double step_s = 0;
                for (int s = 0; s < steps; ++s) {
                    const auto ts = Clock::now();
                    for (int i : S.tip_nodes)
                        if (auto st = world.add_node_force(*body, i, per_tip); !st) {
                            std::fprintf(stderr, "%s\n", st.message().c_str());
                            return 1;
                        }
                    if (auto st = world.step(dt); !st) {
                        std::fprintf(stderr, "%s\n", st.message().c_str());
                        return 1;
                    }
                    if (auto st = world.node_positions(*body, x); !st) {
                        std::fprintf(stderr, "%s\n", st.message().c_str());
                        return 1;
                    }
                    step_s += seconds(ts);
                    traj.push_back(x);
                }
                step_ms = std::min(step_ms, 1e3 * step_s / steps);
            }
            const auto e = metrics::trajectory_error(traj, ref_traj, diag);
            const auto te = metrics::node_error(traj, ref_traj, S.tip, diag);
            if (!e || !te) {
                std::fprintf(stderr, "%s%s\n", e.message().c_str(), te.message().c_str());
                return 1;
            }
            // Truncation error: warping off against the full-space linear solve (the same equations, all
            // modes).
            std::string trunc = "-";
            if (!warping) {
                const auto et = metrics::trajectory_error(traj, lin_traj, diag);
                char buf[32];
                std::snprintf(buf, sizeof buf, "%.3e", et->mean_rms);
                trunc = buf;
            }
            std::printf("| %d | %s | %.3e | %.3e | %.3e | %.3e | %+.2e | %s | %.3f | %.4f |\n", k,
                        warping ? "on" : "off", e->mean_rms, e->max_rms, e->max_max, te->max,
                        metrics::volume_change(S.mesh.nodes, traj.back(), S.mesh.tets), trunc.c_str(), bake_s,
                        step_ms);
        }
    }
    return 0;
}
