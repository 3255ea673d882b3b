// hybridmodal — linear tetrahedral FEM (bake-time and reference code).
// One mathematical function per declaration; inputs in SI units.
#pragma once
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "hybridmodal/scene.hpp"

namespace hm::fem {

/// Signed volume of a tet [m^3] (positive when det[x1-x0, x2-x0, x3-x0] > 0).
double tet_volume(const std::array<Eigen::Vector3d, 4>& x);

/// Gradients of the 4 linear shape functions (rows) [1/m]; constant over the tet.
Eigen::Matrix<double, 4, 3> shape_gradients(const std::array<Eigen::Vector3d, 4>& x);

/// Lame parameters (lambda, mu) [Pa] of E [Pa], nu.
std::pair<double, double> lame(double E, double nu);

/// 12x12 element stiffness of an isotropic linear elastic tet; DOF order
/// (node0 x,y,z, node1 x,y,z, ...). Symmetric PSD with a 6-dim null space.
Eigen::Matrix<double, 12, 12> tet_stiffness(const std::array<Eigen::Vector3d, 4>& x, double E, double nu);

/// Consistent scalar mass matrix of a tet: rho V / 20 (1 + delta_ij) [kg].
Eigen::Matrix4d tet_mass_consistent(double volume, double rho);

/// Assembled matrices of a set of tets over n nodes (3n DOFs, node-major).
struct Assembly {
    Eigen::SparseMatrix<double> K;       ///< 3n x 3n stiffness [N/m]
    Eigen::SparseMatrix<double> M;       ///< 3n x 3n mass [kg] (consistent or lumped)
    Eigen::SparseMatrix<double> Ms;      ///< n x n scalar mass (M = Ms (x) I3)
    Eigen::VectorXd lumped;              ///< n lumped nodal masses [kg] (row sums)
};

/// Assembles K and M. `tets` index into `nodes`; `E`, `nu`, `rho` per tet.
/// Rigid tets may pass E = 0 (no stiffness).
Assembly assemble(const std::vector<Eigen::Vector3d>& nodes, const std::vector<std::array<int32_t, 4>>& tets,
                  const std::vector<double>& E, const std::vector<double>& nu, const std::vector<double>& rho,
                  bool lumped);

/// Node-averaged rotation operator C (3n x 3n): for a displacement field u,
/// (C u) at node i = volume-weighted mean over the node's tets of 1/2 curl(u).
Eigen::SparseMatrix<double> rotation_operator(const std::vector<Eigen::Vector3d>& nodes,
                                              const std::vector<std::array<int32_t, 4>>& tets);

}  // namespace hm::fem
