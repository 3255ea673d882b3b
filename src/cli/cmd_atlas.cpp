// `hybridmodal atlas [--json OUT] [--md OUT]`: the stability atlas. A small
// anchored box (1.0 x 0.2 x 0.2 m, 8 x 2 x 2 cells of 6 tets, 81 nodes) is run
// at extremes, one knob at a time from a base case (E 1e6, nu 0.45, rho 1000,
// 20 modes, dt 0.01, gravity, 200 steps): Poisson ratio, Young's modulus, time
// step, tip force, twists past 2 pi through an orientation constraint on a
// rigid end block, model scale, mode count, and dense / conflicting position
// constraints. Per case: whether the run stays finite, whether the energy
// stays bounded, the largest node rotation |w|, and the error against the
// co-rotational reference where the reference can run the same case.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/scene_runner.hpp"
#include "cli/trade_commands.hpp"

namespace hm::cli {
namespace {

// Kinetic + elastic energy may exceed the work of gravity and forces by this factor before the
// run counts as unbounded (modal warping is not exactly conservative: the modal energy is not the
// energy of the warped shape, so a few % excess is the model, not an instability).
constexpr double kEnergySlack = 1.1;

struct AtlasArgs {
    std::string json, md;
    bool quiet = false;
    int frames = 200;
};

// Box [0,L] x [0,W] x [0,H], nx*ny*nz cubes of 6 (Kuhn) tets (as tests/test_util.hpp).
TetMesh box_mesh(int nx, int ny, int nz, double L, double W, double H) {
    TetMesh m;
    auto id = [&](int i, int j, int k) { return (k * (ny + 1) + j) * (nx + 1) + i; };
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i) m.nodes.emplace_back(L * i / nx, W * j / ny, H * k / nz);
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i)
                for (const auto& p : perms) {
                    int c[3] = {0, 0, 0};
                    std::array<int32_t, 4> t{};
                    t[0] = id(i, j, k);
                    for (int s = 0; s < 3; ++s) {
                        c[p[s]] = 1;
                        t[s + 1] = id(i + c[0], j + c[1], k + c[2]);
                    }
                    const auto& x = m.nodes;
                    if ((x[t[1]] - x[t[0]]).dot((x[t[2]] - x[t[0]]).cross(x[t[3]] - x[t[0]])) < 0) std::swap(t[1], t[2]);
                    m.tets.push_back(t);
                }
    m.tet_attribute.assign(m.tets.size(), 0);
    m.source = "atlas box";
    return m;
}

struct Case {
    std::string group, label;
    double E = 1e6, nu = 0.45, rho = 1000, dt = 0.01, scale = 1, tip_force = 0;
    double twist = 0;          ///< total rotation [rad] of the rigid end block (orientation constraint)
    Eigen::Vector3d twist_axis{1, 0, 0};
    int modes = 20;
    int steps = 200;
    bool gravity = true;
    int pins = 0;              ///< hard position constraints holding nodes at rest
    bool conflict = false;     ///< two hard constraints on the tip node with different targets + an orientation
    bool reference = true;
    int cells_x = 8;
};

struct Outcome {
    Case c;
    bool ran = false, finite = false, bounded = false;
    std::string failure;
    double energy_ratio = 0;
    std::string energy_kind;
    double max_w = 0, max_w_def = 0;
    double rms = -1, max_node = -1, tip = -1;
    double boundary = 0, volume = 0, residual = 0, ref_volume = -1, distortion = 0;
    double tip_disp = 0;  ///< max tip displacement / length
    double ms = 0;
    int total_modes = 0, free_dofs = 0;
    std::string note;
};

int nearest_node_to(const std::vector<Eigen::Vector3d>& X, const Eigen::Vector3d& p) {
    int best = 0;
    for (size_t i = 0; i < X.size(); ++i)
        if ((X[i] - p).norm() < (X[best] - p).norm()) best = static_cast<int>(i);
    return best;
}

