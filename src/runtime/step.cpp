// One implicit reduced step with hard and soft constraints (KKT via Schur complement).
//
// Reduced equations per region (M = I, K = diag(lambda), C = alpha I + beta K):
//   backward Euler:  (I + hC + h^2 K) v1 = v0 + h (f - K q0),              q1 = q0 + h v1
//   Newmark (avg. acceleration / trapezoidal):
//     (I + h/2 C + h^2/4 K) v1 = v0 + h/2 a0 + h/2 (f - K q0 - h/2 K v0),  q1 = q0 + h/2 (v0 + v1)
// Constraints G q1 = c become G v1 = (c - G q0)/hq - theta0 G v0 (hq = h or h/2).
// With A diagonal the KKT system [A G^T; G 0] is solved through S = G A^-1 G^T:
// the boundary block S_bb (fortified rows, constant) is Cholesky-factored once
// per (h, integrator, damping); manipulation rows are eliminated against it and
// solved with a rank-revealing complete orthogonal decomposition (least squares
// when constraints conflict). Soft rows add compliance 1/(h hq k) on the diagonal.
//
// Position constraints with warping are nonlinear: x(q) = X + W(Psi q) Phi q. Their
// rows are linearised with the full Jacobian J = W Phi + dW/dw Psi about a predicted
// state (q0 + h v0), so that J q1 = J q^n - (x(q^n) - x*), and the KKT system is solved.
// The hard constrained nodes are then reconstructed at q1 (the backends' maths); while
// they miss their targets by more than the body's tolerance, correction passes follow:
// the rows relinearised at the current q, the smallest A-norm velocity change that puts
// them on target while keeping the boundary rows (a Newton projection onto the
// constraints), up to BodyDesc::max_constraint_iterations passes. The reported residual
// is that reconstructed miss. Without warping the rows are exact: one pass, as before.
//
// The nonlinear tier (BodyDesc::nonlinear): K q0 becomes the exact co-rotational elastic force
// -f_el(q0) of the region's tets and K the tangent K_t(q0) (nonlinear_force.hpp), so A is dense:
// one linearly implicit step as the full-space reference takes, A^-1 applied through its Cholesky
// factor, rebuilt every step. With linear kinematics (warping off) the rows are the linear ones;
// with the rotation-aware kinematics (warping on) everything else is the warped tier's: the
// nonlinear rows, exact rigid regions and the consistent projection of gravity.
#include <Eigen/Dense>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "runtime/body.hpp"
#include "runtime/nonlinear_force.hpp"
#include "runtime/rigid_kinematics.hpp"

namespace hm::rt {
namespace {

struct Coeffs {
    double hq, theta0;  // q1 = q0 + hq (theta0 v0 + v1)
};

Coeffs coeffs(Integrator in, double h) {
    return in == Integrator::Newmark ? Coeffs{h / 2, 1.0} : Coeffs{h, 0.0};
}

// A^-1 X: the diagonal, or the nonlinear tier's dense factor.
Eigen::MatrixXd ainv(const SchurCache& S, const Eigen::MatrixXd& X) {
    if (X.size() == 0) return Eigen::MatrixXd::Zero(X.rows(), X.cols());  // (an empty solve is UB in Eigen)
    if (S.dense) return S.A.solve(X);
    return S.Ainv.asDiagonal() * X;
}

// The nonlinear tier's elastic force (Q), tangent (Q x Q) and energy [J] of every deformable
// region at q (the step's tets or cubature).
double elastic_state(const Body& b, const Eigen::VectorXd& q, Eigen::VectorXd& f, Eigen::MatrixXd& Kt) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    f.setZero(Q);
    Kt.setZero(Q, Q);
    double E = 0;
    Eigen::MatrixXd K;
    for (const auto& R : m.regions) {
        if (R.modes() == 0 || R.kind != RegionKind::Deformable) continue;
        const size_t r = static_cast<size_t>(&R - m.regions.data());
        E += corotational_region(m, R, q.segment(R.offset, R.modes()), f.segment(R.offset, R.modes()), &K,
                                 region_samples(b.cubature.get(), r), b.desc.warping);
        Kt.block(R.offset, R.offset, R.modes(), R.modes()) = K;
    }
    return E;
}

// The nonlinear tier: elastic force and tangent of every region at q0, A and its factor, and
// the boundary Schur complement with it (every step: A depends on q0).
Status ensure_dense(Body& b, double h) {
    auto& S = b.schur;
    const Model& m = *b.model;
    const int Q = m.total_modes;
    if (S.next.q.size() == Q && S.next.q == b.q && S.next.cubature == b.cubature.get() && S.next.warping == b.desc.warping) {
        // The last step's energy bound evaluated them at this q already.
        S.elastic = S.next.elastic, S.Kt = S.next.Kt, S.elastic_energy = S.next.energy;
    } else {
        S.elastic_energy = elastic_state(b, b.q, S.elastic, S.Kt);
    }
    S.next.q.resize(0);
    const double al = b.desc.alpha, be = b.desc.beta;
    Eigen::MatrixXd A = b.desc.integrator == Integrator::Newmark ? Eigen::MatrixXd((h / 2 * be + h * h / 4) * S.Kt)
                                                                 : Eigen::MatrixXd((h * be + h * h) * S.Kt);
    A.diagonal().array() += b.desc.integrator == Integrator::Newmark ? 1 + h / 2 * al : 1 + h * al;
    if (Q > 0) S.A.compute(A);
    if ((Q > 0 && S.A.info() != Eigen::Success) || !S.elastic.allFinite())
        return Status::error("step: the nonlinear tier's system at this state is not positive definite or not finite "
                             "(an element inverted past recovery?); state left unchanged");
    S.dense = true;
    S.GbAinv = ainv(S, m.boundary_G.transpose()).transpose();
    if (m.boundary_rank > 0) S.Sbb.compute(S.GbAinv * m.boundary_G.transpose());
    S.valid = false;  // rebuilt next step too
    return Status::ok();
}

void ensure_schur(Body& b, double h) {
    auto& S = b.schur;
    const Model& m = *b.model;
    S.dense = false;
    if (S.valid && S.h == h && S.alpha == b.desc.alpha && S.beta == b.desc.beta && S.integrator == b.desc.integrator)
        return;
    const int Q = m.total_modes;
    S.Ainv.resize(Q);
    S.lambda.resize(Q);
    S.damping.resize(Q);
    for (const auto& R : m.regions)
        for (int j = 0; j < R.modes(); ++j) {
            const double lam = R.eigenvalues[j];
            const double c = b.desc.alpha + b.desc.beta * lam;
            const double a = b.desc.integrator == Integrator::Newmark ? 1 + h / 2 * c + h * h / 4 * lam : 1 + h * c + h * h * lam;
            S.Ainv[R.offset + j] = 1.0 / a;
            S.lambda[R.offset + j] = lam;
            S.damping[R.offset + j] = c;
        }
    S.GbAinv = m.boundary_G * S.Ainv.asDiagonal();
    if (m.boundary_rank > 0) S.Sbb.compute(S.GbAinv * m.boundary_G.transpose());
    S.h = h;
    S.alpha = b.desc.alpha;
    S.beta = b.desc.beta;
    S.integrator = b.desc.integrator;
    S.valid = true;
}

// Builds the rows (3 x D) and target (3) of one manipulation constraint, linearised at the
// reduced state `ql`: rows * [q1; frame] = target is the constraint to first order about ql.
// Columns: the Q modal coordinates, then (floating bodies) the frame's translation and
// rotation increments in model axes, scaled by `frame_scale` (= h / hq, see step_body).
// Position rows: model-space target xm = T^-1 x* (start-of-step transform); with warping,
//   x(q) = X + W(w) uL, w = Psi q, uL = Phi q, J = W Phi + dW/dw(w, uL) Psi, and
//   J q1 = xm - X - (u(ql) - J ql). Without warping J = Phi and the target is xm - X.
void manip_rows(const Body& b, const Manip& c, const Eigen::VectorXd& ql, Eigen::Ref<Eigen::MatrixXd> rows,
                Eigen::Ref<Eigen::Vector3d> target, double frame_scale) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    rows.setZero();
    const auto& R = m.regions[c.region];
    const int k = R.modes();
    if (c.kind == Manip::Kind::Position) {
        // k = 0 (a fully anchored block): no columns, and no data to take rows of.
        const Eigen::Matrix<double, 3, Eigen::Dynamic> phi =
            k > 0 ? Eigen::Matrix<double, 3, Eigen::Dynamic>(R.phi.middleRows(3 * c.local, 3))
                  : Eigen::Matrix<double, 3, Eigen::Dynamic>(3, 0);
        const Eigen::VectorXd qr = ql.segment(R.offset, k);
        Eigen::Vector3d u = k > 0 ? Eigen::Vector3d(phi * qr) : Eigen::Vector3d::Zero();
        const Eigen::Vector3d xm = b.desc.transform.inverse() * c.target;  // world -> model
        target = xm - m.rest_positions[c.node];
        if (b.desc.warping && k) {
            const Eigen::Matrix<double, 3, Eigen::Dynamic> psi = R.psi.middleRows(3 * c.local, 3);
            const Eigen::Vector3d w = psi * qr;
            const Eigen::Matrix<double, 3, Eigen::Dynamic> J = warp::W<double>(w) * phi + warp::dW_dw<double>(w, u) * psi;
            rows.middleCols(R.offset, k) = J;
            u = warp::apply_W<double>(w, u);
            target -= u - J * qr;
        } else {
            rows.middleCols(R.offset, k) = phi;
        }
        if (b.floating) {
            // dx_model = dp + dtheta x (x_local - c)
            const Eigen::Vector3d r = m.rest_positions[c.node] + u - m.frame_com;
            rows.block<3, 3>(0, Q) = frame_scale * Eigen::Matrix3d::Identity();
            rows.block<3, 3>(0, Q + 3) = -frame_scale * warp::skew<double>(r);
        }
        return;
    }
    if (k == 0) {
        // a fully anchored block: the rows stay zero (the miss is reported)
    } else if (c.kind == Manip::Kind::NodeOrientation) {
        rows.middleCols(R.offset, k) = R.psi.middleRows(3 * c.local, 3);
    } else {
        Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(3, k);
        for (int i = 0; i < R.local_nodes(); ++i) mean += R.psi.middleRows(3 * i, 3);
        rows.middleCols(R.offset, k) = mean / std::max(1, R.local_nodes());
    }
    target = c.target;
    if (b.floating) {
        // World target orientation, expressed relative to the frame (small-angle composition).
        const Eigen::Matrix3d Rf = b.frame.R.toRotationMatrix();
        const Eigen::AngleAxisd rel(Rf.transpose() * warp::R<double>(c.target));
        target = rel.angle() * rel.axis();
        rows.block<3, 3>(0, Q + 3) = frame_scale * Eigen::Matrix3d::Identity();
    }
}

