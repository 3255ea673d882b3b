// `hybridmodal atlas [--json OUT] [--md OUT]`: the stability atlas. A small
// anchored box (1.0 x 0.2 x 0.2 m, 8 x 2 x 2 cells of 6 tets, 81 nodes) is run
// at extremes, one knob at a time from a base case (E 1e6, nu 0.45, rho 1000,
// 20 modes, dt 0.01, gravity, 200 steps): Poisson ratio, Young's modulus, time
// step, tip force, twists past 2 pi through an orientation constraint on a
// rigid end block, model scale, mode count, and dense / conflicting position
// constraints. Per case: whether the run stays finite, whether the energy
// stays bounded, the largest node rotation |w|, and the error against the
// co-rotational reference where the reference can run the same case.
//
// Contact rows (group "contact"): the same box, free, on a ground plane (the reference
// has the same colliders, docs/CONTACT.md "Reference"): resting, sliding down a 30 degree
// incline, high-speed impacts, a heavy rigid top layer on soft flesh resting on the
// ground, and two bodies (two instances; the reference runs them as one system with
// body-body contact): a stack of two boxes at rest, and a box dropped onto a resting one.
#include <algorithm>
#include <chrono>
#include <optional>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hybridmodal/evaluation.hpp"
#include "cli/trade_commands.hpp"

