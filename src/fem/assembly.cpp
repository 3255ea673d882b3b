// Global assembly of stiffness and mass, and the node-averaged rotation operator.
#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include "hybridmodal/fem.hpp"

namespace hm::fem {

Assembly assemble(const std::vector<Eigen::Vector3d>& nodes, const std::vector<std::array<int32_t, 4>>& tets,
                  const std::vector<double>& E, const std::vector<double>& nu, const std::vector<double>& rho,
                  bool lumped) {
    const int n = static_cast<int>(nodes.size());
    std::vector<Eigen::Triplet<double>> kt, mt;
    kt.reserve(tets.size() * 144);
    mt.reserve(tets.size() * 16);
    for (size_t e = 0; e < tets.size(); ++e) {
        const auto& t = tets[e];
        const std::array<Eigen::Vector3d, 4> x{nodes[t[0]], nodes[t[1]], nodes[t[2]], nodes[t[3]]};
        if (E[e] > 0) {
            const auto Ke = tet_stiffness(x, E[e], nu[e]);
            for (int a = 0; a < 4; ++a)
                for (int b = 0; b < 4; ++b)
                    for (int i = 0; i < 3; ++i)
                        for (int j = 0; j < 3; ++j)
                            kt.emplace_back(3 * t[a] + i, 3 * t[b] + j, Ke(3 * a + i, 3 * b + j));
        }
        const Eigen::Matrix4d Me = tet_mass_consistent(tet_volume(x), rho[e]);
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) mt.emplace_back(t[a], t[b], Me(a, b));
    }
    Assembly out;
    out.K.resize(3 * n, 3 * n);
    out.K.setFromTriplets(kt.begin(), kt.end());
    out.Ms.resize(n, n);
    out.Ms.setFromTriplets(mt.begin(), mt.end());
    out.lumped = out.Ms * Eigen::VectorXd::Ones(n);
    if (lumped) {
        std::vector<Eigen::Triplet<double>> d;
        for (int i = 0; i < n; ++i) d.emplace_back(i, i, out.lumped[i]);
        out.Ms.setZero();
        out.Ms.setFromTriplets(d.begin(), d.end());
    }
    std::vector<Eigen::Triplet<double>> m3;
    m3.reserve(out.Ms.nonZeros() * 3);
    for (int k = 0; k < out.Ms.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(out.Ms, k); it; ++it)
            for (int c = 0; c < 3; ++c) m3.emplace_back(3 * it.row() + c, 3 * it.col() + c, it.value());
    out.M.resize(3 * n, 3 * n);
    out.M.setFromTriplets(m3.begin(), m3.end());
    return out;
}

// Per tet: w = 1/2 curl u = 1/2 sum_a g_a x u_a; node value = volume-weighted mean.
Eigen::SparseMatrix<double> rotation_operator(const std::vector<Eigen::Vector3d>& nodes,
                                              const std::vector<std::array<int32_t, 4>>& tets) {
    const int n = static_cast<int>(nodes.size());
    Eigen::VectorXd vsum = Eigen::VectorXd::Zero(n);
    std::vector<double> vol(tets.size());
    for (size_t e = 0; e < tets.size(); ++e) {
        const auto& t = tets[e];
        vol[e] = std::abs(tet_volume({nodes[t[0]], nodes[t[1]], nodes[t[2]], nodes[t[3]]}));
        for (int a = 0; a < 4; ++a) vsum[t[a]] += vol[e];
    }
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(tets.size() * 4 * 4 * 6);
    for (size_t e = 0; e < tets.size(); ++e) {
        const auto& t = tets[e];
        const auto g = shape_gradients({nodes[t[0]], nodes[t[1]], nodes[t[2]], nodes[t[3]]});
        for (int i = 0; i < 4; ++i) {       // receiving node
            const double wgt = 0.5 * vol[e] / vsum[t[i]];
            for (int a = 0; a < 4; ++a) {   // contributing node: [g_a]x u_a
                const Eigen::Vector3d ga = g.row(a).transpose();
                const int r = 3 * t[i], c = 3 * t[a];
                trip.emplace_back(r + 0, c + 1, -wgt * ga.z());
                trip.emplace_back(r + 0, c + 2, wgt * ga.y());
                trip.emplace_back(r + 1, c + 0, wgt * ga.z());
                trip.emplace_back(r + 1, c + 2, -wgt * ga.x());
                trip.emplace_back(r + 2, c + 0, -wgt * ga.y());
                trip.emplace_back(r + 2, c + 1, wgt * ga.x());
            }
        }
    }
    Eigen::SparseMatrix<double> C(3 * n, 3 * n);
    C.setFromTriplets(trip.begin(), trip.end());
    return C;
}

}  // namespace hm::fem
