// Soak (docs/STABILITY.md, "Soak"): every scene stepped for a long time with its own actions,
// as `hybridmodal simulate` runs it (src/cli/scene_actions.*: colliders, one body per instance,
// the actions on body 0; the model from the tools' bake cache, src/cli/model_cache.*), CPU
// backend, one thread. After every step: every body's reduced state (q, v), floating frame and
// world node positions must be finite, and the total energy is measured:
//   E = sum over bodies of  kinetic (BodyStats: 1/2 v^T v + frame 1/2 M V^2 + 1/2 w.L)
//                         + elastic (BodyStats: 1/2 q^T K q; the nonlinear tier: BodyStats' own,
//                           the co-rotational energy of its tets)
//                         + gravity potential -sum_i m_i g . x_i (world node positions, lumped
//                           masses; BodyStats' potential leaves out a free body's frame motion).
// W = work of the force actions on body 0, sum over the forced nodes and steps of F . (x1 - x0).
// Criterion (the energy tolerance tol = 1e-6 S, S = M |g| D + the largest KE + EL + |PE - PE0|
// seen so far, M the total mass, D the largest model diagonal: rounding of doubles over 1e5 steps
// stays below ~1e-11 S, and a backward-Euler step of a passive system only loses energy):
//  * every state finite, every step accepted;
//  * undriven scene (no actions): E(t) <= E(0) + tol at every step;
//  * force actions only: E(t) <= E(0) + W(t) + tol at every step (a passive body keeps at most
//    the work put in);
//  * drag / orient actions (their work is not measured): after the drive ends (the last key;
//    targets are held after it, a held target does no work) E(t) <= E(T_d) + tol.
// usage: bench_soak [SCENE.json...] [--steps N] [--json FILE] [--md FILE] [--trace-points N]
//                   [--known-gain SCENE.json]...
//   (no scene: every scenes/*.json). --known-gain names a scene whose energy gain is a known,
//   documented open finding (docs/STABILITY.md): its gain is reported as "open" and does not
//   fail the run, but it must still stay finite, and if it passes the run fails (take it off
//   the list). Exit 0: all pass; 1: a scene failed; 2: usage or load error.
// Reported (markdown and JSON alike): the worst excess E - bound [J] over the checked steps, its
// step and the tolerance at that step (JSON worst_excess, worst_excess_step,
// worst_excess_tolerance, worst_excess_energy_scale); JSON energy_scale / tolerance are S and tol
// at the end of the run.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/model_cache.hpp"
#include "cli/scene_actions.hpp"
#include "hybridmodal/hybridmodal.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kRelTol = 1e-6;  // energy tolerance, a fraction of the energy scale S

struct Soak {
    std::string scene, kind, note, failure;
    int steps_done = 0, bodies = 0, modes = 0, first_gain_step = -1;
    double dt = 0, bake_s = 0, wall_s = 0, step_s = 0, drive_end = 0;
    double max_abs_q = 0, max_abs_v = 0, max_abs_x = 0;
    double e0 = 0, e_max = 0, e_end = 0, e_ref = 0, work = 0, scale = 0, worst_excess = -1e300;
    double worst_scale = 0;  // S at the step of the worst excess (the criterion's tol there: kRelTol S)
    int worst_step = 0;
    bool finite = true, energy_ok = true;
    nlohmann::json trace = nlohmann::json::array();
};

double drive_end_time(const hm::SceneDesc& s, bool& constraints, bool& forces) {
    double t = 0;
    constraints = forces = false;
    for (const auto& a : s.actions) {
        if (a.type == hm::ActionDesc::Type::Force) {
            forces = true;
            t = std::max(t, a.end);
        } else {
            constraints = true;
            for (const auto& k : a.keys) t = std::max(t, k[0]);
        }
    }
    return t;
}

