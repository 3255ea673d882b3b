// hybridmodal — collider geometry for contact (issue 11; docs/CONTACT.md).
//
// A collider is a kinematic shape the bodies touch: a half-space (plane), a sphere,
// an oriented box, a capsule or a static triangle mesh. Each one answers, for a world
// point x, the signed distance phi(x) [m] (< 0 inside), the outward unit normal, the
// closest surface point and the collider's surface velocity there, and a swept query
// for a point moving from x0 to x1 during a step (anti-tunnelling).
//
// Shape parameters are given in world coordinates at the initial pose. The collider's
// pose (position + orientation) starts at the shape's natural centre (plane: its point,
// sphere/box: the centre, capsule: the midpoint of a-b, mesh: the file's origin) with
// identity orientation; the engine may set pose and velocity every frame. Velocities are
// those of the pose frame: surface velocity at x is v + w x (x - position).
//
// Units: SI (m, s, rad). Nothing here throws: factories and setters return Status /
// Result with one-line messages; a failed setter leaves the collider unchanged.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hybridmodal/mesh.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"

namespace hm {

/// Friction and restitution of a collider's surface.
struct ContactMaterial {
    double friction = 0.5;     ///< Coulomb coefficient [-], finite and >= 0
    double restitution = 0.0;  ///< normal restitution [-], in [0, 1]
};

/// Checks a material; `where` starts the message, e.g. "make_collider".
Status validate_contact_material(const ContactMaterial& m, const std::string& where);

/// Rigid placement of a collider frame in the world.
struct ColliderPose {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();                ///< frame origin [m]
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();   ///< collider -> world
};

/// Velocity of the collider frame (world coordinates).
struct ColliderVelocity {
    Eigen::Vector3d linear = Eigen::Vector3d::Zero();   ///< of the frame origin [m/s]
    Eigen::Vector3d angular = Eigen::Vector3d::Zero();  ///< [rad/s]
};

/// Result of a point query. For a non-finite x every field is NaN.
struct ContactQuery {
    double phi = 0;                                    ///< signed distance [m], < 0 inside
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< outward unit normal (world)
    Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< closest surface point (world) [m]
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();///< collider surface velocity at `point` [m/s]
};

/// Result of a swept query for a point moving along x0 -> x1 (collider held at its pose).
struct SweepQuery {
    bool contact = false;  ///< crosses, or phi < margin at x0 or x1
    bool crosses = false;  ///< the open segment enters the collider from outside (phi(x0) >= 0)
    double toi = 1;        ///< fraction in [0, 1] where the point first reaches phi = 0 (crosses);
                           ///< 0 if phi(x0) < 0; else 1
    ContactQuery at;       ///< query at x0 + toi (x1 - x0) when crossing; else at the end with smaller phi
};

enum class ColliderType : uint8_t { Plane = 0, Sphere = 1, Box = 2, Capsule = 3, Mesh = 4 };

/// "plane", "sphere", "box", "capsule", "mesh".
const char* collider_type_name(ColliderType t);

/// Closest point on a triangle mesh.
struct MeshClosest {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< [m], mesh coordinates
    int triangle = -1;                                ///< index into the mesh's triangles
    double distance_sq = 0;                           ///< [m^2]
};

/// A triangle mesh prepared for distance queries: vertices welded by exact position,
/// a bounding-volume hierarchy (AABB tree, median split) over the triangles, and
/// angle-weighted pseudo-normals (Baerentzen & Aanaes 2005) for the sign.
/// Closed meshes (every edge shared by exactly two consistently oriented triangles)
/// give a true inside/outside; open meshes (a terrain sheet) are signed by the side
/// the nearest triangles face (counter-clockwise seen from outside).
class TriangleMeshSdf {
public:
    /// Errors: no triangles, a non-finite vertex, an index out of range, a zero-area
    /// triangle, an edge used by more than two triangles or twice in one direction
    /// (inconsistent orientation). `mesh.source` names the mesh in messages.
    static Result<TriangleMeshSdf> build(const SurfaceMesh& mesh);

    [[nodiscard]] MeshClosest closest(const Eigen::Vector3d& x) const;              ///< BVH
    [[nodiscard]] MeshClosest closest_brute_force(const Eigen::Vector3d& x) const;  ///< every triangle
    /// phi [m], outward unit normal and closest point, mesh coordinates.
    [[nodiscard]] ContactQuery signed_distance(const Eigen::Vector3d& x) const;
    /// Smallest fraction t in [0, 1] at which segment x0 -> x1 enters through a triangle
    /// (crosses it against its normal, i.e. from outside to inside), if any.
    [[nodiscard]] std::optional<double> first_hit(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1) const;

