// hybridmodal — analytic collider shapes (see analytic_shapes.hpp).
#include "contact/analytic_shapes.hpp"

#include <algorithm>
#include <cmath>

namespace hm::contact {
namespace {

/// A unit vector orthogonal to u (u unit or zero).
Eigen::Vector3d orthogonal(const Eigen::Vector3d& u) {
    if (u.squaredNorm() == 0) return Eigen::Vector3d::UnitY();
    const Eigen::Vector3d e = std::abs(u.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    return u.cross(e).normalized();
}

/// Smaller root in [0, 1] of |p0 + t d - c|^2 = r^2 with p0 outside or on the sphere.
std::optional<double> first_root(double A, double B, double C) {
    if (!(A > 0)) return std::nullopt;
    const double disc = B * B - 4 * A * C;
    if (disc < 0) return std::nullopt;
    const double t = (-B - std::sqrt(disc)) / (2 * A);
    if (t < 0 || t > 1) return std::nullopt;
    return t;
}

}  // namespace

ContactQuery plane_query(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    ContactQuery q;
    q.phi = n.dot(p);
    q.normal = n;
    q.point = p - q.phi * n;
    return q;
}

ContactQuery sphere_query(const Eigen::Vector3d& p, double r) {
    ContactQuery q;
    const double d = p.norm();
    q.phi = d - r;
    q.normal = d > 0 ? Eigen::Vector3d(p / d) : Eigen::Vector3d::UnitY();
    q.point = r * q.normal;
    return q;
}

ContactQuery box_query(const Eigen::Vector3d& p, const Eigen::Vector3d& h) {
    ContactQuery q;
    const Eigen::Vector3d e = p.cwiseAbs() - h;  // > 0 on the axes where p is outside the slab
    if ((e.array() > 0).any()) {
        const Eigen::Vector3d c = p.cwiseMax(-h).cwiseMin(h);
        const Eigen::Vector3d r = p - c;
        q.phi = r.norm();
        q.normal = r / q.phi;
        q.point = c;
        return q;
    }
    int k = 0;
    q.phi = e.maxCoeff(&k);  // the nearest face (least depth)
    const double s = p[k] < 0 ? -1.0 : 1.0;
    q.normal = s * Eigen::Vector3d::Unit(k);
    q.point = p;
    q.point[k] = s * h[k];
    return q;
}

ContactQuery capsule_query(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
    ContactQuery q;
    const Eigen::Vector3d ab = b - a;
    const double L2 = ab.squaredNorm();
    const double t = L2 > 0 ? std::clamp((p - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
    const Eigen::Vector3d c = a + t * ab;
    const Eigen::Vector3d rel = p - c;
    const double d = rel.norm();
    q.phi = d - r;
    q.normal = d > 0 ? Eigen::Vector3d(rel / d) : orthogonal(L2 > 0 ? Eigen::Vector3d(ab / std::sqrt(L2)) : ab);
    q.point = c + r * q.normal;
    return q;
}

std::optional<double> plane_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& n) {
    const double phi0 = n.dot(p0), phi1 = n.dot(p0 + d);
    if (phi0 < 0 || !(phi1 < 0)) return std::nullopt;
    return phi0 / (phi0 - phi1);
}

std::optional<double> sphere_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& c,
                                   double r) {
    const Eigen::Vector3d m = p0 - c;
    return first_root(d.squaredNorm(), 2 * m.dot(d), m.squaredNorm() - r * r);
}

std::optional<double> box_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& h) {
    double t0 = 0, t1 = 1;
    for (int k = 0; k < 3; ++k) {
        if (d[k] == 0) {
            if (std::abs(p0[k]) > h[k]) return std::nullopt;
            continue;
        }
        double ta = (-h[k] - p0[k]) / d[k], tb = (h[k] - p0[k]) / d[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
        if (t0 >= t1) return std::nullopt;  // a touch at one point (grazing, or leaving the surface) is no entry
    }
    return t0;
}

std::optional<double> capsule_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, double r) {
    // The capsule is the union of the end spheres and the finite cylinder: its first entry
    // is the earliest first entry into one of them (the cylinder only through its side).
    std::optional<double> best = sphere_entry(p0, d, a, r);
    if (const auto t = sphere_entry(p0, d, b, r); t && (!best || *t < *best)) best = t;
    const Eigen::Vector3d ab = b - a;
    const double L = ab.norm();
    if (L > 0) {
        const Eigen::Vector3d u = ab / L;
        const Eigen::Vector3d m = p0 - a;
        const Eigen::Vector3d mp = m - m.dot(u) * u, dp = d - d.dot(u) * u;
        const double C = mp.squaredNorm() - r * r;
        if (C >= 0) {
            if (const auto t = first_root(dp.squaredNorm(), 2 * mp.dot(dp), C)) {
                const double s = (m + *t * d).dot(u);
                if (s >= 0 && s <= L && (!best || *t < *best)) best = t;
            }
        }
    }
    return best;
}

}  // namespace hm::contact
