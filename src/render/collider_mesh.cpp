// Triangle meshes of colliders for drawing (see collider_mesh.hpp).
#include "render/collider_mesh.hpp"

#include "render/scene_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Geometry>

namespace hm::render {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kSegments = 24;  // around an axis
constexpr int kHalfRings = 6;  // latitude steps per hemisphere

// Two unit vectors perpendicular to unit n and to each other.
void tangents(const Eigen::Vector3d& n, Eigen::Vector3d& t1, Eigen::Vector3d& t2) {
    const Eigen::Vector3d helper = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    t1 = n.cross(helper).normalized();
    t2 = n.cross(t1);
}

struct Builder {
    std::vector<Eigen::Vector3d> v;  // collider frame [m]
    std::vector<std::array<int32_t, 3>> t;
    int add(const Eigen::Vector3d& p) {
        v.push_back(p);
        return static_cast<int>(v.size()) - 1;
    }
    void quad(int a, int b, int c, int d) {  // a b c d counter-clockwise
        t.push_back({a, b, c});
        t.push_back({a, c, d});
    }
};

// Latitude rings from the bottom pole of the sphere around `lo` to the top pole of the sphere
// around `hi` (lo == hi: a sphere; else a capsule along lo -> hi), radius r.
void capsule_rings(Builder& B, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double r) {
    Eigen::Vector3d axis = hi - lo;
    axis = axis.norm() > 0 ? Eigen::Vector3d(axis.normalized()) : Eigen::Vector3d::UnitY();
    Eigen::Vector3d t1, t2;
    tangents(axis, t1, t2);
    std::vector<int> prev;
    for (int ring = 0; ring <= 2 * kHalfRings + 1; ++ring) {
        // rings 0..kHalfRings: the lower cap (latitude -90..0 deg) around lo; then the upper cap.
        const bool upper = ring > kHalfRings;
        const int k = upper ? ring - kHalfRings - 1 : ring;
        const double lat = upper ? 0.5 * kPi * k / kHalfRings : -0.5 * kPi + 0.5 * kPi * k / kHalfRings;
        const Eigen::Vector3d c = upper ? hi : lo;
        std::vector<int> cur;
        for (int s = 0; s < kSegments; ++s) {
            const double th = 2.0 * kPi * s / kSegments;
            const Eigen::Vector3d dir = std::cos(lat) * (std::cos(th) * t1 + std::sin(th) * t2) + std::sin(lat) * axis;
            cur.push_back(B.add(c + r * dir));
        }
        if (!prev.empty())
            for (int s = 0; s < kSegments; ++s) {
                const int s1 = (s + 1) % kSegments;
                B.quad(prev[s], prev[s1], cur[s1], cur[s]);
            }
        prev = std::move(cur);
    }
}

}  // namespace