std::string g3(double v) {
    std::ostringstream s;
    s << std::setprecision(3) << v;
    return s.str();
}

Outcome run_case(const Case& k) {
    Outcome o;
    o.c = k;
    const double L = 1.0 * k.scale, W = 0.2 * k.scale;
    TetMesh mesh = box_mesh(k.cells_x, 2, 2, L, W, W);
    SceneDesc s;
    s.materials["m"] = Material{k.E, k.nu, k.rho};
    s.materials["hard"] = Material{k.E, 0.3, k.rho};
    const bool hybrid = k.twist != 0;
    if (hybrid) {
        RegionDesc rig;
        rig.name = "end";
        rig.kind = RegionKind::Rigid;
        rig.material = "hard";
        rig.select.type = RegionSelect::Type::Box;
        rig.select.box = {Eigen::Vector3d(L * (1 - 1.0 / k.cells_x), -1e9, -1e9), Eigen::Vector3d(1e9, 1e9, 1e9)};
        s.regions.push_back(rig);
    }
    RegionDesc r;
    r.name = "body";
    r.material = "m";
    r.modes = k.modes;
    s.regions.push_back(r);
    const double tol = 1e-6 * L;
    s.anchors.push_back({Eigen::Vector3d(-tol, -W, -W), Eigen::Vector3d(tol, 2 * W, 2 * W)});
    s.simulation.dt = k.dt;
    s.simulation.gravity = k.gravity ? Eigen::Vector3d(0, -9.81, 0) : Eigen::Vector3d::Zero();
    const double ramp = 0.6 * k.steps * k.dt;
    if (hybrid) {
        ActionDesc a;
        a.type = ActionDesc::Type::Orient;
        a.region = "end";
        const Eigen::Vector3d w = k.twist * k.twist_axis.normalized();
        a.keys = {{0, 0, 0, 0}, {ramp, w.x(), w.y(), w.z()}};
        s.actions.push_back(a);
    }
    if (k.tip_force != 0) {
        ActionDesc a;
        a.type = ActionDesc::Type::Force;
        a.box = {Eigen::Vector3d(L - tol, -W, -W), Eigen::Vector3d(L + tol, 2 * W, 2 * W)};
        int n = 0;
        for (const auto& p : mesh.nodes) n += a.box.contains(p);
        a.force = Eigen::Vector3d(0, -k.tip_force / std::max(1, n), 0);
        s.actions.push_back(a);
    }
    SceneCase sc = SceneCase::from_memory(s, mesh, k.group + ":" + k.label);
    auto model = bake_case(sc, Knobs{}, nullptr);
    if (!model) {
        o.failure = "bake: " + model.message();
        return o;
    }
    const Model& m = **model;
    const int tip = tip_node(m);
    o.total_modes = m.total_modes;
    o.free_dofs = m.free_dofs();
    // Node sets for constraints.
    std::vector<int> pins;
    if (k.pins > 0) {
        std::vector<int> free_nodes;
        for (int i = 0; i < static_cast<int>(m.rest_positions.size()); ++i)
            if (m.rest_positions[i].x() > tol) free_nodes.push_back(i);
        const int n = std::min<int>(k.pins, static_cast<int>(free_nodes.size()));
        for (int j = 0; j < n; ++j) pins.push_back(free_nodes[(static_cast<size_t>(j) * free_nodes.size()) / n]);
    }
    // Twist/turn cases: the rigid end block is driven fully (orientation action + a hard position
    // constraint on its tip-face centre node, both keyed to a rotation about the block's rest centroid),
    // so that the reference, which prescribes the block's nodes kinematically, sees the same motion.
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    std::vector<int> block;
    int face_centre = -1;
    if (hybrid) {
        for (int i = 0; i < static_cast<int>(m.rest_positions.size()); ++i)
            if (m.rest_positions[i].x() >= L * (1 - 1.0 / k.cells_x) - tol) block.push_back(i), centroid += m.rest_positions[i];
        centroid /= static_cast<double>(block.size());
        face_centre = nearest_node_to(m.rest_positions, Eigen::Vector3d(L, 0.5 * W, 0.5 * W));
    }
    auto block_rotation = [&](double t) {
        const double th = k.twist * std::min(1.0, t / ramp);
        return Eigen::AngleAxisd(th, k.twist_axis.normalized()).toRotationMatrix();
    };
    ConstraintId face_c;
    RunOptions ro;
    ro.frames = k.steps;
    ro.per_frame = [&](World& w, BodyId, int, double t1) {
        if (!face_c.is_null())
            w.set_constraint_target(face_c, centroid + block_rotation(t1) * (m.rest_positions[face_centre] - centroid));
    };
    ro.measure_w = true;
    ro.normals = true;
    ro.setup = [&](World& w, BodyId b, const Model& mm) -> Status {
        for (int p : pins)
            if (auto c = w.add_position_constraint(b, p, mm.rest_positions[p]); !c) return c.status();
        if (face_centre >= 0) {
            auto c = w.add_position_constraint(b, face_centre, mm.rest_positions[face_centre]);
            if (!c) return c.status();
            face_c = *c;
        }
        if (k.conflict) {
            const Eigen::Vector3d X = mm.rest_positions[tip];
            if (auto c = w.add_position_constraint(b, tip, X + Eigen::Vector3d(0, 0.1 * L, 0)); !c) return c.status();
            if (auto c = w.add_position_constraint(b, tip, X - Eigen::Vector3d(0, 0.1 * L, 0)); !c) return c.status();
            if (auto c = w.add_node_orientation_constraint(b, tip, Eigen::Vector3d(0, 0, 1.0)); !c) return c.status();
        }
        return Status::ok();
    };
    const auto t0 = std::chrono::steady_clock::now();
    auto run = run_reduced(sc, *model, Knobs{}, ro);
    o.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / k.steps;
    if (!run) {
        o.failure = "run: " + run.message();
        return o;
    }
    o.ran = true;
    o.finite = run->finite;
    o.failure = run->failure;
    o.max_w = run->max_w;
    o.max_w_def = run->max_w_deformable;
    o.boundary = run->max_boundary_deviation;
    o.volume = run->max_abs_volume_change;
    o.residual = run->max_constraint_residual;
    o.distortion = run->max_rigid_distortion;
    for (const auto& fr : run->nodes) o.tip_disp = std::max(o.tip_disp, (fr[tip] - m.rest_positions[tip]).norm() / L);
    // Energy: kinetic + elastic against the work put in by gravity and forces; with constraints
    // (which put in work we do not measure) against the final mechanical energy.
    const auto& E = run->mech_energy;
    if (!E.empty()) {
        double emax = 0, wmax = 0;
        for (double e : E) emax = std::max(emax, std::isfinite(e) ? e : 1e300);
        for (double w : run->input_work) wmax = std::max(wmax, std::abs(w));
        const bool constrained = hybrid || k.pins > 0 || k.conflict;
        const size_t cut = E.size() - std::max<size_t>(1, E.size() / 10);
        double early = 0, late = 0;
        for (size_t i = 0; i < E.size(); ++i) (i < cut ? early : late) = std::max(i < cut ? early : late, E[i]);
        const bool no_late_growth = late <= 1.5 * early + 1e-12 * (1 + early);
        if (!constrained && wmax > 0) {
            o.energy_ratio = emax / wmax;
            o.energy_kind = "E_max / W_in";
            o.bounded = o.finite && std::isfinite(emax) && no_late_growth && o.energy_ratio <= kEnergySlack;
        } else {
            o.energy_ratio = early > 0 ? late / early : 0;
            o.energy_kind = "E_last10% / E_before";
            o.bounded = o.finite && std::isfinite(emax) && no_late_growth;
        }
    }
    if (k.reference && o.finite) {
        ReferenceOptions rf;
        rf.frames = k.steps;
        if (hybrid || !pins.empty())
            rf.post_step = [&](reference::CorotationalFem& ref, int step, double t1) {
                Eigen::VectorXd x = ref.positions(), v = ref.velocity();
                const double h = k.dt;
                for (int p : pins) x.segment<3>(3 * p) = m.rest_positions[p], v.segment<3>(3 * p).setZero();
                if (hybrid) {
                    const Eigen::Matrix3d R = block_rotation(t1);
                    for (int p : block) {
                        const Eigen::Vector3d xn = centroid + R * (m.rest_positions[p] - centroid);
                        v.segment<3>(3 * p) = (xn - x.segment<3>(3 * p)) / h;
                        x.segment<3>(3 * p) = xn;
                    }
                }
                (void)step;
                ref.set_state(x, v);
            };
        auto ref = run_reference(sc, m.tet_region, rf);
        if (ref && ref->steps > 0) {
            auto cmp = compare(m, *run, *ref, tip);
            if (cmp) {
                o.rms = cmp->rms_mean;
                o.max_node = cmp->max_node;
                o.tip = cmp->tip_max;
                o.ref_volume = cmp->ref_max_abs_volume_change;
            }
            if (!ref->finite) o.note += "reference stopped: " + ref->failure + "; ";
        } else if (!ref) {
            o.note += "reference: " + ref.message() + "; ";
        }
    }
    return o;
}

