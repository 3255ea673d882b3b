// hybridmodal — the runtime world: bodies that share immutable models, stepped
// together. Engines keep a BodyId (a plain 64-bit value) in their own
// component; the world never owns engine entities, threads or renderers.
//
// Per body the only authoritative state is the reduced state (q, v) on the CPU;
// backends only turn it into vertices.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hybridmodal/backend.hpp"
#include "hybridmodal/colliders.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"

namespace hm {

/// Body handle: index + generation (a stale handle is detected). 0 is null.
struct BodyId {
    uint32_t index = 0;       ///< slot + 1
    uint32_t generation = 0;
    [[nodiscard]] bool is_null() const { return index == 0; }
    [[nodiscard]] uint64_t to_u64() const { return (uint64_t(generation) << 32) | index; }
    static BodyId from_u64(uint64_t v) { return {uint32_t(v & 0xffffffffu), uint32_t(v >> 32)}; }
    friend bool operator==(BodyId, BodyId) = default;
};

/// Constraint handle (per world), same scheme as BodyId.
struct ConstraintId {
    uint32_t index = 0;
    uint32_t generation = 0;
    [[nodiscard]] bool is_null() const { return index == 0; }
    friend bool operator==(ConstraintId, ConstraintId) = default;
};

/// Collider handle (per world), same scheme as BodyId.
struct ColliderId {
    uint32_t index = 0;
    uint32_t generation = 0;
    [[nodiscard]] bool is_null() const { return index == 0; }
    friend bool operator==(ColliderId, ColliderId) = default;
};

/// A contact found by the engine's own collision system, for the next step only
/// (World::add_contact; docs/CONTACT.md). The same solver treats it as a collider contact.
struct ExternalContact {
    int node = -1;            ///< input node of the body ...
    int render_vertex = -1;   ///< ... or, when node < 0, a render-mesh vertex (through its embedding)
    Eigen::Vector3d normal{0, 1, 0};  ///< world, pointing from the other side towards the body (normalised)
    double depth = 0;         ///< penetration at the start of the step [m] (> 0 overlapping, < 0 a gap)
    double friction = 0.5;    ///< Coulomb coefficient, >= 0
    double restitution = 0;   ///< in [0, 1]
    Eigen::Vector3d other_velocity = Eigen::Vector3d::Zero();  ///< of the other side at the contact [m/s]
};

/// Contact settings of a world (docs/CONTACT.md).
struct ContactSettings {
    bool enabled = true;       ///< colliders, engine contacts and body-body contact
    bool body_body = true;     ///< hybridmodal bodies touch each other (not themselves)
    int iterations = 60;       ///< projected Gauss-Seidel sweeps over the contacts of a step, >= 1
    /// Speculative distance [fraction of the body's bbox diagonal]: points this close to a
    /// surface where the planned step puts them become contacts (they may close the gap, not
    /// cross it). Fast points are caught by the swept test whatever the margin.
    double margin = 1e-3;
    /// Penetration left alone [fraction of the body's bbox diagonal] (no push-out below it: no jitter).
    double slop = 1e-4;
    /// A second contact pass in steps where a warped body touches something: the contact rows
    /// relinearised where the first pass put the bodies (docs/CONTACT.md "Solve"; about twice
    /// the contact cost of those steps). false: one pass, the rows linearised at the planned step.
    bool correction_pass = true;
    double body_friction = 0.5;     ///< friction between two hybridmodal bodies
    double body_restitution = 0.0;  ///< restitution between two hybridmodal bodies
    /// Sleeping (docs/CONTACT.md, "Sleeping"): a body that has rested for `sleep_time` stops being
    /// stepped (its velocities are zeroed, its shape kept) until something wakes it: a force, a
    /// constraint, an engine contact, a state, transform or setting change, any collider change,
    /// or an awake body coming within reach. At rest means: no manipulation constraint and no
    /// force this step, touching something (a body in no contact never sleeps), and an rms speed
    /// sqrt(2 KE / mass) below `sleep_speed` for the whole time.
    bool sleep = true;
    double sleep_speed = 2e-3;  ///< [fraction of the body's bbox diagonal per second], >= 0
    double sleep_time = 0.5;    ///< [s], > 0
};

/// Per-body creation settings (a plain struct with defaults).
struct BodyDesc {
    Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  ///< model -> world
    Integrator integrator = Integrator::BackwardEuler;
    double alpha = 0.0;   ///< Rayleigh mass damping [1/s]
    double beta = 0.0;    ///< Rayleigh stiffness damping [s]
    bool warping = true;  ///< false: pure linear modal dynamics (rigid regions linear too)
    /// The nonlinear tier: the deformable regions' elastic forces and tangent are the exact
    /// co-rotational ones of their tets, projected on the basis (a model baked with modal
    /// derivatives spans large bending; docs/ACCURACY.md). Its kinematics follow `warping`:
    /// false, x = X + Phi q (converges to the full-space solver as the basis grows; no rigid
    /// regions); true, the rotation-aware x = X + W(Psi q) Phi q of the warped tier, with its
    /// exact rigid regions, forces taken through the exact Jacobian (still -dE/dq).
    /// Chosen at create_body (set_warping then refuses a change).
    bool nonlinear = false;
    /// Nonlinear tier: the elastic forces are summed over a cubature, a few tets per region with
    /// weights that reproduce the region's reduced forces on training poses to this relative
    /// error (built once per model and tolerance by the world, at create_body; docs/ACCURACY.md).
    /// 0: every tet (exact, the cost grows with the tet count). In [0, 1).
    double cubature_tolerance = 1e-2;
    RigidKinematics rigid_kinematics = RigidKinematics::Exact;  ///< with warping on
    /// With warping on: how gravity and a free body's frame inertia reach the deformable
    /// modes (scene.hpp ForceProjection; Rotated is the modal-warping paper's form; point
    /// forces are always projected rotated, docs/RUNTIME.md "Force projection").
    ForceProjection force_projection = ForceProjection::Consistent;
    bool gravity = true;  ///< apply the world's gravity
    /// Hard position constraints with warping are nonlinear in q (x = X + W(Psi q) Phi q):
    /// each step linearises them at the current iterate (including dW/dq) and re-solves,
    /// up to this many times, until every hard constrained node, reconstructed as the
    /// backends do, is within `constraint_tolerance` of its target (docs/RUNTIME.md). >= 1.
    int max_constraint_iterations = 8;
    /// Stop tolerance of those iterations: Euclidean norm of the hard-row misses, as a
    /// fraction of the model's bounding-box diagonal. > 0.
    double constraint_tolerance = 1e-6;
    /// With warping on, in steps with hard manipulation constraints: the most a deformable
    /// node's modal rotation |Psi_i q| may change in one step [rad]. A step that would turn a
    /// node further is refused with the node and the amount, the state unchanged (docs/RUNTIME.md,
    /// "Hard constraints near warping's singularity"): it is how hard constraints that drive a
    /// node's rotation to 2 pi, where modal warping's W(w) loses rank, start to diverge. No
    /// constrained atlas row that runs bounded turns a node by more than 1 rad in a step.
    /// > 0; infinity: off.
    double max_step_rotation = 1.5707963267948966;
    /// With warping, anchored, linear-force tiers: a step whose hard manipulation constraints
    /// all hold still would gain more than 1 % of the body's modal energy beyond the work of its
    /// forces (static hard rows do no work) is solved again with the rows' near-singular
    /// directions left free, so the constraints miss a little there instead of pumping energy
    /// (BodyStats::constraints_relaxed; docs/RUNTIME.md, "Hard constraints near warping's
    /// singularity"). false: the solve as it was (kept to show the difference).
    bool relax_singular_constraints = true;
    /// Nonlinear tier, anchored body without exact rigid regions: a step that would raise the
    /// body's conservative energy H = 1/2 |v|^2 + E_el(q) + V_gravity(q) while no work is put in
    /// (no point forces; every manipulation constraint hard and holding still) has its modal
    /// velocities scaled down so that H does not grow (BodyStats::energy_bounded). The tier's
    /// step is linearly implicit: its forces and tangent are the step's start's, and with
    /// rotation-aware kinematics gravity's generalised force J(q)^T M g changes along the step too,
    /// so a step of a body collapsing under its own weight gained energy (docs/STABILITY.md).
    /// false: the step as it is (kept to show the difference).
    bool bound_nonlinear_energy = true;
    bool collide = true;  ///< takes part in contact (colliders, engine contacts, other bodies)
    ContactSamples contact_samples = ContactSamples::TetBoundary;  ///< the body's points tested for contact
    bool allow_sleep = true;  ///< may fall asleep at rest (ContactSettings::sleep)
    // Free (unanchored) models only: the floating frame's initial motion.
    Eigen::Vector3d linear_velocity = Eigen::Vector3d::Zero();   ///< of the centre of mass, world [m/s]
    Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  ///< about the centre of mass, world [rad/s]
};

/// The floating frame of a free body (a model with no anchored node): the body's
/// rigid motion. The modal coordinates describe the motion relative to it.
struct FrameState {
    bool floating = false;
    Eigen::Vector3d position = Eigen::Vector3d::Zero();          ///< centre of mass, world [m]
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< model -> world
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();          ///< [m/s]
    Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  ///< world [rad/s]
    Eigen::Vector3d angular_momentum = Eigen::Vector3d::Zero();  ///< about the com, world [kg m^2/s]
};

struct WorldDesc {
    Eigen::Vector3d gravity{0, -9.81, 0};  ///< [m/s^2], world space
    ParallelFor parallel_for;              ///< nullptr: the world uses up to `threads` std::threads
    int threads = 2;                       ///< used when parallel_for is null; 1 = serial
    ContactSettings contact;
};

/// What a body reports after a step.
struct BodyStats {
    double kinetic_energy = 0;        ///< 1/2 v^T v (+ frame: 1/2 M V^2 + 1/2 w.L) [J]
    double elastic_energy = 0;        ///< 1/2 q^T K q [J]
    double potential_energy = 0;      ///< gravity, -sum m g.x [J]
    /// What the last step left of the hard manipulation constraints: the Euclidean norm over
    /// their rows of (reconstructed node - target) [m] for position constraints (the same
    /// reconstruction as the backends, after the step, in world space) and of (Psi q - target)
    /// [rad] for orientation constraints. 0 without hard constraints.
    double constraint_residual = 0;
    int constraint_iterations = 0;    ///< linearise-and-solve passes of the last step's constrained solve
    /// The last step's hard rows were solved again with their near-singular directions free
    /// (BodyDesc::relax_singular_constraints): constraint_residual says what they missed.
    bool constraints_relaxed = false;
    /// The last step's modal velocities were scaled so that the body's energy did not grow
    /// (BodyDesc::bound_nonlinear_energy).
    bool energy_bounded = false;
    /// What the last step left of the fortified interface rows (and, for free bodies, the
    /// mean-axis conditions), Euclidean norm [m; rotation rows times the model size]. With
    /// exact rigid kinematics the rows are nonlinear and are corrected until this is within
    /// the body's constraint_tolerance; otherwise they are linear and met to rounding.
    double boundary_residual = 0;
    double boundary_deviation = 0;    ///< max |x_a - x_b| over all interface node copies [m]
    double rigid_distortion = 0;      ///< max relative change of pairwise node distances in rigid regions
    double max_modal_rotation = 0;    ///< max |w| = |Psi_i q| over deformable nodes [rad]
    /// Modal warping is a linearisation of the rotation field: past about pi/2 of
    /// rotation *relative to the frame or the anchor* (large twists) the warped shape
    /// degrades. true when max_modal_rotation > kLargeTwist (docs/STABILITY.md).
    bool large_twist = false;
    int active_constraints = 0;
    int contacts = 0;                 ///< contact points of the last step (colliders, engine, bodies)
    double max_penetration = 0;       ///< deepest contact penetration after the last step [m] (0: none)
    int free_dofs = 0;                ///< reduced DOFs left after all hard constraints
    bool asleep = false;              ///< at rest and not stepped (ContactSettings::sleep)
    /// The last step took its body-force projection from the reconstruction that preceded it
    /// (one pass over the basis per frame: render_vertices / reconstruct_model_batch on a
    /// backend that supports_projection(), with no point force on a free body in between).
    bool projection_reused = false;
};

/// Threshold of BodyStats::large_twist [rad].
inline constexpr double kLargeTwist = 1.5707963267948966;

class World {
public:
    explicit World(const WorldDesc& desc = {});
    ~World();
    World(const World&) = delete;
    World& operator=(const World&) = delete;
    World(World&&) noexcept;
    World& operator=(World&&) noexcept;

