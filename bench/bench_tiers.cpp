// The three deformation tiers against the full-space co-rotational reference (docs/ACCURACY.md,
// "Nonlinear tier"): error and cost per frame of `linear`, `warped` (the paper) and `nonlinear`
// (exact co-rotational forces; plain modes, modes + modal derivatives, with the cubature or every
// tet), through the library's evaluation harness (eval::run_reduced / run_reference / compare),
// on scenes built here: a soft clamped bar sagging under gravity and then pushed sideways, and a
// four-legged creature (a box body on four box legs, feet clamped) sagging and pushed.
// Errors: node RMS over the run (mean over frames) and the worst node, as fractions of the
// bounding-box diagonal; ms per frame: median of step + reconstruction (CPU backend, 1 thread).
// --png DIR: per mesh, the RMS error against ms per frame of every row (log-log), one series per
// tier, the reference's own step time in the notes (tiers_<mesh>.png).
// --fine: also the bar on a 4x finer mesh (3,969 nodes, 18,432 tets), at 50 modes only, for the
// frame-time ratio of the tiers where the reconstruction is a real asset's.
// usage: bench_tiers [--frames N] [--quick] [--fine] [--png DIR]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <cmath>
#include <string>
#include <vector>

#if HM_BENCH_PNG
#include "cli/plot_png.hpp"
#endif
#include "hybridmodal/evaluation.hpp"
#include "hybridmodal/mesh.hpp"

using namespace hm;

namespace {

// Box cells [x0, x0 + nx*s] x ... glued into one tet mesh (shared nodes merged by position).
TetMesh blocks(const std::vector<std::array<double, 6>>& boxes, double s) {
    TetMesh out;
    std::map<std::array<long, 3>, int> index;
    for (const auto& b : boxes) {
        const int nx = static_cast<int>(std::lround(b[3] / s)), ny = static_cast<int>(std::lround(b[4] / s)),
                  nz = static_cast<int>(std::lround(b[5] / s));
        auto m = make_box_tet_mesh(nx, ny, nz, Eigen::Vector3d(b[3], b[4], b[5]));
        if (!m) {
            std::fprintf(stderr, "%s\n", m.message().c_str());
            std::exit(1);
        }
        std::vector<int> map(m->nodes.size());
        for (size_t i = 0; i < m->nodes.size(); ++i) {
            const Eigen::Vector3d p = m->nodes[i] + Eigen::Vector3d(b[0], b[1], b[2]);
            const std::array<long, 3> key{std::lround(p.x() / s * 4), std::lround(p.y() / s * 4), std::lround(p.z() / s * 4)};
            auto [it, added] = index.emplace(key, static_cast<int>(out.nodes.size()));
            if (added) out.nodes.push_back(p);
            map[i] = it->second;
        }
        for (const auto& t : m->tets) out.tets.push_back({map[t[0]], map[t[1]], map[t[2]], map[t[3]]});
    }
    return out;
}

struct Case {
    std::string name;
    SceneDesc scene;
    TetMesh mesh;
};

// One soft region of Young's modulus E [Pa] (nu 0.35, rho 1000), lumped mass, clamped in
// `anchor`, damped (alpha 2/s), pushed on the nodes in `push_box` with `push` [N each] from 40 %
// of the run.
Case soft_case(std::string name, TetMesh mesh, double E, const Box& anchor, const Box& push_box, const Eigen::Vector3d& push,
               int frames) {
    Case c;
    c.name = std::move(name);
    c.mesh = std::move(mesh);
    SceneDesc& s = c.scene;
    s.materials["m"] = Material{E, 0.35, 1000};
    RegionDesc r;
    r.name = "body";
    r.material = "m";
    s.regions.push_back(r);
    s.lumped_mass = true;
    s.anchors.push_back(anchor);
    s.simulation.dt = 0.01;
    s.simulation.alpha = 2.0;
    ActionDesc a;
    a.type = ActionDesc::Type::Force;
    a.box = push_box;
    a.force = push;
    a.start = 0.4 * frames * s.simulation.dt;
    s.actions.push_back(a);
    return c;
}

// A bar 1.2 x 0.2 x 0.2 m clamped at x = 0, pushed sideways at its free end.
Case bar(int frames) {
    return soft_case("bar", blocks({{0, 0, 0, 1.2, 0.2, 0.2}}, 0.1), 3e5, {{-0.01, -1, -1}, {0.01, 1, 1}},
                     {{1.19, -1, -1}, {1.21, 1, 1}}, Eigen::Vector3d(0, 0, 1.0), frames);
}

// The same bar on cells of 0.025 m.
Case bar_fine(int frames) {
    Case c = bar(frames);
    c.name = "bar-fine";
    c.mesh = blocks({{0, 0, 0, 1.2, 0.2, 0.2}}, 0.025);
    c.scene.actions[0].box = {{1.199, -1, -1}, {1.201, 1, 1}};
    c.scene.actions[0].force /= 9;  // the same total push: 81 end-face nodes instead of 9
    return c;
}

// A body 0.8 x 0.2 x 0.4 m on four 0.1 x 0.3 x 0.1 m legs (feet at y = 0, clamped), pushed
// sideways on its back.
Case creature(int frames) {
    return soft_case("creature",
                     blocks({{0, 0.3, 0, 0.8, 0.2, 0.4},
                             {0, 0, 0, 0.1, 0.3, 0.1},
                             {0.7, 0, 0, 0.1, 0.3, 0.1},
                             {0, 0, 0.3, 0.1, 0.3, 0.1},
                             {0.7, 0, 0.3, 0.1, 0.3, 0.1}},
                            0.1),
                     1e5, {{-1, -0.01, -1}, {2, 0.01, 2}}, {{-1, 0.49, -1}, {2, 0.51, 2}}, Eigen::Vector3d(0.3, 0, 0.3), frames);
}

struct Tier {
    std::string label;
    bool warping, nonlinear;
    int derivatives;   // modal_derivatives of the region (-1: the default)
    double cubature;   // cubature tolerance
    bool all = false;  // every mode (run once per mesh, not per mode count)
};

}  // namespace

