// Modal derivatives (Barbic and James 2005) of a deformable region's vibration modes, for the
// nonlinear tier (issue 13; docs/ACCURACY.md, "Nonlinear tier: route study"): the linear modes
// of a slender part lock under the co-rotational force (a bending mode turned by theta
// stretches fibres by theta^2 / 2); the derivatives D_ij = K^-1 d^2 f / dq_i dq_j hold the
// quadratic shortening and through-thickness terms. The bake appends them and re-diagonalises,
// so the basis stays M-orthonormal with a diagonal rest stiffness (every tier uses it as is).
//
// The second derivative of the force is the exact one of the co-rotational element (polar
// rotation R of F = R S, first Piola stress P = R (2 mu (S - I) + lambda tr(S - I) I)
// = 2 mu (F - R) + lambda tr(S - I) R), from the second-order polar decomposition at F = I + H,
// e = sym H, w = skew H:
//     R = I + w + w^2 / 2 - (w e + e w) / 2,   tr(S - I) = tr e + (w : w) / 2,
//     P = 2 mu e + lambda tr(e) I + mu (w e + e w - w^2) + lambda (tr(e) w + (w : w) / 2 I) + O(H^3).
// Note: it is NOT the St. Venant-Kirchhoff one (Green strain): the two agree for pure rotations
// (e = 0) but differ in the e-dependent quadratic terms.
#include "bake/modal_derivatives.hpp"

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <cmath>
#include <string>

#include "hybridmodal/fem.hpp"

