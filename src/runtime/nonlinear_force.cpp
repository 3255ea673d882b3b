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

namespace {

// F, its polar rotation, H = R^T F - I and the stress sigma(H) of element e at q.
struct ElementState {
    Eigen::Matrix3d F, R, sigma;
    double energy = 0;  // V (mu |sym H|^2 + lambda/2 tr(H)^2) [J]
};

ElementState element_state(const Model& m, const RegionModel& Rg, const TetElement& e, const Eigen::Ref<const Eigen::VectorXd>& q) {
    ElementState s;
    s.F.setZero();
    for (int a = 0; a < 4; ++a) {
        const int l = e.local[a];
        const Eigen::Vector3d x = m.rest_positions[Rg.nodes[l]] + Rg.phi.middleRows(3 * l, 3) * q;
        s.F += x * e.g.row(a);
    }
    s.R = fem::polar_rotation(s.F);
    const Eigen::Matrix3d H = s.R.transpose() * s.F - Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d Hs = 0.5 * (H + H.transpose());
    const double tr = H.trace();
    s.sigma = 2 * e.mu * Hs + e.lambda * tr * Eigen::Matrix3d::Identity();
    s.energy = e.volume * (e.mu * Hs.squaredNorm() + 0.5 * e.lambda * tr * tr);
    return s;
}

}  // namespace

void add_element_force(const Model& m, const RegionModel& R, const TetElement& e, const Eigen::Ref<const Eigen::VectorXd>& q,
                       double w, Eigen::Ref<Eigen::VectorXd> f) {
    const ElementState s = element_state(m, R, e, q);
    const Eigen::Matrix3d RS = w * e.volume * s.R * s.sigma;
    for (int a = 0; a < 4; ++a) f.noalias() -= R.phi.middleRows(3 * e.local[a], 3).transpose() * (RS * e.g.row(a).transpose());
}

double corotational_region(const Model& m, const RegionModel& R, const Eigen::Ref<const Eigen::VectorXd>& q,
                           Eigen::Ref<Eigen::VectorXd> f, Eigen::MatrixXd* K, const ElementSamples* samples) {
    const int k = R.modes();
    f.setZero();
    if (K) K->setZero(k, k);
    double energy = 0;
    if (k == 0) return 0;
    Eigen::Matrix<double, 3, Eigen::Dynamic> P[4], T[4];
    for (int a = 0; a < 4; ++a) P[a].resize(3, k), T[a].resize(3, k);
    const size_t n = samples ? samples->size() : R.elements.size();
    for (size_t i = 0; i < n; ++i) {
        const TetElement& e = R.elements[samples ? static_cast<size_t>((*samples)[i].first) : i];
        const double w = samples ? (*samples)[i].second : 1.0;
        const ElementState s = element_state(m, R, e, q);
        energy += w * s.energy;
        const Eigen::Matrix3d RS = w * e.volume * s.R * s.sigma;
        for (int a = 0; a < 4; ++a) f.noalias() -= R.phi.middleRows(3 * e.local[a], 3).transpose() * (RS * e.g.row(a).transpose());
        if (!K) continue;
        // Columns j: y_b = (R^T Phi_b) e_j, H_j = sum_b y_b g_b^T, (K_e y)_a = V sigma(H_j) g_a,
        // then K += w sum_a (R^T Phi_a)^T (K_e y)_a.
        for (int a = 0; a < 4; ++a) P[a].noalias() = s.R.transpose() * R.phi.middleRows(3 * e.local[a], 3);
        const double wv = w * e.volume;
        for (int j = 0; j < k; ++j) {
            Eigen::Matrix3d Hj = Eigen::Matrix3d::Zero();
            for (int b = 0; b < 4; ++b) Hj += P[b].col(j) * e.g.row(b);
            const Eigen::Matrix3d sj = wv * (e.mu * (Hj + Hj.transpose()) + e.lambda * Hj.trace() * Eigen::Matrix3d::Identity());
            for (int a = 0; a < 4; ++a) T[a].col(j) = sj * e.g.row(a).transpose();
        }
        for (int a = 0; a < 4; ++a) K->noalias() += P[a].transpose() * T[a];
    }
    if (K) *K = 0.5 * (*K + K->transpose());  // symmetric up to rounding
    return energy;
}

}  // namespace hm::rt
