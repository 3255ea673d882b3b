// hybridmodal — the evaluation harness (library hybridmodal::reference).
// Runs a scene (its actions, as `hybridmodal simulate` does) with the reduced
// model under a set of "knobs", and the same scene with the full-space
// co-rotational reference, and compares the two. Used by the automatic setting
// choice (auto_settings.hpp) and the tool's `tradeoff`, `autobake` and `atlas`.
//
// How the reference sees the actions (the reduced run applies them as the scene says):
//  * force: the same world force on the same nodes, same frames;
//  * drag (hard or soft): the dragged node is held on the keyed target by a
//    point force found each step from the reference's own compliance at that
//    node (one trial step, one Newton update of the force, then the step: a
//    spring of the stiffness that exactly meets the target for the linearised
//    step). It costs two reference steps per frame.
//  * orient: on a rigid region of an anchored body (no anchored node in it), the
//    reference places the region's nodes rigidly at the target rotation about their
//    centre of mass after each step (reference_drive); the others (deformable
//    regions, anchored rigid parts, free bodies) are NOT applied in the reference,
//    and the error figures then come from a second reduced run with exactly those
//    left out (`ReferenceRun::orients_skipped_actions`, RunOptions::skip_orient_actions).
//
// Contact: both runs get the scene's colliders (built with make_collider, mesh files
// read; the reference tests its tet-boundary nodes, docs/CONTACT.md "Reference").
// Several "instances": the reduced run creates one body per instance, the reference one
// FEM system on the disjoint union of one mesh copy per instance with body-body contact
// (CorotationalFem::ContactDesc::bodies). Node trajectories (ReducedRun::nodes,
// ReferenceRun::nodes) then list every body's nodes, body after body in instance order, so
// the comparison covers all bodies; the actions drive body 0 (docs/SCENE.md), and with
// several instances the reference takes force actions and soft drags only (hard drags and
// orient actions are an error there). Render vertices are recorded for body 0 only.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/hybridmodal.hpp"
#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"

namespace hm::eval {

/// A scene with its meshes loaded once.
struct SceneCase {
    SceneDesc scene;
    TetMesh mesh;
    std::optional<SurfaceMesh> surface;
    std::string name;  ///< for messages (file stem)

    static Result<SceneCase> load(const std::string& scene_path);
    static SceneCase from_memory(SceneDesc scene, TetMesh mesh, std::string name = "memory");
};

/// Settings varied on top of a scene. Defaults leave the scene as it is.
struct Knobs {
    int modes = 0;                          ///< > 0: modes of every deformable region (clipped to its free DOFs)
    double dt_scale = 1.0;                  ///< dt = scene dt * dt_scale
    int constrained_cap = -2;               ///< -2: the scene's; -1: the bake default; >= 0: the cap
    std::optional<Integrator> integrator;   ///< unset: the scene's
    std::optional<bool> lumped;             ///< unset: the scene's
    std::optional<bool> warping;            ///< unset: the scene's
    /// The nonlinear tier (its models are baked with modal derivatives by default, so it is part
    /// of the bake key); unset: the scene's. True sets its kinematics: `warping` when set, else
    /// rotation-aware (warped) for a scene with a rigid region and linear otherwise.
    std::optional<bool> nonlinear;
    std::optional<RigidKinematics> rigid_kinematics;  ///< unset: the scene's (exact or the paper's warped form)
    EmbeddingPath path = EmbeddingPath::ThroughNodes;  ///< render path (ThroughNodes = tet nodes first)

