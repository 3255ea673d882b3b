// Robust rotation part of a 3x3 deformation gradient (the full-space reference and the
// runtime's nonlinear tier use the same one).
#pragma once
#include <Eigen/Dense>

namespace hm::fem {

/// Rotation R of the polar decomposition F = R S, from an SVD F = U Sigma V^T:
/// R = U V^T, with the reflection fix: when det(U V^T) < 0 (an inverted or
/// flattened element) the singular vector of the smallest singular value is
/// negated, so that det(R) = +1 always. Degenerate F (rank < 3, even F = 0)
/// gives a proper rotation too (the identity for F = 0).
inline Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& F) {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d U = svd.matrixU();
    const Eigen::Matrix3d V = svd.matrixV();
    if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);  // singular values are sorted descending
    return U * V.transpose();
}

}  // namespace hm::fem