// A^-1 G^T (D x rows) for rows G (rows x D): modal diagonal A^-1, frame blocks 1/M and I^-1.
Eigen::MatrixXd ainv_gt(const Body& b, const Eigen::Matrix3d& Iinv, const Eigen::MatrixXd& G) {
    const Model& m = *b.model;
    const int Q = m.total_modes, D = static_cast<int>(G.cols());
    Eigen::MatrixXd out(D, G.rows());
    out.topRows(Q) = ainv(b.schur, G.leftCols(Q).transpose());
    if (D > Q) {
        out.middleRows(Q, 3) = G.middleCols(Q, 3).transpose() / m.frame_mass;
        out.bottomRows(3) = Iinv * G.rightCols(3).transpose();
    }
    return out;
}

// The q reached with velocities u (modal part used), moving on from (ql, ul): linear, but for
// exact rigid regions the pose of ql moved by the SE(3) exponential of the twist increment
// hq (u - ul), so that N(ql) is exact at ul.
Eigen::VectorXd q_move(const Body& b, bool exact, double hq, const Eigen::VectorXd& ql, const Eigen::VectorXd& ul,
                       const Eigen::VectorXd& u) {
    const int Q = b.model->total_modes;
    Eigen::VectorXd q = ql + hq * (u.head(Q) - ul.head(Q));
    if (exact)
        for (const auto& g : b.rigid) {
            const Eigen::VectorXd delta = hq * (u.segment(g.offset, g.k) - ul.segment(g.offset, g.k));
            advance(g, ql.data() + g.offset, delta.data(), q.data() + g.offset);
        }
    return q;
}

// Rows G (in q) -> rows in the velocities: the rigid columns times N = dq/d(twist increment).
// `region` >= 0: only that region's rigid columns (the rows have no others).
void apply_N(const Body& b, Eigen::Ref<Eigen::MatrixXd> G, const std::vector<Eigen::MatrixXd>& N, int region = -1) {
    for (size_t i = 0; i < b.rigid.size(); ++i) {
        const auto& g = b.rigid[i];
        if (region >= 0 && g.region != region) continue;
        const Eigen::MatrixXd cols = G.middleCols(g.offset, g.k) * N[i];
        G.middleCols(g.offset, g.k) = cols;
    }
}

// dq/d(twist) of every exact rigid region at q.
std::vector<Eigen::MatrixXd> rigid_jacobians(const Body& b, const Eigen::VectorXd& q) {
    std::vector<Eigen::MatrixXd> N;
    for (const auto& g : b.rigid) N.push_back(jacobian(g, q.data() + g.offset));
    return N;
}

