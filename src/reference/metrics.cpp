// Accuracy metrics (see metrics.hpp).
#include "hybridmodal/metrics.hpp"

#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "hybridmodal/fem.hpp"

namespace hm::metrics {

double bbox_diagonal(const std::vector<Eigen::Vector3d>& points) {
    if (points.empty()) return 0;
    Eigen::Vector3d lo = points[0], hi = points[0];
    for (const auto& p : points) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    return (hi - lo).norm();
}

namespace {
Status check_pair(const Trajectory& a, const Trajectory& r, double diagonal, const char* what) {
    const std::string w = what;
    if (a.size() != r.size())
        return Status::error(w + ": " + std::to_string(a.size()) + " frames vs " + std::to_string(r.size()) +
                             " in the reference");
    if (!(diagonal > 0) || !std::isfinite(diagonal))
        return Status::error(w + ": diagonal must be finite and > 0");
    for (size_t f = 0; f < a.size(); ++f) {
        if (a[f].empty()) return Status::error(w + ": frame " + std::to_string(f) + " is empty");
        if (a[f].size() != r[f].size())
            return Status::error(w + ": frame " + std::to_string(f) + " has " + std::to_string(a[f].size()) +
                                 " nodes vs " + std::to_string(r[f].size()) + " in the reference");
    }
    return Status::ok();
}
}  // namespace

Result<TrajectoryError> trajectory_error(const Trajectory& a, const Trajectory& reference, double diagonal) {
    if (auto s = check_pair(a, reference, diagonal, "trajectory_error"); !s) return s;
    TrajectoryError out;
    const size_t nf = a.size();
    out.rms.resize(nf);
    out.max.resize(nf);
    for (size_t f = 0; f < nf; ++f) {
        double sq = 0, mx = 0;
        for (size_t i = 0; i < a[f].size(); ++i) {
            const double d2 = (a[f][i] - reference[f][i]).squaredNorm();
            sq += d2;
            mx = std::max(mx, d2);
        }
        out.rms[f] = std::sqrt(sq / static_cast<double>(a[f].size())) / diagonal;
        out.max[f] = std::sqrt(mx) / diagonal;
        out.max_rms = std::max(out.max_rms, out.rms[f]);
        out.max_max = std::max(out.max_max, out.max[f]);
        out.mean_rms += out.rms[f];
        out.mean_max += out.max[f];
    }
    if (nf) {
        out.mean_rms /= static_cast<double>(nf);
        out.mean_max /= static_cast<double>(nf);
    }
    return out;
}

Result<NodeError> node_error(const Trajectory& a, const Trajectory& reference, int node, double diagonal) {
    if (auto s = check_pair(a, reference, diagonal, "node_error"); !s) return s;
    NodeError out;
    for (size_t f = 0; f < a.size(); ++f) {
        if (node < 0 || node >= static_cast<int>(a[f].size()))
            return Result<NodeError>::failure("node_error: node " + std::to_string(node) + " out of range");
        const double e = (a[f][node] - reference[f][node]).norm() / diagonal;
        out.per_frame.push_back(e);
        out.max = std::max(out.max, e);
        out.mean += e;
    }
    if (!a.empty()) out.mean /= static_cast<double>(a.size());
    return out;
}

Result<BoundaryDeviation> boundary_deviation(const Model& model, const std::vector<double>& copies) {
    if (copies.size() != 3 * static_cast<size_t>(model.total_copies))
        return Result<BoundaryDeviation>::failure("boundary_deviation: need 3 x " +
                                                  std::to_string(model.total_copies) +
                                                  " copy coordinates, got " + std::to_string(copies.size()));
    if (!(model.bbox_diagonal > 0))
        return Result<BoundaryDeviation>::failure("boundary_deviation: model has no size");
    BoundaryDeviation out;
    double sq = 0;
    for (const auto& I : model.interfaces) {
        const auto& A = model.regions[I.region_a];
        const auto& B = model.regions[I.region_b];
        std::vector<uint8_t> is_c(I.nodes.size(), 0);
        for (int c : I.constrained)
            if (c >= 0 && c < static_cast<int>(is_c.size())) is_c[c] = 1;
        for (size_t k = 0; k < I.nodes.size(); ++k) {
            const size_t a = 3 * static_cast<size_t>(A.copy_offset + I.local_a[k]);
            const size_t b = 3 * static_cast<size_t>(B.copy_offset + I.local_b[k]);
            const Eigen::Vector3d d(copies[a] - copies[b], copies[a + 1] - copies[b + 1],
                                    copies[a + 2] - copies[b + 2]);
            const double e = d.norm() / model.bbox_diagonal;
            out.max = std::max(out.max, e);
            double& bucket = is_c[k] ? out.max_constrained : out.max_unconstrained;
            bucket = std::max(bucket, e);
            sq += e * e;
            ++out.nodes;
        }
    }
    if (out.nodes) out.rms = std::sqrt(sq / out.nodes);
    return out;
}

double mesh_volume(const std::vector<Eigen::Vector3d>& x, const std::vector<std::array<int32_t, 4>>& tets) {
    double v = 0;
    for (const auto& t : tets) v += fem::tet_volume({x[t[0]], x[t[1]], x[t[2]], x[t[3]]});
    return v;
}

double volume_change(const std::vector<Eigen::Vector3d>& rest, const std::vector<Eigen::Vector3d>& x,
                     const std::vector<std::array<int32_t, 4>>& tets) {
    return mesh_volume(x, tets) / mesh_volume(rest, tets) - 1.0;
}

Eigen::VectorXd model_frequencies(const RegionModel& region) {
    Eigen::VectorXd f(region.eigenvalues.size());
    for (Eigen::Index i = 0; i < f.size(); ++i)
        f[i] = std::sqrt(std::max(region.eigenvalues[i], 0.0)) / (2 * M_PI);
    return f;
}

namespace {
// y = (K - sigma M)^{-1} x for Spectra's shift-invert mode.
class ShiftInvertOp {
public:
    using Scalar = double;
    ShiftInvertOp(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M)
        : K_(K), M_(M) {}
    [[nodiscard]] Eigen::Index rows() const { return K_.rows(); }
    [[nodiscard]] Eigen::Index cols() const { return K_.cols(); }
    void set_shift(double sigma) {
        const Eigen::SparseMatrix<double> A = K_ - sigma * M_;
        llt_.compute(A);
        ok_ = llt_.info() == Eigen::Success;
    }
    void perform_op(const double* x_in, double* y_out) const {
        Eigen::Map<const Eigen::VectorXd> x(x_in, rows());
        Eigen::Map<Eigen::VectorXd> y(y_out, rows());
        y = llt_.solve(x);
    }
    [[nodiscard]] bool ok() const { return ok_; }

private:
    const Eigen::SparseMatrix<double>& K_;
    const Eigen::SparseMatrix<double>& M_;
    Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> llt_;
    bool ok_ = false;
};
}  // namespace

Result<Eigen::VectorXd> reference_frequencies(const Eigen::SparseMatrix<double>& K,
                                              const Eigen::SparseMatrix<double>& M,
                                              const std::vector<uint8_t>& anchored, int count) {
    using R = Result<Eigen::VectorXd>;
    const int n3 = static_cast<int>(K.rows());
    if (K.cols() != n3 || M.rows() != n3 || M.cols() != n3 || n3 % 3 != 0)
        return R::failure("reference_frequencies: K and M must be square, same size, 3n");
    if (!anchored.empty() && static_cast<int>(anchored.size()) * 3 != n3)
        return R::failure("reference_frequencies: anchored needs one flag per node");
    std::vector<Eigen::Triplet<double>> st;
    int nf = 0;
    for (int d = 0; d < n3; ++d)
        if (anchored.empty() || !anchored[d / 3]) st.emplace_back(d, nf++, 1.0);
    if (count <= 0 || count > nf)
        return R::failure("reference_frequencies: count must be in [1, " + std::to_string(nf) + "]");
    Eigen::SparseMatrix<double> S(n3, nf);
    S.setFromTriplets(st.begin(), st.end());
    const Eigen::SparseMatrix<double> Kf = S.transpose() * K * S, Mf = S.transpose() * M * S;
    Eigen::VectorXd lambda;
    if (nf <= 1200 || count + 2 >= nf) {
        Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(
            Eigen::MatrixXd(Kf), Eigen::MatrixXd(Mf), Eigen::EigenvaluesOnly);
        if (ges.info() != Eigen::Success)
            return R::failure("reference_frequencies: dense eigen solve failed");
        lambda = ges.eigenvalues().head(count);
    } else {
        ShiftInvertOp op(Kf, Mf);
        Spectra::SparseSymMatProd<double> bop(Mf);
        const double scale = Kf.diagonal().sum() / std::max(1e-300, Mf.diagonal().sum());
        const int ncv = std::min(nf, std::max(2 * count + 1, count + 20));
        Spectra::SymGEigsShiftSolver<ShiftInvertOp, Spectra::SparseSymMatProd<double>,
                                     Spectra::GEigsMode::ShiftInvert>
            eigs(op, bop, count, ncv, -1e-6 * scale);
        if (!op.ok()) return R::failure("reference_frequencies: factorisation of K - sigma M failed");
        std::mt19937_64 rng(4242);
        std::uniform_real_distribution<double> uni(-1.0, 1.0);
        Eigen::VectorXd v0(nf);
        for (int i = 0; i < nf; ++i) v0[i] = uni(rng);
        eigs.init(v0.data());
        eigs.compute(Spectra::SortRule::LargestMagn, 2000, 1e-12, Spectra::SortRule::SmallestAlge);
        if (eigs.info() != Spectra::CompInfo::Successful)
            return R::failure("reference_frequencies: Spectra shift-invert did not converge");
        lambda = eigs.eigenvalues();
        std::sort(lambda.data(), lambda.data() + lambda.size());
    }
    Eigen::VectorXd f(count);
    for (int i = 0; i < count; ++i) f[i] = std::sqrt(std::max(lambda[i], 0.0)) / (2 * M_PI);
    return f;
}

Eigen::VectorXd relative_errors(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double zero) {
    const Eigen::Index n = std::min(a.size(), b.size());
    Eigen::VectorXd e(n);
    for (Eigen::Index i = 0; i < n; ++i) {
        if (std::abs(b[i]) < zero)
            e[i] = std::abs(a[i]) < zero ? 0.0 : std::numeric_limits<double>::infinity();
        else
            e[i] = std::abs(a[i] - b[i]) / std::abs(b[i]);
    }
    return e;
}

}  // namespace hm::metrics
