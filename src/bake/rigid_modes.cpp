// Rigid-body modes (translations, rotations about the centre of mass along the
// principal axes), restricted to what anchors allow, M-orthonormal.
#include <Eigen/Dense>
#include <numeric>

#include "bake/bake_internal.hpp"

namespace hm::baking {

std::vector<int> components(int n, const std::vector<std::array<int32_t, 4>>& tets, int* count) {
    std::vector<int> parent(n);
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](int a) {
        while (parent[a] != a) a = parent[a] = parent[parent[a]];
        return a;
    };
    for (const auto& t : tets)
        for (int a = 1; a < 4; ++a) parent[find(t[a])] = find(t[0]);
    std::vector<int> id(n, -1), comp(n);
    int c = 0;
    for (int i = 0; i < n; ++i) {
        const int root = find(i);
        if (id[root] < 0) id[root] = c++;
        comp[i] = id[root];
    }
    if (count) *count = c;
    return comp;
}

RigidModes rigid_modes(const std::vector<Eigen::Vector3d>& X, const Eigen::SparseMatrix<double>& Ms,
                       const std::vector<int>& subset, const std::vector<uint8_t>& anchored) {
    const int n = static_cast<int>(X.size());
    RigidModes out;
    std::vector<uint8_t> in(n, 0);
    for (int i : subset) in[i] = 1;
    // Mass, centre of mass and inertia from the (scalar) mass matrix restricted to the subset.
    Eigen::VectorXd ind = Eigen::VectorXd::Zero(n);
    for (int i : subset) ind[i] = 1.0;
    const Eigen::VectorXd mrow = Ms * ind;  // sum_j Ms_ij over j in subset
    double m = 0;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i : subset) {
        m += mrow[i];
        c += mrow[i] * X[i];
    }
    c /= m;
    Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
    for (int k = 0; k < Ms.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(Ms, k); it; ++it) {
            const int i = static_cast<int>(it.row()), j = static_cast<int>(it.col());
            if (!in[i] || !in[j]) continue;
            const Eigen::Vector3d a = X[i] - c, b = X[j] - c;
            J += it.value() * (a.dot(b) * Eigen::Matrix3d::Identity() - 0.5 * (a * b.transpose() + b * a.transpose()));
        }
    out.mass = m;
    out.com = c;
    out.inertia = J;
    // 6 generators (t, theta) about c, in the principal frame; the 6x6 rigid mass is diag(m, m, m, I1, I2, I3).
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(J);
    const Eigen::Matrix3d P = es.eigenvectors();
    Eigen::Matrix<double, 6, 6> gen = Eigen::Matrix<double, 6, 6>::Zero();  // columns: (t, theta)
    gen.block<3, 3>(0, 0) = Eigen::Matrix3d::Identity();
    gen.block<3, 3>(3, 3) = P;
    Eigen::Matrix<double, 6, 6> Mrig = Eigen::Matrix<double, 6, 6>::Zero();
    Mrig.block<3, 3>(0, 0) = m * Eigen::Matrix3d::Identity();
    Mrig.block<3, 3>(3, 3) = J;
    // Anchor constraints t + theta x (X_a - c) = 0 restrict the generator space.
    std::vector<int> anch;
    for (int i : subset)
        if (anchored[i]) anch.push_back(i);
    Eigen::MatrixXd N = gen;  // 6 x r basis of allowed (t, theta)
    if (!anch.empty()) {
        Eigen::MatrixXd C(3 * anch.size(), 6);
        for (size_t a = 0; a < anch.size(); ++a) {
            const Eigen::Vector3d d = X[anch[a]] - c;
            Eigen::Matrix3d dx;
            dx << 0, -d.z(), d.y(), d.z(), 0, -d.x(), -d.y(), d.x(), 0;
            C.block(3 * a, 0, 3, 3) = Eigen::Matrix3d::Identity();
            C.block(3 * a, 3, 3, 3) = -dx;  // theta x d = -d x theta
        }
        const double L = std::max(1e-300, std::sqrt(J.trace() / std::max(m, 1e-300)));
        C.rightCols(3) /= L;  // balance units before the rank decision
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(C, Eigen::ComputeFullV);
        const auto& s = svd.singularValues();
        int rank = 0;
        for (int i = 0; i < s.size(); ++i)
            if (s[i] > 1e-8 * s[0]) ++rank;
        if (rank >= 6) {  // fully held by its anchors: no rigid modes
            out.phi.setZero(3 * n, 0);
            out.rot.setZero(3, 0);
            return out;
        }
        Eigen::MatrixXd Nn = svd.matrixV().rightCols(6 - rank);
        Nn.bottomRows(3) /= L;
        N = Nn;
        // M-orthonormalise the allowed generators.
        if (N.cols() > 0) {
            const Eigen::MatrixXd G = N.transpose() * Mrig * N;
            Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eg(G);
            N = N * eg.eigenvectors() * eg.eigenvalues().cwiseMax(1e-300).cwiseSqrt().cwiseInverse().asDiagonal();
        }
    } else {
        for (int a = 0; a < 3; ++a) N.col(a) /= std::sqrt(m);
        for (int a = 0; a < 3; ++a) N.col(3 + a) /= std::sqrt(std::max(es.eigenvalues()[a], 1e-300));
    }
    const int r = static_cast<int>(N.cols());
    out.phi.setZero(3 * n, r);
    out.rot = N.bottomRows(3);
    for (int j = 0; j < r; ++j) {
        const Eigen::Vector3d t = N.col(j).head<3>(), th = N.col(j).tail<3>();
        for (int i : subset) out.phi.col(j).segment<3>(3 * i) = t + th.cross(X[i] - c);
    }
    return out;
}

}  // namespace hm::baking
