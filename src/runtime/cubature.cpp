// Cubature for the nonlinear tier (cubature.hpp).
//
// A = [g_e(q_p)] (columns: the tets' reduced forces over all training poses, each pose's rows
// scaled by 1 / |b_p|), b = sum_e A_e. Greedy: add the tet whose column points most along the
// residual, solve the non-negative least squares on the chosen ones (Lawson-Hanson on the normal
// equations), drop tets whose weight fell to zero, until |A w - b| <= tolerance |b|.
#include "runtime/cubature.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>

namespace hm::rt {
namespace {

// Lawson-Hanson active-set NNLS on the normal equations G w = c restricted to `set` (indices
// into G), warm-started at w (feasible). Elements whose weight reaches 0 leave the set.
void nnls(const Eigen::MatrixXd& G, const Eigen::VectorXd& c, std::vector<int>& set, std::vector<double>& w) {
    for (int guard = 0; guard < 4 * static_cast<int>(set.size()) + 8 && !set.empty(); ++guard) {
        const int s = static_cast<int>(set.size());
        Eigen::MatrixXd Gs(s, s);
        Eigen::VectorXd cs(s);
        for (int i = 0; i < s; ++i) {
            cs[i] = c[set[i]];
            for (int j = 0; j < s; ++j) Gs(i, j) = G(set[i], set[j]);
        }
        const Eigen::VectorXd z = Gs.ldlt().solve(cs);
        if (!z.allFinite()) return;
        if (z.minCoeff() > 0) {
            for (int i = 0; i < s; ++i) w[i] = z[i];
            return;
        }
        double alpha = 1;
        for (int i = 0; i < s; ++i)
            if (z[i] <= 0) alpha = std::min(alpha, w[i] / std::max(w[i] - z[i], 1e-300));
        std::vector<int> keep_set;
        std::vector<double> keep_w;
        for (int i = 0; i < s; ++i) {
            const double wi = w[i] + alpha * (z[i] - w[i]);
            if (wi > 1e-12 * (1 + std::abs(w[i]))) keep_set.push_back(set[i]), keep_w.push_back(wi);
        }
        set = std::move(keep_set);
        w = std::move(keep_w);
    }
}

}  // namespace

std::vector<RegionCubature> build_cubature(const Model& m, double tolerance, int max_samples, uint64_t seed, bool warped) {
    std::vector<RegionCubature> out(m.regions.size());
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> nd(0, 1);
    const double diag = m.bbox_diagonal > 0 ? m.bbox_diagonal : 1.0;
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const RegionModel& R = m.regions[r];
        const int k = R.modes(), ne = static_cast<int>(R.elements.size());
        if (R.kind != RegionKind::Deformable || k == 0 || ne == 0) continue;
        // Poses: enough rows to pin the weights down, at most ~1e7 numbers in A.
        const int P = std::max(4, std::min(32, static_cast<int>(1e7 / (static_cast<double>(k) * ne))));
        const int rows = P * k;
        Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, ne);
        static constexpr double kScale[4] = {0.02, 0.08, 0.2, 0.35};
        Eigen::VectorXd q(k), g(k);
        for (int p = 0; p < P; ++p) {
            q.setZero();
            for (int j = R.rigid_modes; j < k; ++j) q[j] = nd(rng) / std::sqrt(std::max(R.eigenvalues[j], 1e-300));
            double umax = 0;
            for (int l = 0; l < R.local_nodes(); ++l) umax = std::max(umax, (R.phi.middleRows(3 * l, 3) * q).norm());
            if (!(umax > 0)) continue;
            q *= kScale[p % 4] * diag / umax;
            for (int e = 0; e < ne; ++e) {
                g.setZero();
                add_element_force(m, R, R.elements[static_cast<size_t>(e)], q, 1.0, g, warped);
                A.block(p * k, e, k, 1) = g;
            }
            const double bn = A.middleRows(p * k, k).rowwise().sum().norm();
            if (bn > 0) A.middleRows(p * k, k) /= bn;
        }
        const Eigen::VectorXd b = A.rowwise().sum();
        const double bnorm = b.norm();
        RegionCubature& cub = out[r];
        cub.poses = P;
        if (!(bnorm > 0)) {
            for (int e = 0; e < ne; ++e) cub.samples.emplace_back(e, 1.0);
            continue;
        }
        const Eigen::VectorXd colnorm = A.colwise().norm();
        const Eigen::VectorXd Atb = A.transpose() * b;
        Eigen::MatrixXd G = Eigen::MatrixXd::Zero(ne, 0);  // columns: A^T A_s for the chosen s (lazily)
        std::vector<int> gcol(static_cast<size_t>(ne), -1);  // column of G for a tet, -1 none yet
        std::vector<int> set;
        std::vector<double> w;
        std::vector<uint8_t> banned(static_cast<size_t>(ne), 0);  // chosen once and dropped at once: no help
        const int cap = max_samples > 0 ? std::min(max_samples, ne) : ne;
        Eigen::VectorXd res = b;
        double err = 1;
        while (true) {
            err = res.norm() / bnorm;
            if (err <= tolerance || static_cast<int>(set.size()) >= cap) break;
            const Eigen::VectorXd corr = A.transpose() * res;
            int best = -1;
            double bv = 0;
            for (int e = 0; e < ne; ++e) {
                if (!(colnorm[e] > 0) || banned[static_cast<size_t>(e)] || std::find(set.begin(), set.end(), e) != set.end())
                    continue;
                const double v = corr[e] / colnorm[e];
                if (v > bv) bv = v, best = e;
            }
            if (best < 0) break;
            if (gcol[static_cast<size_t>(best)] < 0) {
                gcol[static_cast<size_t>(best)] = static_cast<int>(G.cols());
                G.conservativeResize(ne, G.cols() + 1);
                G.col(G.cols() - 1) = A.transpose() * A.col(best);
            }
            set.push_back(best);
            w.push_back(0.0);
            // Normal equations on the set: G_ss w = (A^T b)_s, solved non-negatively.
            const auto ns = static_cast<Eigen::Index>(set.size());
            Eigen::MatrixXd Gs(ns, ns);
            Eigen::VectorXd cs(ns);
            for (Eigen::Index i = 0; i < ns; ++i) {
                cs[i] = Atb[set[static_cast<size_t>(i)]];
                for (Eigen::Index j = 0; j < ns; ++j)
                    Gs(i, j) = G(set[static_cast<size_t>(i)], gcol[static_cast<size_t>(set[static_cast<size_t>(j)])]);
            }
            std::vector<int> local(set.size());
            for (size_t i = 0; i < set.size(); ++i) local[i] = static_cast<int>(i);
            std::vector<double> wl = w;
            nnls(Gs, cs, local, wl);
            std::vector<int> nset;
            std::vector<double> nw;
            for (size_t i = 0; i < local.size(); ++i) nset.push_back(set[static_cast<size_t>(local[i])]), nw.push_back(wl[i]);
            set = std::move(nset);
            w = std::move(nw);
            if (std::find(set.begin(), set.end(), best) == set.end()) banned[static_cast<size_t>(best)] = 1;
            res = b;
            for (size_t i = 0; i < set.size(); ++i) res -= w[i] * A.col(set[i]);
            if (set.empty()) break;
        }
        cub.training_error = err;
        for (size_t i = 0; i < set.size(); ++i) cub.samples.emplace_back(set[i], w[i]);
        std::sort(cub.samples.begin(), cub.samples.end());
    }
    return out;
}

}  // namespace hm::rt
