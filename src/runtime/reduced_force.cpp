// Force projection into the reduced space: f_hat = sum_i Phi_i^T R(w_i)^T f_i.
#include <Eigen/Eigenvalues>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "runtime/body.hpp"

namespace hm::rt {

Eigen::VectorXd reduced_force(const Body& body, const Eigen::Vector3d& g_in, const Eigen::Vector3d& accel,
                              const Eigen::Vector3d& omega) {
    const Model& m = *body.model;
    Eigen::VectorXd f = Eigen::VectorXd::Zero(m.total_modes);
    const bool warping = body.desc.warping;
    // Uniform body force per unit mass: gravity minus the frame's acceleration.
    const Eigen::Vector3d g = (body.desc.gravity ? g_in : Eigen::Vector3d::Zero()) - accel;
    const bool spin = omega.squaredNorm() > 0;
    const bool gravity = g.squaredNorm() > 0 || spin;
    // Point forces per copy, grouped per region.
    std::vector<std::vector<std::pair<int, Eigen::Vector3d>>> per(m.regions.size());
    for (const auto& [c, F] : body.forces) per[m.copy_region[c]].emplace_back(m.copy_local[c], F);
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const auto& R = m.regions[r];
        const int k = R.modes();
        if (k == 0 || (!gravity && per[r].empty())) continue;
        const Eigen::Map<const Eigen::VectorXd> qr(body.q.data() + R.offset, k);
        auto body_force = [&](const RegionModel& Rg, int i) -> Eigen::Vector3d {
            Eigen::Vector3d a = g;
            if (spin) a -= omega.cross(omega.cross(m.rest_positions[Rg.nodes[i]] - m.frame_com));
            return Rg.node_mass[i] * a;
        };
        if (gravity && !warping && !spin) {
            // Uniform acceleration without warping: precomputed projection (exact, double).
            f.segment(R.offset, k) += R.mass_phi * g;
            for (const auto& [l, F] : per[r]) f.segment(R.offset, k) += R.phi.middleRows<3>(3 * l).transpose() * F;
        } else if (gravity) {
            // Every node carries m_i a: stacked local forces R(w_i)^T f_i, then Phi^T. With
            // warping both passes stream the float interleaved basis (R(w) and the
            // projection to ~1e-7 relative); without warping the double basis is used.
            const int n = R.local_nodes();
            if (warping) {
                const Eigen::VectorXf y = R.basis_f * qr.cast<float>();
                Eigen::VectorXf fl = Eigen::VectorXf::Zero(6 * n);
                for (int i = 0; i < n; ++i)
                    fl.segment<3>(6 * i) =
                        warp::apply_RT<double>(y.segment<3>(6 * i + 3).cast<double>(), body_force(R, i)).cast<float>();
                for (const auto& [l, F] : per[r])
                    fl.segment<3>(6 * l) += warp::apply_RT<double>(R.psi.middleRows<3>(3 * l) * qr, F).cast<float>();
                f.segment(R.offset, k) += (R.basis_f.transpose() * fl).cast<double>();
            } else {
                Eigen::VectorXd fl(3 * n);
                for (int i = 0; i < n; ++i) fl.segment<3>(3 * i) = body_force(R, i);
                for (const auto& [l, F] : per[r]) fl.segment<3>(3 * l) += F;
                f.segment(R.offset, k) += R.phi.transpose() * fl;
            }
        } else {
            for (const auto& [l, F] : per[r]) {
                const Eigen::Vector3d Fl = warping ? warp::apply_RT<double>(R.psi.middleRows<3>(3 * l) * qr, F) : F;
                f.segment(R.offset, k) += R.phi.middleRows<3>(3 * l).transpose() * Fl;
            }
        }
    }
    return f;
}

void sync_transform(Body& b) {
    const Eigen::Matrix3d R = b.frame.R.toRotationMatrix();
    b.desc.transform.linear() = R;
    b.desc.transform.translation() = b.frame.p - R * b.model->frame_com;
}

void init_frame(Body& b, const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
    const Model& m = *b.model;
    Frame& F = b.frame;
    F.R = Eigen::Quaterniond(b.desc.transform.linear()).normalized();
    F.p = b.desc.transform * m.frame_com;
    F.V = v;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(m.frame_inertia);
    F.P = es.eigenvectors();
    if (F.P.determinant() < 0) F.P.col(2) *= -1;
    F.I = es.eigenvalues().cwiseMax(1e-300);
    const Eigen::Matrix3d R = F.R.toRotationMatrix();
    F.L = R * m.frame_inertia * (R.transpose() * w);
    sync_transform(b);
}

Eigen::Vector3d copy_position(const Body& b, int copy) { return copy_position(b, b.q, copy); }

Eigen::Vector3d copy_position(const Body& b, const Eigen::VectorXd& q, int copy) {
    const Model& m = *b.model;
    const auto& R = m.regions[m.copy_region[copy]];
    const int l = m.copy_local[copy];
    const Eigen::Vector3d X = m.rest_positions[R.nodes[l]];
    if (R.modes() == 0) return X;
    const Eigen::Map<const Eigen::VectorXd> qr(q.data() + R.offset, R.modes());
    const Eigen::Vector3d uL = R.phi.middleRows<3>(3 * l) * qr;
    return X + (b.desc.warping ? warp::apply_W<double>(Eigen::Vector3d(R.psi.middleRows<3>(3 * l) * qr), uL) : uL);
}

void copy_positions(const Body& body, std::vector<double>& out) {
    reconstruct_copies(*body.model, body.q.data(), body.desc.warping, out);
}

}  // namespace hm::rt