// Torque-free rotation of the frame over h: the symplectic splitting of the free
// rigid body into exact rotations about the principal axes (1: h/2, 2: h/2, 3: h,
// 2: h/2, 1: h/2). Angular momentum in the world is unchanged to rounding.
void free_rotor(Frame& F, double h) {
    const Eigen::Matrix3d R0 = F.R.toRotationMatrix();
    Eigen::Vector3d Lp = F.P.transpose() * (R0.transpose() * F.L);
    Eigen::Matrix3d Rp = R0 * F.P;  // principal frame -> world
    auto flow = [&](int a, double tau) {
        const double phi = tau * Lp[a] / F.I[a];
        const Eigen::Matrix3d Ra = Eigen::AngleAxisd(phi, Eigen::Vector3d::Unit(a)).toRotationMatrix();
        Rp = Rp * Ra;
        Lp = Ra.transpose() * Lp;
    };
    flow(0, h / 2);
    flow(1, h / 2);
    flow(2, h);
    flow(1, h / 2);
    flow(0, h / 2);
    F.R = Eigen::Quaterniond(Rp * F.P.transpose()).normalized();
}


// 1/2 |v|^2 + 1/2 q^T K q: the modal energy (M = I) [J].
double modal_energy(const Body& b, const Eigen::VectorXd& q, const Eigen::VectorXd& v) {
    return 0.5 * v.squaredNorm() + 0.5 * q.dot(b.schur.lambda.cwiseProduct(q));
}

// Hard constraints with static targets do no work, and a backward Euler or Newmark step of the
// modal system gains no energy beyond the work of its external forces: E1 - E0 <= f.(q1 - q0)
// (Newmark: equal, to first order). Warped position rows are nonlinear, and where modal warping
// is singular (a node's rotation near 2 pi, W(w) losing rank) their near-singular directions take
// huge impulses for tiny misses: a face held at a full turn gained 23-790x its energy and
// diverged (docs/RUNTIME.md, "Hard constraints near warping's singularity"). When such a step
// gains more than kStaticGain of the energy, it is solved again with the rows' near-singular
// directions (pivots below kStaticPivot of the block's scale) left free: the constraint then
// misses in them (BodyStats::constraint_residual) instead of pumping energy. Anchored bodies
// of deformable (or warped-rigid) regions with warping, the linear-force tiers, every
// manipulation constraint hard and static, no point forces this step.
constexpr double kStaticGain = 1e-2;
constexpr double kStaticPivot = 1e-4;

// plan_step's last act (body.hpp declares plan_step, which the re-solve calls; the re-solve's
// own pivot is kStaticPivot, so it does not check again).
Status check_static_energy(Body& b, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h,
                           const Eigen::VectorXd& f, StepWork& w) {
    if (w.pivot >= kStaticPivot || !b.desc.relax_singular_constraints || !b.desc.warping || b.desc.nonlinear ||
        b.floating || w.exact || w.hard_rows == 0 || !b.forces.empty())
        return Status::ok();
    for (const Manip* c : manips)
        if (c->stiffness > 0 || !(c->target == c->stepped_target)) return Status::ok();
    const int Q = b.model->total_modes;
    const double E0 = modal_energy(b, b.q, b.v);
    auto energy = [&](const StepWork& s) { return modal_energy(b, s.q1, s.u1.head(Q)); };
    // The energy a step ends with (E1) beyond E0 and the work of its forces.
    auto gain_of = [&](const StepWork& s, double E1) { return E1 - E0 - f.dot(s.q1 - b.q); };
    const double E1 = energy(w), gain = gain_of(w, E1);
    // Below the energy of the body moving at 1e-6 of its diagonal per second: rounding.
    double mass = 0;
    for (const auto& R : b.model->regions) mass += R.mass;
    const double floor = 0.5 * mass * std::pow(1e-6 * b.model->bbox_diagonal, 2);
    if (!(gain > kStaticGain * std::max(E0, E1) + floor)) return Status::ok();
    StepWork r;
    r.pass = w.pass;
    r.pivot = kStaticPivot;
    if (auto st = plan_step(b, manips, gravity_world, h, r); !st) return st;
    if (gain_of(r, energy(r)) < gain) {
        r.regularised = true;
        w = std::move(r);
    }
    return Status::ok();
}
// The nonlinear tier's energy bound (BodyDesc::bound_nonlinear_energy). H(q, v) = 1/2 |v|^2 +
// E_el(q) + V_g(q): the modal kinetic energy (unit modal mass), the co-rotational energy of the
// step's own tets or cubature, and gravity's potential -sum_i m_i g.(x_i(q) - X_i) at the
// reconstructed nodes (the backends' maths, warped or not), the same terms as BodyStats. Without
// work put in (no point forces, every manipulation row hard and static, anchored: no frame), the
// exact flow keeps H and backward Euler or Newmark should not raise it. A step that does has its
// modal velocities scaled by s = sqrt((H0 - E_el(q1) - V_g(q1)) / KE(v1)) (0 when the potential
// alone exceeds H0): q1 and the constraints are as solved, only the kinetic energy is cut.
void bound_nonlinear_energy(Body& b, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world,
                            const Eigen::VectorXd& f, StepWork& w) {
    if (!b.desc.nonlinear || !b.desc.bound_nonlinear_energy || b.floating || w.exact || !b.forces.empty()) return;
    for (const Manip* c : manips)
        if (c->stiffness > 0 || !(c->target == c->stepped_target)) return;
    const Model& m = *b.model;
    const int Q = m.total_modes;
    if (Q == 0) return;
    const Eigen::Vector3d g = b.desc.gravity ? Eigen::Vector3d(b.desc.transform.linear().transpose() * gravity_world)
                                             : Eigen::Vector3d::Zero();
    // Gravity's potential change. Linear kinematics: V_g = -(Phi^T M g).q, and f is that
    // projection (no point forces), so dV = -f.(q1 - q0). Warped: from the nodes at q1, and at
    // q0 from the previous step's q1 (cached while q and g are the same).
    std::vector<double> x;
    auto potential = [&](const Eigen::VectorXd& q) {
        if (b.energy_cache.q.size() == q.size() && b.energy_cache.q == q && b.energy_cache.g == g) return b.energy_cache.V;
        hm::reconstruct_copies(m, q.data(), true, x);
        const double V = gravity_potential(m, x, g);
        b.energy_cache = {q, g, V};
        return V;
    };
    auto potential_change = [&]() {
        if (g.isZero()) return 0.0;
        if (!b.desc.warping) return -f.dot(w.q1 - b.q);
        const double V0 = potential(b.q);
        return potential(w.q1) - V0;
    };
    // E_el at q1 with its force and tangent: the next step starts there unless something moves q.
    auto& next = b.schur.next;
    const double E1 = elastic_state(b, w.q1, next.elastic, next.Kt);
    next.q = w.q1, next.energy = E1, next.cubature = b.cubature.get(), next.warping = b.desc.warping;
    // (Energies relative to the potential at q0.)
    const double U0 = b.schur.elastic_energy, U1 = E1 + potential_change();
    const double H0 = 0.5 * b.v.squaredNorm() + U0;
    const double K1 = 0.5 * w.u1.head(Q).squaredNorm();
    // Gains of rounding size are left alone: 1e-12 of the energies in play.
    if (!(K1 + U1 > H0 + 1e-12 * (std::abs(H0) + std::abs(U1) + K1)) || !(K1 > 0)) return;
    const double s = std::sqrt(std::max(0.0, H0 - U1) / K1);
    w.u1.head(Q) *= s;
    w.energy_bounded = true;
}
}  // namespace

