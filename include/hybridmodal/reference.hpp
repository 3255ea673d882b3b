// hybridmodal — full-space reference solvers (for accuracy measurements, not the fast path).
#pragma once
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "hybridmodal/mesh.hpp"
#include "hybridmodal/scene.hpp"

namespace hm::reference {

/// Full-space linear FEM, backward Euler:
///   (M + hC + h^2 K) v1 = M v0 + h (f - K u0),  u1 = u0 + h v1,  C = alpha M + beta K,
/// on every node of the mesh; anchored nodes are fixed (Dirichlet). One sparse
/// LDLT factorisation per time step size.
class LinearFem {
public:
    struct Desc {
        std::vector<double> E, nu, rho;      ///< per tet
        std::vector<uint8_t> anchored;       ///< per node
        bool lumped = false;
        double alpha = 0, beta = 0;
    };
    LinearFem(const TetMesh& mesh, const Desc& desc);
    ~LinearFem();
    /// One step with nodal forces f (3n, [N]).
    void step(double h, const Eigen::VectorXd& f);
    [[nodiscard]] const Eigen::VectorXd& displacement() const { return u_; }  ///< 3n [m]
    [[nodiscard]] const Eigen::VectorXd& velocity() const { return v_; }
    [[nodiscard]] const Eigen::VectorXd& lumped_mass() const { return lumped_; }  ///< n [kg]
    [[nodiscard]] const Eigen::SparseMatrix<double>& K() const { return K_; }
    [[nodiscard]] const Eigen::SparseMatrix<double>& M() const { return M_; }

private:
    struct Factor;
    Eigen::SparseMatrix<double> K_, M_, S_;  // S_: free-DOF selection (3n x nf)
    Eigen::VectorXd u_, v_, lumped_;
    double alpha_, beta_, h_ = -1;
    std::unique_ptr<Factor> factor_;
};

}  // namespace hm::reference