    [[nodiscard]] bool closed() const;
    [[nodiscard]] size_t vertex_count() const;    ///< after welding
    [[nodiscard]] size_t triangle_count() const;
    [[nodiscard]] size_t bvh_node_count() const;
    [[nodiscard]] const std::string& source() const;

    struct Impl;

private:
    std::shared_ptr<const Impl> impl_;
};

/// A kinematic collider. Copies share the (immutable) mesh data.
class Collider {
public:
    /// Half-space below the plane through `point` with unit normal `normal` (normalised
    /// here; zero or non-finite is an error). Pose position = point.
    static Result<Collider> plane(const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                                  const ContactMaterial& material = {});
    /// radius [m] finite and >= 0 (0 is a point).
    static Result<Collider> sphere(const Eigen::Vector3d& center, double radius,
                                   const ContactMaterial& material = {});
    /// half_extents [m] finite and > 0; rotation vector [rad] (axis * angle) of the box axes.
    static Result<Collider> box(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
                                const Eigen::Vector3d& rotation = Eigen::Vector3d::Zero(),
                                const ContactMaterial& material = {});
    /// Segment a-b swept by a sphere of `radius` [m] >= 0; a == b is a sphere.
    static Result<Collider> capsule(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius,
                                    const ContactMaterial& material = {});
    /// Static triangle mesh (see TriangleMeshSdf::build for the errors).
    static Result<Collider> mesh(const SurfaceMesh& surface, const ContactMaterial& material = {});
    /// Reads the mesh with read_surface (OBJ, OFF, PLY, STL, ...); errors name the path.
    /// Defined in hybridmodal::bake (the mesh readers); the runtime alone builds with mesh().
    static Result<Collider> mesh_file(const std::string& path, const ContactMaterial& material = {});

    [[nodiscard]] ColliderType type() const { return type_; }
    [[nodiscard]] const ContactMaterial& material() const { return material_; }
    [[nodiscard]] const ColliderPose& pose() const { return pose_; }
    [[nodiscard]] const ColliderVelocity& velocity() const { return velocity_; }

    Status set_material(const ContactMaterial& m);
    /// Position finite; orientation finite and non-zero (normalised here).
    Status set_pose(const ColliderPose& pose);
    Status set_velocity(const ColliderVelocity& v);

    /// v + w x (x - position) [m/s] for a world point x.
    [[nodiscard]] Eigen::Vector3d velocity_at(const Eigen::Vector3d& x) const;
    /// phi, normal, closest point and surface velocity for a world point x.
    [[nodiscard]] ContactQuery query(const Eigen::Vector3d& x) const;
    /// phi alone [m] (NaN for a non-finite x): the same value as query(x).phi, without the
    /// normal, closest point and velocity.
    [[nodiscard]] double signed_distance(const Eigen::Vector3d& x) const;
    /// Swept query for x0 -> x1 (world) against the collider at its current pose.
    /// `margin` [m] >= 0: speculative distance at which an end point already counts.
    [[nodiscard]] SweepQuery sweep(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1, double margin = 0) const;

    // Shape parameters in the collider frame (pose identity at the initial placement).
    [[nodiscard]] const Eigen::Vector3d& local_normal() const { return normal_; }        ///< plane
    [[nodiscard]] double radius() const { return radius_; }                              ///< sphere, capsule
    [[nodiscard]] const Eigen::Vector3d& half_extents() const { return half_; }          ///< box
    [[nodiscard]] const Eigen::Vector3d& local_a() const { return a_; }                  ///< capsule
    [[nodiscard]] const Eigen::Vector3d& local_b() const { return b_; }                  ///< capsule
    [[nodiscard]] const TriangleMeshSdf* mesh_sdf() const { return mesh_ ? &*mesh_ : nullptr; }

private:
    Collider() = default;
    [[nodiscard]] ContactQuery local_query(const Eigen::Vector3d& p) const;

    ColliderType type_ = ColliderType::Plane;
    ContactMaterial material_;
    ColliderPose pose_;
    ColliderVelocity velocity_;
    Eigen::Vector3d normal_ = Eigen::Vector3d::UnitY();
    Eigen::Vector3d half_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d a_ = Eigen::Vector3d::Zero(), b_ = Eigen::Vector3d::Zero();
    double radius_ = 0;
    std::optional<TriangleMeshSdf> mesh_;
};

/// Builds the collider a scene describes (reads the mesh file of a "mesh" collider).
/// In hybridmodal::bake, as mesh_file.
Result<Collider> make_collider(const ColliderDesc& desc);

/// Rotation matrix of a rotation vector [rad] (axis * angle); identity for zero.
Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& r);

}  // namespace hm