Status plan_step(Body& b, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h,
                 StepWork& w) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    const int D = Q + (b.floating ? 6 : 0);
    if (b.desc.nonlinear) {
        if (auto st = ensure_dense(b, h); !st) return st;
    } else {
        ensure_schur(b, h);
    }
    const auto& S = b.schur;
    const Coeffs cf = coeffs(b.desc.integrator, h);
    const Eigen::Matrix3d Rt = b.desc.transform.linear();  // model -> world rotation
    const Eigen::Vector3d g_model = Rt.transpose() * gravity_world;

    // Floating frame: external force and torque (model axes). The modes feel the uniform
    // field of predicted_field (gravity, or the frame's inertial forces), and on a free body
    // the frame acceleration of the point forces, -(sum F)/M.
    Eigen::Vector3d F_l = Eigen::Vector3d::Zero(), tau_l = Eigen::Vector3d::Zero();
    ForceField field = predicted_field(b, gravity_world);
    if (b.floating) {
        if (b.desc.gravity) F_l += m.frame_mass * g_model;
        // Torque of the point forces about the com: only their nodes are reconstructed.
        Eigen::Vector3d Fp = Eigen::Vector3d::Zero();
        for (const auto& [c, F] : b.forces) {
            Fp += F;
            tau_l += (copy_position(b, c) - m.frame_com).cross(F);
        }
        F_l += Fp;
        if (!b.forces.empty()) field.accel -= Fp / m.frame_mass;
    }
    // Exact rigid kinematics (rigid_kinematics.hpp): rigid regions' velocities are body
    // twists, their coordinates follow the pose nonlinearly, and the rows are corrected.
    const bool exact = b.desc.warping && b.desc.rigid_kinematics == RigidKinematics::Exact && !b.rigid.empty();
    if (exact)
        for (auto& g : b.rigid) update_singular_band(g, b.q.data() + g.offset, b.v.data() + g.offset);
    Eigen::VectorXd f = reduced_force(b, field, w.pass, &b.last_reused);
    if (exact)
        for (const auto& g : b.rigid) f.segment(g.offset, g.k) += gyroscopic_force(g, b.v.data() + g.offset);

    const Eigen::VectorXd& lam = S.lambda;
    const Eigen::VectorXd& C = S.damping;
    Eigen::VectorXd rhs;
    if (b.desc.nonlinear) {
        // K q0 -> -f_el(q0), K v0 -> K_t v0, C v0 -> alpha v0 + beta K_t v0 (A from ensure_dense).
        const Eigen::VectorXd Kv = S.Kt * b.v;
        if (b.desc.integrator == Integrator::Newmark) {
            const Eigen::VectorXd a0 = f + S.elastic - b.desc.alpha * b.v - b.desc.beta * Kv;
            rhs = b.v + h / 2 * a0 + h / 2 * (f + S.elastic - h / 2 * Kv);
        } else {
            rhs = b.v + h * (f + S.elastic);
        }
    } else if (b.desc.integrator == Integrator::Newmark) {
        const Eigen::VectorXd a0 = f.array() - C.array() * b.v.array() - lam.array() * b.q.array();
        rhs = b.v + h / 2 * a0 + h / 2 * (f.array() - lam.array() * b.q.array() - h / 2 * lam.array() * b.v.array()).matrix();
    } else {
        rhs = b.v + h * (f.array() - lam.array() * b.q.array()).matrix();
    }
    Eigen::VectorXd v1 = ainv(S, rhs);  // unconstrained velocity

    // Frame unknowns (model axes, at the start-of-step orientation): momentum balance
    // M V1 = M V0 + h F,  I w1 = I w0 + h tau  (world angular momentum L = R I w is the state).
    const bool frame_in_kkt = b.floating && !manips.empty();
    Eigen::Vector3d V1 = Eigen::Vector3d::Zero(), W1 = Eigen::Vector3d::Zero();
    Eigen::Matrix3d Iinv = Eigen::Matrix3d::Zero();
    if (b.floating) {  // also without manipulation constraints: contact may need them
        Iinv = b.frame.P * b.frame.I.cwiseInverse().asDiagonal() * b.frame.P.transpose();
        V1 = Rt.transpose() * b.frame.V + h * F_l / m.frame_mass;
        W1 = Iinv * (Rt.transpose() * b.frame.L + h * tau_l);
    }
    const double frame_scale = h / cf.hq;  // frame pose moves by h * V1 while q moves by hq * (theta0 v0 + v1)

    const int rb = m.boundary_rank;
    const int nm = static_cast<int>(manips.size());
    const int p = 3 * nm;
    Eigen::VectorXd eps = Eigen::VectorXd::Zero(p);
    int hard_rows = 0;
    bool nonlinear = exact && rb > 0;  // hard or soft position rows under warping, or rows on exact rigid parts
    for (int i = 0; i < nm; ++i) {
        if (manips[i]->stiffness > 0) eps.segment<3>(3 * i).setConstant(1.0 / (h * cf.hq * manips[i]->stiffness));
        else hard_rows += 3;
        nonlinear = nonlinear || (manips[i]->kind == Manip::Kind::Position && b.desc.warping) ||
                    (exact && m.regions[manips[i]->region].kind == RegionKind::Rigid);
    }
    // The q reached with velocity u over this step (from the start: u_lin = -theta0 v0), and
    // moving on from a linearisation point (q_move).
    const Eigen::VectorXd u_start = -cf.theta0 * b.v;
    auto q_of = [&](const Eigen::VectorXd& u) { return q_move(b, exact, cf.hq, b.q, u_start, u); };
    double residual = 0;
    int iterations = 0;
    std::vector<double> orient_miss2;  // squared misses of hard orientation rows (floating: re-used after the step)
    int free = Q - rb + (b.floating ? 6 : 0);
    Eigen::VectorXd u1(D), q1_solved;
    u1.head(Q) = v1;
    if (b.floating) u1.segment<3>(Q) = V1, u1.tail<3>() = W1;
    if (rb > 0 || p > 0) {
        const Eigen::VectorXd u_free = u1;  // unconstrained velocities
        if (p == 0 && !exact) {
            // Linear, constant boundary rows: one solve with the cached factor.
            const Eigen::VectorXd rhs_b = -(m.boundary_G * b.q) / cf.hq - cf.theta0 * (m.boundary_G * b.v);
            const Eigen::VectorXd r_b = m.boundary_G * v1 - rhs_b;  // S mu = G u* - rhs
            u1.head(Q) -= S.GbAinv.transpose() * S.Sbb.solve(r_b);
        } else {
            // One linearise-and-solve pass: the rows linearised at q_lin = q_of(u_lin), the KKT
            // system solved for u = base - A^-1 G^T mu. The first pass starts from the unconstrained
            // velocities; a correction pass starts from the previous pass's u (linearised at the q it
            // reaches) and finds the smallest change, in the A norm, that puts the hard rows on target
            // while keeping the boundary rows (soft rows resist the change with their compliance). So
            // the iteration is a Newton projection onto the constraints: it converges quadratically in
            // the miss and moves the state along the constraints only by O(miss). A row g(q) = d is
            // linearised as G N (u - u_lin) hq = d - g(q_lin) (N = I but for exact rigid regions).
            // Returns the velocities, the rank of the eliminated manipulation block, and the true
            // residuals (hard manipulation rows; boundary rows).
            Eigen::MatrixXd Gm(p, D), Gm_raw(p, D), Gb_e, GbAinv_e;
            Eigen::LLT<Eigen::MatrixXd> Sbb_e;
            Eigen::VectorXd dm(p);
            std::vector<double> omiss;
            auto pass = [&](const Eigen::VectorXd& u_lin, const Eigen::VectorXd& q_lin, const Eigen::VectorXd& base,
                            bool correct, Eigen::VectorXd& u, Eigen::VectorXd& qn, int& rank, double& res, double& res_b) {
                const std::vector<Eigen::MatrixXd> N = exact ? rigid_jacobians(b, q_lin) : std::vector<Eigen::MatrixXd>{};
                const Eigen::MatrixXd* Gb = &m.boundary_G;
                const Eigen::MatrixXd* GbAinv = &S.GbAinv;
                const Eigen::LLT<Eigen::MatrixXd>* Sbb = &S.Sbb;
                if (exact && rb > 0) {
                    Gb_e = m.boundary_G;
                    apply_N(b, Gb_e, N);
                    GbAinv_e = ainv(S, Gb_e.transpose()).transpose();
                    Sbb_e.compute(GbAinv_e * Gb_e.transpose());
                    Gb = &Gb_e, GbAinv = &GbAinv_e, Sbb = &Sbb_e;
                }
                Eigen::VectorXd r_bb;
                if (rb > 0) r_bb = *Gb * (base.head(Q) - u_lin) + (m.boundary_G * q_lin) / cf.hq;  // G u - rhs_b
                Eigen::VectorXd mu_m;
                u = base;
                if (p > 0) {
                    for (int i = 0; i < nm; ++i) {
                        Eigen::Vector3d t;
                        manip_rows(b, *manips[i], q_lin, Gm.middleRows(3 * i, 3), t, frame_scale);
                        dm.segment<3>(3 * i) = t;
                    }
                    Gm_raw = Gm;
                    if (exact) apply_N(b, Gm.leftCols(Q), N);
                    const Eigen::VectorXd rhs_m = (dm - Gm_raw.leftCols(Q) * q_lin) / cf.hq + Gm.leftCols(Q) * u_lin;
                    Eigen::VectorXd r_m = Gm * base - rhs_m;
                    if (correct)
                        for (int i = 0; i < p; ++i)
                            if (eps[i] > 0) r_m[i] = 0;
                    const Eigen::MatrixXd AGm = ainv_gt(b, Iinv, Gm);
                    Eigen::MatrixXd T = Gm * AGm;
                    // Rank decisions relative to what the rows could do without the boundary rows: after
                    // the elimination below, a direction the boundary rows already fix leaves only
                    // rounding noise in T, which must read as "no freedom", not as a tiny pivot.
                    const double scale = T.diagonal().cwiseAbs().maxCoeff();
                    T.diagonal() += eps;
                    Eigen::VectorXd tr = r_m;
                    Eigen::MatrixXd X;  // S_bb^-1 S_bm
                    if (rb > 0) {
                        const Eigen::MatrixXd Sbm = *GbAinv * Gm.leftCols(Q).transpose();
                        X = Sbb->solve(Sbm);
                        T -= Sbm.transpose() * X;
                        tr -= X.transpose() * r_bb;
                    }
                    // The decomposition's threshold is relative to its own largest pivot (~ the largest
                    // column norm of T); set it so that pivots below 1e-10 * scale count as zero (and never
                    // below 1e-10 of the largest pivot, as before).
                    const double tmax = T.colwise().norm().maxCoeff();
                    Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
                    const double pv = w.pivot;
                    cod.setThreshold(tmax > pv * scale && tmax > 0 ? std::max(pv, pv * scale / tmax) : 1.0);
                    cod.compute(T);
                    mu_m = cod.solve(tr);
                    rank = static_cast<int>(cod.rank());
                    if (rb > 0) u.head(Q) -= GbAinv->transpose() * (Sbb->solve(r_bb) - X * mu_m);
                    u -= AGm * mu_m;
                } else if (rb > 0) {
                    u.head(Q) -= GbAinv->transpose() * Sbb->solve(r_bb);
                }
                // True misses at the q this pass reaches: position rows from the reconstructed node
                // (the backends' maths), orientation rows from the rows, boundary rows from G q.
                qn = q_move(b, exact, cf.hq, q_lin, u_lin, u);
                double r2 = 0;
                omiss.clear();
                for (int i = 0; i < nm; ++i) {
                    const Manip& c = *manips[i];
                    if (c.stiffness > 0) continue;
                    double e2;
                    if (c.kind == Manip::Kind::Position) {
                        const Eigen::Vector3d x = copy_position(b, qn, m.regions[c.region].copy_offset + c.local);
                        Eigen::Vector3d miss = x - b.desc.transform.inverse() * c.target;
                        // The frame's part, linear in its velocities as in the rows: h (V1 + W1 x r).
                        if (b.floating) miss += cf.hq * (Gm.block(3 * i, Q, 3, 6) * u.tail<6>());
                        e2 = miss.squaredNorm();
                    } else {
                        Eigen::Vector3d miss = Gm_raw.block(3 * i, 0, 3, Q) * qn - dm.segment<3>(3 * i);
                        if (b.floating) miss += cf.hq * (Gm_raw.block(3 * i, Q, 3, 6) * u.tail<6>());
                        e2 = miss.squaredNorm();
                        omiss.push_back(e2);
                    }
                    r2 += e2;
                }
                res = std::sqrt(r2);
                res_b = rb > 0 ? (m.boundary_G * qn).norm() : 0.0;
            };
            const int max_it = nonlinear ? std::max(1, b.desc.max_constraint_iterations) : 1;
            const double tol = b.desc.constraint_tolerance * (m.bbox_diagonal > 0 ? m.bbox_diagonal : 1.0);
            // First linearisation point: the state this step reaches if the velocity stays v0 (for
            // smooth motion the first pass then misses only by O(h^2 |dv| |dw|), one pass). Linear
            // rows do not depend on it: there the start of the step is used.
            Eigen::VectorXd u_lin = nonlinear ? Eigen::VectorXd(b.v) : Eigen::VectorXd(-cf.theta0 * b.v);
            Eigen::VectorXd q_lin = nonlinear ? q_of(b.v) : b.q, u = u_free, best_u, qn;
            double best = std::numeric_limits<double>::infinity(), prev = best;
            int best_rank = 0;
            for (int it = 0; it < max_it; ++it) {
                int rank = 0;
                double res = 0, res_b = 0;
                const Eigen::VectorXd base = u;
                pass(u_lin, q_lin, base, it > 0, u, qn, rank, res, res_b);
                ++iterations;
                const double tot = std::hypot(res, res_b);
                if (best_u.size() == 0 || tot < best || (std::isnan(best) && !std::isnan(tot))) {  // keep the best pass
                    best = tot;
                    best_u = u;
                    q1_solved = qn;
                    best_rank = rank;
                    orient_miss2 = omiss;
                    residual = res;
                }
                // Stop when met, when no longer converging (conflicting rows: least squares), or at the cap.
                // The boundary rows are met 1000x tighter: the interface stays as exact as before.
                const bool met = !(res > tol) && !(res_b > 1e-3 * tol);
                if (met || !(tot < 0.5 * prev)) break;
                prev = tot;
                u_lin = u.head(Q);
                q_lin = qn;
            }
            u1 = best_u;
            free -= std::min(hard_rows, best_rank);
            if (exact && rb > 0) w.Gb_e = std::move(Gb_e), w.Sbb_e = std::move(Sbb_e);
        }
        v1 = u1.head(Q);
        if (b.floating) V1 = u1.segment<3>(Q), W1 = u1.tail<3>();
    }
    w.h = h, w.hq = cf.hq, w.theta0 = cf.theta0;
    w.exact = exact;
    w.frame_in_kkt = frame_in_kkt;
    w.D = D;
    w.Rt = Rt;
    w.Iinv = Iinv;
    w.F_l = F_l, w.tau_l = tau_l;
    w.u1 = u1;
    w.u1.head(Q) = v1;
    if (b.floating) w.u1.segment<3>(Q) = V1, w.u1.tail<3>() = W1;
    w.q1 = q1_solved.size() ? q1_solved : q_of(v1);
    w.manips = manips;
    w.hard_rows = hard_rows, w.iterations = iterations, w.free = free;
    w.residual = residual;
    w.orient_miss2 = orient_miss2;
    w.contact = false;
    if (auto st = check_static_energy(b, manips, gravity_world, h, f, w); !st) return st;
    bound_nonlinear_energy(b, manips, gravity_world, f, w);
    return Status::ok();
}

