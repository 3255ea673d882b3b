// Internal pieces of the bake (not part of the public API).
#pragma once
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "hybridmodal/model.hpp"
#include "hybridmodal/status.hpp"

namespace hm::baking {

/// Rigid-body modes of a set of nodes that are compatible with anchors.
/// Columns are M-orthonormal rigid displacement fields (3n rows, zero outside
/// `subset`), `rot` holds each column's rotation vector (constant over the field).
/// Unanchored: 3 translations + 3 rotations about the centre of mass along the
/// principal axes of inertia. Anchored: the anchor-compatible subspace.
struct RigidModes {
    Eigen::MatrixXd phi;   ///< 3n x r
    Eigen::MatrixXd rot;   ///< 3 x r
    double mass = 0;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
};
RigidModes rigid_modes(const std::vector<Eigen::Vector3d>& X, const Eigen::SparseMatrix<double>& Ms,
                       const std::vector<int>& subset, const std::vector<uint8_t>& anchored);

/// Connected components of a tet set over n local nodes: component id per node.
std::vector<int> components(int n, const std::vector<std::array<int32_t, 4>>& tets, int* count);

/// Lowest generalised eigenpairs K phi = lambda M phi on the free DOFs, in the
/// M-orthogonal complement of `rigid` (n_f x r, M-orthonormal, exact lambda = 0).
/// Returns k - r elastic modes (ascending), M-orthonormal, K-diagonal
/// (Rayleigh-Ritz), or an error. `dense`: solve densely (every mode).
struct ElasticModes {
    Eigen::MatrixXd phi;
    Eigen::VectorXd lambda;
    std::string method;
};
Result<ElasticModes> elastic_modes(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                   const Eigen::MatrixXd& rigid, int count, bool dense);

/// Chooses up to `cap` well-spread nodes (farthest-point sampling) among `candidates`.
std::vector<int32_t> spread_subset(const std::vector<Eigen::Vector3d>& points, const std::vector<int32_t>& candidates,
                                   int cap);

/// Embeds points into the tet mesh: containing tet, else the nearest one.
struct Embedded {
    int32_t tet = 0;
    std::array<double, 4> bary{};
    double distance = 0;
};
std::vector<Embedded> embed_points(const std::vector<Eigen::Vector3d>& nodes,
                                   const std::vector<std::array<int32_t, 4>>& tets,
                                   const std::vector<Eigen::Vector3d>& points);

}  // namespace hm::baking