    /// Bake-relevant part only (modes, cap, mass) as a key for caching models.
    [[nodiscard]] std::string bake_key() const;
};

/// The scene with the knobs' bake settings applied. `base` (a model baked from
/// the same scene, may be null) clips the modes to each region's free DOFs and
/// keeps at least its rigid-body modes.
SceneDesc apply_knobs(const SceneDesc& scene, const Knobs& k, const Model* base);

/// Free DOFs of region r of a baked model (3 x unanchored local nodes).
int region_free_dofs(const Model& m, int r);

struct RunOptions {
    int frames = 100;                ///< frames at the *scene's* dt; the run covers frames * dt seconds
    bool record_nodes = true;        ///< keep node positions per frame (needed for errors)
    bool record_render = false;      ///< keep render-vertex positions per frame
    bool skip_orient = false;        ///< leave out every orient action
    /// Leave out these orient actions (indices into the scene's actions), e.g. the ones the
    /// reference could not apply (ReferenceRun::orients_skipped_actions); the others still run.
    std::vector<int> skip_orient_actions;
    bool normals = true;             ///< reconstruct normals too (timed)
    bool measure_w = false;          ///< max |w| over nodes (not timed)
    int timing_reps = 1;             ///< time the frame loop this many times (best-of by median); first run records
    /// Extra actions (tests/atlas): called before each step with (world, body, frame, t1).
    std::function<void(World&, BodyId, int, double)> per_frame;
    /// Called once after the body is created (add constraints, set state ...).
    std::function<Status(World&, BodyId, const Model&)> setup;
    /// Backend factory (default: CPU, one thread).
    std::function<std::unique_ptr<ReconstructionBackend>()> backend;
};

struct ReducedRun {
    double dt = 0;
    int steps = 0;
    metrics::Trajectory nodes;                 ///< world node positions per step
    std::vector<std::vector<float>> render;    ///< world render positions per step (if recorded)
    std::vector<double> step_ms, recon_ms;     ///< per step
    double median_step_ms = 0, median_recon_ms = 0, median_frame_ms = 0;
    double max_boundary_deviation = 0;         ///< relative to the bbox diagonal
    double max_rigid_distortion = 0;
    double max_constraint_residual = 0;
    double max_abs_volume_change = 0;          ///< over the run (needs record_nodes)
    double max_w = 0;                          ///< max |w_i| over nodes and steps [rad] (measure_w)
    double max_w_deformable = 0;               ///< the same over deformable regions only
    std::vector<double> mech_energy;           ///< kinetic + elastic per step [J]
    std::vector<double> input_work;            ///< cumulative work of gravity and force actions [J]
    bool finite = true;
    /// The run stopped because World::step refused a step (it leaves the state unchanged, so
    /// what was recorded is finite); `finite` is false all the same: the run did not complete.
    bool step_refused = false;
    std::string failure;                       ///< first step that failed, if any
    int free_dofs = 0;
    int total_modes = 0;
    int orient_actions = 0;                    ///< orient actions applied
};

/// Bakes the case with the knobs (see apply_knobs for `base`).
Result<ModelPtr> bake_case(const SceneCase& c, const Knobs& k, const Model* base);

/// Runs the scene's actions with the reduced model. Never fails on a numerical
/// blow-up: the run stops and `finite` = false, `failure` says where.
Result<ReducedRun> run_reduced(const SceneCase& c, const ModelPtr& model, const Knobs& k, const RunOptions& o);

struct ReferenceRun {
    double dt = 0;
    int steps = 0;
    metrics::Trajectory nodes;
    std::vector<double> step_ms;
    double median_step_ms = 0;
    bool finite = true;
    std::string failure;
    int drags = 0;                  ///< hard drags (held on their targets by a solved point force)
    int soft_drags = 0;             ///< soft drags: springs of the drag's stiffness [N/m] (CorotationalFem soft constraints)
    int orients_skipped = 0;        ///< orient actions the reference left out (deformable region, anchored rigid part, free body)
    std::vector<int> orients_skipped_actions;  ///< their indices in the scene's actions
    int orients_driven = 0;         ///< orient actions on rigid regions, driven rigidly with free translation
    int compliance_updates = 0;     ///< drag compliance measurements (3 trial solves per dragged node each)
    double max_drag_miss = 0;       ///< max |x_p - target| after a step / bbox diagonal
};

/// Options for the reference run.
struct ReferenceOptions {
    int frames = 100;               ///< at the scene's dt (as RunOptions::frames)
    double dt_scale = 1.0;
    std::optional<bool> lumped;     ///< unset: the scene's
    /// Extra per-step nodal forces (3n, world) added to gravity + actions; may be null.
    std::function<void(int step, double t0, Eigen::VectorXd& f)> extra_force;
    /// Called after every step (kinematic prescriptions): may overwrite the state.
    std::function<void(reference::CorotationalFem&, int step, double t1)> post_step;
    /// Nodes held on a path by hard constraints inside each step, as the scene's hard drags are
    /// (the nodal forces that put them on path(t1) at the end of the linearly implicit step, by
    /// Newton on the forces): the reduced run's hard position constraints. (Overwriting the
    /// state after a free step instead lets the nodes move under the elastic forces during it and
    /// then injects the miss as velocity.)
    std::vector<std::pair<int, std::function<Eigen::Vector3d(double t1)>>> prescribed;
};

/// Runs the scene with CorotationalFem. `tet_region` from the model.
Result<ReferenceRun> run_reference(const SceneCase& c, const std::vector<int32_t>& tet_region, const ReferenceOptions& o);

/// Errors of a reduced run against a reference run with the same dt.
struct Comparison {
    double rms_mean = 0, rms_max = 0;     ///< node RMS / diagonal: mean, max over steps
    double max_node = 0;                  ///< worst node error / diagonal over the run
    double tip_max = 0;                   ///< tip node error / diagonal, max over the run
    double render_rms_mean = -1;          ///< render vertices vs the embedded reference (-1: not recorded)
    double ref_max_abs_volume_change = 0;
    int tip = -1;
    int steps = 0;                        ///< compared (both runs may stop early)
};
Result<Comparison> compare(const Model& m, const ReducedRun& a, const ReferenceRun& r, int tip);

/// The node farthest from the anchored nodes (the free end), or from the centre
/// of mass for a free body.
int tip_node(const Model& m);

/// Median of a list (0 if empty).
double median(std::vector<double> v);

/// Max |w| over the nodes of every region (or the deformable ones only) for reduced coordinates q [rad].
double max_node_rotation(const Model& m, const Eigen::VectorXd& q, bool deformable_only = false);

const char* integrator_name(Integrator i);

}  // namespace hm::eval

