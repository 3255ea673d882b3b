// `hybridmodal tradeoff SCENE.json [--frames N] [--json OUT] [--png-dir DIR]`:
// sweeps one knob at a time from the scene's settings (modes, dt, constrained
// interface nodes, integrator, mass, render path, warping, the nonlinear tier), runs the scene's
// actions for each, and compares with the full-space co-rotational reference
// at the same dt (scene_runner.hpp says how the reference sees drags/orients).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "cli/commands.hpp"
#include "cli/plot_png.hpp"
#include "hybridmodal/evaluation.hpp"
#include "cli/trade_commands.hpp"

namespace hm::cli {
using namespace hm::eval;  // the evaluation harness (library hybridmodal::reference)
namespace {

struct TradeArgs {
    std::string scene, json, png_dir, replot;
    int frames = 120;
    int reps = 3;
    std::vector<int> modes{5, 10, 20, 40, 80};
    bool quiet = false;
    std::string only;  ///< run the baseline and this knob's rows only (no dt/4 reference)
};

struct Row {
    std::string knob, value;
    Measured m;
};

std::string fmt(double v, int prec = 3) {
    std::ostringstream s;
    s << std::setprecision(prec) << v;
    return s.str();
}

nlohmann::json row_json(const Row& r) {
    const Measured& m = r.m;
    nlohmann::json j;
    j["knob"] = r.knob;
    j["value"] = r.value;
    j["ok"] = m.ok;
    if (!m.error.empty()) j["error"] = m.error;
    j["modes"] = m.modes;
    j["deformable_modes"] = m.deformable_modes;
    j["free_dofs"] = m.free_dofs;
    j["dt"] = m.run.dt;
    j["steps"] = m.run.steps;
    j["ms_per_step"] = m.ms_per_step;
    j["ms_per_frame"] = m.ms_per_frame;
    j["step_ms"] = m.step_ms;
    j["reconstruct_ms"] = m.recon_ms;
    j["rms_mean"] = m.cmp.rms_mean;
    j["rms_max"] = m.cmp.rms_max;
    j["max_node_error"] = m.cmp.max_node;
    j["tip_error"] = m.cmp.tip_max;
    j["render_rms_mean"] = m.cmp.render_rms_mean;
    j["boundary_deviation"] = m.run.max_boundary_deviation;
    j["volume_change"] = m.run.max_abs_volume_change;
    j["reference_volume_change"] = m.cmp.ref_max_abs_volume_change;
    j["rms_vs_finest_reference"] = m.rms_vs_fine;
    j["constraint_residual"] = m.run.max_constraint_residual;
    return j;
}

const uint32_t kColors[] = {0x1f77b4, 0xd62728, 0x2ca02c, 0x9467bd, 0xff7f0e, 0x8c564b, 0xe377c2, 0x17becf, 0xbcbd22, 0x393b79};

// A number of a row; NaN where the JSON holds null (inf and NaN are written as null).
double num(const nlohmann::json& r, const std::string& key) {
    const auto it = r.find(key);
    return it != r.end() && it->is_number() ? it->get<double>() : NAN;
}

// Error ceiling of the plots: settings that blew up (error > 1 diagonal) are listed in a note instead.
constexpr double kPlotCeiling = 1.0;

std::string short_label(const std::string& knob, const std::string& value) {
    if (knob == "baseline") return "SCENE";
    const std::string v = value.substr(0, value.find(' '));
    if (knob == "modes_default_cap") return "K" + v + " DEF CAP";
    if (knob == "constrained_nodes") return "CAP " + v;
    return knob.substr(0, 4) + " " + v;
}

// Pareto plot of `key` (rms_mean or rms_vs_finest_reference) against ms per frame.
plot::Plot pareto_plot(const nlohmann::json& j, const std::string& key, const std::string& title, const std::string& ylabel,
                       const std::string& note) {
    plot::Plot p;
    p.title = title;
    p.xlabel = "ms per frame (step + reconstruction)";
    p.ylabel = ylabel;
    p.logx = p.logy = true;
    p.notes.push_back(note);
    std::vector<std::string> knobs;
    for (const auto& r : j["rows"])
        if (std::find(knobs.begin(), knobs.end(), r["knob"].get<std::string>()) == knobs.end()) knobs.push_back(r["knob"]);
    std::vector<double> ax, ay;
    std::vector<std::string> al, off;
    for (size_t ki = 0; ki < knobs.size(); ++ki) {
        plot::Series s;
        s.label = knobs[ki];
        s.rgb = kColors[ki % 10];
        s.marker = static_cast<int>(ki % 3);
        for (const auto& r : j["rows"]) {
            if (r["knob"] != knobs[ki]) continue;
            const double e = num(r, key), ms = num(r, "ms_per_frame");
            if (!r["ok"].get<bool>() || !(e > 0)) continue;
            if (e > kPlotCeiling || !std::isfinite(e)) {
                off.push_back(short_label(r["knob"], r["value"]));
                continue;
            }
            s.x.push_back(ms);
            s.y.push_back(e);
            ax.push_back(ms);
            ay.push_back(e);
            al.push_back(short_label(r["knob"], r["value"]));
        }
        p.series.push_back(std::move(s));
    }
    plot::Series pf;
    pf.label = "pareto front";
    pf.rgb = 0x000000;
    pf.line = true;
    pf.marker = 3;
    pf.size = 6;
    for (size_t i : plot::pareto_front(ax, ay)) {
        pf.x.push_back(ax[i]);
        pf.y.push_back(ay[i]);
        pf.point_labels.push_back(al[i]);
    }
    p.series.push_back(std::move(pf));
    if (!off.empty()) {
        std::string o = "off scale (error > 1 diagonal):";
        for (const auto& x : off) o += " " + x + ";";
        p.notes.push_back(o);
    }
    return p;
}

Status write_plots(const nlohmann::json& j, const std::string& dir) {
    std::filesystem::create_directories(dir);
    const std::string name =
        j.contains("name") ? j["name"].get<std::string>() : std::filesystem::path(j.value("scene", "scene")).stem().string();
    const std::string stem = (std::filesystem::path(dir) / ("tradeoff_" + name)).string();
    const std::string size = std::to_string(j["nodes"].get<int>()) + " nodes, " + std::to_string(j["tets"].get<int>()) +
                             " tets, " + std::to_string(j["frames"].get<int>()) + " frames";
    auto p = pareto_plot(j, "rms_mean", "tradeoff: " + name, "RMS node error / bbox diagonal",
                         size + ", vs co-rotational FEM at the same dt");
    if (auto st = plot::write_png(p, stem + "_pareto.png"); !st) return st;
    auto p2 = pareto_plot(j, "rms_vs_finest_reference", "tradeoff vs the dt/4 reference: " + name,
                          "RMS node error vs dt/4 reference", size + ", vs co-rotational FEM at dt/4 (sampled at each run's steps)");
    if (auto st = plot::write_png(p2, stem + "_pareto_fine.png"); !st) return st;

    plot::Plot q;
    q.title = "error vs modes: " + name;
    q.xlabel = "modes kept (deformable)";
    q.ylabel = "error / bbox diagonal";
    q.logx = q.logy = true;
    q.notes.push_back("labels: ms per frame");
    plot::Series rm, mx, tip, rd;
    rm.label = "RMS mean";
    rm.line = true;
    rm.rgb = kColors[0];
    mx.label = "worst node";
    mx.line = true;
    mx.rgb = kColors[1];
    mx.marker = 1;
    tip.label = "tip";
    tip.line = true;
    tip.rgb = kColors[2];
    tip.marker = 2;
    rd.label = "RMS mean, default cap";
    rd.line = true;
    rd.rgb = kColors[3];
    rd.marker = 3;
    int locked = 0;
    std::string off;
    for (const auto& r : j["rows"]) {
        const std::string knob = r["knob"];
        if ((knob != "modes" && knob != "modes_default_cap") || !r["ok"].get<bool>()) continue;
        if (r["free_dofs"].get<int>() == 0) ++locked;
        const double k = num(r, "deformable_modes"), e = num(r, "rms_mean");
        if (!(e <= kPlotCeiling)) {
            off += " " + short_label(knob, r["value"]) + ";";
            continue;
        }
        if (knob == "modes_default_cap") {
            rd.x.push_back(k), rd.y.push_back(e);
            continue;
        }
        rm.x.push_back(k), rm.y.push_back(e);
        mx.x.push_back(k), mx.y.push_back(num(r, "max_node_error"));
        tip.x.push_back(k), tip.y.push_back(num(r, "tip_error"));
        rm.point_labels.push_back(fmt(num(r, "ms_per_frame"), 2) + " MS");
    }
    q.series = {rm, mx, tip};
    if (!rd.x.empty()) {
        q.series.push_back(rd);
        q.notes.push_back("scene's cap " + std::to_string(j.value("scene_max_constrained_nodes", -1)) +
                          " unless 'default cap' (round(0.55 k / 6) per interface piece)");
    }
    if (locked) q.notes.push_back(std::to_string(locked) + " point(s) with 0 free DOFs: the boundary rows take every mode");
    if (!off.empty()) q.notes.push_back("off scale (RMS > 1 diagonal):" + off);
    for (const auto& r : j["rows"])
        if (r["knob"] == "warping" && r["value"] == "off" && r["ok"].get<bool>())
            q.hlines.push_back({num(r, "rms_mean"), "RMS, warping off (scene modes)", 0x888888});
    return plot::write_png(q, stem + "_modes.png");
}

int replot(const std::string& json_path, const std::string& dir) {
    std::ifstream f(json_path);
    if (!f) {
        std::cerr << "hybridmodal tradeoff: cannot read " << json_path << "\n";
        return 1;
    }
    try {
        const auto j = nlohmann::json::parse(f);
        if (auto st = write_plots(j, dir); !st) {
            std::cerr << "hybridmodal tradeoff: " << st.message() << "\n";
            return 1;
        }
    } catch (const std::exception& e) {
        std::cerr << "hybridmodal tradeoff: " << json_path << ": " << e.what() << "\n";
        return 1;
    }
    return 0;
}

int run_tradeoff(const TradeArgs& a) {
    if (!a.replot.empty()) return replot(a.replot, a.png_dir.empty() ? "." : a.png_dir);
    auto log = [&](const std::string& s) {
        if (!a.quiet) std::cerr << "[tradeoff] " << s << "\n";
    };
    auto cs = SceneCase::load(a.scene);
    if (!cs) {
        std::cerr << "hybridmodal tradeoff: " << cs.message() << "\n";
        return 1;
    }
    if (a.frames <= 0) {
        std::cerr << "hybridmodal tradeoff: --frames must be positive\n";
        return 1;
    }
    const SceneCase& C = *cs;
    Evaluator ev(C, a.frames, a.reps);
    ev.set_log(log);
    if (auto st = ev.init(); !st) {
        std::cerr << "hybridmodal tradeoff: " << st.message() << "\n";
        return 1;
    }
    const Model& base = ev.base();
    const SceneDesc& S = C.scene;
    ev.set_fine_scale(a.only.empty() ? 0.25 : 0.0);

    std::vector<Row> rows;
    auto add = [&](const std::string& knob, const std::string& value, const Knobs& k) {
        if (!a.only.empty() && knob != "baseline" && knob != a.only && !(a.only == "modes" && knob == "modes_default_cap")) return;
        log(knob + " = " + value + " ...");
        Row r{knob, value, ev.measure(k)};
        if (!r.m.error.empty()) log("  " + r.m.error);
        rows.push_back(std::move(r));
    };
    add("baseline", "scene", Knobs{});
    // modes, clipped to the DOFs of the largest deformable region
    int max_free = 0;
    for (int r = 0; r < static_cast<int>(base.regions.size()); ++r)
        if (base.regions[r].kind == RegionKind::Deformable) max_free = std::max(max_free, region_free_dofs(base, r));
    std::set<int> seen;
    for (int k : a.modes) {
        const int kk = std::min(k, max_free);
        if (kk <= 0 || !seen.insert(kk).second) continue;
        Knobs kn;
        kn.modes = kk;
        add("modes", std::to_string(kk), kn);
    }
    // With interfaces and a fixed cap in the scene, the same sweep with the bake's default cap (follows k).
    if (!base.interfaces.empty() && S.max_constrained_nodes >= 0) {
        seen.clear();
        for (int k : a.modes) {
            const int kk = std::min(k, max_free);
            if (kk <= 0 || !seen.insert(kk).second) continue;
            Knobs kn;
            kn.modes = kk;
            kn.constrained_cap = -1;
            add("modes_default_cap", std::to_string(kk) + " (cap " + std::to_string(default_constrained_cap(kk)) + ")", kn);
        }
    }
    for (double s : {0.25, 0.5, 1.0, 2.0}) {
        Knobs kn;
        kn.dt_scale = s;
        add("dt", "x" + fmt(s) + " (" + fmt(S.simulation.dt * s) + " s)", kn);
    }
    if (!base.interfaces.empty())
        for (int cap : {1, 2, 4, 8}) {
            Knobs kn;
            kn.constrained_cap = cap;
            add("constrained_nodes", std::to_string(cap), kn);
        }
    for (Integrator in : {Integrator::BackwardEuler, Integrator::Newmark}) {
        Knobs kn;
        kn.integrator = in;
        add("integrator", integrator_name(in), kn);
    }
    for (bool l : {false, true}) {
        Knobs kn;
        kn.lumped = l;
        add("mass", l ? "lumped" : "consistent", kn);
    }
    for (EmbeddingPath p : {EmbeddingPath::ThroughNodes, EmbeddingPath::Direct}) {
        Knobs kn;
        kn.path = p;
        add("render_path", p == EmbeddingPath::Direct ? "direct" : "through_nodes", kn);
    }
    for (bool w : {true, false}) {
        Knobs kn;
        kn.warping = w;
        add("warping", w ? "on" : "off", kn);
    }
    bool rigid = false;
    for (const auto& R : base.regions) rigid = rigid || R.kind == RegionKind::Rigid;
    // The third tier (the warping rows are the other two): exact co-rotational forces with modal
    // derivatives, with the rotation-aware kinematics where the model has a rigid region.
    if (!S.simulation.nonlinear) {
        Knobs kn;
        kn.nonlinear = true;
        add("deformation", rigid ? "nonlinear (rotation-aware)" : "nonlinear", kn);
    }
    if (rigid)
        for (RigidKinematics rk : {RigidKinematics::Exact, RigidKinematics::Warped}) {
            Knobs kn;
            kn.rigid_kinematics = rk;
            add("rigid_kinematics", rk == RigidKinematics::Exact ? "exact" : "warped", kn);
        }

    // ---- table ----
    auto ref1 = ev.reference(1.0);
    std::vector<std::string> notes;
    {
        int drags = 0, orients = 0;
        for (const auto& act : S.actions) drags += act.type == ActionDesc::Type::Drag, orients += act.type == ActionDesc::Type::Orient;
        if (drags) {
            std::ostringstream d;
            d << drags << " drag action(s): in the reference the dragged node is held on its target by a point force "
                 "solved each step from the reference's compliance (2 reference solves per step, the compliance "
                 "re-measured when it went stale)";
            if (ref1)
                d << "; at the scene's dt: " << (*ref1)->compliance_updates << " compliance measurements, max miss "
                  << fmt((*ref1)->max_drag_miss) << " of the diagonal";
            notes.push_back(d.str());
        }
        if (orients && ref1 && (*ref1)->orients_driven > 0)
            notes.push_back(std::to_string((*ref1)->orients_driven) +
                            " orient action(s) on rigid regions: in the reference the region's nodes are placed rigidly at the "
                            "target rotation about their own centre of mass after each step (free translation; about the "
                            "dragged node when a drag holds one of them), as the reduced model's exact rigid kinematics does");
        if (orients && (!ref1 || (*ref1)->orients_skipped > 0))
            notes.push_back(std::to_string(ref1 ? (*ref1)->orients_skipped : orients) +
                            " orient action(s) (on deformable regions, anchored rigid parts or a free body): NOT applied in "
                            "the reference; errors compare a reduced run with those orient actions skipped too (the driven ones kept; timing, "
                            "boundary deviation and volume come from the full scene)");
        notes.push_back("errors are fractions of the rest bbox diagonal (" + fmt(base.bbox_diagonal, 4) +
                        " m); RMS over nodes per step, mean/max over the run; reference = CorotationalFem at the same dt, "
                        "consistent with the scene's mass setting and backward Euler");
        notes.push_back("ms/frame = median (World::step + render-mesh reconstruction with normals, CPU backend, 1 thread) "
                        "per scene time step (dt " + fmt(S.simulation.dt) + " s), best of " + std::to_string(a.reps) +
                        " runs; ms/step is per solver step");
    }
    std::cout << "# tradeoff " << a.scene << ": " << base.rest_positions.size() << " nodes, " << base.tets.size()
              << " tets, " << a.frames << " frames of " << S.simulation.dt << " s";
    if (ref1) std::cout << "; reference " << fmt((*ref1)->median_step_ms) << " ms/step";
    std::cout << "\n";
    for (const auto& n : notes) std::cout << "# " << n << "\n";
    std::cout << "\n| knob | value | modes | free DOFs | ms/frame | ms/step (solve + recon) | RMS mean | RMS max | worst node | tip | "
                 "boundary dev | max dV/V | render RMS | RMS vs dt/4 ref |\n";
    std::cout << "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& r : rows) {
        const Measured& m = r.m;
        std::cout << "| " << r.knob << " | " << r.value << " | " << m.modes << " | " << m.free_dofs << " | "
                  << fmt(m.ms_per_frame) << " | " << fmt(m.ms_per_step) << " (" << fmt(m.step_ms) << " + " << fmt(m.recon_ms)
                  << ") | " << fmt(m.cmp.rms_mean) << " | " << fmt(m.cmp.rms_max) << " | " << fmt(m.cmp.max_node) << " | "
                  << fmt(m.cmp.tip_max) << " | " << fmt(m.run.max_boundary_deviation) << " | "
                  << fmt(m.run.max_abs_volume_change) << " | "
                  << (m.cmp.render_rms_mean >= 0 ? fmt(m.cmp.render_rms_mean) : std::string("-")) << " | "
                  << (m.rms_vs_fine >= 0 ? fmt(m.rms_vs_fine) : std::string("-")) << " |"
                  << (m.ok ? "" : " FAILED: " + m.error)
                  << (m.free_dofs == 0 ? " no free DOF left by the boundary rows (cap too high for these modes)" : "") << "\n";
    }