Status commit_step(Body& b, StepWork& w) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    const double h = w.h;
    const Eigen::VectorXd& q1 = w.q1;
    const Eigen::VectorXd v1 = w.u1.head(Q);
    const Eigen::Vector3d V1 = b.floating ? Eigen::Vector3d(w.u1.segment<3>(Q)) : Eigen::Vector3d::Zero();
    const Eigen::Vector3d W1 = b.floating ? Eigen::Vector3d(w.u1.tail<3>()) : Eigen::Vector3d::Zero();
    const bool frame_in_kkt = w.frame_in_kkt || w.contact;
    const Eigen::Matrix3d& Rt = w.Rt;
    const Eigen::Vector3d& F_l = w.F_l;
    const Eigen::Vector3d& tau_l = w.tau_l;
    const auto& manips = w.manips;
    double residual = w.residual;
    if (!q1.allFinite() || !v1.allFinite() || !V1.allFinite() || !W1.allFinite())
        return Status::error("step: the solve produced non-finite values; state left unchanged");
    if (auto st = check_coordinates(b, q1, "step: the solve diverged"); !st) return st;
    if (w.hard_rows > 0)
        if (auto st = check_step_rotation(b, q1); !st) return st;
    if (b.floating) {
        Frame F = b.frame;  // committed only when finite
        if (frame_in_kkt) {
            F.V = Rt * V1;
            F.L = Rt * (F.inertia() * W1);  // the inertia W1 was solved with (I(q0): w.Iinv)
            F.p += h * F.V;
            // The KKT solve gave the momenta after the constraint and external impulses;
            // rotate with the exact torque-free flow of those momenta (as in free flight).
            free_rotor(F, h);
        } else {
            // Free flight: symplectic Euler for the centre of mass, kick-rotate-kick for the rotation.
            const Eigen::Vector3d Fw = Rt * F_l, tw = Rt * tau_l;
            F.V += h * Fw / m.frame_mass;
            F.p += h * F.V;
            F.L += 0.5 * h * tw;
            free_rotor(F, h);
            F.L += 0.5 * h * tw;
        }
        if (!F.p.allFinite() || !F.L.allFinite() || !F.R.coeffs().allFinite())
            return Status::error("step: the frame became non-finite; state left unchanged");
        b.frame = F;
        sync_transform(b);
    }
    for (const Manip* c : manips) c->stepped_target = c->target;
    b.q = q1;
    b.v = v1;
    // The frame turns with the inertia of the new shape (angular momentum kept): the kinetic
    // energy of the spin 1/2 L.I(q)^-1 L then pays for the centrifugal work on the modes.
    if (b.floating) set_frame_inertia(b);
    if (w.frame_in_kkt) {
        // Post-stabilisation: the rotation update R1 = R0 exp(h w1) drifts hard position
        // constraints by O(h^2 w^2 r) (the rows are linear in the rotation). Shift the frame
        // by the least-squares translation that removes that drift; velocities untouched,
        // so the correction injects no energy.
        Eigen::Vector3d shift = Eigen::Vector3d::Zero();
        int count = 0;
        for (const Manip* c : manips) {
            if (c->kind != Manip::Kind::Position || c->stiffness > 0) continue;
            shift += c->target - b.desc.transform * copy_position(b, m.regions[c->region].copy_offset + c->local);
            ++count;
        }
        if (count > 0) {
            b.frame.p += shift / count;
            sync_transform(b);
        }
        // Report what is left after the frame moved: hard position rows from the reconstructed
        // nodes in the world, orientation rows as solved.
        if (w.hard_rows > 0) {
            double r2 = 0;
            for (double e2 : w.orient_miss2) r2 += e2;
            for (const Manip* c : manips)
                if (c->kind == Manip::Kind::Position && c->stiffness <= 0)
                    r2 += (c->target - b.desc.transform * copy_position(b, m.regions[c->region].copy_offset + c->local)).squaredNorm();
            residual = std::sqrt(r2);
        }
    }
    b.last_residual = residual;
    b.last_boundary_residual = m.boundary_rank > 0 ? (m.boundary_G * q1).norm() : 0.0;
    b.last_iterations = w.iterations;
    b.last_relaxed = w.regularised;
    b.last_energy_bounded = w.energy_bounded;
    b.last_free_dofs = std::max(0, w.free);
    b.last_active = static_cast<int>(manips.size());
    return Status::ok();
}

