// Linear tetrahedron: volume, shape gradients, stiffness, consistent mass (part of the
// runtime: the nonlinear tier evaluates its elements at run time; fem.hpp).
#include <Eigen/Dense>

#include "hybridmodal/fem.hpp"

namespace hm::fem {

double tet_volume(const std::array<Eigen::Vector3d, 4>& x) {
    return (x[1] - x[0]).dot((x[2] - x[0]).cross(x[3] - x[0])) / 6.0;
}

Eigen::Matrix<double, 4, 3> shape_gradients(const std::array<Eigen::Vector3d, 4>& x) {
    Eigen::Matrix3d Dm;
    Dm.col(0) = x[1] - x[0];
    Dm.col(1) = x[2] - x[0];
    Dm.col(2) = x[3] - x[0];
    const Eigen::Matrix3d inv = Dm.inverse();  // rows: gradients of N1, N2, N3
    Eigen::Matrix<double, 4, 3> g;
    g.row(1) = inv.row(0);
    g.row(2) = inv.row(1);
    g.row(3) = inv.row(2);
    g.row(0) = -(g.row(1) + g.row(2) + g.row(3));
    return g;
}

std::pair<double, double> lame(double E, double nu) {
    const double mu = E / (2.0 * (1.0 + nu));
    const double lambda = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    return {lambda, mu};
}

// K_ab = V [ mu (g_a . g_b) I + mu g_b g_a^T + lambda g_a g_b^T ]
// (second derivative of V (mu eps:eps + lambda/2 tr(eps)^2) with eps the small strain).
Eigen::Matrix<double, 12, 12> tet_stiffness(const std::array<Eigen::Vector3d, 4>& x, double E, double nu) {
    const double V = std::abs(tet_volume(x));
    const auto g = shape_gradients(x);
    const auto [lambda, mu] = lame(E, nu);
    Eigen::Matrix<double, 12, 12> K;
    for (int a = 0; a < 4; ++a) {
        for (int b = 0; b < 4; ++b) {
            const Eigen::Vector3d ga = g.row(a).transpose(), gb = g.row(b).transpose();
            const Eigen::Matrix3d blk = mu * ga.dot(gb) * Eigen::Matrix3d::Identity() + mu * gb * ga.transpose() +
                                        lambda * ga * gb.transpose();
            K.block<3, 3>(3 * a, 3 * b) = V * blk;
        }
    }
    return K;
}

Eigen::Matrix4d tet_mass_consistent(double volume, double rho) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Constant(1.0);
    m.diagonal().setConstant(2.0);
    return m * (rho * std::abs(volume) / 20.0);
}

}  // namespace hm::fem