namespace hm::cli {
using namespace hm::eval;  // the evaluation harness (library hybridmodal::reference)
namespace {

// Kinetic + elastic energy may exceed the work of gravity and forces by this factor before the
// run counts as unbounded (modal warping is not exactly conservative: the modal energy is not the
// energy of the warped shape, so a few % excess is the model, not an instability).
constexpr double kEnergySlack = 1.1;

struct AtlasArgs {
    std::string json, md;
    bool quiet = false;
    int frames = 200;
    std::string only;    ///< run only this group
    int modes = 0;       ///< override the mode count of every case (exploration)
    int cap = -2;        ///< override the constrained-node cap
    std::string force_projection = "consistent";  ///< consistent | rotated (the paper's)
    std::string deformation = "warped";           ///< linear | warped | nonlinear, for every case
};

struct Case {
    std::string group, label;
    double E = 1e6, nu = 0.45, rho = 1000, dt = 0.01, scale = 1, tip_force = 0;
    ForceProjection projection = ForceProjection::Consistent;  ///< --force-projection
    std::string deformation = "warped";                         ///< --deformation
    double twist = 0;          ///< total rotation [rad] of the rigid end block (orientation constraint)
    Eigen::Vector3d twist_axis{1, 0, 0};
    int modes = 20;
    int steps = 200;
    bool gravity = true;
    int pins = 0;              ///< hard position constraints holding nodes at rest
    bool conflict = false;     ///< two hard constraints on the tip node with different targets + an orientation
    bool reference = true;
    int cells_x = 8;
    int cap = -2;
    bool face_drive = false;   ///< with twist: drive the tip face nodes by hard position constraints (no rigid block)
    double alpha = 0;          ///< Rayleigh mass damping (both solvers)
    /// Contact rows: "" (none), "rest", "incline", "impact", "heavy-rigid", "stack" (two instances,
    /// the upper one 1 mm above the lower, or falling onto it at `speed` from 0.1 m) (run_contact_case).
    std::string contact;
    double mu = 0.5;           ///< contact: friction of the ground
    double speed = 0;          ///< contact "impact": downward speed at the start [m/s]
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
    bool step_refused = false;  // World::step refused a step: the run stopped there, finite
    double tip_disp = 0;  ///< max tip displacement / length
    double tip_rel = -1;  ///< tip error / max tip displacement
    double ms = 0;
    int total_modes = 0, free_dofs = 0;
    double block_err = 0;  ///< driven rigid block: max distance from its prescribed motion / L
    std::string verdict;
    std::string note;
};

int nearest_node_to(const std::vector<Eigen::Vector3d>& X, const Eigen::Vector3d& p) {
    int best = 0;
    for (size_t i = 0; i < X.size(); ++i)
        if ((X[i] - p).norm() < (X[best] - p).norm()) best = static_cast<int>(i);
    return best;
}

// --deformation: linear | warped | nonlinear (linear kinematics) | nonlinear-warped.
void set_deformation(SimulationDesc& sim, const std::string& d) {
    sim.warping = d == "warped" || d == "nonlinear-warped";
    sim.nonlinear = d.rfind("nonlinear", 0) == 0;
}

std::string g3(double v) {
    std::ostringstream s;
    s << std::setprecision(3) << v;
    return s.str();
}

// One word per case: what went wrong first.
std::string verdict(const Outcome& o) {
    if (!o.ran) return "error";
    if (!o.finite) return "DIVERGED";
    if (o.max_w > 100 || o.volume > 10) return "BLOW-UP (finite, geometry meaningless)";
    if (!o.bounded) return "ENERGY GAIN";
    if (o.step_refused) return "REFUSED (a step, with a reason; finite, energy bounded)";
    if (o.c.twist != 0 && o.block_err > 0.05) return "CONSTRAINT MISS";
    if (o.c.conflict) return o.residual > 1e-3 ? "ok (least squares, as designed)" : "ok";
    if (o.rms > 0.05) return "INACCURATE (> 5%)";
    if (o.rms > 0.01) return "approx. (1-5%)";
    return "ok";
}

// Runs the reduced case, timing it per step, and fills the outcome's run fields (o.ms, ran,
// finite, failure and the run's maxima). On a run error: o.failure set, nothing returned.
std::optional<ReducedRun> timed_run(const SceneCase& sc, const ModelPtr& model, const RunOptions& ro, const Case& k, Outcome& o) {
    const auto t0 = std::chrono::steady_clock::now();
    auto run = run_reduced(sc, model, Knobs{}, ro);
    o.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / k.steps;
    if (!run) {
        // The API refused the case before it ran (body creation, a load, a constraint): the
        // reason is in the note.
        o.failure = "run: " + run.message();
        o.verdict = "REFUSED (up front, with a reason)";
        o.finite = o.bounded = true;  // nothing ran: the state is the finite one it was given
        return std::nullopt;
    }
    o.ran = true;
    // A refused step leaves the state as it was: the run so far is finite (the reason is in the note).
    o.finite = run->finite || run->step_refused;
    o.step_refused = run->step_refused;
    o.failure = run->failure;
    o.max_w = run->max_w;
    o.max_w_def = run->max_w_deformable;
    o.boundary = run->max_boundary_deviation;
    o.volume = run->max_abs_volume_change;
    o.residual = run->max_constraint_residual;
    o.distortion = run->max_rigid_distortion;
    return std::move(run.value());
}

Outcome run_contact_case(const Case& k);

Outcome run_case(const Case& k) {
    if (!k.contact.empty()) return run_contact_case(k);
    Outcome o;
    o.c = k;
    const double L = 1.0 * k.scale, W = 0.2 * k.scale;
    auto box = make_box_tet_mesh(k.cells_x, 2, 2, Eigen::Vector3d(L, W, W));
    if (!box) {
        o.failure = box.message();
        return o;
    }
    const TetMesh& mesh = *box;
    SceneDesc s;
    s.materials["m"] = Material{k.E, k.nu, k.rho};
    s.materials["hard"] = Material{k.E, 0.3, k.rho};
    const bool driven = k.twist != 0;
    const bool hybrid = driven && !k.face_drive;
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
    s.simulation.alpha = k.alpha;
    s.simulation.force_projection = k.projection;
    set_deformation(s.simulation, k.deformation);
    s.simulation.gravity = k.gravity ? Eigen::Vector3d(0, -9.81, 0) : Eigen::Vector3d::Zero();
    const double ramp = 0.6 * k.steps * k.dt;
    if (hybrid) {
        ActionDesc a;  // + a position constraint on the face centre (below)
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
    if (k.cap != -2) s.max_constrained_nodes = k.cap;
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
    // Twist/turn cases. Hybrid: the rigid end block is driven fully (orientation action + a hard
    // position constraint on its tip-face centre node, keyed to a rotation about the block's rest
    // centroid). Face drive: every tip-face node gets a hard position constraint on the rotated face.
    // The reference prescribes the same nodes kinematically, so both see the same motion.
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    std::vector<int> block;  // nodes whose motion is prescribed
    std::vector<int> constrained_nodes;
    if (driven) {
        const double x0 = hybrid ? L * (1 - 1.0 / k.cells_x) - tol : L - tol;
        for (int i = 0; i < static_cast<int>(m.rest_positions.size()); ++i)
            if (m.rest_positions[i].x() >= x0) block.push_back(i), centroid += m.rest_positions[i];
        centroid /= static_cast<double>(block.size());
        if (hybrid) constrained_nodes.push_back(nearest_node_to(m.rest_positions, Eigen::Vector3d(L, 0.5 * W, 0.5 * W)));
        else constrained_nodes = block;
    }
    auto block_rotation = [&](double t) {
        const double th = k.twist * std::min(1.0, t / ramp);
        return Eigen::AngleAxisd(th, k.twist_axis.normalized()).toRotationMatrix();
    };
    std::vector<ConstraintId> drive_c;
    RunOptions ro;
    ro.frames = k.steps;
    ro.per_frame = [&](World& w, BodyId, int, double t1) {
        // (void): the drive's own live constraints and finite targets (a rotation of rest
        // positions): set_constraint_target fails only for a bad handle or a non-finite target.
        for (size_t j = 0; j < drive_c.size(); ++j)
            (void)w.set_constraint_target(drive_c[j], centroid + block_rotation(t1) * (m.rest_positions[constrained_nodes[j]] - centroid));
    };
    ro.measure_w = true;
    ro.normals = true;
    ro.setup = [&](World& w, BodyId b, const Model& mm) -> Status {
        for (int p : pins)
            if (auto c = w.add_position_constraint(b, p, mm.rest_positions[p]); !c) return c.status();
        drive_c.clear();
        for (int p : constrained_nodes) {
            auto c = w.add_position_constraint(b, p, mm.rest_positions[p]);
            if (!c) return c.status();
            drive_c.push_back(*c);
        }
        if (k.conflict) {
            const Eigen::Vector3d X = mm.rest_positions[tip];
            if (auto c = w.add_position_constraint(b, tip, X + Eigen::Vector3d(0, 0.1 * L, 0)); !c) return c.status();
            if (auto c = w.add_position_constraint(b, tip, X - Eigen::Vector3d(0, 0.1 * L, 0)); !c) return c.status();
            if (auto c = w.add_node_orientation_constraint(b, tip, Eigen::Vector3d(0, 0, 1.0)); !c) return c.status();
        }
        return Status::ok();
    };
    auto run = timed_run(sc, *model, ro, k, o);
    if (!run) return o;
    for (size_t st = 0; st < run->nodes.size() && driven; ++st) {
        const Eigen::Matrix3d R = block_rotation((st + 1) * k.dt);
        for (int p : block)
            o.block_err = std::max(o.block_err, (run->nodes[st][p] - (centroid + R * (m.rest_positions[p] - centroid))).norm() / L);
    }
    for (const auto& fr : run->nodes) o.tip_disp = std::max(o.tip_disp, (fr[tip] - m.rest_positions[tip]).norm() / L);
    // Energy: kinetic + elastic against the work put in by gravity and forces; with constraints
    // (which put in work we do not measure) against the final mechanical energy.
    const auto& E = run->mech_energy;
    if (!E.empty()) {
        double emax = 0, wmax = 0;
        for (double e : E) emax = std::max(emax, std::isfinite(e) ? e : 1e300);
        for (double w : run->input_work) wmax = std::max(wmax, std::abs(w));
        const bool constrained = driven || k.pins > 0 || k.conflict;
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
    if (k.reference && o.finite && !o.step_refused) {
        ReferenceOptions rf;
        rf.frames = k.steps;
        // The driven nodes are hard constraints inside the reference's step, as they are in the
        // reduced run (its rows hold at the end of each step). Until 2026-12-25 the reference
        // stepped them freely and then overwrote them with the path (velocity: the miss / h), a
        // different problem: the face turned 0.05 pi was 1 % of the diagonal off with every mode.
        if (driven)
            for (int p : block)
                rf.prescribed.emplace_back(p, [&, p](double t1) { return Eigen::Vector3d(centroid + block_rotation(t1) * (m.rest_positions[p] - centroid)); });
        if (!pins.empty())
            rf.post_step = [&](reference::CorotationalFem& ref, int step, double) {
                Eigen::VectorXd x = ref.positions(), v = ref.velocity();
                for (int p : pins) x.segment<3>(3 * p) = m.rest_positions[p], v.segment<3>(3 * p).setZero();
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
                if (o.tip_disp > 1e-9) o.tip_rel = cmp->tip_max * m.bbox_diagonal / (o.tip_disp * L);
                o.ref_volume = cmp->ref_max_abs_volume_change;
            }
            if (!ref->finite) o.note += "reference stopped: " + ref->failure + "; ";
        } else if (!ref) {
            o.note += "reference: " + ref.message() + "; ";
        }
    }
    o.verdict = verdict(o);
    return o;
}

// Centre of the nodes (uniform weights) of one recorded frame.
Eigen::Vector3d node_centre(const std::vector<Eigen::Vector3d>& x, const std::vector<int>* only = nullptr) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    if (only) {
        for (int i : *only) c += x[i];
        return only->empty() ? c : Eigen::Vector3d(c / static_cast<double>(only->size()));
    }
    for (const auto& p : x) c += p;
    return x.empty() ? c : Eigen::Vector3d(c / static_cast<double>(x.size()));
}

// The contact rows: the atlas box (1.0 x 0.2 x 0.2 m), free, over a ground plane through the
// origin, run by both solvers with the scene's collider. Energy: E - W_in (kinetic + elastic
// minus the work of gravity) must not rise above its start by more than 10 % of
// E_0 + W_in,max (E_0 the initial kinetic energy). The note gives the deepest node below the
// plane per solver and, per case, the quantity with a closed form (incline: the sliding
// acceleration; impact: whether any node ends below the plane; heavy-rigid: the rigid
// layer's height).
Outcome run_contact_case(const Case& k) {
    Outcome o;
    o.c = k;
    const double L = 1.0, W = 0.2;
    auto box = make_box_tet_mesh(k.cells_x, 2, 2, Eigen::Vector3d(L, W, W));
    if (!box) {
        o.failure = box.message();
        return o;
    }
    const TetMesh& mesh = *box;
    SceneDesc s;
    s.materials["m"] = Material{k.E, k.nu, k.rho};
    s.materials["heavy"] = Material{k.E, 0.3, 10 * k.rho};
    std::vector<int> rigid_nodes;
    if (k.contact == "heavy-rigid") {  // the top cell layer rigid, 10x denser than the flesh
        RegionDesc rig;
        rig.name = "heavy";
        rig.kind = RegionKind::Rigid;
        rig.material = "heavy";
        rig.select.type = RegionSelect::Type::Box;
        rig.select.box = {Eigen::Vector3d(-1e9, 0.5 * W + 1e-9, -1e9), Eigen::Vector3d(1e9, 1e9, 1e9)};
        s.regions.push_back(rig);
        for (int i = 0; i < static_cast<int>(mesh.nodes.size()); ++i)
            if (mesh.nodes[i].y() > W - 1e-9) rigid_nodes.push_back(i);
    }
    RegionDesc r;
    r.name = "body";
    r.material = "m";
    r.modes = k.modes;
    s.regions.push_back(r);
    s.lumped_mass = true;
    s.simulation.dt = k.dt;
    s.simulation.alpha = k.alpha;
    s.simulation.force_projection = k.projection;
    set_deformation(s.simulation, k.deformation);
    const Eigen::Vector3d g(0, -9.81, 0);
    s.simulation.gravity = g;
    ColliderDesc ground;
    ground.type = ColliderDesc::Type::Plane;
    ground.friction = k.mu;
    const double theta = k.contact == "incline" ? M_PI / 6 : 0.0;
    ground.normal = Eigen::Vector3d(-std::sin(theta), std::cos(theta), 0);  // rises towards +x
    s.colliders.push_back(ground);
    // Start: lying on its long side, the bottom face 1 mm above the plane and parallel to it
    // (turned with the incline); the impact starts 1 m up with the given speed. The centre of
    // mass is placed once the model is baked (the heavy layer moves it up).
    const double gap = k.contact == "impact" ? 1.0 : 1e-3;
    const bool stack = k.contact == "stack";
    s.initial.rotation = Eigen::Vector3d(0, 0, theta);
    s.initial.velocity = Eigen::Vector3d(0, stack ? 0.0 : -k.speed, 0);
    const Eigen::Matrix3d R0 = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d bottom_rest(0.5 * L, 0, 0.5 * W), bottom_world = Eigen::Vector3d(0, 0, 0.5 * W) + gap * ground.normal;
    SceneCase sc = SceneCase::from_memory(s, mesh, k.group + ":" + k.label);
    auto model = bake_case(sc, Knobs{}, nullptr);
    if (!model) {
        o.failure = "bake: " + model.message();
        return o;
    }
    const Model& m = **model;
    sc.scene.initial.position = bottom_world + R0 * (m.frame_com - bottom_rest);
    const double stack_gap = k.speed > 0 ? 0.1 : 1e-3;  // the upper box's start above the lower one
    if (stack) {  // two instances: the lower as above, the upper on top of it (falling at `speed`)
        InitialState up = sc.scene.initial;
        *up.position += Eigen::Vector3d(0, W + stack_gap, 0);
        up.velocity = Eigen::Vector3d(0, -k.speed, 0);
        sc.scene.instances = {sc.scene.initial, up};
    }
    const size_t nbodies = stack ? 2 : 1;
    const int nb_nodes = static_cast<int>(m.rest_positions.size());  // per body
    const int tip = tip_node(m);
    o.total_modes = m.total_modes;
    o.free_dofs = m.free_dofs();
    auto plane = make_collider(ground);
    if (!plane) {
        o.failure = plane.message();
        return o;
    }
    auto deepest = [&](const metrics::Trajectory& tr) {
        double d = 0;
        for (const auto& fr : tr)
            for (const auto& p : fr) d = std::max(d, -plane->signed_distance(p));
        return d / m.bbox_diagonal;
    };
    const Eigen::Vector3d down = -Eigen::Vector3d(std::cos(theta), std::sin(theta), 0);
    auto slide_acceleration = [&](const metrics::Trajectory& tr) {  // from the node centre, 2nd half
        const size_t n = tr.size();
        if (n < 8) return 0.0;
        const size_t a = n / 2, b = n - 1;
        const double va = (node_centre(tr[a]) - node_centre(tr[a - 1])).dot(down) / k.dt;
        const double vb = (node_centre(tr[b]) - node_centre(tr[b - 1])).dot(down) / k.dt;
        return (vb - va) / ((b - a) * k.dt);
    };

    RunOptions ro;
    ro.frames = k.steps;
    ro.measure_w = true;
    auto run = timed_run(sc, *model, ro, k, o);
    if (!run) return o;
    // Energy: W_in(t) = sum_i m_i g.(x_i(t) - x_i(0)) from the node trajectory and the lumped masses.
    // Several bodies: their nodes one body after the other (run_reduced, run_reference).
    std::vector<double> mass(nbodies * nb_nodes, 0.0);
    for (size_t i = 0; i < mass.size(); ++i)
        for (const auto& [reg, l] : m.node_copies[i % nb_nodes]) mass[i] += m.regions[reg].node_mass[l];
    std::vector<Eigen::Vector3d> x_start(nbodies * nb_nodes);
    for (size_t b = 0; b < nbodies; ++b) {
        const Eigen::Vector3d start = stack ? *sc.scene.instances[b].position : *sc.scene.initial.position;
        for (int i = 0; i < nb_nodes; ++i) x_start[b * nb_nodes + i] = start + R0 * (m.rest_positions[i] - m.frame_com);
    }
    const auto& E = run->mech_energy;
    if (!E.empty() && E.size() == run->nodes.size()) {
        const double e0 = 0.5 * m.frame_mass * k.speed * k.speed;  // stack: the upper body's
        double gain = -1e300, wmax = 0;
        bool finite_e = true;
        for (size_t st = 0; st < E.size(); ++st) {
            double w = 0;
            for (size_t i = 0; i < mass.size(); ++i) w += mass[i] * g.dot(run->nodes[st][i] - x_start[i]);
            finite_e = finite_e && std::isfinite(E[st]);
            gain = std::max(gain, E[st] - w - e0);
            wmax = std::max(wmax, w);
        }
        o.energy_ratio = gain / std::max(e0 + wmax, 1e-300);
        o.energy_kind = "max gain / (E_0 + W_in)";
        o.bounded = o.finite && finite_e && o.energy_ratio <= kEnergySlack - 1;
    }
    for (const auto& fr : run->nodes) o.tip_disp = std::max(o.tip_disp, (fr[tip] - x_start[tip]).norm() / L);
    // Stack: the upper box's bottom face (rest y 0, second body) and the lower's top face (rest y W).
    std::vector<int> upper_bottom, lower_top;
    if (stack)
        for (int i = 0; i < nb_nodes; ++i) {
            if (m.rest_positions[i].y() < 1e-9) upper_bottom.push_back(nb_nodes + i);
            if (m.rest_positions[i].y() > W - 1e-9) lower_top.push_back(i);
        }
    // Deepest upper-bottom node below the lower box's top face (its nodes' mean height) / diag,
    // over the frames [first, end) of the trajectory.
    auto overlap = [&](const metrics::Trajectory& tr, size_t first) {
        double d = 0;
        for (size_t f = first; f < tr.size(); ++f) {
            const auto& fr = tr[f];
            if (fr.size() < static_cast<size_t>(2 * nb_nodes)) break;
            const double top = node_centre(fr, &lower_top).y();
            for (int i : upper_bottom) d = std::max(d, top - fr[i].y());
        }
        return d / m.bbox_diagonal;
    };
    auto g5 = [](double v) {
        std::ostringstream os;
        os << std::setprecision(5) << v;
        return os.str();
    };
    std::ostringstream note;
    note << "max depth / diag: reduced " << g3(deepest(run->nodes));
    if (o.finite && !o.step_refused) {
        ReferenceOptions rf;
        rf.frames = k.steps;
        auto ref = run_reference(sc, m.tet_region, rf);
        if (ref && ref->steps > 0) {
            note << ", reference " << g3(deepest(ref->nodes));
            auto cmp = compare(m, *run, *ref, tip);
            if (cmp) {
                o.rms = cmp->rms_mean;
                o.max_node = cmp->max_node;
                o.tip = cmp->tip_max;
                if (o.tip_disp > 1e-9) o.tip_rel = cmp->tip_max * m.bbox_diagonal / (o.tip_disp * L);
                o.ref_volume = cmp->ref_max_abs_volume_change;
            }
            if (k.contact == "incline") {
                const double exact = 9.81 * std::max(0.0, std::sin(theta) - k.mu * std::cos(theta));
                note << "; slide acceleration [m/s^2]: reduced " << g3(slide_acceleration(run->nodes)) << ", reference "
                     << g3(slide_acceleration(ref->nodes)) << ", Coulomb " << g3(exact);
            }
            if (stack && !run->nodes.empty() && !ref->nodes.empty()) {
                // 1-D columns under gravity: the lower box shortens by (m_u g / A + m_l g / (2 A)) W / E.
                const double column = W - 1.5 * k.rho * 9.81 * W * W / k.E;
                note << "; upper box bottom y [m] at the end (mean of its nodes): reduced "
                     << g5(node_centre(run->nodes.back(), &upper_bottom).y()) << ", reference "
                     << g5(node_centre(ref->nodes.back(), &upper_bottom).y()) << " (1-D column " << g5(column) << ", rigid "
                     << g3(W) << "); deepest upper-bottom node below the lower's top / diag, whole run: reduced "
                     << g3(overlap(run->nodes, 0)) << ", reference " << g3(overlap(ref->nodes, 0)) << ", last frame: reduced "
                     << g3(overlap(run->nodes, run->nodes.size() - 1)) << ", reference "
                     << g3(overlap(ref->nodes, ref->nodes.size() - 1)) << "; reference " << g3(ref->median_step_ms) << " ms/step";
            }
            if (k.contact == "heavy-rigid" && !run->nodes.empty() && !ref->nodes.empty())
                note << "; rigid layer top y [m] at the end: reduced " << g3(node_centre(run->nodes.back(), &rigid_nodes).y())
                     << ", reference " << g3(node_centre(ref->nodes.back(), &rigid_nodes).y()) << " (rest height " << g3(W) << ")";
            if (!run->nodes.empty() && !ref->nodes.empty()) {
                const Eigen::Vector3d c0 = node_centre(x_start);
                note << "; node centre moved [m]: reduced " << g3((node_centre(run->nodes.back()) - c0).norm())
                     << ", reference " << g3((node_centre(ref->nodes.back()) - c0).norm());
            }
            if (!ref->finite) note << "; reference stopped: " << ref->failure;
        } else if (!ref) {
            note << "; reference: " << ref.message();
        }
    }
    o.note = note.str() + "; ";
    o.verdict = verdict(o);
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
    // Bending by a tip force (no gravity, damped to near-static): where does modal warping break?
    for (double f : {10.0, 30.0, 100.0, 200.0, 300.0, 500.0, 1000.0, 2000.0, 3000.0, 1e4})
        add("bend", "tip force " + g3(f) + " N, damped", [=](Case& c) {
            c.tip_force = f;
            c.gravity = false;
            c.alpha = 3.0;
            c.modes = 40;
        });
    // Tip face driven by position constraints (no interface): modal warping alone, large rotations.
    for (int modes : {40, 120})
        for (double t : {0.05, 0.125, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0})
            add("face-bend", "face turned " + g3(t) + " pi (y), " + std::to_string(modes) + " modes", [=](Case& c) {
                c.twist = t * M_PI;
                c.twist_axis = Eigen::Vector3d(0, 1, 0);
                c.face_drive = true;
                c.gravity = false;
                c.modes = modes;
                c.alpha = 3.0;
            });
    for (double t : {0.25, 0.5, 1.0, 1.5, 2.0, 3.0})
        add("face-twist", "face twisted " + g3(t) + " pi (x), 120 modes", [=](Case& c) {
            c.twist = t * M_PI;
            c.face_drive = true;
            c.gravity = false;
            c.modes = 120;
            c.alpha = 3.0;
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
    // Contact (both solvers with the ground plane).
    add("contact", "resting on a plane (1 mm drop, mu 0.5)", [](Case& c) {
        c.contact = "rest";
        c.alpha = 2.0;
    });
    for (double mu : {0.3, 0.7})
        add("contact", "30 deg incline, mu " + g3(mu), [=](Case& c) {
            c.contact = "incline";
            c.mu = mu;
            c.steps = 100;
        });
    for (double speed : {10.0, 100.0})
        add("contact", "impact at " + g3(speed) + " m/s (" + g3(speed * 0.01 / 0.2) + "x thickness per step)", [=](Case& c) {
            c.contact = "impact";
            c.speed = speed;
            c.alpha = 2.0;
        });
    add("contact", "heavy rigid top layer (10x rho) on soft flesh (E 1e5), resting", [](Case& c) {
        c.contact = "heavy-rigid";
        c.E = 1e5;
        c.alpha = 2.0;
    });
    // Two bodies (two instances; the reference: one system with body-body contact).
    add("contact", "stack: two boxes (E 1e6) on a plane, resting", [](Case& c) {
        c.contact = "stack";
        c.alpha = 2.0;
    });
    add("contact", "box dropped at 3 m/s onto a resting box", [](Case& c) {
        c.contact = "stack";
        c.speed = 3.0;
        c.alpha = 2.0;
    });
    return v;
}

int run_atlas(const AtlasArgs& a) {
    std::vector<Outcome> out;
    for (Case c : cases(a.frames)) {
        if (!a.only.empty() && c.group != a.only) continue;
        if (a.modes > 0) c.modes = a.modes;
        if (a.cap != -2) c.cap = a.cap;
        c.projection = a.force_projection == "rotated" ? ForceProjection::Rotated : ForceProjection::Consistent;
        c.deformation = a.deformation;
        if (!a.quiet) std::cerr << "[atlas] " << c.group << ": " << c.label << " ...\n";
        out.push_back(run_case(c));
    }
    std::ostringstream md;
    md << "| group | case | verdict | finite | energy bounded | energy ratio | max abs(w) all / deformable [rad] | max tip disp / L | tip err / tip disp | "
          "RMS err vs ref | worst node | max dV/V (ref) | boundary dev | constraint residual (driven-node error / L) | ms/step |\n";
    md << "|---|---|---|:---:|:---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& o : out) {
        md << "| " << o.c.group << " | " << o.c.label << " | " << o.verdict << " | " << (o.finite ? "yes" : "**no**") << " | "
           << (o.bounded ? "yes" : "**no**") << " | " << (o.energy_kind.empty() ? "-" : g3(o.energy_ratio) + " (" + o.energy_kind + ")")
           << " | " << g3(o.max_w) << " / " << g3(o.max_w_def) << " | " << g3(o.tip_disp) << " | "
           << (o.tip_rel >= 0 ? g3(o.tip_rel) : "-") << " | "
           << (o.rms >= 0 ? g3(o.rms) : "-") << " | " << (o.max_node >= 0 ? g3(o.max_node) : "-") << " | " << g3(o.volume)
           << " (" << (o.ref_volume >= 0 ? g3(o.ref_volume) : "-") << ") | " << g3(o.boundary) << " | " << g3(o.residual)
           << (o.c.twist != 0 ? " (" + g3(o.block_err) + ")" : std::string()) << " | " << g3(o.ms) << " |";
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
            j.push_back({{"group", o.c.group}, {"verdict", o.verdict},       {"case", o.c.label},         {"finite", o.finite},
                         {"bounded", o.bounded},     {"energy_ratio", o.energy_ratio}, {"energy_kind", o.energy_kind},
                         {"max_w", o.max_w},         {"max_w_deformable", o.max_w_def}, {"max_tip_displacement", o.tip_disp}, {"tip_error_relative", o.tip_rel},
                         {"rms_mean", o.rms},        {"max_node_error", o.max_node}, {"tip_error", o.tip},
                         {"volume_change", o.volume}, {"reference_volume_change", o.ref_volume},
                         {"boundary_deviation", o.boundary}, {"constraint_residual", o.residual},
                         {"rigid_distortion", o.distortion}, {"ms_per_step", o.ms}, {"failure", o.failure}, {"step_refused", o.step_refused}, {"note", o.note},
                         {"E", o.c.E}, {"nu", o.c.nu}, {"dt", o.c.dt}, {"steps", o.c.steps}, {"scale", o.c.scale},
                         {"tip_force", o.c.tip_force}, {"twist", o.c.twist}, {"modes", o.c.modes}, {"pins", o.c.pins},
                         {"total_modes", o.total_modes}, {"driven_block_error", o.block_err}, {"free_dofs", o.free_dofs}});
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
    c->add_option("--only", a->only, "run only this group (base, nu, E, dt, force, twist, turn, bend, face-bend, face-twist, scale, modes, constraints, contact)");
    c->add_option("--modes", a->modes, "override every case's mode count");
    c->add_option("--cap", a->cap, "override the constrained interface-node cap");
    c->add_option("--force-projection", a->force_projection,
                  "consistent (default) | rotated (the modal-warping paper's Phi^T R^T f), for every case")
        ->check(CLI::IsMember({"consistent", "rotated"}));
    c->add_option("--deformation", a->deformation,
                  "warped (default, the paper) | linear | nonlinear (exact co-rotational forces, modal derivatives, "
                  "linear kinematics) | nonlinear-warped (the same forces at the warped positions: rotation-aware "
                  "kinematics, rigid regions allowed), for every case")
        ->check(CLI::IsMember({"linear", "warped", "nonlinear", "nonlinear-warped"}));
    c->add_flag("--quiet", a->quiet, "no progress on stderr");
    c->callback([a, &rc] { rc = run_atlas(*a); });
}

}  // namespace hm::cli