Status step_body(Body& b, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h) {
    StepWork w;
    if (auto st = plan_step(b, manips, gravity_world, h, w); !st) return st;
    return commit_step(b, w);
}

Eigen::VectorXd q_step_from(const Body& b, const StepWork& w, const Eigen::VectorXd& ql, const Eigen::VectorXd& ul,
                            const Eigen::VectorXd& u) {
    return q_move(b, w.exact, w.hq, ql, ul, u);
}

Eigen::MatrixXd point_velocity_rows(const Body& b, StepWork& w, const std::vector<std::pair<int, double>>& copies) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    Eigen::MatrixXd rows = Eigen::MatrixXd::Zero(3, w.D);
    if (w.exact && w.N.size() != b.rigid.size()) w.N = rigid_jacobians(b, w.q1);
    Eigen::MatrixXd r3(3, w.D);
    Eigen::Vector3d t;
    for (const auto& [copy, weight] : copies) {
        if (weight == 0) continue;
        Manip c;
        c.kind = Manip::Kind::Position;
        c.region = m.copy_region[copy];
        c.local = m.copy_local[copy];
        c.node = m.regions[c.region].nodes[c.local];
        manip_rows(b, c, w.q1, r3, t, w.h / w.hq);
        if (w.exact) apply_N(b, r3, w.N, c.region);  // the rows have columns in the copy's region only
        rows += weight * r3;
    }
    // Displacement over the step per unit u is hq * rows (model space); as a velocity, / h; in the world, Rt.
    Eigen::MatrixXd out = (w.hq / w.h) * (w.Rt * rows);
    if (!b.floating) out.conservativeResize(3, Q);
    return out;
}

