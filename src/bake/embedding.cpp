// Render-surface embedding: barycentric coordinates of each point in its tet
// (the containing one, else the nearest), found through a uniform grid.
#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "bake/bake_internal.hpp"

namespace hm::baking {
namespace {

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                    const Eigen::Vector3d& c) {
    const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

std::array<double, 4> barycentric(const std::array<Eigen::Vector3d, 4>& x, const Eigen::Vector3d& p) {
    Eigen::Matrix3d D;
    D << x[1] - x[0], x[2] - x[0], x[3] - x[0];
    const Eigen::Vector3d l = D.partialPivLu().solve(p - x[0]);
    return {1.0 - l.sum(), l[0], l[1], l[2]};
}

}  // namespace

std::vector<Embedded> embed_points(const std::vector<Eigen::Vector3d>& nodes,
                                   const std::vector<std::array<int32_t, 4>>& tets,
                                   const std::vector<Eigen::Vector3d>& points) {
    std::vector<Embedded> out(points.size());
    if (tets.empty()) return out;
    Eigen::Vector3d lo = nodes[0], hi = nodes[0];
    for (const auto& p : nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const double diag = std::max((hi - lo).norm(), 1e-300);
    const int target = static_cast<int>(std::cbrt(static_cast<double>(tets.size()))) + 1;
    const double h = std::max(diag / (2.0 * target), 1e-300);
    Eigen::Vector3i dims = (((hi - lo) / h).array().floor().cast<int>() + 1).matrix();
    dims = dims.cwiseMax(1);
    auto cell = [&](const Eigen::Vector3d& p) -> Eigen::Vector3i {  // explicit type: no dangling expression
        Eigen::Vector3i c = ((p - lo) / h).array().floor().cast<int>().matrix();
        return c.cwiseMax(0).cwiseMin(dims - Eigen::Vector3i::Ones());
    };
    auto flat = [&](const Eigen::Vector3i& c) { return (static_cast<size_t>(c.z()) * dims.y() + c.y()) * dims.x() + c.x(); };
    std::vector<std::vector<int32_t>> grid(static_cast<size_t>(dims.x()) * dims.y() * dims.z());
    for (size_t e = 0; e < tets.size(); ++e) {
        Eigen::Vector3d a = nodes[tets[e][0]], b = a;
        for (int k = 1; k < 4; ++k) a = a.cwiseMin(nodes[tets[e][k]]), b = b.cwiseMax(nodes[tets[e][k]]);
        const Eigen::Vector3i c0 = cell(a), c1 = cell(b);
        for (int z = c0.z(); z <= c1.z(); ++z)
            for (int y = c0.y(); y <= c1.y(); ++y)
                for (int x = c0.x(); x <= c1.x(); ++x) grid[flat({x, y, z})].push_back(static_cast<int32_t>(e));
    }
    auto tet_x = [&](int e) {
        return std::array<Eigen::Vector3d, 4>{nodes[tets[e][0]], nodes[tets[e][1]], nodes[tets[e][2]], nodes[tets[e][3]]};
    };
    auto distance = [&](int e, const Eigen::Vector3d& p) {
        const auto x = tet_x(e);
        const auto l = barycentric(x, p);
        if (l[0] >= 0 && l[1] >= 0 && l[2] >= 0 && l[3] >= 0) return 0.0;
        static constexpr int F[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
        double best = std::numeric_limits<double>::infinity();
        for (const auto& f : F) best = std::min(best, (closest_on_triangle(p, x[f[0]], x[f[1]], x[f[2]]) - p).norm());
        return best;
    };
    for (size_t i = 0; i < points.size(); ++i) {
        const Eigen::Vector3d& p = points[i];
        const Eigen::Vector3i c = ((p - lo) / h).array().floor().cast<int>().matrix();
        int best = -1;
        double bestd = std::numeric_limits<double>::infinity();
        const int maxr = dims.maxCoeff() + 2 + static_cast<int>(std::max(0.0, (p - (lo + hi) / 2).norm() / h));
        for (int r = 0; r <= maxr; ++r) {
            // ring r: cells with Chebyshev distance r from c (clamped to the grid)
            for (int z = c.z() - r; z <= c.z() + r; ++z)
                for (int y = c.y() - r; y <= c.y() + r; ++y)
                    for (int x = c.x() - r; x <= c.x() + r; ++x) {
                        if (std::max({std::abs(x - c.x()), std::abs(y - c.y()), std::abs(z - c.z())}) != r) continue;
                        if (x < 0 || y < 0 || z < 0 || x >= dims.x() || y >= dims.y() || z >= dims.z()) continue;
                        for (int32_t e : grid[flat({x, y, z})]) {
                            const double d = distance(e, p);
                            if (d < bestd) bestd = d, best = e;
                        }
                    }
            if (best >= 0 && bestd <= (r > 0 ? (r - 1) * h : 0.0)) break;  // nothing closer can lie in outer rings
            if (bestd == 0.0) break;
        }
        out[i].tet = best;
        out[i].bary = barycentric(tet_x(best), p);
        out[i].distance = bestd;
    }
    return out;
}

std::vector<int32_t> spread_subset(const std::vector<Eigen::Vector3d>& points, const std::vector<int32_t>& candidates,
                                   int cap) {
    std::vector<int32_t> chosen;
    if (cap <= 0 || candidates.empty()) return chosen;
    if (cap >= static_cast<int>(candidates.size())) return candidates;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (int32_t c : candidates) centroid += points[c];
    centroid /= static_cast<double>(candidates.size());
    // Start with the candidate farthest from the centroid, then farthest-point sampling.
    std::vector<double> dmin(candidates.size(), std::numeric_limits<double>::infinity());
    size_t first = 0;
    double far = -1;
    for (size_t i = 0; i < candidates.size(); ++i) {
        const double d = (points[candidates[i]] - centroid).squaredNorm();
        if (d > far) far = d, first = i;
    }
    size_t next = first;
    while (static_cast<int>(chosen.size()) < cap) {
        chosen.push_back(candidates[next]);
        const Eigen::Vector3d last = points[candidates[next]];
        double best = -1;
        for (size_t i = 0; i < candidates.size(); ++i) {
            dmin[i] = std::min(dmin[i], (points[candidates[i]] - last).squaredNorm());
            if (dmin[i] > best) best = dmin[i], next = i;
        }
        if (best <= 0) break;
    }
    return chosen;
}

}  // namespace hm::baking
