// hybridmodal — kinematic colliders: construction, validation, pose, point and swept
// queries (colliders.hpp, docs/CONTACT.md). Lengths in metres, time in seconds.
// Built from files (Collider::mesh_file, make_collider): scene/collider_file.cpp (bake).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "contact/analytic_shapes.hpp"
#include "hybridmodal/colliders.hpp"

namespace hm {
namespace {

std::string num(double v) {
    char buf[32];  // shortest form that reads back the same
    for (int prec = 6; prec <= 17; ++prec) {
        std::snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (std::strtod(buf, nullptr) == v || std::isnan(v)) break;
    }
    return buf;
}

std::string vec(const Eigen::Vector3d& v) { return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]"; }

Status finite(const Eigen::Vector3d& v, const std::string& where, const char* what) {
    if (v.allFinite()) return Status::ok();
    return Status::error(where + ": " + what + " must be finite, got " + vec(v));
}

Status radius_ok(double r, const std::string& where) {
    if (std::isfinite(r) && r >= 0) return Status::ok();
    return Status::error(where + ": radius must be finite and >= 0, got " + num(r));
}

ContactQuery nan_query() {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    ContactQuery q;
    q.phi = nan;
    q.normal = q.point = q.velocity = Eigen::Vector3d::Constant(nan);
    return q;
}

}  // namespace

Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& r) {
    const double angle = r.norm();
    if (!(angle > 0)) return Eigen::Matrix3d::Identity();
    return Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
}

const char* collider_type_name(ColliderType t) {
    switch (t) {
        case ColliderType::Plane: return "plane";
        case ColliderType::Sphere: return "sphere";
        case ColliderType::Box: return "box";
        case ColliderType::Capsule: return "capsule";
        case ColliderType::Mesh: return "mesh";
    }
    return "unknown";
}

Status validate_contact_material(const ContactMaterial& m, const std::string& where) {
    if (!(std::isfinite(m.friction) && m.friction >= 0))
        return Status::error(where + ": friction must be finite and >= 0, got " + num(m.friction));
    if (!(m.restitution >= 0 && m.restitution <= 1))
        return Status::error(where + ": restitution must be in [0, 1], got " + num(m.restitution));
    return Status::ok();
}

Result<Collider> Collider::plane(const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                                 const ContactMaterial& material) {
    const std::string w = "plane collider";
    if (auto s = finite(point, w, "point"); !s) return s;
    if (auto s = finite(normal, w, "normal"); !s) return s;
    const double len = normal.norm();
    if (!(len > 0) || !std::isfinite(len)) return Status::error(w + ": normal must not be zero, got " + vec(normal));
    if (auto s = validate_contact_material(material, w); !s) return s;
    Collider c;
    c.type_ = ColliderType::Plane;
    c.material_ = material;
    c.pose_.position = point;
    c.normal_ = normal / len;
    return c;
}

Result<Collider> Collider::sphere(const Eigen::Vector3d& center, double radius, const ContactMaterial& material) {
    const std::string w = "sphere collider";
    if (auto s = finite(center, w, "center"); !s) return s;
    if (auto s = radius_ok(radius, w); !s) return s;
    if (auto s = validate_contact_material(material, w); !s) return s;
    Collider c;
    c.type_ = ColliderType::Sphere;
    c.material_ = material;
    c.pose_.position = center;
    c.radius_ = radius;
    return c;
}

Result<Collider> Collider::box(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
                               const Eigen::Vector3d& rotation, const ContactMaterial& material) {
    const std::string w = "box collider";
    if (auto s = finite(center, w, "center"); !s) return s;
    if (auto s = finite(half_extents, w, "half_extents"); !s) return s;
    if (!(half_extents.array() > 0).all())
        return Status::error(w + ": half_extents must be > 0, got " + vec(half_extents));
    if (auto s = finite(rotation, w, "rotation"); !s) return s;
    if (auto s = validate_contact_material(material, w); !s) return s;
    Collider c;
    c.type_ = ColliderType::Box;
    c.material_ = material;
    c.pose_.position = center;
    c.pose_.orientation = Eigen::Quaterniond(rotation_from_vector(rotation));
    c.half_ = half_extents;
    return c;
}

Result<Collider> Collider::capsule(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius,
                                   const ContactMaterial& material) {
    const std::string w = "capsule collider";
    if (auto s = finite(a, w, "a"); !s) return s;
    if (auto s = finite(b, w, "b"); !s) return s;
    if (auto s = radius_ok(radius, w); !s) return s;
    if (auto s = validate_contact_material(material, w); !s) return s;
    Collider c;
    c.type_ = ColliderType::Capsule;
    c.material_ = material;
    c.pose_.position = 0.5 * (a + b);
    c.a_ = a - c.pose_.position;
    c.b_ = b - c.pose_.position;
    c.radius_ = radius;
    return c;
}