Soak run(const std::string& path, int steps, int trace_points) {
    Soak r;
    r.scene = std::filesystem::path(path).filename().string();
    auto sc = hm::load_scene(path);
    if (!sc) {
        r.failure = "load: " + sc.message();
        r.finite = false;
        return r;
    }
    const hm::SceneDesc& scene = *sc;
    const auto b0 = Clock::now();
    auto model = hm::cli::bake_scene_cached(scene, &r.note);
    r.bake_s = std::chrono::duration<double>(Clock::now() - b0).count();
    if (!model) {
        r.failure = "bake: " + model.message();
        r.finite = false;
        return r;
    }
    auto shared = std::make_shared<const hm::Model>(std::move(model.value()));
    const hm::Model& m = *shared;
    r.modes = m.total_modes;
    const hm::SimulationDesc& sim = scene.simulation;
    r.dt = sim.dt;
    bool constraints = false, forces = false;
    r.drive_end = drive_end_time(scene, constraints, forces);
    r.kind = constraints ? "driven (constraints)" : forces ? "driven (forces)" : "undriven";
    hm::WorldDesc wd;
    wd.gravity = sim.gravity;
    wd.threads = 1;
    hm::World world(wd);
    world.set_backend(hm::make_cpu_backend(1));
    auto fail = [&](const std::string& why) {
        r.failure = why;
        r.finite = false;
        return r;
    };
    if (auto cs = hm::cli::add_scene_colliders(world, scene); !cs) return fail(cs.message());
    auto bodies = hm::cli::create_scene_bodies(world, shared, scene, sim);
    if (!bodies) return fail(bodies.message());
    r.bodies = static_cast<int>(bodies->size());
    hm::cli::SceneActions actions;
    if (auto st = actions.attach(world, (*bodies)[0], m, scene); !st) return fail(st.message());

    // Lumped mass per input node (a node on an interface has a share in each region).
    std::vector<double> mass(m.rest_positions.size(), 0.0);
    for (const auto& R : m.regions)
        for (int i = 0; i < R.local_nodes(); ++i) mass[static_cast<size_t>(R.nodes[i])] += R.node_mass[i];
    double M1 = 0;
    for (double x : mass) M1 += x;
    // Force actions on body 0: their nodes (the same box test as SceneActions).
    std::vector<std::pair<const hm::ActionDesc*, std::vector<int>>> forced;
    for (const auto& a : scene.actions)
        if (a.type == hm::ActionDesc::Type::Force) {
            std::vector<int> nodes;
            for (size_t i = 0; i < m.rest_positions.size(); ++i)
                if (a.box.contains(m.rest_positions[i])) nodes.push_back(static_cast<int>(i));
            forced.emplace_back(&a, std::move(nodes));
        }

    const Eigen::Vector3d g = sim.gravity;
    std::vector<std::vector<Eigen::Vector3d>> x(bodies->size());
    Eigen::VectorXd q, v;
    double pe0 = 0;
    // Total energy now; false (with r.failure) when a state is not finite. The kinetic and
    // elastic terms are BodyStats' formulas, evaluated here from the state (World::stats also
    // reconstructs every node a second time and measures rigid distortion: 4x the cost of the
    // step on dragon_jaws); `check_stats` compares them with World::stats.
    auto measure = [&](int step, double& ke, double& el, double& pe, bool check_stats = false) {
        ke = el = pe = 0;
        for (size_t b = 0; b < bodies->size(); ++b) {
            const hm::BodyId id = (*bodies)[b];
            auto fr = world.frame(id);
            if (!fr || !world.get_state(id, q, v) || !world.node_positions(id, x[b])) {
                r.failure = "step " + std::to_string(step) + ": body " + std::to_string(b) + ": state not readable";
                return false;
            }
            bool ok = q.allFinite() && v.allFinite() && fr->position.allFinite() && fr->velocity.allFinite() &&
                      fr->angular_velocity.allFinite() && fr->orientation.coeffs().allFinite();
            double kb = 0.5 * v.squaredNorm(), eb = 0;
            if (fr->floating)
                kb += 0.5 * m.frame_mass * fr->velocity.squaredNorm() + 0.5 * fr->angular_velocity.dot(fr->angular_momentum);
            if (sim.nonlinear) {  // the co-rotational energy of the tets (or the cubature's): World::stats'
                auto st = world.stats(id);
                eb = st ? st->elastic_energy : std::numeric_limits<double>::quiet_NaN();
            } else {
                for (const auto& R : m.regions)
                    eb += 0.5 * (R.eigenvalues.array() * q.segment(R.offset, R.modes()).array().square()).sum();
            }
            for (size_t i = 0; i < x[b].size(); ++i) {
                ok = ok && x[b][i].allFinite();
                r.max_abs_x = std::max(r.max_abs_x, x[b][i].cwiseAbs().maxCoeff());
                pe -= mass[i] * g.dot(x[b][i]);
            }
            if (q.size()) r.max_abs_q = std::max(r.max_abs_q, q.cwiseAbs().maxCoeff());
            if (v.size()) r.max_abs_v = std::max(r.max_abs_v, v.cwiseAbs().maxCoeff());
            if (!ok || !std::isfinite(kb) || !std::isfinite(eb)) {
                r.failure = "step " + std::to_string(step) + ": body " + std::to_string(b) + ": non-finite state";
                return false;
            }
            if (check_stats) {
                auto st = world.stats(id);
                const double tol = 1e-12 * (1 + kb + eb);
                if (!st || std::abs(st->kinetic_energy - kb) > tol || std::abs(st->elastic_energy - eb) > tol) {
                    r.failure = "step " + std::to_string(step) + ": body " + std::to_string(b) +
                                ": the energy here differs from World::stats";
                    return false;
                }
            }
            ke += kb;
            el += eb;
        }
        return true;
    };
    double ke = 0, el = 0, pe = 0;
    if (!measure(0, ke, el, pe, true)) {
        r.finite = false;
        return r;
    }
    pe0 = pe;
    r.e0 = r.e_max = r.e_end = ke + el + pe;
    r.e_ref = r.e0;
    const double base_scale = static_cast<double>(bodies->size()) * M1 * g.norm() * m.bbox_diagonal;
    double seen = ke + el;
    r.scale = base_scale + seen;
    const int trace_every = std::max(1, steps / std::max(1, trace_points));
    auto trace = [&](int s, double E) {
        r.trace.push_back({{"step", s}, {"t", s * sim.dt}, {"kinetic", ke}, {"elastic", el}, {"potential", pe - pe0},
                           {"total", E}, {"work", r.work}});
    };
    trace(0, r.e0);
    std::vector<Eigen::Vector3d> before;
    const auto w0 = Clock::now();
    for (int s = 1; s <= steps; ++s) {
        const double t0 = (s - 1) * sim.dt, t1 = s * sim.dt;
        if (auto st = actions.apply(world, (*bodies)[0], s, sim.dt); !st) {
            r.failure = "step " + std::to_string(s) + ": " + st.message();
            r.finite = false;
            break;
        }
        before = x[0];
        const auto c0 = Clock::now();
        const hm::Status stepped = world.step(sim.dt);
        r.step_s += std::chrono::duration<double>(Clock::now() - c0).count();
        if (const auto& st = stepped; !st) {
            r.failure = "step " + std::to_string(s) + ": " + st.message();
            r.finite = false;
            break;
        }
        if (!measure(s, ke, el, pe, s == steps)) {
            r.finite = false;
            break;
        }
        for (const auto& [a, nodes] : forced)
            if (t0 >= a->start && t0 < a->end)
                for (int i : nodes) r.work += a->force.dot(x[0][static_cast<size_t>(i)] - before[static_cast<size_t>(i)]);
        const double E = ke + el + pe;
        r.steps_done = s;
        r.e_max = std::max(r.e_max, E);
        r.e_end = E;
        seen = std::max(seen, ke + el + std::abs(pe - pe0));
        r.scale = base_scale + seen;
        // The bound this step must meet (see the header).
        bool checked = true;
        double bound = r.e0;
        if (constraints) {
            if (t1 <= r.drive_end + 1e-12 * sim.dt) {
                checked = false;
                r.e_ref = E;  // E(T_d) once the drive ends
            } else {
                bound = r.e_ref;
            }
        } else if (forces) {
            bound = r.e0 + r.work;
        }
        if (checked) {
            const double excess = E - bound;
            if (excess > r.worst_excess) r.worst_excess = excess, r.worst_step = s, r.worst_scale = r.scale;
            if (excess > kRelTol * r.scale && r.energy_ok) {
                r.energy_ok = false;
                r.first_gain_step = s;
            }
        }
        if (s % trace_every == 0 || s == steps || (!r.energy_ok && r.first_gain_step == s)) trace(s, E);
    }
    r.wall_s = std::chrono::duration<double>(Clock::now() - w0).count();
    return r;
}

