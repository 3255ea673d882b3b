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
#include <Eigen/Dense>
#include <Eigen/QR>

#include "hybridmodal/warping.hpp"
#include "runtime/body.hpp"

namespace hm::rt {
namespace {

struct Coeffs {
    double hq, theta0;  // q1 = q0 + hq (theta0 v0 + v1)
};

Coeffs coeffs(Integrator in, double h) {
    return in == Integrator::Newmark ? Coeffs{h / 2, 1.0} : Coeffs{h, 0.0};
}

void ensure_schur(Body& b, double h) {
    auto& S = b.schur;
    const Model& m = *b.model;
    if (S.valid && S.h == h && S.alpha == b.desc.alpha && S.beta == b.desc.beta && S.integrator == b.desc.integrator)
        return;
    const int Q = m.total_modes;
    S.Ainv.resize(Q);
    for (const auto& R : m.regions)
        for (int j = 0; j < R.modes(); ++j) {
            const double lam = R.eigenvalues[j];
            const double c = b.desc.alpha + b.desc.beta * lam;
            const double a = b.desc.integrator == Integrator::Newmark ? 1 + h / 2 * c + h * h / 4 * lam : 1 + h * c + h * h * lam;
            S.Ainv[R.offset + j] = 1.0 / a;
        }
    S.GbAinv = m.boundary_G * S.Ainv.asDiagonal();
    if (m.boundary_rank > 0) S.Sbb.compute(S.GbAinv * m.boundary_G.transpose());
    S.h = h;
    S.alpha = b.desc.alpha;
    S.beta = b.desc.beta;
    S.integrator = b.desc.integrator;
    S.valid = true;
}

// Builds the rows (3 x D) and target (3) of one manipulation constraint at the current state.
// Columns: the Q modal coordinates, then (floating bodies) the frame's translation and
// rotation increments in model axes, scaled by `frame_scale` (= h / hq, see step_body).
void manip_rows(const Body& b, const Manip& c, Eigen::Ref<Eigen::MatrixXd> rows, Eigen::Ref<Eigen::Vector3d> target,
                double frame_scale) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    rows.setZero();
    const auto& R = m.regions[c.region];
    const int k = R.modes();
    if (c.kind == Manip::Kind::Position) {
        const Eigen::Matrix<double, 3, Eigen::Dynamic> phi = R.phi.middleRows(3 * c.local, 3);
        const Eigen::VectorXd qr = b.q.segment(R.offset, k);
        Eigen::Vector3d u = phi * qr;
        if (b.desc.warping && k) {
            const Eigen::Vector3d w = R.psi.middleRows(3 * c.local, 3) * qr;
            const Eigen::Matrix3d W = warp::W<double>(w);  // W from the current state
            rows.middleCols(R.offset, k) = W * phi;
            u = W * u;
        } else {
            rows.middleCols(R.offset, k) = phi;
        }
        const Eigen::Vector3d xm = b.desc.transform.inverse() * c.target;  // world -> model
        target = xm - m.rest_positions[c.node];
        if (b.floating) {
            // dx_model = dp + dtheta x (x_local - c)
            const Eigen::Vector3d r = m.rest_positions[c.node] + u - m.frame_com;
            rows.block<3, 3>(0, Q) = frame_scale * Eigen::Matrix3d::Identity();
            rows.block<3, 3>(0, Q + 3) = -frame_scale * warp::skew<double>(r);
        }
        return;
    }
    if (c.kind == Manip::Kind::NodeOrientation) {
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

}  // namespace

Status step_body(Body& b, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    const int D = Q + (b.floating ? 6 : 0);
    ensure_schur(b, h);
    const auto& S = b.schur;
    const Coeffs cf = coeffs(b.desc.integrator, h);
    const Eigen::Matrix3d Rt = b.desc.transform.linear();  // model -> world rotation
    const Eigen::Vector3d g_model = Rt.transpose() * gravity_world;

    // Floating frame: external force and torque (model axes), the frame's acceleration
    // and angular velocity for the inertial forces seen by the modes.
    Eigen::Vector3d F_l = Eigen::Vector3d::Zero(), tau_l = Eigen::Vector3d::Zero(), acc = Eigen::Vector3d::Zero(),
                    om = Eigen::Vector3d::Zero();
    if (b.floating) {
        if (b.desc.gravity) F_l += m.frame_mass * g_model;
        // Torque of the point forces about the com: only their nodes are reconstructed.
        for (const auto& [c, F] : b.forces) {
            F_l += F;
            tau_l += (copy_position(b, c) - m.frame_com).cross(F);
        }
        acc = F_l / m.frame_mass;
        om = Rt.transpose() * b.frame.omega();
    }
    const Eigen::VectorXd f = reduced_force(b, g_model, acc, om);

    Eigen::VectorXd lam(Q), C(Q);
    for (const auto& R : m.regions) lam.segment(R.offset, R.modes()) = R.eigenvalues;
    C = b.desc.alpha + b.desc.beta * lam.array();
    Eigen::VectorXd rhs;
    if (b.desc.integrator == Integrator::Newmark) {
        const Eigen::VectorXd a0 = f.array() - C.array() * b.v.array() - lam.array() * b.q.array();
        rhs = b.v + h / 2 * a0 + h / 2 * (f.array() - lam.array() * b.q.array() - h / 2 * lam.array() * b.v.array()).matrix();
    } else {
        rhs = b.v + h * (f.array() - lam.array() * b.q.array()).matrix();
    }
    Eigen::VectorXd v1 = S.Ainv.asDiagonal() * rhs;  // unconstrained velocity

    // Frame unknowns (model axes, at the start-of-step orientation): momentum balance
    // M V1 = M V0 + h F,  I w1 = I w0 + h tau  (world angular momentum L = R I w is the state).
    const bool frame_in_kkt = b.floating && !manips.empty();
    Eigen::Vector3d V1 = Eigen::Vector3d::Zero(), W1 = Eigen::Vector3d::Zero();
    Eigen::Matrix3d Iinv = Eigen::Matrix3d::Zero();
    if (frame_in_kkt) {
        Iinv = b.frame.P * b.frame.I.cwiseInverse().asDiagonal() * b.frame.P.transpose();
        V1 = Rt.transpose() * b.frame.V + h * F_l / m.frame_mass;
        W1 = Iinv * (Rt.transpose() * b.frame.L + h * tau_l);
    }
    const double frame_scale = h / cf.hq;  // frame pose moves by h * V1 while q moves by hq * (theta0 v0 + v1)

    const int rb = m.boundary_rank;
    const int p = 3 * static_cast<int>(manips.size());
    Eigen::MatrixXd Gm(p, D);
    Eigen::VectorXd dm(p), eps = Eigen::VectorXd::Zero(p);
    for (int i = 0; i < static_cast<int>(manips.size()); ++i) {
        Eigen::Vector3d t;
        manip_rows(b, *manips[i], Gm.middleRows(3 * i, 3), t, frame_scale);
        dm.segment<3>(3 * i) = t;
        if (manips[i]->stiffness > 0) eps.segment<3>(3 * i).setConstant(1.0 / (h * cf.hq * manips[i]->stiffness));
    }
    // A^-1 G^T for the manipulation rows (modal diagonal, frame blocks 1/M and I^-1).
    auto ainv_gt = [&](const Eigen::MatrixXd& G) {
        Eigen::MatrixXd out(D, G.rows());
        out.topRows(Q) = S.Ainv.asDiagonal() * G.leftCols(Q).transpose();
        if (b.floating) {
            out.middleRows(Q, 3) = G.middleCols(Q, 3).transpose() / m.frame_mass;
            out.bottomRows(3) = Iinv * G.rightCols(3).transpose();
        }
        return out;
    };
    double residual = 0;
    int free = Q - rb + (b.floating ? 6 : 0);
    if (rb > 0 || p > 0) {
        Eigen::VectorXd u1(D);
        u1.head(Q) = v1;
        if (b.floating) u1.segment<3>(Q) = V1, u1.tail<3>() = W1;
        const Eigen::VectorXd rhs_b = -(m.boundary_G * b.q) / cf.hq - cf.theta0 * (m.boundary_G * b.v);
        Eigen::VectorXd rhs_m = (dm - Gm.leftCols(Q) * b.q) / cf.hq - cf.theta0 * (Gm.leftCols(Q) * b.v);
        const Eigen::VectorXd r_b = m.boundary_G * v1 - rhs_b;  // S mu = G u* - rhs
        Eigen::VectorXd mu_b, mu_m;
        Eigen::MatrixXd AGm;
        if (p == 0) {
            mu_b = S.Sbb.solve(r_b);
        } else {
            const Eigen::VectorXd r_m = Gm * u1 - rhs_m;
            AGm = ainv_gt(Gm);
            Eigen::MatrixXd T = Gm * AGm;
            T.diagonal() += eps;
            Eigen::VectorXd tr = r_m;
            Eigen::MatrixXd X;  // S_bb^-1 S_bm
            if (rb > 0) {
                const Eigen::MatrixXd Sbm = S.GbAinv * Gm.leftCols(Q).transpose();
                X = S.Sbb.solve(Sbm);
                T -= Sbm.transpose() * X;
                tr -= X.transpose() * r_b;
            }
            Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
            const double scale = std::max(T.diagonal().cwiseAbs().maxCoeff(), 1e-300);
            cod.setThreshold(1e-10);
            cod.compute(T / scale);
            mu_m = cod.solve(tr) / scale;
            int hard_rank = 0;
            for (int i = 0; i < static_cast<int>(manips.size()); ++i)
                if (manips[i]->stiffness <= 0) hard_rank += 3;
            free -= std::min(hard_rank, static_cast<int>(cod.rank()));
            if (rb > 0) mu_b = S.Sbb.solve(r_b) - X * mu_m;
        }
        if (rb > 0) u1.head(Q) -= S.GbAinv.transpose() * mu_b;
        if (p > 0) u1 -= AGm * mu_m;
        v1 = u1.head(Q);
        if (b.floating) V1 = u1.segment<3>(Q), W1 = u1.tail<3>();
        if (p > 0) {
            // Residual of the hard manipulation rows, in model units (m / rad) at the end of the step.
            Eigen::VectorXd res = Gm * u1 - rhs_m;
            for (int i = 0; i < p; ++i)
                if (eps[i] > 0) res[i] = 0;
            residual = cf.hq * res.norm();
        }
    }
    const Eigen::VectorXd q1 = b.q + cf.hq * (cf.theta0 * b.v + v1);
    if (!q1.allFinite() || !v1.allFinite() || !V1.allFinite() || !W1.allFinite())
        return Status::error("step: the solve produced non-finite values; state left unchanged");
    if (b.floating) {
        Frame& F = b.frame;
        if (frame_in_kkt) {
            F.V = Rt * V1;
            F.L = Rt * (m.frame_inertia * W1);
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
        if (!F.p.allFinite() || !F.L.allFinite()) return Status::error("step: the frame became non-finite");
        sync_transform(b);
    }
    b.q = q1;
    b.v = v1;
    if (frame_in_kkt) {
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
    }
    b.last_residual = residual;
    b.last_free_dofs = std::max(0, free);
    b.last_active = static_cast<int>(manips.size());
    return Status::ok();
}

}  // namespace hm::rt