void sample_velocity_rows(const Body& b, StepWork& w, const ContactSampling& s, int k, const Eigen::Matrix3d& B,
                          Eigen::Ref<Eigen::MatrixXd> out) {
    // point_velocity_rows from the sample's gathered basis rows (contiguous 6 x k per copy; the
    // model's are strided), without per-copy temporaries of the manipulation-row builder.
    const Model& m = *b.model;
    const int Q = m.total_modes;
    if (w.exact && w.N.size() != b.rigid.size()) w.N = rigid_jacobians(b, w.q1);
    const double fs = w.h / w.hq;  // frame columns' scale, as manip_rows
    Eigen::Matrix<double, 3, Eigen::Dynamic> rows = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, w.D);
    Eigen::Matrix<double, 3, Eigen::Dynamic> J;
    for (const auto& c : s.rows[static_cast<size_t>(k)]) {
        const auto& R = m.regions[static_cast<size_t>(c.region)];
        const int kr = R.modes();
        Eigen::Vector3d uw = Eigen::Vector3d::Zero();
        if (kr > 0) {
            const Eigen::Map<const Eigen::VectorXd> qr(w.q1.data() + R.offset, kr);
            Eigen::Vector3d u, ww;
            for (int d = 0; d < 3; ++d) u[d] = c.rows.row(d).dot(qr), ww[d] = c.rows.row(3 + d).dot(qr);
            if (b.desc.warping) {
                J.noalias() = warp::W<double>(ww) * c.rows.topRows(3);
                J.noalias() += warp::dW_dw<double>(ww, u) * c.rows.bottomRows(3);
                uw = warp::apply_W<double>(ww, u);
            } else {
                J = c.rows.topRows(3);
                uw = u;
            }
            if (w.exact)
                for (size_t i = 0; i < b.rigid.size(); ++i)
                    if (b.rigid[i].region == c.region) J = (J * w.N[i]).eval();
            rows.middleCols(R.offset, kr) += c.weight * J;
        }
        if (b.floating) {
            const Eigen::Vector3d r = c.rest + uw - m.frame_com;
            rows.block<3, 3>(0, Q).diagonal().array() += c.weight * fs;
            rows.block<3, 3>(0, Q + 3) -= (c.weight * fs) * warp::skew<double>(r);
        }
    }
    const Eigen::Matrix3d M = (w.hq / w.h) * (B.transpose() * w.Rt);
    out.noalias() = M * rows.leftCols(out.cols());
}

Eigen::Vector3d point_start(const Body& b, const std::vector<std::pair<int, double>>& copies) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (const auto& [copy, weight] : copies)
        if (weight != 0) x += weight * copy_position(b, b.q, copy);
    return b.desc.transform * x;
}

Eigen::Vector3d end_world(const Body& b, const StepWork& w, const Eigen::Vector3d& x) {
    if (!b.floating) return b.desc.transform * x;
    // Frame at the end of the step, to first order as in the rows: p + h R V1, R (I + h [W1]x).
    const Model& m = *b.model;
    const int Q = m.total_modes;
    const Eigen::Vector3d V1 = w.u1.segment<3>(Q), W1 = w.u1.tail<3>();
    const Eigen::Vector3d r = x - m.frame_com;
    return b.frame.p + w.Rt * (w.h * V1 + r + w.h * W1.cross(r));
}

Eigen::Vector3d point_end(const Body& b, const StepWork& w, const std::vector<std::pair<int, double>>& copies) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (const auto& [copy, weight] : copies)
        if (weight != 0) x += weight * copy_position(b, w.q1, copy);
    return end_world(b, w, x);
}