    // ---- JSON ----
    nlohmann::json j;
    j["scene"] = a.scene;
    j["name"] = C.name;
    j["frames"] = a.frames;
    j["dt"] = S.simulation.dt;
    j["nodes"] = base.rest_positions.size();
    j["tets"] = base.tets.size();
    j["bbox_diagonal"] = base.bbox_diagonal;
    j["scene_max_constrained_nodes"] = S.max_constrained_nodes;
    j["notes"] = notes;
    if (ref1) j["reference_ms_per_step"] = (*ref1)->median_step_ms;
    j["rows"] = nlohmann::json::array();
    for (const auto& r : rows) j["rows"].push_back(row_json(r));
    if (!a.json.empty()) {
        std::ofstream f(a.json);
        if (!f) {
            std::cerr << "hybridmodal tradeoff: cannot write " << a.json << "\n";
            return 1;
        }
        f << j.dump(2) << "\n";
    }
    if (!a.png_dir.empty()) {
        if (auto st = write_plots(j, a.png_dir); !st) {
            std::cerr << "hybridmodal tradeoff: " << st.message() << "\n";
            return 1;
        }
        log("wrote " + a.png_dir + "/tradeoff_" + C.name + "_{pareto,pareto_fine,modes}.png");
    }
    return 0;
}

}  // namespace

