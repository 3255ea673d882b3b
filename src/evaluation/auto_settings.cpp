// Automatic choice of reduced settings (see hybridmodal/auto_settings.hpp).
#include "hybridmodal/auto_settings.hpp"

#include "evaluation/auto_settings_json.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

namespace hm::eval {

std::vector<ModeResolution> mode_resolution(const Model& m, double dt) {
    std::vector<ModeResolution> out;
    for (const auto& R : m.regions) {
        if (R.kind != RegionKind::Deformable) continue;
        ModeResolution r;
        r.region = R.name;
        r.modes = R.modes();
        r.cutoff_hz = 2.0 / (2 * M_PI * dt);
        for (int i = 0; i < R.modes(); ++i) {
            const double wdt = std::sqrt(std::max(0.0, R.eigenvalues[i])) * dt;
            if (wdt <= 2.0) ++r.resolved;
            r.omega_dt_last = wdt;
        }
        out.push_back(r);
    }
    return out;
}

namespace {

int wasted(const Model& m, double dt) {
    int n = 0;
    for (const auto& r : mode_resolution(m, dt)) n += r.modes - r.resolved;
    return n;
}

const char* path_name(EmbeddingPath p) { return p == EmbeddingPath::Direct ? "direct" : "through_nodes"; }

}  // namespace

Result<AutoChoice> choose_settings(const SceneCase& c, const AutoBudget& budget, const AutoOptions& o) {
    const bool by_error = budget.error > 0;
    if (by_error == (budget.frame_ms > 0))
        return Result<AutoChoice>::failure("auto settings: give exactly one of an error budget or a frame budget");
    auto log = [&](const std::string& s) {
        if (o.log) o.log(s);
    };
    Evaluator ev(c, o.frames, o.timing_reps);
    ev.set_log(o.log);
    if (auto st = ev.init(); !st) return st;
    const Model& base = ev.base();
    const double dt = c.scene.simulation.dt;

    AutoChoice ch;
    ch.mode = by_error ? "error" : "frame";
    ch.budget = by_error ? budget.error : budget.frame_ms;
    int max_free = 0, min_modes = 1;
    for (int r = 0; r < static_cast<int>(base.regions.size()); ++r)
        if (base.regions[r].kind == RegionKind::Deformable) {
            max_free = std::max(max_free, region_free_dofs(base, r));
            min_modes = std::max(min_modes, base.regions[r].rigid_modes + 1);
        }
    if (max_free == 0) return Result<AutoChoice>::failure("auto settings: the scene has no deformable region");
    std::set<int> ks;
    for (int k : o.sweep) ks.insert(std::clamp(k, min_modes, max_free));

    std::map<int, Measured> by_k;     // ThroughNodes, scene cap, the scene's tier
    std::map<int, Measured> nl_by_k;  // the same in the nonlinear tier
    const std::string scene_tier =
        c.scene.simulation.nonlinear ? "nonlinear" : c.scene.simulation.warping ? "warped" : "linear";
    auto tier_of = [&](const Measured& m) { return m.knobs.nonlinear && *m.knobs.nonlinear ? std::string("nonlinear") : scene_tier; };
    bool any_rigid = false;
    for (const auto& R : base.regions) any_rigid = any_rigid || R.kind == RegionKind::Rigid;
    const bool try_nonlinear = o.consider_nonlinear && !c.scene.simulation.nonlinear;
    // How to ask for the nonlinear tier (a model with a rigid region runs it with the
    // rotation-aware kinematics, Knobs::nonlinear).
    const std::string nl_how = any_rigid ? "\"deformation\": \"nonlinear\", \"warping\": true; BodyDesc::nonlinear and warping"
                                         : "\"deformation\": \"nonlinear\", BodyDesc::nonlinear";
    auto point = [&](const std::string& what, const Measured& m, int k) {
        AutoPoint p;
        p.what = what;
        p.deformation = tier_of(m);
        p.modes = k;
        p.cap = m.knobs.constrained_cap;
        p.path = m.knobs.path;
        p.rms = m.cmp.rms_mean;
        p.max_node = m.cmp.max_node;
        p.boundary = m.run.max_boundary_deviation;
        p.ms = m.ms_per_frame;
        p.free_dofs = m.free_dofs;
        p.ok = m.ok;
        ch.points.push_back(p);
        std::ostringstream s;
        s << what << " (" << p.deformation << "): modes " << k << " cap " << p.cap << " path " << path_name(p.path) << ": RMS " << p.rms << ", "
          << p.ms << " ms/frame" << (m.ok ? "" : " (failed: " + m.error + ")");
        log(s.str());
    };
    auto measure_k = [&](int k, const std::string& what) -> const Measured& {
        auto it = by_k.find(k);
        if (it != by_k.end()) return it->second;
        Knobs kn;
        kn.modes = k;
        Measured m = ev.measure(kn, false);
        point(what, m, k);
        return by_k.emplace(k, std::move(m)).first->second;
    };
    auto measure_nl = [&](int k, const std::string& what) -> const Measured& {
        auto it = nl_by_k.find(k);
        if (it != nl_by_k.end()) return it->second;
        Knobs kn;
        kn.modes = k;
        kn.nonlinear = true;
        Measured m = ev.measure(kn, false);
        point(what, m, k);
        return nl_by_k.emplace(k, std::move(m)).first->second;
    };
    bool chose_nonlinear = false;
    auto meets = [&](const Measured& m) {
        if (!m.ok) return false;
        return by_error ? m.cmp.rms_mean <= budget.error : m.ms_per_frame <= budget.frame_ms;
    };
    // Error budget: the fewest modes that meet it, bisected between sorted[first - 1] and
    // sorted[first] (the first swept count that meets it) with `measure` (one tier's).
    auto fewest_meeting = [&](const std::vector<int>& sorted, int first, auto&& measure) {
        int hi = sorted[first], lo = first > 0 ? sorted[first - 1] : min_modes - 1;
        for (int it = 0; it < o.max_bisection && hi - lo > 1; ++it) {
            const int mid = (lo + hi) / 2;
            if (meets(measure(mid, "bisect"))) hi = mid;
            else lo = mid;
        }
        return hi;
    };
    for (int k : ks) measure_k(k, "sweep");
    const std::vector<int> sorted(ks.begin(), ks.end());
    ch.resolution = mode_resolution(*by_k.at(sorted.back()).model, dt);

    int chosen = sorted.front();
    if (by_error) {
        int first = -1;
        for (size_t i = 0; i < sorted.size(); ++i)
            if (meets(by_k.at(sorted[i]))) {
                first = static_cast<int>(i);
                break;
            }
        if (first < 0) {
            double best = 1e300;
            for (int k : sorted)
                if (by_k.at(k).ok && by_k.at(k).cmp.rms_mean < best) best = by_k.at(k).cmp.rms_mean, chosen = k;
            // The tier as a knob: the nonlinear tier's error falls with the basis where warping's floors.
            int nl_first = -1;
            if (try_nonlinear)
                for (size_t i = 0; i < sorted.size() && nl_first < 0; ++i)
                    if (meets(measure_nl(sorted[i], "sweep"))) nl_first = static_cast<int>(i);
            std::ostringstream s;
            s << "error budget " << budget.error << " not reachable in the " << scene_tier << " tier by modes alone: the best "
              << "measured is " << best << " at " << chosen << " modes (the warping approximation, the integrator or the "
              << "reference's model set a floor)";
            if (nl_first >= 0) {
                chosen = fewest_meeting(sorted, nl_first, measure_nl);
                chose_nonlinear = true;
                s << "; the nonlinear tier meets it at " << chosen << " modes (plus their modal derivatives): RMS "
                  << nl_by_k.at(chosen).cmp.rms_mean << " at " << nl_by_k.at(chosen).ms_per_frame
                  << " ms/frame (create the bodies in that tier: " << nl_how << ")";
            } else if (try_nonlinear) {
                s << "; the nonlinear tier does not either";
            }
            ch.notes.push_back(s.str());
        } else {
            chosen = fewest_meeting(sorted, first, measure_k);
        }
    } else {
        // Usable: ran, leaves the body free DOFs, and did not blow up; fits: usable and within the budget.
        auto usable = [&](const Measured& m) {
            return m.ok && m.free_dofs > 0 && std::isfinite(m.cmp.rms_mean) && m.cmp.rms_mean < 1.0;
        };
        auto fits = [&](const Measured& m) { return usable(m) && meets(m); };
        int last = -1;
        for (size_t i = 0; i < sorted.size(); ++i)
            if (fits(by_k.at(sorted[i]))) last = static_cast<int>(i);
        if (last < 0) {
            double fastest = 1e300;
            for (int k : sorted)
                if (usable(by_k.at(k)) && by_k.at(k).ms_per_frame < fastest) fastest = by_k.at(k).ms_per_frame, chosen = k;
            ch.notes.push_back("frame budget " + std::to_string(budget.frame_ms) + " ms not met by any usable setting; " +
                               std::to_string(chosen) + " modes is the fastest usable one");
        } else {
            int lo = sorted[last];
            if (last + 1 < static_cast<int>(sorted.size())) {
                int hi = sorted[last + 1];
                for (int it = 0; it < o.max_bisection && hi - lo > 1; ++it) {
                    const int mid = (lo + hi) / 2;
                    if (fits(measure_k(mid, "bisect"))) lo = mid;
                    else hi = mid;
                }
            }
            // The lowest error among the settings that fit (error is not monotone in k).
            chosen = lo;
            double best = by_k.at(lo).cmp.rms_mean;
            for (const auto& [k, m] : by_k)
                if (fits(m) && m.cmp.rms_mean < best) best = m.cmp.rms_mean, chosen = k;
        }
        // The nonlinear tier where it fits the frame with a lower error.
        if (try_nonlinear) {
            const double have = fits(by_k.at(chosen)) ? by_k.at(chosen).cmp.rms_mean : 1e300;
            int nl_best = -1;
            double nl_err = have;
            for (int k : sorted) {
                const Measured& m = measure_nl(k, "sweep");
                if (fits(m) && m.cmp.rms_mean < nl_err) nl_err = m.cmp.rms_mean, nl_best = k;
            }
            if (nl_best >= 0) {
                std::ostringstream s;
                s << "the nonlinear tier fits the frame budget with a lower error: RMS " << nl_err << " at " << nl_best
                  << " modes (plus their modal derivatives) against " << have << " in the " << scene_tier
                  << " tier (create the bodies in that tier: " << nl_how << ")";
                ch.notes.push_back(s.str());
                chosen = nl_best;
                chose_nonlinear = true;
            }
        }
    }
    Measured cur = chose_nonlinear ? nl_by_k.at(chosen) : by_k.at(chosen);
    ch.budget_met = meets(cur);

    // Render path: the faster unless it breaks the budget.
    if (o.tune_path) {
        Knobs kn = cur.knobs;
        kn.path = EmbeddingPath::Direct;
        Measured d = ev.measure(kn, true);
        point("path", d, chosen);
        Knobs kt = cur.knobs;
        kt.path = EmbeddingPath::ThroughNodes;
        Measured t = ev.measure(kt, true);  // with render error, for the comparison
        bool direct_ok = d.ok && d.ms_per_frame < t.ms_per_frame;
        if (by_error && d.cmp.render_rms_mean > budget.error) direct_ok = false;
        if (!by_error && d.ms_per_frame > budget.frame_ms) direct_ok = false;
        if (direct_ok) cur = d;
        std::ostringstream s;
        s << "render path: direct " << d.ms_per_frame << " ms (render RMS " << d.cmp.render_rms_mean << "), through_nodes "
          << t.ms_per_frame << " ms (render RMS " << t.cmp.render_rms_mean << "): " << (direct_ok ? "direct" : "through_nodes");
        ch.notes.push_back(s.str());
    }
    // Constrained-node cap.
    if (o.tune_cap && !base.interfaces.empty()) {
        const int kmin_free = std::max(6, chosen / 4);
        auto score = [](const Measured& m) { return std::max(m.cmp.rms_mean, m.run.max_boundary_deviation); };
        Measured best = cur;
        for (int cap : {1, 2, 4, 8, -1}) {
            Knobs kn = cur.knobs;
            kn.constrained_cap = cap;
            Measured m = ev.measure(kn, false);
            point("cap", m, chosen);
            if (!m.ok || m.free_dofs < kmin_free || !std::isfinite(m.cmp.rms_mean)) continue;
            if (ch.budget_met && !meets(m)) continue;
            if (score(m) < score(best)) best = m;
        }
        if (best.knobs.constrained_cap != cur.knobs.constrained_cap) {
            std::ostringstream s;
            s << "constrained-node cap " << best.knobs.constrained_cap << ": max(RMS, boundary deviation) " << score(best)
              << " against " << score(cur) << " with the scene's setting";
            ch.notes.push_back(s.str());
        }
        cur = best;
    }
    ch.modes = chosen;
    ch.deformation = tier_of(cur);
    ch.rotation_aware = ch.deformation == "nonlinear" && any_rigid;
    ch.constrained_cap = cur.knobs.constrained_cap;
    ch.path = cur.knobs.path;
    ch.rms = cur.cmp.rms_mean;
    ch.max_node = cur.cmp.max_node;
    ch.boundary = cur.run.max_boundary_deviation;
    ch.ms = cur.ms_per_frame;
    ch.free_dofs = cur.free_dofs;
    ch.knobs = cur.knobs;
    ch.model = cur.model;
    ch.budget_met = meets(cur);
    ch.wasted_modes = wasted(*cur.model, dt);
    if (ch.wasted_modes > 0) {
        std::ostringstream s;
        s << ch.wasted_modes << " of the chosen modes have omega dt > 2 at dt " << dt
          << " s: the time step cannot show them (kept for their static contribution, which the budget needed)";
        ch.notes.push_back(s.str());
    }
    if (ev.has_orient())
        if (auto ref = ev.reference(cur.knobs.dt_scale); ref && (*ref)->orients_skipped > 0)
            ch.notes.push_back(std::to_string((*ref)->orients_skipped) +
                               " of the scene's orient actions (on deformable regions, anchored rigid parts or a free body) "
                               "are skipped in the error measurement: the reference cannot apply them");
    return ch;
}

nlohmann::json to_json(const AutoChoice& c) {
    nlohmann::json j;
    j["budget"] = {{"kind", c.mode}, {"value", c.budget}, {"met", c.budget_met}};
    j["choice"] = {{"modes", c.modes},
                   {"deformation", c.deformation},
                   {"warping", c.deformation == "nonlinear" ? c.rotation_aware : c.deformation == "warped"},
                   {"max_constrained_nodes", c.constrained_cap == -2   ? nlohmann::json("scene")
                                             : c.constrained_cap == -1 ? nlohmann::json(default_constrained_cap(c.modes))
                                                                       : nlohmann::json(c.constrained_cap)},
                   {"max_constrained_nodes_source", c.constrained_cap == -2   ? "the scene's setting"
                                                    : c.constrained_cap == -1 ? "bake default round(0.55 k / 6)"
                                                                              : "chosen"},
                   {"render_path", path_name(c.path)},
                   {"reconstruct", c.path == EmbeddingPath::Direct ? "render vertices only (EmbeddingPath::Direct)"
                                                                   : "tet nodes, then the embedding (EmbeddingPath::ThroughNodes)"},
                   {"free_dofs", c.free_dofs},
                   {"wasted_modes", c.wasted_modes}};
    j["measured"] = {{"rms_mean", c.rms}, {"max_node_error", c.max_node}, {"boundary_deviation", c.boundary}, {"ms_per_frame", c.ms}};
    j["resolution"] = nlohmann::json::array();
    for (const auto& r : c.resolution)
        j["resolution"].push_back({{"region", r.region},
                                   {"modes_probed", r.modes},
                                   {"resolved_modes", r.resolved},
                                   {"omega_dt_of_last", r.omega_dt_last},
                                   {"cutoff_hz", r.cutoff_hz},
                                   {"criterion", "omega * dt <= 2"}});
    j["points"] = nlohmann::json::array();
    for (const auto& p : c.points)
        j["points"].push_back({{"what", p.what}, {"deformation", p.deformation}, {"modes", p.modes}, {"cap", p.cap}, {"path", path_name(p.path)},
                               {"rms_mean", p.rms}, {"max_node_error", p.max_node}, {"boundary_deviation", p.boundary},
                               {"ms_per_frame", p.ms}, {"free_dofs", p.free_dofs}, {"ok", p.ok}});
    j["notes"] = c.notes;
    return j;
}

std::string to_json_text(const AutoChoice& c, int indent) { return to_json(c).dump(indent); }

}  // namespace hm::eval