std::vector<Case> cases(int frames) {
    std::vector<Case> v;
    Case b;
    b.steps = frames;
    auto add = [&](const std::string& g, const std::string& l, auto edit) {
        Case c = b;
        c.group = g;
        c.label = l;
        edit(c);
        v.push_back(c);
    };
    add("base", "E 1e6, nu 0.45, 20 modes, dt 0.01", [](Case&) {});
    for (const char* nus : {"0", "0.3", "0.45", "0.49", "0.4999"})
        add("nu", std::string("nu ") + nus, [=](Case& c) { c.nu = std::stod(nus); });
    for (double E : {1e2, 1e4, 1e6, 1e8, 1e11}) add("E", "E " + g3(E), [=](Case& c) { c.E = E; });
    for (double dt : {1e-5, 1e-4, 1e-3, 1e-2, 1e-1})
        add("dt", "dt " + g3(dt), [=](Case& c) {
            c.dt = dt;
            c.steps = std::clamp(static_cast<int>(std::lround(2.0 / dt)), 20, 20000);
        });
    for (double f : {1.0, 1e2, 1e4, 1e6}) add("force", "tip force " + g3(f) + " N", [=](Case& c) { c.tip_force = f; });
    for (double t : {0.5, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0})
        add("twist", "twist " + g3(t) + " pi (x)", [=](Case& c) {
            c.twist = t * M_PI;
            c.gravity = false;
        });
    for (double t : {0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0})
        add("turn", "turn " + g3(t) + " pi (y, bending)", [=](Case& c) {
            c.twist = t * M_PI;
            c.twist_axis = Eigen::Vector3d(0, 1, 0);
            c.gravity = false;
        });
    for (double s : {1e-3, 1e3}) add("scale", "scale " + g3(s), [=](Case& c) { c.scale = s; });
    for (int k : {2, 200}) add("modes", std::to_string(k) + " modes", [=](Case& c) { c.modes = k; });
    for (int p : {10, 72}) add("constraints", std::to_string(p) + " hard pins at rest", [=](Case& c) { c.pins = p; });
    add("constraints", "72 pins, 2 modes (rows >> DOFs)", [](Case& c) {
        c.pins = 72;
        c.modes = 2;
    });
    add("constraints", "conflicting targets + orientation on one node", [](Case& c) {
        c.conflict = true;
        c.reference = false;
    });
    return v;
}