Result<ColliderMesh> collider_mesh(const Collider& c, const SurfaceMesh* surface, const Eigen::Vector3f& focus,
                                   float plane_half_size) {
    Builder B;
    const Eigen::Quaterniond& R = c.pose().orientation;
    const Eigen::Vector3d& P = c.pose().position;
    switch (c.type()) {
        case ColliderType::Plane: {
            if (!(plane_half_size > 0) || !std::isfinite(plane_half_size))
                return Status::error("render: plane collider: the drawn half size must be > 0, got " +
                                     std::to_string(plane_half_size));
            // In the collider frame the plane passes through the origin with local_normal.
            const Eigen::Vector3d n = c.local_normal();
            const Eigen::Vector3d f = R.conjugate() * (focus.cast<double>() - P);
            const Eigen::Vector3d centre = f - n.dot(f) * n;
            Eigen::Vector3d t1, t2;
            tangents(n, t1, t2);
            const double h = plane_half_size;
            // A 4 x 4 grid of quads (a long single quad shades poorly under perspective).
            constexpr int kCells = 4;
            std::vector<int> id;
            for (int i = 0; i <= kCells; ++i)
                for (int j = 0; j <= kCells; ++j)
                    id.push_back(B.add(centre + h * ((2.0 * i / kCells - 1.0) * t1 + (2.0 * j / kCells - 1.0) * t2)));
            for (int i = 0; i < kCells; ++i)
                for (int j = 0; j < kCells; ++j) {
                    const int a = i * (kCells + 1) + j;
                    B.quad(id[a], id[a + kCells + 1], id[a + kCells + 2], id[a + 1]);
                }
            break;
        }
        case ColliderType::Sphere: capsule_rings(B, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), c.radius()); break;
        case ColliderType::Capsule: capsule_rings(B, c.local_a(), c.local_b(), c.radius()); break;
        case ColliderType::Box: {
            const Eigen::Vector3d& h = c.half_extents();
            for (int k = 0; k < 8; ++k)
                B.add(Eigen::Vector3d((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(), (k & 4) ? h.z() : -h.z()));
            // faces -x, +x, -y, +y, -z, +z (outward, counter-clockwise)
            B.quad(0, 4, 6, 2);
            B.quad(1, 3, 7, 5);
            B.quad(0, 1, 5, 4);
            B.quad(2, 6, 7, 3);
            B.quad(0, 2, 3, 1);
            B.quad(4, 5, 7, 6);
            break;
        }
        case ColliderType::Mesh: {
            if (!surface || surface->vertices.empty() || surface->triangles.empty())
                return Status::error("render: mesh collider: no surface to draw");
            for (const auto& p : surface->vertices) B.add(p);
            B.t = surface->triangles;
            break;
        }
    }
    ColliderMesh out;
    out.triangles = std::move(B.t);
    out.positions.reserve(B.v.size() * 3);
    for (const auto& p : B.v) {
        const Eigen::Vector3d w = R * p + P;
        out.positions.push_back(static_cast<float>(w.x()));
        out.positions.push_back(static_cast<float>(w.y()));
        out.positions.push_back(static_cast<float>(w.z()));
    }
    return out;
}

std::optional<float> horizontal_ground(const Collider& c) {
    if (c.type() != ColliderType::Plane) return std::nullopt;
    const Eigen::Vector3d n = c.pose().orientation * c.local_normal();
    if (n.y() < std::cos(kPi / 180.0)) return std::nullopt;  // within 1 degree of +y
    return static_cast<float>(c.pose().position.y());
}

std::vector<float> collider_tint(size_t vertices) {
    // A light neutral grey (linear rgb), apart from the bodies' clay and steel tints.
    std::vector<float> t(vertices * 3);
    for (size_t i = 0; i < vertices; ++i) {
        t[3 * i] = 0.55f;
        t[3 * i + 1] = 0.56f;
        t[3 * i + 2] = 0.58f;
    }
    return t;
}

Result<std::vector<DrawnCollider>> add_collider_meshes(SceneRenderer& renderer, const std::vector<ColliderDesc>& colliders,
                                                       const Eigen::Vector3f& lo, const Eigen::Vector3f& hi,
                                                       int first_slot) {
    std::vector<DrawnCollider> out;
    const Eigen::Vector3f focus = 0.5f * (lo + hi);
    const float half = 2.f * std::max(1e-3f, (hi - lo).maxCoeff());
    bool ground_set = false;
    for (size_t i = 0; i < colliders.size(); ++i) {
        const ColliderDesc& d = colliders[i];
        const std::string where = d.where.empty() ? "colliders[" + std::to_string(i) + "]" : d.where;
        auto c = make_collider(d);  // its errors start with d.where when set
        if (!c) return Status::error(d.where.empty() ? where + ": " + c.message() : c.message());
        if (auto gy = horizontal_ground(*c); gy && !ground_set) {
            renderer.style().ground_height = *gy;
            ground_set = true;
            continue;
        }
        std::optional<SurfaceMesh> surface;
        if (c->type() == ColliderType::Mesh) {
            auto sm = read_surface(d.path);
            if (!sm) return Status::error(where + ": " + sm.message());
            surface = std::move(sm.value());
        }
        auto cm = collider_mesh(*c, surface ? &*surface : nullptr, focus, half);
        if (!cm) return Status::error(where + ": " + cm.message());
        const int slot = first_slot + static_cast<int>(i);
        if (auto st = renderer.set_mesh(slot, cm->triangles, collider_tint(cm->positions.size() / 3), MeshShading::Flat); !st)
            return Status::error(where + ": " + st.message());
        out.push_back({slot, std::move(cm->positions)});
    }
    return out;
}

}  // namespace hm::render
