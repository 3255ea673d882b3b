// Generalised eigenproblem K phi = lambda M phi for the lowest elastic modes:
// Spectra shift-invert (sparse Cholesky of K - sigma M with sigma < 0, so the
// factorisation is never singular), deflated against the exact rigid modes;
// then Rayleigh-Ritz so that Phi^T M Phi = I and Phi^T K Phi = diag(lambda).
#include <Eigen/Dense>
#include <random>
#include <Eigen/SparseCholesky>
#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include "bake/bake_internal.hpp"

namespace hm::baking {
namespace {

// y = P (K - sigma M)^{-1} x with P = I - R R^T M: the M-orthogonal projector
// that removes the rigid subspace (an invariant subspace of (K - sigma M)^{-1} M),
// so Lanczos only sees elastic modes.
class DeflatedShiftInvert {
public:
    using Scalar = double;
    DeflatedShiftInvert(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                        const Eigen::MatrixXd& R)
        : K_(K), M_(M), R_(R), RtM_(R.transpose() * M) {}
    [[nodiscard]] Eigen::Index rows() const { return K_.rows(); }
    [[nodiscard]] Eigen::Index cols() const { return K_.cols(); }
    void set_shift(double sigma) {
        Eigen::SparseMatrix<double> A = K_ - sigma * M_;
        llt_.compute(A);
        ok_ = llt_.info() == Eigen::Success;
    }
    void perform_op(const double* x_in, double* y_out) const {
        Eigen::Map<const Eigen::VectorXd> x(x_in, rows());
        Eigen::Map<Eigen::VectorXd> y(y_out, rows());
        y = llt_.solve(x);
        if (R_.cols()) y -= R_ * (RtM_ * y);
    }
    [[nodiscard]] bool ok() const { return ok_; }

private:
    const Eigen::SparseMatrix<double>& K_;
    const Eigen::SparseMatrix<double>& M_;
    const Eigen::MatrixXd& R_;
    Eigen::MatrixXd RtM_;
    Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> llt_;
    bool ok_ = false;
};

// Rayleigh-Ritz on span(V) after removing the rigid part: returns M-orthonormal,
// K-diagonal vectors sorted by eigenvalue.
void rayleigh_ritz(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                   const Eigen::MatrixXd& R, Eigen::MatrixXd& V, Eigen::VectorXd& lambda) {
    if (R.cols()) V -= R * (R.transpose() * (M * V));
    const Eigen::MatrixXd Kr = V.transpose() * (K * V);
    const Eigen::MatrixXd Mr = V.transpose() * (M * V);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(0.5 * (Kr + Kr.transpose()),
                                                                  0.5 * (Mr + Mr.transpose()));
    lambda = ges.eigenvalues();
    V = V * ges.eigenvectors();
}

}  // namespace

Result<ElasticModes> elastic_modes(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                   const Eigen::MatrixXd& rigid, int count, bool dense) {
    const int n = static_cast<int>(K.rows());
    const int r = static_cast<int>(rigid.cols());
    ElasticModes out;
    if (count <= 0) {
        out.phi.resize(n, 0);
        out.lambda.resize(0);
        out.method = "none";
        return out;
    }
    if (count > n - r) return Result<ElasticModes>::failure("asked for more modes than free DOFs");
    // A scale for the shift: mean diagonal ratio ~ a typical (high) eigenvalue.
    const double scale = K.diagonal().sum() / std::max(1e-300, M.diagonal().sum());
    if (!(scale > 0) || !std::isfinite(scale)) return Result<ElasticModes>::failure("stiffness matrix is zero or not finite");
    const bool use_dense = dense || n <= 64 || count + 2 >= n - r;
    if (use_dense) {
        const Eigen::MatrixXd Kd(K), Md(M);
        Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(Kd, Md);
        if (ges.info() != Eigen::Success) return Result<ElasticModes>::failure("dense eigen solve failed");
        // Drop the r lowest (the rigid subspace, replaced by the exact modes), keep the next `count`.
        Eigen::MatrixXd V = ges.eigenvectors().middleCols(r, count);
        rayleigh_ritz(K, M, rigid, V, out.lambda);
        out.phi = V;
        out.method = "dense";
        return out;
    }
    DeflatedShiftInvert op(K, M, rigid);
    Spectra::SparseSymMatProd<double> bop(M);
    const int ncv = std::min(n - r, std::max(2 * count + 1, count + 20));
    const double sigma = -1e-6 * scale;
    Spectra::SymGEigsShiftSolver<DeflatedShiftInvert, Spectra::SparseSymMatProd<double>, Spectra::GEigsMode::ShiftInvert>
        eigs(op, bop, count, ncv, sigma);
    if (!op.ok()) return Result<ElasticModes>::failure("sparse Cholesky of K - sigma M failed (matrix not positive definite)");
    // Deterministic start vector (reproducible bakes), with the rigid part removed.
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    Eigen::VectorXd v0(n);
    for (int i = 0; i < n; ++i) v0[i] = uni(rng);
    if (r) v0 -= rigid * (rigid.transpose() * (M * v0));
    eigs.init(v0.data());
    eigs.compute(Spectra::SortRule::LargestMagn, 2000, 1e-12, Spectra::SortRule::SmallestAlge);
    if (eigs.info() != Spectra::CompInfo::Successful)
        return Result<ElasticModes>::failure("Spectra shift-invert did not converge");
    Eigen::MatrixXd V = eigs.eigenvectors();
    rayleigh_ritz(K, M, rigid, V, out.lambda);
    out.phi = V;
    out.method = "spectra-shift-invert";
    return out;
}

}  // namespace hm::baking
