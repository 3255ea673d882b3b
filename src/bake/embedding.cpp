// Render-surface embedding: for each point, its tet (the containing one, else the nearest)
// with barycentric coordinates there and the point's distance to that tet. Lengths are in
// the mesh's unit (m); barycentric coordinates are dimensionless.
//
// Inside points: a uniform grid over the tets' bounding boxes lists a few candidate tets per
// point, tested with precomputed inverse edge matrices (one 3x3 mat-vec each).
// Outside points: the nearest point of a union of tets to a point outside it lies on the
// union's boundary, which the boundary faces (faces not shared by two tets on opposite sides)
// cover; a BVH over those triangles finds the nearest one exactly (branch and bound on box
// distances), and the tet owning it is a nearest tet. The answer is the one a loop over
// every tet gives: distance 0 inside, else min over tets of the exact point-tet distance.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>

#include "bake/bake_internal.hpp"

namespace hm::baking {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
Vec3 closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const Vec3 bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
    const Vec3 cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

using TetX = std::array<Vec3, 4>;

std::array<double, 4> barycentric(const TetX& x, const Vec3& p) {
    Eigen::Matrix3d D;
    D << x[1] - x[0], x[2] - x[0], x[3] - x[0];
    const Vec3 l = D.partialPivLu().solve(p - x[0]);
    return {1.0 - l.sum(), l[0], l[1], l[2]};
}

// Exact distance [m] from p to the solid tet x: 0 inside, else to the nearest of its faces.
double tet_distance(const TetX& x, const Vec3& p) {
    const auto l = barycentric(x, p);
    if (l[0] >= 0 && l[1] >= 0 && l[2] >= 0 && l[3] >= 0) return 0.0;
    static constexpr int F[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
    double best = kInf;
    for (const auto& f : F) best = std::min(best, (closest_on_triangle(p, x[f[0]], x[f[1]], x[f[2]]) - p).norm());
    return best;
}

struct Box {
    Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
    void add(const Vec3& p) { lo = lo.cwiseMin(p), hi = hi.cwiseMax(p); }
    void add(const Box& b) { lo = lo.cwiseMin(b.lo), hi = hi.cwiseMax(b.hi); }
    double dist2(const Vec3& p) const {  // squared distance [m^2] from p to the box (0 inside)
        double s = 0;
        for (int k = 0; k < 3; ++k) {
            const double d = std::max({lo[k] - p[k], p[k] - hi[k], 0.0});
            s += d * d;
        }
        return s;
    }
};

// Uniform grid of cells of side h [m]; cell c lists every tet whose bounding box meets it.
struct TetGrid {
    Box box;
    double h = 1;
    Eigen::Vector3i dims = Eigen::Vector3i::Ones();
    std::vector<int32_t> start, items;  // cell c: items[start[c] .. start[c + 1])

    Eigen::Vector3i cell(const Vec3& p) const {
        const Eigen::Vector3i c = ((p - box.lo) / h).array().floor().cast<int>().matrix();
        return c.cwiseMax(0).cwiseMin(dims - Eigen::Vector3i::Ones());
    }
    size_t flat(const Eigen::Vector3i& c) const { return (size_t(c.z()) * dims.y() + c.y()) * dims.x() + c.x(); }

    explicit TetGrid(const std::vector<Box>& tet_boxes) {
        for (const auto& b : tet_boxes) box.add(b);
        const Vec3 ext = (box.hi - box.lo).cwiseMax(1e-300);
        // About one cell per tet over the bounding box (a tet then meets a few cells).
        h = std::cbrt(ext.prod() / static_cast<double>(tet_boxes.size()));
        h = std::max({h, ext.maxCoeff() / 512, 1e-300});
        const double max_cells = 4.0 * static_cast<double>(tet_boxes.size()) + 64;  // flat or thin meshes
        while ((ext / h).array().ceil().max(1).prod() > max_cells) h *= 1.25;
        dims = ((ext / h).array().ceil().cast<int>().max(1)).matrix();
        std::vector<int32_t> count(size_t(dims.prod()) + 1, 0);
        auto each_cell = [&](const Box& b, auto&& f) {
            const Eigen::Vector3i c0 = cell(b.lo), c1 = cell(b.hi);
            for (int z = c0.z(); z <= c1.z(); ++z)
                for (int y = c0.y(); y <= c1.y(); ++y)
                    for (int x = c0.x(); x <= c1.x(); ++x) f(flat({x, y, z}));
        };
        for (const auto& b : tet_boxes) each_cell(b, [&](size_t c) { ++count[c + 1]; });
        std::partial_sum(count.begin(), count.end(), count.begin());
        start = count;
        items.resize(size_t(start.back()));
        for (size_t e = 0; e < tet_boxes.size(); ++e)
            each_cell(tet_boxes[e], [&](size_t c) { items[size_t(count[c]++)] = static_cast<int32_t>(e); });
    }
};

// BVH over triangles (leaves of up to 4), for the exact nearest triangle to a point.
struct TriBvh {
    struct Node {
        Box box;
        int32_t first = 0, count = 0;  // leaf: tris[first .. first + count); inner: children first, first + 1
    };
    std::vector<std::array<Vec3, 3>> tris;  // in leaf order
    std::vector<int32_t> perm;              // tris[i] is input triangle perm[i]
    std::vector<Node> nodes;                // nodes[0]: the root

    explicit TriBvh(std::vector<std::array<Vec3, 3>> t) : tris(std::move(t)) {
        if (tris.empty()) return;
        std::vector<int32_t> order(tris.size());
        std::iota(order.begin(), order.end(), 0);
        std::vector<Vec3> centre(tris.size());
        for (size_t i = 0; i < tris.size(); ++i) centre[i] = (tris[i][0] + tris[i][1] + tris[i][2]) / 3;
        nodes.reserve(2 * tris.size());
        nodes.emplace_back();
        build(0, 0, static_cast<int32_t>(tris.size()), order, centre);
        std::vector<std::array<Vec3, 3>> sorted(tris.size());
        for (size_t i = 0; i < order.size(); ++i) sorted[i] = tris[size_t(order[i])];
        tris = std::move(sorted);
        perm = std::move(order);
    }

    // The input index of a nearest triangle and its squared distance [m^2], among those nearer
    // than sqrt(bound2) (else -1 and bound2).
    std::pair<int32_t, double> nearest(const Vec3& p, double bound2) const {
        int32_t best = -1;
        double best2 = bound2;
        if (nodes.empty()) return {best, best2};
        int32_t stack[64];
        int top = 0;
        stack[top++] = 0;
        while (top > 0) {
            const Node& n = nodes[size_t(stack[--top])];
            if (n.box.dist2(p) >= best2) continue;
            if (n.count > 0) {
                for (int32_t i = n.first; i < n.first + n.count; ++i) {
                    const auto& t = tris[size_t(i)];
                    const double d2 = (closest_on_triangle(p, t[0], t[1], t[2]) - p).squaredNorm();
                    if (d2 < best2) best2 = d2, best = perm[size_t(i)];
                }
                continue;
            }
            const double da = nodes[size_t(n.first)].box.dist2(p), db = nodes[size_t(n.first) + 1].box.dist2(p);
            // nearer child on top of the stack, so it is searched first
            stack[top++] = da < db ? n.first + 1 : n.first;
            stack[top++] = da < db ? n.first : n.first + 1;
        }
        return {best, best2};
    }

private:
    void build(size_t at, int32_t first, int32_t count, std::vector<int32_t>& order, const std::vector<Vec3>& centre) {
        Box b, cb;
        for (int32_t i = first; i < first + count; ++i) {
            for (const Vec3& v : tris[size_t(order[size_t(i)])]) b.add(v);
            cb.add(centre[size_t(order[size_t(i)])]);
        }
        nodes[at].box = b;
        if (count <= 4) {
            nodes[at].first = first, nodes[at].count = count;
            return;
        }
        int axis = 0;
        (cb.hi - cb.lo).maxCoeff(&axis);
        const int32_t half = count / 2;  // median split: depth <= log2(n) + 1, well under the stack size
        std::nth_element(order.begin() + first, order.begin() + first + half, order.begin() + first + count,
                         [&](int32_t a, int32_t c) {
                             const double ka = centre[size_t(a)][axis], kc = centre[size_t(c)][axis];
                             return ka < kc || (ka == kc && a < c);
                         });
        const auto child = static_cast<int32_t>(nodes.size());
        nodes[at].first = child, nodes[at].count = 0;
        nodes.emplace_back();
        nodes.emplace_back();
        build(size_t(child), first, half, order, centre);
        build(size_t(child) + 1, first + half, count - half, order, centre);
    }
};

// Faces on the boundary of the union of the tets, each with a tet that owns it: all faces
// except those shared by exactly two tets lying on opposite sides of them (a superset of the
// boundary is safe: every listed face belongs to its tet).
std::vector<std::pair<std::array<int32_t, 3>, int32_t>> boundary_faces_with_owner(
    const std::vector<Vec3>& nodes, const std::vector<std::array<int32_t, 4>>& tets) {
    static constexpr int F[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
    struct Entry {
        std::array<int32_t, 3> key;  // sorted node ids
        int32_t tet, opposite;       // owning tet, its node off the face
    };
    // Bucket the 4 faces of every tet by their smallest node (counting sort), then sort each
    // (small) bucket: equal faces end up adjacent.
    auto key_of = [&](size_t t, int f) {
        std::array<int32_t, 3> k{tets[t][F[f][0]], tets[t][F[f][1]], tets[t][F[f][2]]};
        std::sort(k.begin(), k.end());
        return k;
    };
    std::vector<size_t> start(nodes.size() + 1, 0);
    for (size_t t = 0; t < tets.size(); ++t)
        for (int f = 0; f < 4; ++f) ++start[size_t(key_of(t, f)[0]) + 1];
    std::partial_sum(start.begin(), start.end(), start.begin());
    std::vector<Entry> e(4 * tets.size());
    std::vector<size_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < tets.size(); ++t)
        for (int f = 0; f < 4; ++f) {
            const auto k = key_of(t, f);
            e[fill[size_t(k[0])]++] = {k, static_cast<int32_t>(t), tets[t][f]};
        }
    for (size_t n = 0; n + 1 < start.size(); ++n)
        std::sort(e.begin() + std::ptrdiff_t(start[n]), e.begin() + std::ptrdiff_t(start[n + 1]),
                  [](const Entry& a, const Entry& b) {
                      return std::tie(a.key[1], a.key[2], a.tet) < std::tie(b.key[1], b.key[2], b.tet);
                  });
    auto side = [&](const std::array<int32_t, 3>& k, int32_t q) {
        const double v = (nodes[k[1]] - nodes[k[0]]).cross(nodes[k[2]] - nodes[k[0]]).dot(nodes[q] - nodes[k[0]]);
        return (v > 0) - (v < 0);
    };
    std::vector<std::pair<std::array<int32_t, 3>, int32_t>> out;
    for (size_t i = 0; i < e.size();) {
        size_t j = i;
        while (j < e.size() && e[j].key == e[i].key) ++j;
        const bool interior = j - i == 2 && side(e[i].key, e[i].opposite) * side(e[i].key, e[i + 1].opposite) < 0;
        if (!interior)
            for (size_t k = i; k < j; ++k) out.push_back({e[k].key, e[k].tet});
        i = j;
    }
    return out;
}

}  // namespace

std::vector<Embedded> embed_points(const std::vector<Eigen::Vector3d>& nodes,
                                   const std::vector<std::array<int32_t, 4>>& tets,
                                   const std::vector<Eigen::Vector3d>& points) {
    std::vector<Embedded> out(points.size());
    if (tets.empty()) return out;
    auto tet_x = [&](size_t e) {
        return TetX{nodes[tets[e][0]], nodes[tets[e][1]], nodes[tets[e][2]], nodes[tets[e][3]]};
    };
    // Per tet: its box and inverse edge matrix (barycentric l1..l3 = Dinv (p - x0), x0 its first node).
    std::vector<Box> boxes(tets.size());
    std::vector<Eigen::Matrix3d> dinv(tets.size());
    std::vector<uint8_t> invertible(tets.size());
    for (size_t e = 0; e < tets.size(); ++e) {
        const TetX x = tet_x(e);
        for (const Vec3& v : x) boxes[e].add(v);
        Eigen::Matrix3d D;
        D << x[1] - x[0], x[2] - x[0], x[3] - x[0];
        const double det = D.determinant();
        invertible[e] = std::isfinite(det) && det != 0;
        if (invertible[e]) dinv[e] = D.inverse();
    }
    const TetGrid grid(boxes);
    std::vector<std::array<Vec3, 3>> tris;
    std::vector<int32_t> owner;
    for (const auto& [f, t] : boundary_faces_with_owner(nodes, tets)) {
        tris.push_back({nodes[f[0]], nodes[f[1]], nodes[f[2]]});
        owner.push_back(t);
    }
    const TriBvh bvh(std::move(tris));

    for (size_t i = 0; i < points.size(); ++i) {
        const Vec3& p = points[i];
        // The candidate tet of p's cell with the largest smallest barycentric coordinate.
        int32_t cand = -1;
        double cand_min = -kInf;
        if (grid.box.dist2(p) == 0) {
            const size_t c = grid.flat(grid.cell(p));
            for (int32_t k = grid.start[c]; k < grid.start[c + 1] && cand_min < 0; ++k) {
                const int32_t e = grid.items[size_t(k)];
                if (!invertible[size_t(e)] || boxes[size_t(e)].dist2(p) > 0) continue;
                const Vec3 l = dinv[size_t(e)] * (p - nodes[tets[size_t(e)][0]]);
                const double m = std::min(1.0 - l.sum(), l.minCoeff());
                if (m > cand_min) cand_min = m, cand = e;
            }
        }
        int32_t best = cand;
        double bestd = 0;
        if (cand_min < 0) {  // not inside a tet (or only to within rounding): the exact nearest tet
            bestd = cand >= 0 ? tet_distance(tet_x(size_t(cand)), p) : kInf;
            const auto [f, d2] = bvh.nearest(p, bestd * bestd);
            if (f >= 0) {
                const double d = tet_distance(tet_x(size_t(owner[size_t(f)])), p);
                if (d < bestd) bestd = d, best = owner[size_t(f)];
            }
            if (best < 0)  // no boundary face (a degenerate mesh): every tet
                for (size_t e = 0; e < tets.size(); ++e) {
                    const double d = tet_distance(tet_x(e), p);
                    if (d < bestd) bestd = d, best = static_cast<int32_t>(e);
                }
        }
        if (best < 0) best = 0, bestd = std::numeric_limits<double>::quiet_NaN();  // p not finite
        out[i].tet = best;
        out[i].bary = barycentric(tet_x(size_t(best)), p);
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