void add_tradeoff(CLI::App& app, int& rc) {
    auto a = std::make_shared<TradeArgs>();
    auto* c = app.add_subcommand("tradeoff", "sweep the speed/accuracy knobs of a scene against the full-space reference");
    c->add_option("scene", a->scene, "SCENE.json (not needed with --replot)");
    c->add_option("--frames", a->frames, "frames at the scene's dt (default 120)");
    c->add_option("--replot", a->replot, "redraw the PNGs (into --png-dir) from a JSON written by --json; no runs");
    c->add_option("--json", a->json, "write the table as JSON");
    c->add_option("--png-dir", a->png_dir, "write tradeoff_<scene>_pareto.png and _modes.png here");
    c->add_option("--reps", a->reps, "timing repetitions per setting (default 3)");
    c->add_option("--modes", a->modes, "mode counts to sweep (default 5 10 20 40 80)");
    c->add_flag("--quiet", a->quiet, "no progress on stderr");
    c->add_option("--only", a->only,
                  "run the baseline and one knob's rows only (modes, dt, constrained_nodes, integrator, mass, render_path, "
                  "warping, deformation, rigid_kinematics), without the dt/4 reference: a quick comparison");
    c->callback([a, &rc] { rc = run_tradeoff(*a); });
}

}  // namespace hm::cli