    // ---- bodies --------------------------------------------------------------
    Result<BodyId> create_body(ModelPtr model, const BodyDesc& desc = {});
    Status destroy_body(BodyId body);
    [[nodiscard]] bool is_valid(BodyId body) const;
    [[nodiscard]] int body_count() const;
    [[nodiscard]] std::vector<BodyId> bodies() const;
    [[nodiscard]] ModelPtr model(BodyId body) const;  ///< null for an invalid handle

    Status set_transform(BodyId body, const Eigen::Isometry3d& model_to_world);
    Status set_warping(BodyId body, bool on);
    Status set_damping(BodyId body, double alpha, double beta);
    Status set_integrator(BodyId body, Integrator integrator);
    void set_gravity(const Eigen::Vector3d& g);

    /// Reduced state (q, v) of a body (size model.total_modes each).
    Status get_state(BodyId body, Eigen::VectorXd& q, Eigen::VectorXd& v) const;
    Status set_state(BodyId body, const Eigen::VectorXd& q, const Eigen::VectorXd& v);

    // ---- forces (world space, cleared after each step) -----------------------
    /// Force [N] on input node `node`; on an interface node it goes to its first copy.
    Status add_node_force(BodyId body, int node, const Eigen::Vector3d& force);
    /// Total force [N] on region `region`, spread over its nodes by lumped mass.
    Status add_region_force(BodyId body, int region, const Eigen::Vector3d& force);
    /// Persistent force per node (actions): replaced, not accumulated; empty clears.
    Status clear_forces(BodyId body);