int run_atlas(const AtlasArgs& a) {
    std::vector<Outcome> out;
    for (const Case& c : cases(a.frames)) {
        if (!a.quiet) std::cerr << "[atlas] " << c.group << ": " << c.label << " ...\n";
        out.push_back(run_case(c));
    }
    std::ostringstream md;
    md << "| group | case | finite | energy bounded | energy ratio | max abs(w) all / deformable [rad] | max tip disp / L | "
          "RMS err vs ref | worst node | max dV/V (ref) | boundary dev | constraint residual | ms/step |\n";
    md << "|---|---|:---:|:---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& o : out) {
        md << "| " << o.c.group << " | " << o.c.label << " | " << (o.finite ? "yes" : "**no**") << " | "
           << (o.bounded ? "yes" : "**no**") << " | " << (o.energy_kind.empty() ? "-" : g3(o.energy_ratio) + " (" + o.energy_kind + ")")
           << " | " << g3(o.max_w) << " / " << g3(o.max_w_def) << " | " << g3(o.tip_disp) << " | "
           << (o.rms >= 0 ? g3(o.rms) : "-") << " | " << (o.max_node >= 0 ? g3(o.max_node) : "-") << " | " << g3(o.volume)
           << " (" << (o.ref_volume >= 0 ? g3(o.ref_volume) : "-") << ") | " << g3(o.boundary) << " | " << g3(o.residual)
           << " | " << g3(o.ms) << " |";
        if (!o.failure.empty() || !o.note.empty()) md << " " << o.failure << " " << o.note;
        md << "\n";
    }
    std::cout << md.str();
    if (!a.md.empty()) {
        std::ofstream f(a.md);
        if (!f) {
            std::cerr << "hybridmodal atlas: cannot write " << a.md << "\n";
            return 1;
        }
        f << md.str();
    }
    if (!a.json.empty()) {
        nlohmann::json j = nlohmann::json::array();
        for (const auto& o : out)
            j.push_back({{"group", o.c.group},       {"case", o.c.label},         {"finite", o.finite},
                         {"bounded", o.bounded},     {"energy_ratio", o.energy_ratio}, {"energy_kind", o.energy_kind},
                         {"max_w", o.max_w},         {"max_w_deformable", o.max_w_def}, {"max_tip_displacement", o.tip_disp},
                         {"rms_mean", o.rms},        {"max_node_error", o.max_node}, {"tip_error", o.tip},
                         {"volume_change", o.volume}, {"reference_volume_change", o.ref_volume},
                         {"boundary_deviation", o.boundary}, {"constraint_residual", o.residual},
                         {"rigid_distortion", o.distortion}, {"ms_per_step", o.ms}, {"failure", o.failure}, {"note", o.note},
                         {"E", o.c.E}, {"nu", o.c.nu}, {"dt", o.c.dt}, {"steps", o.c.steps}, {"scale", o.c.scale},
                         {"tip_force", o.c.tip_force}, {"twist", o.c.twist}, {"modes", o.c.modes}, {"pins", o.c.pins},
                         {"total_modes", o.total_modes}, {"free_dofs", o.free_dofs}});
        std::ofstream f(a.json);
        if (!f) {
            std::cerr << "hybridmodal atlas: cannot write " << a.json << "\n";
            return 1;
        }
        f << j.dump(2) << "\n";
    }
    return 0;
}

}  // namespace

void add_atlas(CLI::App& app, int& rc) {
    auto a = std::make_shared<AtlasArgs>();
    auto* c = app.add_subcommand("atlas", "stability atlas: extremes of material, time step, load, rotation, scale, constraints");
    c->add_option("--json", a->json, "write the results as JSON");
    c->add_option("--md", a->md, "write the Markdown table");
    c->add_option("--frames", a->frames, "steps per case (default 200; dt cases cover 2 s)");
    c->add_flag("--quiet", a->quiet, "no progress on stderr");
    c->callback([a, &rc] { rc = run_atlas(*a); });
}

}  // namespace hm::cli
