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

/// Static attachment shapes (3n x 6 per neighbour) of a region (local tets `tets`) whose
/// nodes `shared_nodes[b]` are shared with rigid neighbour b: those nodes and the nodes of
/// the region tets touching them follow a unit rigid motion (translations, then rotations
/// about centers[b]),
/// the other neighbours' nodes stay fixed, anchored DOFs are zero, the rest is
/// in static equilibrium (K + shift M, shift > 0 keeps unheld pieces finite).
/// See attachment_modes.cpp. Empty on a failed factorisation.
Eigen::MatrixXd attachment_shapes(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                  const std::vector<Eigen::Vector3d>& X, const std::vector<std::array<int32_t, 4>>& tets,
                                  const std::vector<uint8_t>& anchored,
                                  const std::vector<std::vector<int>>& shared_nodes,
                                  const std::vector<Eigen::Vector3d>& centers, double shift);

/// Rayleigh-Ritz over span[E U] in the M-orthogonal complement of `rigid` (all 3n x .):
/// M-orthonormal, K-diagonal columns with ascending eigenvalues; directions already
/// spanned are dropped.
Result<ElasticModes> enrich_modes(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                  const Eigen::MatrixXd& rigid, const Eigen::MatrixXd& E, const Eigen::MatrixXd& U);

/// Chooses up to `cap` well-spread nodes (farthest-point sampling) among `candidates`.
std::vector<int32_t> spread_subset(const std::vector<Eigen::Vector3d>& points, const std::vector<int32_t>& candidates,
                                   int cap);

/// Embeds points into the tet mesh: containing tet (distance 0), else a nearest one and the
/// exact distance to it [m]; `bary` are the point's barycentric coordinates in that tet
/// (extrapolated outside). Any containing tet for a point on a shared face or edge.
struct Embedded {
    int32_t tet = 0;
    std::array<double, 4> bary{};
    double distance = 0;
};
std::vector<Embedded> embed_points(const std::vector<Eigen::Vector3d>& nodes,
                                   const std::vector<std::array<int32_t, 4>>& tets,
                                   const std::vector<Eigen::Vector3d>& points);

}  // namespace hm::baking