std::string fmt(double v, const char* f = "%.6g") {
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

}  // namespace

int main(int argc, char** argv) {
    int steps = 100000, trace_points = 200;
    std::string json_path, md_path;
    std::vector<std::string> scenes, known_gain;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto value = [&](const char* what) -> const char* {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "bench_soak: %s needs a value\n", what);
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--steps") {
            steps = std::atoi(value("--steps"));
            if (steps < 1) {
                std::fprintf(stderr, "bench_soak: --steps must be a positive integer\n");
                return 2;
            }
        } else if (a == "--json") {
            json_path = value("--json");
        } else if (a == "--md") {
            md_path = value("--md");
        } else if (a == "--trace-points") {
            trace_points = std::max(1, std::atoi(value("--trace-points")));
        } else if (a == "--known-gain") {
            known_gain.push_back(value("--known-gain"));
        } else if (a.rfind("--", 0) == 0) {
            std::fprintf(stderr, "bench_soak: unknown option %s\n", a.c_str());
            return 2;
        } else {
            scenes.push_back(a);
        }
    }
    if (scenes.empty()) {
        for (const auto& e : std::filesystem::directory_iterator(HM_SCENE_DIR))
            if (e.path().extension() == ".json") scenes.push_back(e.path().string());
        std::sort(scenes.begin(), scenes.end());
    }
    std::string md =
        "| scene | kind | bodies | modes | steps | dt [s] | bake [s] | wall [s] | step us | max abs q | max abs x [m] | "
        "E start [J] | E max [J] | E end [J] | work in [J] | bound [J] | worst excess [J] (step) | tol at that step [J] | verdict |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    nlohmann::json out = nlohmann::json::array();
    bool all_ok = true, load_error = false;
    for (const auto& path : scenes) {
        const Soak r = run(path, steps, trace_points);
        const bool ok = r.finite && r.energy_ok && r.steps_done == steps;
        const bool known = std::find(known_gain.begin(), known_gain.end(), r.scene) != known_gain.end();
        if (r.failure.rfind("load: ", 0) == 0) load_error = true;
        std::string verdict = ok ? "pass" : !r.finite ? "FAIL: " + r.failure : "FAIL: energy gain from step " + std::to_string(r.first_gain_step);
        if (known && ok) {
            verdict = "FAIL: passes, but is listed with --known-gain (take it off the list)";
            all_ok = false;
        } else if (known && r.finite && r.steps_done == steps) {
            verdict = "open (known, docs/STABILITY.md): energy gain from step " + std::to_string(r.first_gain_step);
        } else {
            all_ok = all_ok && ok;
        }
        // The worst E - bound in joules, its step, and the tolerance the criterion applied there
        // (1e-6 S with S so far at that step), as the JSON's worst_excess, worst_excess_step and
        // worst_excess_tolerance; n/a when no step was checked (the drive had not ended).
        const bool checked = r.worst_excess > -1e299;
        const std::string worst =
            checked ? fmt(r.worst_excess, "%+.3g") + " (" + std::to_string(r.worst_step) + ")" : std::string("n/a");
        const std::string worst_tol = checked ? fmt(kRelTol * r.worst_scale, "%.3g") : std::string("n/a");
        const std::string bound = r.kind == "undriven" ? "E start" : r.kind == "driven (forces)" ? "E start + work" : "E(T_d = " + fmt(r.drive_end) + " s)";
        md += "| " + r.scene + " | " + r.kind + " | " + std::to_string(r.bodies) + " | " + std::to_string(r.modes) + " | " +
              std::to_string(r.steps_done) + " | " + fmt(r.dt) + " | " + fmt(r.bake_s, "%.2f") + " | " + fmt(r.wall_s, "%.1f") + " | " +
              fmt(r.steps_done ? 1e6 * r.step_s / r.steps_done : 0, "%.0f") + " | " + fmt(r.max_abs_q, "%.3g") + " | " +
              fmt(r.max_abs_x, "%.3g") + " | " + fmt(r.e0) + " | " + fmt(r.e_max) + " | " + fmt(r.e_end) + " | " + fmt(r.work, "%.4g") +
              " | " + bound + " | " + worst + " | " + worst_tol + " | " + verdict + " |\n";
        std::printf("%s: %s (%d steps, %.1f s; %s)\n", r.scene.c_str(), verdict.c_str(), r.steps_done, r.wall_s, r.note.c_str());
        std::fflush(stdout);
        out.push_back({{"scene", r.scene}, {"kind", r.kind}, {"bodies", r.bodies}, {"modes", r.modes}, {"steps", r.steps_done},
                       {"dt", r.dt}, {"bake_s", r.bake_s}, {"bake", r.note}, {"wall_s", r.wall_s}, {"step_s", r.step_s}, {"drive_end_s", r.drive_end},
                       {"max_abs_q", r.max_abs_q}, {"max_abs_v", r.max_abs_v}, {"max_abs_x", r.max_abs_x},
                       {"energy_start", r.e0}, {"energy_max", r.e_max}, {"energy_end", r.e_end}, {"energy_at_drive_end", r.e_ref},
                       {"work_in", r.work}, {"energy_scale", r.scale}, {"tolerance", kRelTol * r.scale},
                       {"worst_excess", r.worst_excess}, {"worst_excess_step", r.worst_step},
                       {"worst_excess_energy_scale", r.worst_scale}, {"worst_excess_tolerance", kRelTol * r.worst_scale},
                       {"first_gain_step", r.first_gain_step}, {"finite", r.finite}, {"energy_ok", r.energy_ok},
                       {"failure", r.failure}, {"verdict", verdict}, {"trace", r.trace}});
    }
    std::printf("\n%s", md.c_str());
    if (!json_path.empty()) std::ofstream(json_path) << out.dump(1) << "\n";
    if (!md_path.empty()) std::ofstream(md_path) << md;
    if (load_error) return 2;
    return all_ok ? 0 : 1;
}
