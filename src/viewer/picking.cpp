#include "viewer/picking.hpp"

#include <cmath>
#include <limits>

namespace hm::viewer {

std::optional<double> ray_triangle(const Ray& r, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c) {
    const Eigen::Vector3d e1 = b - a, e2 = c - a;
    const Eigen::Vector3d p = r.dir.cross(e2);
    const double det = e1.dot(p);
    const double scale = e1.norm() * e2.norm();
    if (!(std::abs(det) > 1e-12 * scale)) return std::nullopt;
    const double inv = 1.0 / det;
    const Eigen::Vector3d s = r.origin - a;
    const double u = s.dot(p) * inv;
    if (u < 0.0 || u > 1.0) return std::nullopt;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = r.dir.dot(q) * inv;
    if (v < 0.0 || u + v > 1.0) return std::nullopt;
    const double t = e2.dot(q) * inv;
    if (!(t > 0.0)) return std::nullopt;
    return t;
}

std::optional<PickHit> pick(const Model& m, const std::vector<Eigen::Vector3d>& x, const Ray& r) {
    PickHit best;
    best.t = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < m.boundary_triangles.size(); ++i) {
        const auto& tri = m.boundary_triangles[i];
        const auto t = ray_triangle(r, x[tri[0]], x[tri[1]], x[tri[2]]);
        if (t && *t < best.t) {
            best.t = *t;
            best.triangle = static_cast<int>(i);
        }
    }
    if (best.triangle < 0) return std::nullopt;
    best.point = r.origin + best.t * r.dir;
    const auto& tri = m.boundary_triangles[best.triangle];
    best.node = tri[0];
    for (int k = 1; k < 3; ++k)
        if ((x[tri[k]] - best.point).squaredNorm() < (x[best.node] - best.point).squaredNorm()) best.node = tri[k];
    return best;
}

std::optional<Eigen::Vector3d> ray_plane(const Ray& r, const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    const double dn = r.dir.dot(n);
    if (std::abs(dn) < 1e-9) return std::nullopt;
    const double t = (p - r.origin).dot(n) / dn;
    return r.origin + t * r.dir;
}

int rigid_region_of_node(const Model& m, int node) {
    if (node < 0 || node >= static_cast<int>(m.node_copies.size())) return -1;
    for (const auto& [region, local] : m.node_copies[node])
        if (m.regions[region].kind == RegionKind::Rigid) return region;
    return -1;
}

}  // namespace hm::viewer