namespace hm::baking {

Eigen::VectorXd corotational_force_second_derivative(const std::vector<Eigen::Vector3d>& X,
                                                     const std::vector<std::array<int32_t, 4>>& tets, double E,
                                                     double nu, const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    const auto [lambda, mu] = fem::lame(E, nu);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(a.size());
    for (const auto& t : tets) {
        const std::array<Eigen::Vector3d, 4> x{X[t[0]], X[t[1]], X[t[2]], X[t[3]]};
        const double V = std::abs(fem::tet_volume(x));  // [m^3]
        const Eigen::Matrix<double, 4, 3> g = fem::shape_gradients(x);  // rows [1/m]
        Eigen::Matrix3d HA = Eigen::Matrix3d::Zero(), HB = Eigen::Matrix3d::Zero();  // displacement gradients
        for (int n = 0; n < 4; ++n) {
            HA += a.segment<3>(3 * t[n]) * g.row(n);
            HB += b.segment<3>(3 * t[n]) * g.row(n);
        }
        const Eigen::Matrix3d eA = 0.5 * (HA + HA.transpose()), wA = 0.5 * (HA - HA.transpose());
        const Eigen::Matrix3d eB = 0.5 * (HB + HB.transpose()), wB = 0.5 * (HB - HB.transpose());
        // d^2 P / ds dt of P(I + s HA + t HB) [Pa]: the polarised quadratic term above.
        const Eigen::Matrix3d P2 = mu * (wA * eB + eB * wA + wB * eA + eA * wB - wA * wB - wB * wA) +
                                   lambda * (eA.trace() * wB + eB.trace() * wA +
                                             (wA.cwiseProduct(wB)).sum() * Eigen::Matrix3d::Identity());
        for (int n = 0; n < 4; ++n) f.segment<3>(3 * t[n]) -= V * (P2 * g.row(n).transpose());  // f_n = -V P g_n
    }
    return f;
}

Result<Eigen::MatrixXd> modal_derivatives(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                          const Eigen::MatrixXd& rigid, const std::vector<Eigen::Vector3d>& X,
                                          const std::vector<std::array<int32_t, 4>>& tets, double E, double nu,
                                          const std::vector<uint8_t>& anchored, const Eigen::MatrixXd& modes,
                                          double lambda1) {
    using R = Result<Eigen::MatrixXd>;
    const int n = static_cast<int>(X.size());
    const int m = static_cast<int>(modes.cols());
    if (modes.rows() != 3 * n || rigid.rows() != 3 * n || K.rows() != 3 * n || M.rows() != 3 * n)
        return R::failure("modal derivatives: size mismatch");
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(3 * n, m * (m + 1) / 2);
    if (m == 0) return D;
    std::vector<int> free_dofs;
    for (int i = 0; i < n; ++i)
        if (anchored.empty() || !anchored[static_cast<size_t>(i)])
            for (int c = 0; c < 3; ++c) free_dofs.push_back(3 * i + c);
    const int nf = static_cast<int>(free_dofs.size());
    std::vector<Eigen::Triplet<double>> sel;
    for (int j = 0; j < nf; ++j) sel.emplace_back(free_dofs[static_cast<size_t>(j)], j, 1.0);
    Eigen::SparseMatrix<double> S(3 * n, nf);
    S.setFromTriplets(sel.begin(), sel.end());
    const Eigen::SparseMatrix<double> Kf = S.transpose() * K * S, Mf = S.transpose() * M * S;
    const Eigen::MatrixXd Rf = S.transpose() * rigid;
    const Eigen::MatrixXd MRf = Mf * Rf;
    const bool singular = Rf.cols() > 0;
    const double shift = singular ? 1e-4 * lambda1 : 0.0;  // [1/s^2]
    if (singular && !(shift > 0)) return R::failure("modal derivatives: no positive elastic eigenvalue for the shift");
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
    if (singular) {
        const Eigen::SparseMatrix<double> A = Kf + shift * Mf;
        ldlt.compute(A);
    } else {
        ldlt.compute(Kf);
    }
    if (ldlt.info() != Eigen::Success) return R::failure("modal derivatives: factorisation of the stiffness failed");
    int col = 0;
    for (int i = 0; i < m; ++i)
        for (int j = i; j < m; ++j, ++col) {
            const Eigen::VectorXd h = corotational_force_second_derivative(X, tets, E, nu, modes.col(i), modes.col(j));
            Eigen::VectorXd g = S.transpose() * h;  // [N] per unit q_i q_j
            if (singular) g -= MRf * (Rf.transpose() * g);  // no rigid part: K u = g is solvable
            Eigen::VectorXd u = ldlt.solve(g);
            if (singular) {
                // (K + s M) u = g leaves an error of s/(lambda + s) <= 1e-4 per elastic component;
                // refine against K (each pass multiplies it by at most 1e-4; two reach round-off),
                // staying M-orthogonal to the rigid modes.
                u -= Rf * (MRf.transpose() * u);
                for (int pass = 0; pass < 2; ++pass) {
                    u += ldlt.solve(g - Kf * u);
                    u -= Rf * (MRf.transpose() * u);
                }
            }
            if (ldlt.info() != Eigen::Success || !u.allFinite())
                return R::failure("modal derivatives: the solve for (" + std::to_string(i) + ", " + std::to_string(j) +
                                  ") failed");
            D.col(col) = S * u;
        }
    return D;
}

Result<ElasticModes> append_and_rediagonalise(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                              const Eigen::MatrixXd& rigid, const Eigen::MatrixXd& E,
                                              const Eigen::MatrixXd& D, int* dropped) {
    using R = Result<ElasticModes>;
    const Eigen::Index n3 = E.rows(), total = E.cols() + D.cols();
    // Orthonormal so far: the rigid modes (kept out of the result), then E and the kept D.
    Eigen::MatrixXd U(n3, rigid.cols() + total), MU(n3, rigid.cols() + total);
    Eigen::Index k = 0;
    auto append = [&](Eigen::VectorXd v, bool may_drop) {
        Eigen::VectorXd Mv = M * v;
        const double before = std::sqrt(std::max(0.0, v.dot(Mv)));
        if (!(before > 0) || !std::isfinite(before)) return false;
        v /= before;
        for (int pass = 0; pass < 2 && k > 0; ++pass) {
            const Eigen::VectorXd c = MU.leftCols(k).transpose() * v;
            v -= U.leftCols(k) * c;
        }
        Mv = M * v;
        const double after = std::sqrt(std::max(0.0, v.dot(Mv)));
        if (may_drop && !(after > 1e-7)) return false;
        if (!(after > 0)) return false;
        U.col(k) = v / after;
        MU.col(k) = Mv / after;
        ++k;
        return true;
    };
    for (Eigen::Index j = 0; j < rigid.cols(); ++j) {
        U.col(k) = rigid.col(j);
        MU.col(k) = M * rigid.col(j);
        ++k;
    }
    const Eigen::Index r = k;
    for (Eigen::Index j = 0; j < E.cols(); ++j)
        if (!append(E.col(j), false)) return R::failure("modal derivatives: a vibration mode lies in the span of the others");
    int drop = 0;
    for (Eigen::Index j = 0; j < D.cols(); ++j)
        if (!append(D.col(j), true)) ++drop;
    if (dropped) *dropped = drop;
    const Eigen::MatrixXd B = U.middleCols(r, k - r);
    Eigen::MatrixXd Kr = B.transpose() * (K * B), Mr = B.transpose() * MU.middleCols(r, k - r);
    Kr = 0.5 * (Kr + Kr.transpose());
    Mr = 0.5 * (Mr + Mr.transpose());
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(Kr, Mr);
    if (ges.info() != Eigen::Success) return R::failure("modal derivatives: the reduced eigen-solve failed");
    ElasticModes out;
    out.phi = B * ges.eigenvectors();  // ascending eigenvalues, Y^T Mr Y = I
    out.lambda = ges.eigenvalues();
    out.method = "vibration modes + modal derivatives (Rayleigh-Ritz)";
    return out;
}

}  // namespace hm::baking