    // ---- constraints ------------------------------------------------------------
    /// Position constraint: input node `node` is at world point `target` [m].
    /// stiffness <= 0: hard; > 0: soft spring of that stiffness [N/m] pulling the node to the target
    /// (a body hung by one settles M g / k below it: tests/test_reference_soft.cpp).
    Result<ConstraintId> add_position_constraint(BodyId body, int node, const Eigen::Vector3d& target,
                                                 double stiffness = 0);
    /// Orientation constraint on a region: its modal rotation equals `rotation`
    /// (rotation vector in model space [rad], relative to rest).
    Result<ConstraintId> add_region_orientation_constraint(BodyId body, int region,
                                                           const Eigen::Vector3d& rotation,
                                                           double stiffness = 0);
    /// Orientation constraint on one input node.
    Result<ConstraintId> add_node_orientation_constraint(BodyId body, int node,
                                                         const Eigen::Vector3d& rotation,
                                                         double stiffness = 0);
    Status set_constraint_target(ConstraintId c, const Eigen::Vector3d& target);
    Status remove_constraint(ConstraintId c);
    [[nodiscard]] bool is_valid(ConstraintId c) const;

    // ---- contact (docs/CONTACT.md) ---------------------------------------------------
    /// Adds a static or kinematic collider (a copy; mesh data shared).
    Result<ColliderId> add_collider(const Collider& collider);
    Status remove_collider(ColliderId id);
    [[nodiscard]] bool is_valid(ColliderId id) const;
    /// Moves a kinematic collider (pose now, velocity over the next step; contact sees it).
    Status set_collider_pose(ColliderId id, const ColliderPose& pose, const ColliderVelocity& velocity = {});
    Status set_collider_material(ColliderId id, const ContactMaterial& material);
    [[nodiscard]] const Collider* collider(ColliderId id) const;  ///< null for an invalid handle
    /// An engine-found contact for the next step (cleared after it). Errors leave the world unchanged.
    Status add_contact(BodyId body, const ExternalContact& contact);