namespace hm::eval {

/// One knob setting measured: baked, run, compared with the reference at its dt.
struct Measured {
    Knobs knobs;
    ModelPtr model;
    bool ok = false;
    std::string error;
    int modes = 0;               ///< total reduced coordinates of the model
    int deformable_modes = 0;    ///< of the deformable regions
    int free_dofs = 0;
    ReducedRun run;              ///< the scene as given (timing, boundary deviation, energy)
    Comparison cmp;              ///< against the reference (orient actions it cannot apply skipped in both)
    double rms_vs_fine = -1;     ///< RMS mean against the finest reference computed (dt sweeps)
    double ms_per_step = 0;      ///< median step + reconstruction
    double ms_per_frame = 0;     ///< per scene time step (ms_per_step / dt_scale)
    double step_ms = 0, recon_ms = 0;
};

/// Bakes, runs and compares settings of one scene, caching models and references.
class Evaluator {
public:
    /// Keeps its own copy of the case.
    Evaluator(const SceneCase& c, int frames, int timing_reps = 3);
    Status init();                                     ///< bakes the scene as given
    [[nodiscard]] const Model& base() const { return *base_; }
    [[nodiscard]] const ModelPtr& base_ptr() const { return base_; }
    Result<const ReferenceRun*> reference(double dt_scale);
    Measured measure(const Knobs& k, bool record_render = true);
    void set_log(std::function<void(const std::string&)> log) { log_ = std::move(log); }
    [[nodiscard]] int frames() const { return frames_; }
    [[nodiscard]] bool has_orient() const { return orient_; }
    [[nodiscard]] const SceneCase& scene_case() const { return c_; }
    /// Finest reference (smallest dt scale) computed so far, for rms_vs_fine.
    void set_fine_scale(double s) { fine_scale_ = s; }

private:
    SceneCase c_;  ///< its own copy (a temporary passed to the constructor would dangle)
    int frames_, reps_;
    ModelPtr base_;
    bool orient_ = false;
    double fine_scale_ = 0;
    std::map<std::string, ModelPtr> models_;
    std::map<double, ReferenceRun> refs_;
    std::function<void(const std::string&)> log_;
};

}  // namespace hm::eval