Result<Collider> Collider::mesh(const SurfaceMesh& surface, const ContactMaterial& material) {
    const std::string w = (surface.source.empty() ? std::string("mesh collider") : surface.source);
    if (auto s = validate_contact_material(material, w); !s) return s;
    auto sdf = TriangleMeshSdf::build(surface);
    if (!sdf) return sdf.status();
    Collider c;
    c.type_ = ColliderType::Mesh;
    c.material_ = material;
    c.mesh_ = std::move(*sdf);
    return c;
}

Status Collider::set_material(const ContactMaterial& m) {
    if (auto s = validate_contact_material(m, std::string(collider_type_name(type_)) + " collider: set_material"); !s)
        return s;
    material_ = m;
    return Status::ok();
}

Status Collider::set_pose(const ColliderPose& pose) {
    const std::string w = std::string(collider_type_name(type_)) + " collider: set_pose";
    if (auto s = finite(pose.position, w, "position"); !s) return s;
    const double len = pose.orientation.norm();
    if (!pose.orientation.coeffs().allFinite() || !(len > 0))
        return Status::error(w + ": orientation must be a finite non-zero quaternion");
    pose_.position = pose.position;
    pose_.orientation = pose.orientation.normalized();
    return Status::ok();
}

Status Collider::set_velocity(const ColliderVelocity& v) {
    const std::string w = std::string(collider_type_name(type_)) + " collider: set_velocity";
    if (auto s = finite(v.linear, w, "linear velocity"); !s) return s;
    if (auto s = finite(v.angular, w, "angular velocity"); !s) return s;
    velocity_ = v;
    return Status::ok();
}

Eigen::Vector3d Collider::velocity_at(const Eigen::Vector3d& x) const {
    return velocity_.linear + velocity_.angular.cross(x - pose_.position);
}

ContactQuery Collider::local_query(const Eigen::Vector3d& p) const {
    switch (type_) {
        case ColliderType::Plane: return contact::plane_query(p, normal_);
        case ColliderType::Sphere: return contact::sphere_query(p, radius_);
        case ColliderType::Box: return contact::box_query(p, half_);
        case ColliderType::Capsule: return contact::capsule_query(p, a_, b_, radius_);
        case ColliderType::Mesh: return mesh_->signed_distance(p);
    }
    return nan_query();
}

ContactQuery Collider::query(const Eigen::Vector3d& x) const {
    if (!x.allFinite()) return nan_query();
    const Eigen::Quaterniond& R = pose_.orientation;
    ContactQuery q = local_query(R.conjugate() * (x - pose_.position));
    q.normal = R * q.normal;
    q.point = R * q.point + pose_.position;
    q.velocity = velocity_at(q.point);
    return q;
}

double Collider::signed_distance(const Eigen::Vector3d& x) const {
    if (!x.allFinite()) return nan_query().phi;
    const Eigen::Vector3d p = pose_.orientation.conjugate() * (x - pose_.position);
    if (type_ == ColliderType::Plane) return normal_.dot(p);
    return local_query(p).phi;
}

SweepQuery Collider::sweep(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1, double margin) const {
    SweepQuery out;
    const ContactQuery q0 = query(x0), q1 = query(x1);
    if (!(q0.phi == q0.phi) || !(q1.phi == q1.phi)) {  // NaN input
        out.at = nan_query();
        return out;
    }
    if (q0.phi < 0) {
        out.contact = true;
        out.toi = 0;
        out.at = q0;
        return out;
    }
    std::optional<double> t;
    if (x1 != x0) {
        const Eigen::Quaterniond& R = pose_.orientation;
        const Eigen::Vector3d p0 = R.conjugate() * (x0 - pose_.position);
        const Eigen::Vector3d d = R.conjugate() * (x1 - x0);
        switch (type_) {
            case ColliderType::Plane: t = contact::plane_entry(p0, d, normal_); break;
            case ColliderType::Sphere: t = contact::sphere_entry(p0, d, Eigen::Vector3d::Zero(), radius_); break;
            case ColliderType::Box: t = contact::box_entry(p0, d, half_); break;
            case ColliderType::Capsule: t = contact::capsule_entry(p0, d, a_, b_, radius_); break;
            case ColliderType::Mesh: t = mesh_->first_hit(p0, p0 + d); break;
        }
    }
    if (t) {
        out.contact = out.crosses = true;
        out.toi = *t;
        out.at = query(x0 + *t * (x1 - x0));
        return out;
    }
    out.at = q1.phi < q0.phi ? q1 : q0;
    out.contact = q0.phi < margin || q1.phi < margin;
    return out;
}

}  // namespace hm
