// Exact rigid-body kinematics of rigid regions (see rigid_kinematics.hpp).
#include "runtime/rigid_kinematics.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <string>

#include "hybridmodal/warping.hpp"

namespace hm::rt {
namespace {

constexpr double kTwoPi = 6.283185307179586;

// The rotation vector of R nearest to `near` (tied) or the principal one (|theta| <= pi).
Eigen::Vector3d log_near(const Eigen::Matrix3d& R, const Eigen::Vector3d& near, bool tied) {
    const Eigen::AngleAxisd aa(R);
    const double phi = aa.angle();  // [0, pi]
    const Eigen::Vector3d a = aa.axis();
    if (!tied) return phi * a;
    if (phi < 1e-12) {
        // R = I: every 2 pi n along any axis; keep the direction of `near`.
        const double t0 = near.norm();
        const double n = std::round(t0 / kTwoPi);
        return n > 0 ? Eigen::Vector3d(near / t0 * (kTwoPi * n)) : Eigen::Vector3d(phi * a);
    }
    // All rotation vectors of R: a (phi + 2 pi n); the nearest to `near`.
    const double n = std::round((a.dot(near) - phi) / kTwoPi);
    return a * (phi + kTwoPi * n);
}

}  // namespace

Eigen::Matrix3d warp_inverse(const Eigen::Vector3d& theta) {
    const Eigen::Matrix3d W = warp::W<double>(theta);
    // W's singular values are 1 (along theta) and 2 |sin(t/2)| / t (twice, across): they
    // vanish at t = 2 pi n. Far from there the inverse is exact; within ~2 pi kWarpDamping
    // rad of it, damped least squares (what the warped flesh can follow, nothing more).
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(W, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Vector3d sv = svd.singularValues();
    if (sv.minCoeff() > 4 * kWarpDamping) return svd.matrixV() * sv.cwiseInverse().asDiagonal() * svd.matrixU().transpose();
    const Eigen::Vector3d damped = sv.cwiseQuotient((sv.array().square() + kWarpDamping * kWarpDamping).matrix());
    return svd.matrixV() * damped.asDiagonal() * svd.matrixU().transpose();
}

namespace {

void set_q(const RigidMap& g, const Eigen::Vector3d& theta, const Eigen::Vector3d& d, double* qr) {
    Eigen::Matrix<double, 6, 1> tt;
    tt.head<3>() = warp_inverse(theta) * d;  // t~ = W(theta)^-1 d
    tt.tail<3>() = theta;
    Eigen::Map<Eigen::VectorXd>(qr, g.k) = g.Lp * tt;
}

}  // namespace

Result<std::vector<RigidMap>> build_rigid_maps(const Model& m) {
    std::vector<RigidMap> out;
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const auto& R = m.regions[r];
        if (R.kind != RegionKind::Rigid || R.modes() == 0) continue;
        const std::string where = "region " + std::to_string(r) + " '" + R.name + "': ";
        RigidMap g;
        g.region = static_cast<int>(r);
        g.offset = R.offset;
        g.k = R.modes();
        g.c0 = R.center_of_mass;
        g.mass = R.mass;
        g.J = R.inertia;
        if (g.k > 6 || !(g.mass > 0)) return Result<std::vector<RigidMap>>::failure(where + "not a rigid basis (k > 6 or no mass)");
        // Omega from the (uniform) modal rotation, T from node 0, checked on every node.
        const Eigen::MatrixXd Om = R.psi.topRows(3);
        const Eigen::Vector3d r0 = m.rest_positions[R.nodes[0]] - g.c0;
        Eigen::MatrixXd T(3, g.k);
        for (int j = 0; j < g.k; ++j)
            T.col(j) = R.phi.block<3, 1>(0, j) - Eigen::Vector3d(Om.col(j)).cross(r0);
        const double scale = std::max(R.phi.cwiseAbs().maxCoeff(), 1e-300);
        double worst = 0;
        for (int i = 0; i < R.local_nodes(); ++i) {
            const Eigen::Vector3d ri = m.rest_positions[R.nodes[i]] - g.c0;
            for (int j = 0; j < g.k; ++j) {
                const Eigen::Vector3d p = T.col(j) + Eigen::Vector3d(Om.col(j)).cross(ri);
                worst = std::max(worst, (p - R.phi.block<3, 1>(3 * i, j)).norm());
                worst = std::max(worst, (R.psi.block<3, 1>(3 * i, j) - Om.col(j)).norm() * r0.norm());
            }
        }
        if (!(worst <= 1e-8 * scale))
            return Result<std::vector<RigidMap>>::failure(where + "its basis is not a rigid motion (off by " +
                                                          std::to_string(worst / scale) + " relative)");
        g.L.resize(6, g.k);
        g.L.topRows(3) = T;
        g.L.bottomRows(3) = Om;
        // Left inverse, rotation rows balanced by the radius of gyration (metres on both).
        const double ell = std::sqrt(std::max(g.J.trace() / g.mass, 1e-300));
        Eigen::Matrix<double, 6, 1> w2;
        w2 << 1, 1, 1, ell * ell, ell * ell, ell * ell;
        const Eigen::MatrixXd LtW = g.L.transpose() * w2.asDiagonal();
        g.Lp = (LtW * g.L).ldlt().solve(LtW);
        if (!g.Lp.allFinite()) return Result<std::vector<RigidMap>>::failure(where + "rank-deficient rigid basis");
        for (const auto& I : m.interfaces)
            if ((I.region_a == g.region || I.region_b == g.region) && !I.constrained.empty()) g.tied = true;
        g.tied = g.tied || m.floating;
        out.push_back(std::move(g));
    }
    return out;
}

RigidPose pose_of(const RigidMap& g, const double* qr) {
    const Eigen::Map<const Eigen::VectorXd> q(qr, g.k);
    const Eigen::Matrix<double, 6, 1> tt = g.L * q;
    RigidPose p;
    p.theta = tt.tail<3>();
    p.R = warp::R<double>(p.theta);
    p.d = warp::apply_W<double>(p.theta, Eigen::Vector3d(tt.head<3>()));
    return p;
}

void advance(const RigidMap& g, const double* qr0, const double* delta, double* qr1) {
    if (g.linear_now) {
        for (int j = 0; j < g.k; ++j) qr1[j] = qr0[j] + delta[j];
        return;
    }
    const RigidPose p0 = pose_of(g, qr0);
    const Eigen::Matrix<double, 6, 1> xi = g.L * Eigen::Map<const Eigen::VectorXd>(delta, g.k);
    const Eigen::Vector3d dV = xi.head<3>(), dw = xi.tail<3>();
    const Eigen::Matrix3d R1 = p0.R * warp::R<double>(dw);
    const Eigen::Vector3d d1 = p0.d + p0.R * warp::apply_W<double>(dw, dV);
    set_q(g, log_near(R1, p0.theta, g.tied), d1, qr1);
}

Eigen::MatrixXd jacobian(const RigidMap& g, const double* qr) {
    if (g.linear_now) return Eigen::MatrixXd::Identity(g.k, g.k);
    const Eigen::Map<const Eigen::VectorXd> q(qr, g.k);
    const Eigen::Matrix<double, 6, 1> tt = g.L * q;
    const Eigen::Vector3d theta = tt.tail<3>(), tq = tt.head<3>();
    const Eigen::Matrix3d Winv = warp_inverse(theta);
    const Eigen::Matrix3d WinvT = Winv.transpose();
    const Eigen::Matrix3d R = warp::R<double>(theta);
    // d theta = W^-T dw;  d t~ = W^-1 (R dV - dW/dw(theta, t~) d theta).
    Eigen::Matrix<double, 6, 6> M6 = Eigen::Matrix<double, 6, 6>::Zero();
    M6.block<3, 3>(0, 0) = Winv * R;
    M6.block<3, 3>(0, 3) = -Winv * warp::dW_dw<double>(theta, tq) * WinvT;
    M6.block<3, 3>(3, 3) = WinvT;
    return g.Lp * M6 * g.L;
}

Eigen::VectorXd gyroscopic_force(const RigidMap& g, const double* vr) {
    if (g.linear_now) return Eigen::VectorXd::Zero(g.k);
    const Eigen::Matrix<double, 6, 1> xi = g.L * Eigen::Map<const Eigen::VectorXd>(vr, g.k);
    const Eigen::Vector3d V = xi.head<3>(), w = xi.tail<3>();
    Eigen::Matrix<double, 6, 1> F;
    F.head<3>() = -g.mass * w.cross(V);
    F.tail<3>() = -w.cross(g.J * w);
    return g.L.transpose() * F;
}

bool update_singular_band(RigidMap& g, const double* qr, double* vr) {
    if (!g.tied) return false;
    const double t = (g.L.bottomRows(3) * Eigen::Map<const Eigen::VectorXd>(qr, g.k)).norm();
    const double n = std::round(t / kTwoPi);
    const double off = std::abs(t - kTwoPi * n);
    // Enter inside the band, leave a little outside it (no chattering at the edge).
    const bool in = n >= 1 && off < (g.linear_now ? kSingularBand + 0.05 : kSingularBand);
    if (in == g.linear_now) return false;
    RigidMap exact = g;
    exact.linear_now = false;
    const Eigen::MatrixXd N = jacobian(exact, qr);  // dq = N d(twist)
    Eigen::Map<Eigen::VectorXd> v(vr, g.k);
    if (in) v = N * v;                          // twist -> dq/dt
    else v = N.partialPivLu().solve(Eigen::VectorXd(v));  // dq/dt -> twist
    g.linear_now = in;
    return true;
}

}  // namespace hm::rt