int main(int argc, char** argv) {
    int frames = 150;
    bool quick = false, fine = false;
    std::string png;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--frames") == 0 && i + 1 < argc) frames = std::max(10, std::atoi(argv[++i]));
        else if (std::strcmp(argv[i], "--quick") == 0) quick = true;
        else if (std::strcmp(argv[i], "--fine") == 0) fine = true;
        else if (std::strcmp(argv[i], "--png") == 0 && i + 1 < argc) png = argv[++i];
        else {
            std::fprintf(stderr, "usage: bench_tiers [--frames N] [--quick] [--fine] [--png DIR]\n");
            return 2;
        }
    }
    const std::vector<Tier> tiers = {
        {"linear", false, false, 0, 0},
        {"warped (the paper)", true, false, 0, 0},
        {"nonlinear, plain modes, cubature 1e-2", false, true, 0, 1e-2},
        {"nonlinear, modes + derivatives of 5, cubature 1e-2", false, true, 5, 1e-2},
        {"nonlinear, modes + derivatives of 9, cubature 1e-2", false, true, 9, 1e-2},
        {"nonlinear, modes + derivatives of 9, cubature 1e-3", false, true, 9, 1e-3},
        {"nonlinear, modes + derivatives of 9, every tet", false, true, 9, 0},
        {"nonlinear, rotation-aware (warped) kinematics, derivatives of 9, cubature 1e-2", true, true, 9, 1e-2},
        {"nonlinear, every mode, every tet (the reference in reduced coordinates)", false, true, 0, 0, true},
    };
    const std::vector<int> ks = quick ? std::vector<int>{10} : std::vector<int>{10, 20, 50};
    std::printf("| mesh | tier | modes | reduced coordinates | RMS error | worst node | ms/frame |\n|---|---|---:|---:|---:|---:|---:|\n");
    std::vector<Case> cases = {bar(frames), creature(frames)};
    if (fine) cases.push_back(bar_fine(frames));
    for (const Case& base : cases) {
        const bool is_fine = base.name == "bar-fine";
        const eval::SceneCase c0 = eval::SceneCase::from_memory(base.scene, base.mesh, base.name);
        auto m0 = eval::bake_case(c0, eval::Knobs{}, nullptr);
        if (!m0) {
            std::fprintf(stderr, "%s: %s\n", base.name.c_str(), m0.message().c_str());
            return 1;
        }
        eval::ReferenceOptions ro;
        ro.frames = frames;
        auto ref = eval::run_reference(c0, (*m0)->tet_region, ro);
        if (!ref) {
            std::fprintf(stderr, "%s reference: %s\n", base.name.c_str(), ref.message().c_str());
            return 1;
        }
        int free_dofs = 0;
        for (const auto& R : (*m0)->regions) free_dofs += eval::region_free_dofs(**m0, static_cast<int>(&R - (*m0)->regions.data()));
        std::printf("| %s | reference (%zu nodes, %zu tets) | | %d (full space) | | | %.3f |\n", base.name.c_str(),
                    base.mesh.nodes.size(), base.mesh.tets.size(), free_dofs, ref->median_step_ms);
#if HM_BENCH_PNG
        cli::plot::Plot plot;
        plot.title = "tiers: " + base.name;
        plot.xlabel = "ms per frame (step + reconstruction)";
        plot.ylabel = "RMS node error / bbox diagonal";
        plot.logx = plot.logy = true;
        plot.notes.push_back(std::to_string(base.mesh.nodes.size()) + " nodes, " + std::to_string(base.mesh.tets.size()) +
                             " tets; vs co-rotational FEM at the same dt");
        plot.notes.push_back("the reference itself: " + std::to_string(ref->median_step_ms) + " ms per step");
        static constexpr uint32_t kColour[] = {0x7f7f7f, 0xd62728, 0xff7f0e, 0x2ca02c, 0x1f77b4, 0x9467bd, 0x17becf, 0xe377c2, 0x000000};
        for (size_t t = 0; t < tiers.size(); ++t) {
            if (tiers[t].all) break;  // the last tier; not plotted
            cli::plot::Series sr;
            sr.label = tiers[t].label;
            sr.rgb = kColour[t % 9];
            sr.line = true;
            sr.marker = static_cast<int>(t % 4);
            plot.series.push_back(sr);
        }
#endif
        std::fflush(stdout);
        for (int k : is_fine ? std::vector<int>{50} : ks)
            for (const Tier& t : tiers) {
                // The fine bar at the default cubature only (every tet of 18,432 is the slow part).
                if (is_fine && (t.label.find("plain") != std::string::npos || t.cubature != 1e-2) && t.nonlinear) continue;
                if (t.all && (is_fine || k != ks.front())) continue;
                SceneDesc s = base.scene;
                s.regions[0].modes = k;
                s.regions[0].all_modes = t.all;
                s.regions[0].modal_derivatives = t.derivatives;
                s.simulation.warping = t.warping;
                s.simulation.nonlinear = t.nonlinear;
                s.simulation.cubature_tolerance = t.cubature;
                const eval::SceneCase c = eval::SceneCase::from_memory(s, base.mesh, base.name);
                auto model = eval::bake_case(c, eval::Knobs{}, nullptr);
                if (!model) {
                    std::printf("| %s | %s | %d | bake failed: %s | | | |\n", base.name.c_str(), t.label.c_str(), k, model.message().c_str());
                    continue;
                }
                eval::RunOptions o;
                o.frames = frames;
                o.timing_reps = 3;
                auto run = eval::run_reduced(c, *model, eval::Knobs{}, o);
                if (!run || !run->finite) {
                    std::printf("| %s | %s | %d | %d | failed: %s | | |\n", base.name.c_str(), t.label.c_str(), k, (*model)->total_modes,
                                run ? run->failure.c_str() : run.message().c_str());
                    continue;
                }
                auto cmp = eval::compare(**model, *run, *ref, eval::tip_node(**model));
                if (!cmp) {
                    std::printf("| %s | %s | %d | compare: %s | | | |\n", base.name.c_str(), t.label.c_str(), k, cmp.message().c_str());
                    continue;
                }
                auto pct = [](double v, const char* fixed) {  // tiny errors in exponent form
                    char b[32];
                    std::snprintf(b, sizeof b, 100 * v < 1e-3 ? "%.1e" : fixed, 100 * v);
                    return std::string(b);
                };
                std::printf("| %s | %s | %s | %d | %s %% | %s %% | %.3f |\n", base.name.c_str(), t.label.c_str(),
                            t.all ? "all" : std::to_string(k).c_str(), (*model)->total_modes, pct(cmp->rms_mean, "%.4f").c_str(),
                            pct(cmp->max_node, "%.3f").c_str(), run->median_frame_ms);
                std::fflush(stdout);
#if HM_BENCH_PNG
                if (t.all) {  // ~1e-14: a point that would squash the others; in the notes instead
                    plot.notes.push_back("every mode, every tet: " + pct(cmp->rms_mean, "%.4f") + " % at " +
                                         std::to_string(run->median_frame_ms) + " ms per frame");
                    continue;
                }
                auto& sr = plot.series[static_cast<size_t>(&t - tiers.data())];
                sr.x.push_back(run->median_frame_ms);
                sr.y.push_back(cmp->rms_mean);
                sr.point_labels.push_back(std::to_string((*model)->total_modes));
#endif
            }
#if HM_BENCH_PNG
        if (!png.empty()) {
            const std::string path = png + "/tiers_" + base.name + ".png";
            if (auto st = cli::plot::write_png(plot, path); !st) {
                std::fprintf(stderr, "%s\n", st.message().c_str());
                return 1;
            }
            std::fprintf(stderr, "wrote %s\n", path.c_str());
        }
#else
        if (!png.empty()) std::fprintf(stderr, "--png: this build has no PNG writer (HM_BUILD_TOOLS off)\n");
#endif
    }
    return 0;
}
