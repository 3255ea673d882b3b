// Reduced co-rotational elastic forces of the nonlinear tier (nonlinear_force.hpp).
//
// Per element, with y_a = R^T x_a - X_a and H = sum_a y_a g_a^T = R^T F - I, the rest element
// stiffness acts as (K_e y)_a = V sigma(H) g_a, sigma(H) = mu (H + H^T) + lambda tr(H) I (the
// linear tet of fem::tet_stiffness written without its 12 x 12 matrix). So the force on node a
// is -V R sigma(H) g_a, and the tangent's columns are the same map applied to R^T Phi_b.
#include "runtime/nonlinear_force.hpp"

#include <Eigen/Dense>

#include "model/polar.hpp"

namespace hm::rt {

double corotational_region(const Model& m, const RegionModel& R, const Eigen::Ref<const Eigen::VectorXd>& q,
                           Eigen::Ref<Eigen::VectorXd> f, Eigen::MatrixXd* K) {
    const int k = R.modes();
    f.setZero();
    if (K) K->setZero(k, k);
    double energy = 0;
    if (k == 0) return 0;
    Eigen::Matrix<double, 3, Eigen::Dynamic> P[4], T[4];
    for (int a = 0; a < 4; ++a) P[a].resize(3, k), T[a].resize(3, k);
    for (const TetElement& e : R.elements) {
        Eigen::Matrix3d F = Eigen::Matrix3d::Zero();
        for (int a = 0; a < 4; ++a) {
            const int l = e.local[a];
            const Eigen::Vector3d x = m.rest_positions[R.nodes[l]] + R.phi.middleRows(3 * l, 3) * q;
            F += x * e.g.row(a);
        }
        const Eigen::Matrix3d Rot = fem::polar_rotation(F);
        const Eigen::Matrix3d H = Rot.transpose() * F - Eigen::Matrix3d::Identity();
        const Eigen::Matrix3d Hs = 0.5 * (H + H.transpose());
        const double tr = H.trace();
        const Eigen::Matrix3d sigma = 2 * e.mu * Hs + e.lambda * tr * Eigen::Matrix3d::Identity();
        energy += e.volume * (e.mu * Hs.squaredNorm() + 0.5 * e.lambda * tr * tr);
        const Eigen::Matrix3d RS = e.volume * Rot * sigma;
        for (int a = 0; a < 4; ++a) {
            const int l = e.local[a];
            f.noalias() -= R.phi.middleRows(3 * l, 3).transpose() * (RS * e.g.row(a).transpose());
        }
        if (!K) continue;
        // Columns j: y_b = (R^T Phi_b) e_j, H_j = sum_b y_b g_b^T, (K_e y)_a = V sigma(H_j) g_a,
        // then K += sum_a (R^T Phi_a)^T (K_e y)_a.
        for (int a = 0; a < 4; ++a) P[a].noalias() = Rot.transpose() * R.phi.middleRows(3 * e.local[a], 3);
        for (int j = 0; j < k; ++j) {
            Eigen::Matrix3d Hj = Eigen::Matrix3d::Zero();
            for (int b = 0; b < 4; ++b) Hj += P[b].col(j) * e.g.row(b);
            const Eigen::Matrix3d sj =
                e.volume * (e.mu * (Hj + Hj.transpose()) + e.lambda * Hj.trace() * Eigen::Matrix3d::Identity());
            for (int a = 0; a < 4; ++a) T[a].col(j) = sj * e.g.row(a).transpose();
        }
        for (int a = 0; a < 4; ++a) K->noalias() += P[a].transpose() * T[a];
    }
    if (K) *K = 0.5 * (*K + K->transpose());  // symmetric up to rounding
    return energy;
}

}  // namespace hm::rt