    // ---- stepping ---------------------------------------------------------------
    /// Advances every body by dt [s] (0 < dt, finite). Bodies step in parallel.
    Status step(double dt);

    // ---- results ------------------------------------------------------------------
    /// World positions of the input nodes (double precision, interface node: mean of copies).
    Status node_positions(BodyId body, std::vector<Eigen::Vector3d>& out) const;
    /// Render-mesh positions and normals through the world's backend (float, world space).
    Status render_vertices(BodyId body, HostVertices& out);
    Result<BodyStats> stats(BodyId body) const;
    /// The floating frame (floating == false for anchored bodies).
    Result<FrameState> frame(BodyId body) const;
    /// Sets the frame's velocities of a free body (world, [m/s], [rad/s]).
    Status set_frame_velocity(BodyId body, const Eigen::Vector3d& v, const Eigen::Vector3d& omega);
    /// Wakes a sleeping body (ContactSettings::sleep); a no-op for an awake one.
    Status wake(BodyId body);

    /// Anchors at runtime ("pick up"): hard position constraints holding every input
    /// node whose rest position lies in `rest_box` at its current world position.
    /// Remove the returned constraints to let go.
    Result<std::vector<ConstraintId>> pin_nodes(BodyId body, const Box& rest_box);

    /// Replaces the reconstruction backend (default: CPU). The world keeps it.
    void set_backend(std::unique_ptr<ReconstructionBackend> backend);
    [[nodiscard]] ReconstructionBackend& backend();

    /// Reconstructs every body that uses `model` in one batch (one dispatch on a GPU).
    Status reconstruct_model_batch(const ModelPtr& model, ReconstructTarget target, HostVertices* out,
                                   std::vector<BodyId>* order = nullptr);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace hm
