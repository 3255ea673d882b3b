// Internal per-body state of the runtime (not public).
#pragma once
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "hybridmodal/world.hpp"
#include "runtime/contact_broadphase.hpp"
#include "runtime/cubature.hpp"
#include "runtime/rigid_kinematics.hpp"

namespace hm::rt {

/// A manipulation constraint on one body.
struct Manip {
    enum class Kind : uint8_t { Position, RegionOrientation, NodeOrientation } kind = Kind::Position;
    int node = -1;       ///< input node (position / node orientation)
    int region = -1;     ///< region (region orientation), or the region of the node's copy
    int local = -1;      ///< local index of the node's copy in `region`
    Eigen::Vector3d target = Eigen::Vector3d::Zero();  ///< world point [m] or model-space rotation vector [rad]
    double stiffness = 0;  ///< 0 = hard; else spring [N/m] or [N m/rad]
    /// The target of the last committed step (NaN before the first): a target equal to it is
    /// static this step (plan_step's energy check of hard constraints).
    mutable Eigen::Vector3d stepped_target = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// Cached factor of the boundary Schur complement S_bb = G_b A^-1 G_b^T for one
/// (h, integrator, alpha, beta): rebuilt only when one of them changes.
struct SchurCache {
    double h = -1, alpha = 0, beta = 0;
    Integrator integrator = Integrator::BackwardEuler;
    Eigen::VectorXd Ainv;                  ///< diag of A^-1
    Eigen::VectorXd lambda;                ///< K = diag(eigenvalues), all regions (Q)
    Eigen::VectorXd damping;               ///< C = alpha + beta lambda (Q)
    Eigen::MatrixXd GbAinv;                ///< G_b A^-1 (r x Q)
    Eigen::LLT<Eigen::MatrixXd> Sbb{Eigen::MatrixXd(0, 0)};  ///< factor of S_bb (initialised: Body is copied)
    bool valid = false;
    /// The nonlinear tier (BodyDesc::nonlinear): A = (1 + h alpha) I + (h beta + h^2) K_t(q0) (or
    /// Newmark's) is dense and rebuilt every step from the tangent at the step's start; A^-1 is
    /// applied through its Cholesky factor instead of Ainv.
    bool dense = false;
    Eigen::LLT<Eigen::MatrixXd> A{Eigen::MatrixXd(0, 0)};
    Eigen::VectorXd elastic;               ///< reduced elastic force at q0 (Q) [N per unit q]
    double elastic_energy = 0;             ///< nonlinear tier: E_el(q0) of the step's start [J]
    Eigen::MatrixXd Kt;                    ///< its tangent at q0 (Q x Q)
    /// The same three at the last planned q1 (the energy bound evaluates them there): the next
    /// step starts from them when it starts at that q (no contact or set_state moved it since).
    struct AtState {
        Eigen::VectorXd q, elastic;
        Eigen::MatrixXd Kt;
        double energy = 0;
        const void* cubature = nullptr;
        bool warping = false;
    } next;
};

/// Floating frame of a free body: the body's rigid motion. World positions are
/// x = p + R (x_local - c), with x_local the warped model-space position and c
/// the model's rest centre of mass; so desc.transform = T(p) R T(-c).
struct Frame {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  ///< centre of mass, world [m]
    Eigen::Quaterniond R = Eigen::Quaterniond::Identity();  ///< model -> world rotation
    Eigen::Vector3d V = Eigen::Vector3d::Zero();  ///< centre-of-mass velocity, world [m/s]
    Eigen::Vector3d L = Eigen::Vector3d::Zero();  ///< angular momentum about the com, world [kg m^2/s]
    /// Principal axes (model frame, det +1) and moments [kg m^2] of the inertia of the body's
    /// current shape, Model::frame_inertia_at(q), set by set_frame_inertia whenever q changes.
    Eigen::Matrix3d P = Eigen::Matrix3d::Identity();
    Eigen::Vector3d I = Eigen::Vector3d::Ones();
    /// Floor of those moments: 1/10 of the smallest rest moment (set once by init_frame) [kg m^2].
    double I_floor = 1e-300;
    /// That inertia, model axes [kg m^2].
    [[nodiscard]] Eigen::Matrix3d inertia() const { return P * I.asDiagonal() * P.transpose(); }
    /// Angular velocity, world [rad/s].
    [[nodiscard]] Eigen::Vector3d omega() const {
        const Eigen::Matrix3d Rm = R.toRotationMatrix();
        const Eigen::Vector3d Lp = P.transpose() * (Rm.transpose() * L);
        return Rm * (P * Lp.cwiseQuotient(I));
    }
};

/// Threads a body's own basis pass may use (the world's, when it steps one body).
struct PassContext {
    int threads = 1;
    const ParallelFor* pf = nullptr;
};

struct Body {
    ModelPtr model;
    bool floating = false;
    Frame frame;
    BodyDesc desc;
    Eigen::VectorXd q, v;                 ///< reduced state
    std::vector<std::pair<int, Eigen::Vector3d>> forces;  ///< (copy index, model-space force [N]) this step
    std::vector<uint32_t> constraints;    ///< constraint slots (world-level) on this body
    std::vector<ExternalContact> external;  ///< engine contacts for the next step
    ContactSampling contact_sampling;     ///< samples and their clusters (built on first contact)
    /// This step's start-of-step world positions of the samples reconstructed so far (valid where
    /// contact_x0_have; cleared by each step's first contact pass, reused by its correction pass).
    std::vector<Eigen::Vector3d> contact_x0;
    std::vector<uint8_t> contact_x0_have;
    /// Last step's contact impulses per (other side, sample): collider or body address, sample
    /// index -> world impulse per unit step [N] (warm start of the next step's solve).
    std::map<std::pair<const void*, int>, Eigen::Vector3d> contact_warm;
    /// Body-body contacts: the other body's boundary triangle (index into its model's
    /// boundary_triangles) each sample was measured against last step, kept while it stays close.
    std::map<std::pair<const void*, int>, int> contact_face;
    /// This step's restitution targets (normal separation speed [m/s]) per (other side, sample),
    /// set by the first contact pass, kept by its correction pass.
    std::map<std::pair<const void*, int>, double> contact_bounce;
    /// The first contact pass's count and deepest penetration of engine contacts (a correction
    /// pass does not see them again, and keeps them in last_contacts / last_penetration).
    int external_contacts = 0;
    double external_penetration = 0;
    int last_contacts = 0;
    double last_penetration = 0;
    std::vector<double> psi_bound;        ///< per region: largest ||Psi_i||_F (check_step_rotation)
    std::vector<double> q_limit;          ///< per region: largest |q_r| check_coordinates accepts
    bool asleep = false;                  ///< at rest: not stepped (ContactSettings::sleep)
    double still_time = 0;                ///< how long it has been at rest [s]
    Eigen::AlignedBox3d contact_box;      ///< world box of its contact samples over its last awake step
    SchurCache schur;
    /// Nonlinear tier: the cubature per region (null: every tet; BodyDesc::cubature_tolerance).
    std::shared_ptr<const std::vector<RegionCubature>> cubature;
    /// Rigid regions with reduced coordinates (exact rigid kinematics; rigid_kinematics.hpp).
    std::vector<RigidMap> rigid;
    /// The warped projection of `field` at `q` handed over by the last reconstruction
    /// (ReconstructBatch::fields); reduced_force uses it when q and field match exactly.
    struct FusedProjection {
        bool valid = false;
        Eigen::VectorXd q, f;
        ForceField field;
    } fused;
    bool last_reused = false;             ///< the last step's field projection came from `fused`
    double last_residual = 0;
    double last_boundary_residual = 0;
    int last_iterations = 0;
    bool last_relaxed = false;            ///< the last step's hard rows were relaxed (check_static_energy)
    bool last_energy_bounded = false;     ///< the last step's velocities were scaled (bound_nonlinear_energy)
    /// Gravity's potential at one q (bound_nonlinear_energy, warped nonlinear tier: the step's q1
    /// is the next step's q0).
    struct EnergyCache {
        Eigen::VectorXd q;
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        double V = 0;
    } energy_cache;
    int last_free_dofs = 0;
    int last_active = 0;
};

/// A planned step: what plan_step solved (the bilateral rows: fortified interface rows and
/// manipulation constraints) and what commit_step needs to finish it. Between the two,
/// World::step solves the contacts of all bodies and changes u1 (and q1) by velocity
/// changes that keep the bilateral rows (contact_*.cpp).
struct StepWork {
    double h = 0, hq = 0, theta0 = 0;
    bool exact = false;          ///< exact rigid kinematics active
    bool frame_in_kkt = false;   ///< floating with manipulation constraints: frame velocities solved (post-stabilisation)
    int D = 0;                   ///< unknowns: Q modal + 6 frame (floating)
    Eigen::Matrix3d Rt = Eigen::Matrix3d::Identity();    ///< model -> world at the start of the step
    Eigen::Matrix3d Iinv = Eigen::Matrix3d::Zero();      ///< frame inverse inertia (model axes)
    Eigen::Vector3d F_l = Eigen::Vector3d::Zero(), tau_l = Eigen::Vector3d::Zero();  ///< frame force, torque (model)
    Eigen::VectorXd u1;          ///< D: velocities (modal; frame V, W in model axes)
    Eigen::VectorXd q1;          ///< Q: the coordinates reached with u1
    std::vector<const Manip*> manips;
    int hard_rows = 0, iterations = 0, free = 0;
    double residual = 0;
    std::vector<double> orient_miss2;
    bool contact = false;        ///< contact changed u1 this step (the frame velocities then count as solved)
    std::vector<Eigen::MatrixXd> N;  ///< exact rigid parts: dq/d(twist) at q1 (point_velocity_rows; built on first use)
    /// Exact rigid parts: plan_step's boundary rows of its last pass (rigid columns on SE(3)) and
    /// the Cholesky factor of G_b A^-1 G_b^T (reused by constrained_response).
    PassContext pass;            ///< threads for the body's own basis pass (set by the world)
    /// Rank threshold of the manipulation block, relative to its scale: 1e-10 (rounding); the
    /// energy check's re-solve raises it (kStaticPivot) so near-singular rows do not pump energy.
    double pivot = 1e-10;
    bool regularised = false;    ///< the step was re-solved by the energy check of static hard rows
    bool energy_bounded = false; ///< the nonlinear tier's velocities were scaled so that H did not grow
    Eigen::MatrixXd Gb_e;
    Eigen::LLT<Eigen::MatrixXd> Sbb_e{Eigen::MatrixXd(0, 0)};
};

/// Refuses coordinates no backend could reconstruct meaningfully: a node displaced by more than
/// kMaxDisplacement bounding-box diagonals (|u_i| <= ||Phi_i||_F |q_r| per region r), which is also
/// where single-precision reconstruction would overflow long before double does. O(Q) per call
/// (the per-region limits are cached in the body). `where` starts the message.
Status check_coordinates(Body& body, const Eigen::VectorXd& q, const std::string& where);
/// With warping (commit_step calls it in steps with hard manipulation rows): refuses a step whose
/// q1 would change a deformable node's modal rotation by more than BodyDesc::max_step_rotation
/// (naming the node and the amount).
Status check_step_rotation(Body& body, const Eigen::VectorXd& q1);
inline constexpr double kMaxDisplacement = 1e6;

/// Wakes a sleeping body (and restarts its rest timer).
inline void wake(Body& b) { b.asleep = false, b.still_time = 0; }
/// rms speed sqrt(2 KE / mass) of the body [m/s]: modal, rigid-part and frame kinetic energy.
double rms_speed(const Body& body);

/// First half of step_body: the bilateral solve. Leaves the body unchanged.
Status plan_step(Body& body, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h,
                 StepWork& work);
/// Second half: commits q1, u1 and the frame (only when finite; else an error, state kept).
Status commit_step(Body& body, StepWork& work);

/// q reached from (ql, ul) with velocities u (D or Q): linear, exact rigid regions on SE(3).
Eigen::VectorXd q_step_from(const Body& body, const StepWork& work, const Eigen::VectorXd& ql,
                            const Eigen::VectorXd& ul, const Eigen::VectorXd& u);
/// Rows (3 x D) of the world-space velocity of a point sum_j weight_j x(copy_j) at the end of
/// the step per unit change of u1 (linearised at q1; rigid columns on SE(3), frame columns).
Eigen::MatrixXd point_velocity_rows(const Body& body, StepWork& work,
                                    const std::vector<std::pair<int, double>>& copies);
/// The same rows for contact sample k of `sampling` (from its gathered basis rows), rotated into
/// the contact frame: out = B^T rows (3 x D, or Q for an anchored body).
void sample_velocity_rows(const Body& body, StepWork& work, const ContactSampling& sampling, int k,
                          const Eigen::Matrix3d& B, Eigen::Ref<Eigen::MatrixXd> out);
/// World position of that point at the start of the step and at the end reached with u1.
Eigen::Vector3d point_start(const Body& body, const std::vector<std::pair<int, double>>& copies);
Eigen::Vector3d point_end(const Body& body, const StepWork& work, const std::vector<std::pair<int, double>>& copies);
/// World position at the end of the step of a model-space point x reached with q1 (the floating
/// frame moved to first order, as in the rows).
Eigen::Vector3d end_world(const Body& body, const StepWork& work, const Eigen::Vector3d& x);
/// Z = P Gc^T (D x m): velocity change per unit impulse on the rows Gc (m x D) that keeps the
/// bilateral rows (hard rows exactly to first order, soft rows with their compliance).
Eigen::MatrixXd constrained_response(const Body& body, const StepWork& work, const Eigen::MatrixXd& Gc);
/// u1 += du, and q1 moved on accordingly.
void apply_velocity_change(const Body& body, StepWork& work, const Eigen::VectorXd& du);

/// One implicit step of one body. `manips` are the active manipulation
/// constraints with their world targets. Writes the new state into body.q/v
/// only when every value is finite; otherwise returns an error and leaves it.
Status step_body(Body& body, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h);

/// The uniform body-force field the modes of `body` feel in its next step when no point
/// force is applied (model axes): gravity on an anchored body; on a free body gravity
/// less the frame's acceleration, which cancel exactly, and the centrifugal field of the
/// frame's spin. plan_step adds -(sum of point forces)/M for a free body. The CPU backend
/// projects this field while it reconstructs, so the next step need not stream the basis.
ForceField predicted_field(const Body& body, const Eigen::Vector3d& gravity_world);

/// Reduced generalised force: f_hat = sum_i Phi_i^T R_i^T f_i, all in model space, for the
/// uniform field `field` (f_i = m_i (accel - omega x (omega x (X_i - center)))) plus the
/// body's point forces (exact, double). With warping the field's projection comes from the
/// last reconstruction's fused pass when it was made for exactly this q and field, else
/// from one pass over the float basis (modal_pass.hpp).
Eigen::VectorXd reduced_force(const Body& body, const ForceField& field, const PassContext& ctx = {},
                              bool* reused = nullptr);

/// Model-space position of one node copy (the same maths as copy_positions, one node).
Eigen::Vector3d copy_position(const Body& body, int copy);
/// The same for the reduced state `q` instead of body.q.
Eigen::Vector3d copy_position(const Body& body, const Eigen::VectorXd& q, int copy);

/// Sets desc.transform from the frame.
void sync_transform(Body& body);
/// Initialises the frame of a floating body from desc (transform, velocities).
void init_frame(Body& body, const Eigen::Vector3d& v_world, const Eigen::Vector3d& omega_world);
/// Sets the frame's principal axes and moments from the inertia of the shape at body.q
/// (Model::frame_inertia_at; moments floored at 1/10 of the smallest rest moment, so that a
/// finite but absurd q cannot make it singular). The angular momentum L is kept, so the
/// angular velocity follows the shape: a body that stretches as it spins turns slower.
void set_frame_inertia(Body& body);

/// Model-space positions of every node copy (3 per copy).
void copy_positions(const Body& body, std::vector<double>& out);
/// Gravity's potential -sum_i m_i g.(x_i - X_i) [J] of the node copies at `copies` (3 per copy,
/// model space; g in model axes [m/s^2]): BodyStats::potential_energy and the energy bound's.
double gravity_potential(const Model& model, const std::vector<double>& copies, const Eigen::Vector3d& g);

}  // namespace hm::rt
