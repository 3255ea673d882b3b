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

// Builds the rows (3 x Q) and target (3) of one manipulation constraint at the current state.
void manip_rows(const Body& b, const Manip& c, Eigen::Ref<Eigen::MatrixXd> rows, Eigen::Ref<Eigen::Vector3d> target) {
    const Model& m = *b.model;
    rows.setZero();
    if (c.kind == Manip::Kind::Position) {
        const auto& R = m.regions[c.region];
        const int k = R.modes();
        const Eigen::Matrix<double, 3, Eigen::Dynamic> phi = R.phi.middleRows(3 * c.local, 3);
        if (b.desc.warping && k) {
            const Eigen::Vector3d w = R.psi.middleRows(3 * c.local, 3) * b.q.segment(R.offset, k);
            rows.middleCols(R.offset, k) = warp::W<double>(w) * phi;  // W from the current state
        } else {
            rows.middleCols(R.offset, k) = phi;
        }
        const Eigen::Vector3d xm = b.desc.transform.inverse() * c.target;  // world -> model
        target = xm - m.rest_positions[c.node];
    } else if (c.kind == Manip::Kind::NodeOrientation) {
        const auto& R = m.regions[c.region];
        rows.middleCols(R.offset, R.modes()) = R.psi.middleRows(3 * c.local, 3);
        target = c.target;
    } else {
        const auto& R = m.regions[c.region];
        Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(3, R.modes());
        for (int i = 0; i < R.local_nodes(); ++i) mean += R.psi.middleRows(3 * i, 3);
        rows.middleCols(R.offset, R.modes()) = mean / std::max(1, R.local_nodes());
        target = c.target;
    }
}

}  // namespace

Status step_body(Body& b, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h) {
    const Model& m = *b.model;
    const int Q = m.total_modes;
    ensure_schur(b, h);
    const auto& S = b.schur;
    const Coeffs cf = coeffs(b.desc.integrator, h);
    const Eigen::Vector3d g_model = b.desc.transform.linear().transpose() * gravity_world;
    const Eigen::VectorXd f = reduced_force(b, g_model);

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

    // Constraint right-hand sides: G v1 = (c - G q0)/hq - theta0 G v0.
    const int rb = m.boundary_rank;
    const int p = 3 * static_cast<int>(manips.size());
    Eigen::MatrixXd Gm(p, Q);
    Eigen::VectorXd dm(p), eps = Eigen::VectorXd::Zero(p);
    for (int i = 0; i < static_cast<int>(manips.size()); ++i) {
        Eigen::Vector3d t;
        manip_rows(b, *manips[i], Gm.middleRows(3 * i, 3), t);
        dm.segment<3>(3 * i) = t;
        if (manips[i]->stiffness > 0) eps.segment<3>(3 * i).setConstant(1.0 / (h * cf.hq * manips[i]->stiffness));
    }
    Eigen::VectorXd mu_b, mu_m;
    double residual = 0;
    int free = Q - rb;
    if (rb > 0 || p > 0) {
        const Eigen::VectorXd rhs_b = -(m.boundary_G * b.q) / cf.hq - cf.theta0 * (m.boundary_G * b.v);
        const Eigen::VectorXd rhs_m = (dm - Gm * b.q) / cf.hq - cf.theta0 * (Gm * b.v);
        const Eigen::VectorXd r_b = m.boundary_G * v1 - rhs_b;  // S mu = G v* - rhs
        const Eigen::VectorXd r_m = Gm * v1 - rhs_m;
        if (p == 0) {
            mu_b = S.Sbb.solve(r_b);
        } else {
            const Eigen::MatrixXd GmAinv = Gm * S.Ainv.asDiagonal();
            Eigen::MatrixXd T = GmAinv * Gm.transpose();
            T.diagonal() += eps;
            Eigen::VectorXd tr = r_m;
            Eigen::MatrixXd X;  // S_bb^-1 S_bm
            if (rb > 0) {
                const Eigen::MatrixXd Sbm = S.GbAinv * Gm.transpose();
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
        Eigen::VectorXd corr = Eigen::VectorXd::Zero(Q);
        if (rb > 0) corr += S.GbAinv.transpose() * mu_b;
        if (p > 0) corr += (Gm * S.Ainv.asDiagonal()).transpose() * mu_m;
        v1 -= corr;
        if (p > 0) {
            // Residual of the hard manipulation rows, in model units (m / rad) at the end of the step.
            Eigen::VectorXd res = Gm * v1 - rhs_m;
            for (int i = 0; i < p; ++i)
                if (eps[i] > 0) res[i] = 0;
            residual = cf.hq * res.norm();
        }
    }
    const Eigen::VectorXd q1 = b.q + cf.hq * (cf.theta0 * b.v + v1);
    if (!q1.allFinite() || !v1.allFinite())
        return Status::error("step: the solve produced non-finite values; state left unchanged");
    b.q = q1;
    b.v = v1;
    b.last_residual = residual;
    b.last_free_dofs = std::max(0, free);
    b.last_active = static_cast<int>(manips.size());
    return Status::ok();
}

}  // namespace hm::rt
