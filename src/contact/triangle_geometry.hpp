// hybridmodal — closest point on a triangle and segment/triangle intersection
// (internal; used by the mesh collider, src/contact/mesh_sdf.cpp). Lengths in metres.
#pragma once
#include <algorithm>
#include <cmath>
#include <utility>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hm::contact {

/// Which feature of a triangle the closest point lies on.
enum class TriFeature : int { Face = 0, VertexA, VertexB, VertexC, EdgeAB, EdgeBC, EdgeCA };

struct TriClosest {
    Eigen::Vector3d point;
    TriFeature feature;
};

/// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5),
/// with the Voronoi region it falls in.
inline TriClosest closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                      const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return {a, TriFeature::VertexA};
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return {b, TriFeature::VertexB};
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        const double v = d1 / (d1 - d3);
        return {a + v * ab, TriFeature::EdgeAB};
    }
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return {c, TriFeature::VertexC};
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        const double w = d2 / (d2 - d6);
        return {a + w * ac, TriFeature::EdgeCA};
    }
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return {b + w * (c - b), TriFeature::EdgeBC};
    }
    const double denom = 1.0 / (va + vb + vc);
    const double v = vb * denom, w = vc * denom;
    return {a + ab * v + ac * w, TriFeature::Face};
}

/// Fraction t in [0, 1] at which segment p0 -> p0 + d hits triangle abc (Moeller-Trumbore,
/// edges and corners count as hits), or nothing (also when parallel to the triangle).
/// With `entering_only`, only a hit against the triangle's normal (counter-clockwise side,
/// d . n < 0) counts.
inline std::optional<double> segment_triangle(const Eigen::Vector3d& p0, const Eigen::Vector3d& d,
                                              const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                              const Eigen::Vector3d& c, bool entering_only = false) {
    constexpr double kBary = 1e-12;  // barycentric slack so that shared edges are not missed
    const Eigen::Vector3d e1 = b - a, e2 = c - a;
    const Eigen::Vector3d h = d.cross(e2);
    const double det = e1.dot(h);
    const double scale = e1.norm() * e2.norm() * d.norm();
    if (!(std::abs(det) > 1e-14 * scale)) return std::nullopt;
    if (entering_only && det < 0) return std::nullopt;  // det = -d . (e1 x e2)
    const double inv = 1.0 / det;
    const Eigen::Vector3d s = p0 - a;
    const double u = inv * s.dot(h);
    if (u < -kBary || u > 1 + kBary) return std::nullopt;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = inv * d.dot(q);
    if (v < -kBary || u + v > 1 + kBary) return std::nullopt;
    const double t = inv * e2.dot(q);
    if (t < 0 || t > 1) return std::nullopt;
    return t;
}

/// Entry/exit fractions of segment p0 -> p0 + d through box [lo, hi] clipped to [0, t_max], if any.
inline bool segment_hits_box(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::AlignedBox3d& box,
                             double t_max) {
    double t0 = 0, t1 = t_max;
    for (int k = 0; k < 3; ++k) {
        if (d[k] == 0) {
            if (p0[k] < box.min()[k] || p0[k] > box.max()[k]) return false;
            continue;
        }
        const double inv = 1.0 / d[k];
        double ta = (box.min()[k] - p0[k]) * inv, tb = (box.max()[k] - p0[k]) * inv;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
        if (t0 > t1) return false;
    }
    return true;
}

}  // namespace hm::contact
