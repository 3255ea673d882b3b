// Modal derivatives (Barbic and James 2005) for the bake: the second-order static response of
// the co-rotational elastic force to pairs of vibration modes, and the Rayleigh-Ritz that
// appends them to a region's basis (modal_derivatives.cpp; scene.hpp RegionDesc::modal_derivatives).
#pragma once
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "bake/bake_internal.hpp"
#include "hybridmodal/status.hpp"

namespace hm::baking {

/// Second derivative at rest of the co-rotational elastic force (the reference's and the
/// nonlinear tier's: polar rotation R of F, f_e = -R K_e (R^T x_e - X_e)) along displacement
/// fields a and b (3n each, [m] per unit coordinate): d^2 f(X + s a + t b) / ds dt at s = t = 0,
/// 3n [N] per unit s, t. Exact (the second-order expansion of the polar decomposition),
/// symmetric in a and b. One material (E [Pa], nu) for every tet.
Eigen::VectorXd corotational_force_second_derivative(const std::vector<Eigen::Vector3d>& X,
                                                     const std::vector<std::array<int32_t, 4>>& tets, double E,
                                                     double nu, const Eigen::VectorXd& a, const Eigen::VectorXd& b);

/// The modal derivatives of the columns of `modes` (3n x m, M-orthonormal vibration modes, zero
/// on anchored DOFs): for i <= j, in the order (0,0), (0,1), ..., (0,m-1), (1,1), ...,
///     K D_ij = d^2 f / dq_i dq_j   on the free DOFs, anchored DOFs zero,
/// solved in the M-orthogonal complement of `rigid` (3n x r, M-orthonormal rigid-body modes; the
/// right-hand side loses its rigid part first). With rigid modes K is singular: the solve uses
/// K + s M, s = 1e-4 `lambda1` (the lowest elastic eigenvalue [1/s^2]), and iterative refinement
/// against K. Returns 3n x m (m + 1) / 2 [m per unit modal coordinate^2], or an error.
Result<Eigen::MatrixXd> modal_derivatives(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                          const Eigen::MatrixXd& rigid, const std::vector<Eigen::Vector3d>& X,
                                          const std::vector<std::array<int32_t, 4>>& tets, double E, double nu,
                                          const std::vector<uint8_t>& anchored, const Eigen::MatrixXd& modes,
                                          double lambda1);

/// Rayleigh-Ritz over span[E D] in the M-orthogonal complement of `rigid` (all 3n x .): every
/// column of D is M-normalised, then M-orthogonalised against the rigid modes, E and the kept
/// columns (classical Gram-Schmidt, twice); a column with less than 1e-7 of its M-norm left is
/// dropped (numerically dependent). The reduced problem (B^T K B) y = lambda (B^T M B) y is then
/// solved densely: M-orthonormal, K-diagonal columns with ascending eigenvalues [1/s^2].
/// `dropped` (optional): how many columns of D were dropped.
Result<ElasticModes> append_and_rediagonalise(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                              const Eigen::MatrixXd& rigid, const Eigen::MatrixXd& E,
                                              const Eigen::MatrixXd& D, int* dropped = nullptr);

}  // namespace hm::baking