Eigen::MatrixXd constrained_response(const Body& b, const StepWork& w, const Eigen::MatrixXd& Gc) {
    const Model& m = *b.model;
    const int Q = m.total_modes, D = static_cast<int>(Gc.cols());
    // Z = Z0 - A^-1 G^T S^+ G Z0, Z0 = A^-1 Gc^T, over the bilateral rows G = [G_b; G_m] at the
    // step's linearisation: S = G A^-1 G^T (+ compliance of soft rows) eliminated by blocks as in
    // plan_step: the boundary block S_bb (full rank) by its Cholesky factor (the cached one, or
    // for exact rigid parts the one plan_step built in its last pass), the manipulation rows by a
    // rank-revealing decomposition of their Schur complement (conflicting or redundant rows).
    Eigen::MatrixXd Z = ainv_gt(b, w.Iinv, Gc);
    const int rb = m.boundary_rank, nm = static_cast<int>(w.manips.size());
    const bool own_b = w.exact && rb > 0 && w.Gb_e.rows() == rb;
    const Eigen::MatrixXd& Gb = own_b ? w.Gb_e : m.boundary_G;
    const Eigen::LLT<Eigen::MatrixXd>& Sbb = own_b ? w.Sbb_e : b.schur.Sbb;
    Eigen::MatrixXd rb_rhs;  // G_b Z0
    if (rb > 0) rb_rhs = Gb * Z.topRows(Q);
    if (nm == 0) {
        if (rb > 0) Z.topRows(Q) -= ainv(b.schur, Gb.transpose() * Sbb.solve(rb_rhs));
        return Z;
    }
    Eigen::MatrixXd Gm(3 * nm, D);
    Eigen::VectorXd eps = Eigen::VectorXd::Zero(3 * nm);
    Eigen::MatrixXd r3(3, Q + (b.floating ? 6 : 0));
    Eigen::Vector3d t;
    for (int i = 0; i < nm; ++i) {
        manip_rows(b, *w.manips[i], w.q1, r3, t, w.h / w.hq);
        Gm.middleRows(3 * i, 3) = r3.leftCols(D);
        if (w.manips[i]->stiffness > 0) eps.segment<3>(3 * i).setConstant(1.0 / (w.h * w.hq * w.manips[i]->stiffness));
    }
    if (w.exact) apply_N(b, Gm.leftCols(Q), w.N.size() == b.rigid.size() ? w.N : rigid_jacobians(b, w.q1));
    const Eigen::MatrixXd AGm = ainv_gt(b, w.Iinv, Gm);
    Eigen::MatrixXd T = Gm * AGm;
    const double scale = T.diagonal().cwiseAbs().maxCoeff();
    T.diagonal() += eps;
    Eigen::MatrixXd rm = Gm * Z;
    Eigen::MatrixXd X;  // S_bb^-1 S_bm
    if (rb > 0) {
        const Eigen::MatrixXd Sbm = (own_b ? Eigen::MatrixXd(ainv(b.schur, Gb.transpose()).transpose()) : b.schur.GbAinv) * Gm.leftCols(Q).transpose();
        X = Sbb.solve(Sbm);
        T -= Sbm.transpose() * X;
        rm -= X.transpose() * rb_rhs;
    }
    Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
    const double tmax = T.colwise().norm().maxCoeff();
    cod.setThreshold(tmax > 1e-10 * scale && tmax > 0 ? std::max(1e-10, 1e-10 * scale / tmax) : 1.0);
    cod.compute(T);
    const Eigen::MatrixXd mu_m = cod.solve(rm);
    if (rb > 0) Z.topRows(Q) -= ainv(b.schur, Gb.transpose() * (Sbb.solve(rb_rhs) - X * mu_m));
    Z -= AGm * mu_m;
    return Z;
}

Status check_coordinates(Body& b, const Eigen::VectorXd& q, const std::string& where) {
    const Model& m = *b.model;
    if (b.q_limit.size() != m.regions.size()) {
        const double diag = m.bbox_diagonal > 0 ? m.bbox_diagonal : 1.0;
        b.q_limit.clear();
        for (const auto& R : m.regions) {
            double worst = 0;  // largest ||Phi_i||_F over the region's nodes
            for (int i = 0; i < R.local_nodes() && R.modes(); ++i) worst = std::max(worst, R.phi.middleRows(3 * i, 3).norm());
            b.q_limit.push_back(worst > 0 ? kMaxDisplacement * diag / worst : std::numeric_limits<double>::infinity());
        }
    }
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const auto& R = m.regions[r];
        const double n = q.segment(R.offset, R.modes()).norm();
        if (!(n <= b.q_limit[r]))
            return Status::error(where + ": region '" + R.name + "' coordinates of norm " + std::to_string(n) +
                                 " would displace nodes by more than " + std::to_string(kMaxDisplacement) +
                                 " bounding-box diagonals (limit " + std::to_string(b.q_limit[r]) + "); state left unchanged");
    }
    return Status::ok();
}

Status check_step_rotation(Body& b, const Eigen::VectorXd& q1) {
    const Model& m = *b.model;
    const double limit = b.desc.max_step_rotation;
    if (!b.desc.warping || !std::isfinite(limit)) return Status::ok();
    if (b.psi_bound.size() != m.regions.size()) {
        b.psi_bound.assign(m.regions.size(), 0.0);
        for (size_t r = 0; r < m.regions.size(); ++r) {
            const auto& R = m.regions[r];
            for (int i = 0; i < R.local_nodes() && R.modes(); ++i)
                b.psi_bound[r] = std::max(b.psi_bound[r], R.psi.middleRows(3 * i, 3).norm());
        }
    }
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const auto& R = m.regions[r];
        if (R.kind == RegionKind::Rigid || R.modes() == 0) continue;
        const Eigen::VectorXd dq = q1.segment(R.offset, R.modes()) - b.q.segment(R.offset, R.modes());
        if (!(b.psi_bound[r] * dq.norm() > limit)) continue;  // |Psi_i dq| <= ||Psi_i||_F |dq|: cheap, usually enough
        int worst = 0;
        double dw = 0;
        for (int i = 0; i < R.local_nodes(); ++i) {
            const double n = (R.psi.middleRows(3 * i, 3) * dq).norm();
            if (n > dw) dw = n, worst = i;
        }
        if (dw > limit) {
            std::ostringstream msg;
            msg << "step: region '" << R.name << "' node " << R.nodes[worst] << " would turn by " << std::setprecision(3) << dw
                << " rad in this step, more than max_step_rotation (" << limit
                << " rad): the step does not resolve it, and modal warping is singular where a node's rotation reaches 2 pi"
                   " (hard constraints held there diverge); state left unchanged. Soften or slow the constraints, take"
                   " smaller steps, or use the nonlinear tier with warping";
            return Status::error(msg.str());
        }
    }
    return Status::ok();
}

double rms_speed(const Body& b) {
    const Model& m = *b.model;
    double mass = 0;
    for (const auto& R : m.regions) mass += R.mass;
    double ke2 = b.v.squaredNorm();  // modal and rigid-part velocities: M-orthonormal, 2 KE = |v|^2
    if (b.floating) {
        ke2 += m.frame_mass * b.frame.V.squaredNorm() + b.frame.omega().dot(b.frame.L);
        mass = m.frame_mass;
    }
    return mass > 0 ? std::sqrt(std::max(0.0, ke2) / mass) : 0.0;
}

void apply_velocity_change(const Body& b, StepWork& w, const Eigen::VectorXd& du) {
    const Eigen::VectorXd u_old = w.u1;
    w.u1 += du;
    w.q1 = q_step_from(b, w, w.q1, u_old, w.u1);
    w.contact = true;
    w.N.clear();
}

}  // namespace hm::rt
