// Force projection into the reduced space: f_hat = sum_i Phi_i^T R(w_i)^T f_i.
#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "runtime/body.hpp"

namespace hm::rt {

Eigen::VectorXd reduced_force(const Body& body, const Eigen::Vector3d& g) {
    const Model& m = *body.model;
    Eigen::VectorXd f = Eigen::VectorXd::Zero(m.total_modes);
    const bool warping = body.desc.warping;
    const bool gravity = body.desc.gravity && g.squaredNorm() > 0;
    // Point forces per copy, grouped per region.
    std::vector<std::vector<std::pair<int, Eigen::Vector3d>>> per(m.regions.size());
    for (const auto& [c, F] : body.forces) per[m.copy_region[c]].emplace_back(m.copy_local[c], F);
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const auto& R = m.regions[r];
        const int k = R.modes();
        if (k == 0 || (!gravity && per[r].empty())) continue;
        const Eigen::Map<const Eigen::VectorXd> qr(body.q.data() + R.offset, k);
        if (gravity) {
            // Every node carries m_i g: form the stacked local forces, one transposed GEMV.
            Eigen::VectorXd fl(3 * R.local_nodes());
            if (warping) {
                const Eigen::VectorXd w = R.psi * qr;
                for (int i = 0; i < R.local_nodes(); ++i)
                    fl.segment<3>(3 * i) = warp::apply_RT<double>(w.segment<3>(3 * i), R.node_mass[i] * g);
            } else {
                for (int i = 0; i < R.local_nodes(); ++i) fl.segment<3>(3 * i) = R.node_mass[i] * g;
            }
            for (const auto& [l, F] : per[r])
                fl.segment<3>(3 * l) += warping ? warp::apply_RT<double>(R.psi.middleRows<3>(3 * l) * qr, F) : F;
            f.segment(R.offset, k) += R.phi.transpose() * fl;
        } else {
            for (const auto& [l, F] : per[r]) {
                const Eigen::Vector3d Fl = warping ? warp::apply_RT<double>(R.psi.middleRows<3>(3 * l) * qr, F) : F;
                f.segment(R.offset, k) += R.phi.middleRows<3>(3 * l).transpose() * Fl;
            }
        }
    }
    return f;
}

void copy_positions(const Body& body, std::vector<double>& out) {
    reconstruct_copies(*body.model, body.q.data(), body.desc.warping, out);
}

}  // namespace hm::rt
