// Full-space linear FEM with backward Euler (reference solver).
#include <Eigen/SparseCholesky>

#include "hybridmodal/fem.hpp"
#include "hybridmodal/reference.hpp"

namespace hm::reference {

struct LinearFem::Factor {
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
};

LinearFem::LinearFem(const TetMesh& mesh, const Desc& d) : alpha_(d.alpha), beta_(d.beta), factor_(std::make_unique<Factor>()) {
    const auto A = fem::assemble(mesh.nodes, mesh.tets, d.E, d.nu, d.rho, d.lumped);
    K_ = A.K;
    M_ = A.M;
    lumped_ = A.lumped;
    const int n = static_cast<int>(mesh.nodes.size());
    std::vector<Eigen::Triplet<double>> t;
    int j = 0;
    for (int i = 0; i < n; ++i)
        if (d.anchored.empty() || !d.anchored[i])
            for (int c = 0; c < 3; ++c) t.emplace_back(3 * i + c, j++, 1.0);
    S_.resize(3 * n, j);
    S_.setFromTriplets(t.begin(), t.end());
    u_ = Eigen::VectorXd::Zero(3 * n);
    v_ = Eigen::VectorXd::Zero(3 * n);
}

LinearFem::~LinearFem() = default;

void LinearFem::step(double h, const Eigen::VectorXd& f) {
    if (h != h_) {
        const Eigen::SparseMatrix<double> C = alpha_ * M_ + beta_ * K_;
        const Eigen::SparseMatrix<double> A = M_ + h * C + h * h * K_;
        const Eigen::SparseMatrix<double> Af = S_.transpose() * A * S_;
        factor_->ldlt.compute(Af);
        h_ = h;
    }
    const Eigen::VectorXd rhs = M_ * v_ + h * (f - K_ * u_);
    const Eigen::VectorXd vf = factor_->ldlt.solve(S_.transpose() * rhs);
    v_ = S_ * vf;
    u_ += h * v_;
}

}  // namespace hm::reference
