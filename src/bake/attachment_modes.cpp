// Attachment modes of a deformable region next to rigid parts (component mode
// synthesis in the Craig-Bampton spirit, applied to the modal basis).
//
// A deformable region's vibration modes are computed with its interfaces free,
// so they know nothing about the rigid parts that will drive it: a knee that
// bends between two rigid bones is a combination of global modes that also
// swings the tail. The attachment shapes are the static equilibria
//     K_ff u_f = -K_fi u_i,   u_i = unit rigid motion of one rigid neighbour's shared nodes,
// with the nodes shared with the other rigid neighbours held at zero and the
// anchors fixed; the region tets touching the shared nodes move with them (see
// the "sleeve" below). Six per rigid neighbour (3 translations, 3 rotations about its
// centre). Rayleigh-Ritz over [vibration modes, attachment shapes] keeps the
// runtime's form: M-orthonormal, K-diagonal columns.
#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>

#include "bake/bake_internal.hpp"

namespace hm::baking {

Eigen::MatrixXd attachment_shapes(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                  const std::vector<Eigen::Vector3d>& X, const std::vector<std::array<int32_t, 4>>& tets,
                                  const std::vector<uint8_t>& anchored,
                                  const std::vector<std::vector<int>>& shared_nodes,
                                  const std::vector<Eigen::Vector3d>& centers, double shift) {
    const int n = static_cast<int>(X.size());
    const int nb = static_cast<int>(shared_nodes.size());
    if (nb == 0) return Eigen::MatrixXd(3 * n, 0);
    // Each neighbour's prescribed set: its shared nodes and every node of a region tet that
    // touches one (the "sleeve"). The sleeve moving rigidly makes the curl of those tets, and so
    // the node-averaged rotation Psi at every shared node, equal the neighbour's rotation: the
    // shape satisfies the fortified rows (position and rotation) at all shared nodes by
    // construction, instead of fighting the rotation rows at the constrained ones.
    std::vector<int> owner(n, -1);  // first neighbour whose sleeve holds the node
    {
        std::vector<int> shared_by(n, -1);
        for (int b = 0; b < nb; ++b)
            for (int i : shared_nodes[b])
                if (shared_by[i] < 0) shared_by[i] = b;
        for (int i = 0; i < n; ++i) owner[i] = shared_by[i];
        for (const auto& t : tets) {
            int b = -1;
            for (int a = 0; a < 4 && b < 0; ++a) b = shared_by[t[a]];
            if (b < 0) continue;
            for (int a = 0; a < 4; ++a)
                if (owner[t[a]] < 0) owner[t[a]] = b;
        }
    }
    std::vector<std::vector<int>> neighbour_nodes(nb);
    for (int i = 0; i < n; ++i)
        if (owner[i] >= 0) neighbour_nodes[owner[i]].push_back(i);
    // DOF classes: -1 fixed (anchor), -2 - b prescribed by neighbour b, >= 0 interior index.
    std::vector<int> cls(3 * n, 0);
    for (int i = 0; i < n; ++i)
        if (anchored[i])
            for (int c = 0; c < 3; ++c) cls[3 * i + c] = -1;
    for (int b = 0; b < nb; ++b)
        for (int i : neighbour_nodes[b])
            if (!anchored[i])
                for (int c = 0; c < 3; ++c) cls[3 * i + c] = -2 - b;
    std::vector<int> interior;
    for (int d = 0; d < 3 * n; ++d)
        if (cls[d] >= 0) {
            cls[d] = static_cast<int>(interior.size());
            interior.push_back(d);
        }
    const int ni = static_cast<int>(interior.size());
    Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3 * n, 6 * nb);
    // Prescribed values: unit rigid motions of each neighbour's shared nodes.
    for (int b = 0; b < nb; ++b)
        for (int i : neighbour_nodes[b]) {
            if (anchored[i]) continue;
            const Eigen::Vector3d r = X[i] - centers[b];
            for (int a = 0; a < 3; ++a) {
                U(3 * i + a, 6 * b + a) = 1.0;
                const Eigen::Vector3d e = Eigen::Vector3d::Unit(a).cross(r);
                U.block<3, 1>(3 * i, 6 * b + 3 + a) = e;
            }
        }
    if (ni == 0) return U;
    // K_ii (+ a tiny mass shift so that interior pieces no rigid part holds stay finite).
    std::vector<Eigen::Triplet<double>> tii;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(ni, 6 * nb);
    for (int col = 0; col < K.outerSize(); ++col) {
        for (Eigen::SparseMatrix<double>::InnerIterator it(K, col); it; ++it) {
            const int r = static_cast<int>(it.row()), c = static_cast<int>(it.col());
            if (cls[r] < 0) continue;
            if (cls[c] >= 0) tii.emplace_back(cls[r], cls[c], it.value());
            else if (cls[c] <= -2) rhs.row(cls[r]) -= it.value() * U.row(c);
        }
    }
    for (int col = 0; col < M.outerSize() && shift > 0; ++col)
        for (Eigen::SparseMatrix<double>::InnerIterator it(M, col); it; ++it) {
            const int r = static_cast<int>(it.row()), c = static_cast<int>(it.col());
            if (cls[r] >= 0 && cls[c] >= 0) tii.emplace_back(cls[r], cls[c], shift * it.value());
        }
    Eigen::SparseMatrix<double> Kii(ni, ni);
    Kii.setFromTriplets(tii.begin(), tii.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(Kii);
    if (ldlt.info() != Eigen::Success) return Eigen::MatrixXd(3 * n, 0);
    const Eigen::MatrixXd ui = ldlt.solve(rhs);
    if (ldlt.info() != Eigen::Success || !ui.allFinite()) return Eigen::MatrixXd(3 * n, 0);
    for (int j = 0; j < ni; ++j) U.row(interior[j]) = ui.row(j);
    return U;
}

Result<ElasticModes> enrich_modes(const Eigen::SparseMatrix<double>& K, const Eigen::SparseMatrix<double>& M,
                                  const Eigen::MatrixXd& rigid, const Eigen::MatrixXd& E, const Eigen::MatrixXd& U) {
    using R = Result<ElasticModes>;
    const Eigen::Index m = E.cols() + U.cols();
    Eigen::MatrixXd B(E.rows(), m);
    B << E, U;
    // M-orthogonal complement of the rigid modes (twice, for rounding).
    for (int pass = 0; pass < 2 && rigid.cols() > 0; ++pass) B -= rigid * (rigid.transpose() * (M * B));
    // M-orthonormalise through the Gram matrix; drop directions already spanned.
    const Eigen::MatrixXd MB = M * B;
    Eigen::MatrixXd G = B.transpose() * MB;
    G = 0.5 * (G + G.transpose());
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> gs(G);
    if (gs.info() != Eigen::Success) return R::failure("attachment modes: Gram eigen-solve failed");
    const double gmax = gs.eigenvalues().cwiseAbs().maxCoeff();
    std::vector<int> keep;
    for (Eigen::Index j = 0; j < m; ++j)
        if (gs.eigenvalues()[j] > 1e-10 * gmax) keep.push_back(static_cast<int>(j));
    Eigen::MatrixXd T(m, keep.size());
    for (size_t j = 0; j < keep.size(); ++j)
        T.col(j) = gs.eigenvectors().col(keep[j]) / std::sqrt(gs.eigenvalues()[keep[j]]);
    const Eigen::MatrixXd Bo = B * T;  // M-orthonormal
    Eigen::MatrixXd Kr = Bo.transpose() * (K * Bo);
    Kr = 0.5 * (Kr + Kr.transpose());
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ks(Kr);
    if (ks.info() != Eigen::Success) return R::failure("attachment modes: Rayleigh-Ritz eigen-solve failed");
    ElasticModes out;
    out.phi = Bo * ks.eigenvectors();  // ascending eigenvalues
    out.lambda = ks.eigenvalues();
    out.method = "vibration + attachment modes (Rayleigh-Ritz)";
    return out;
}

}  // namespace hm::baking
