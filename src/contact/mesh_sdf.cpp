// hybridmodal — signed distance to a triangle mesh (TriangleMeshSdf, colliders.hpp).
//
// Vertices are welded by exact position (STL and assimp imports repeat corners), the
// topology is checked (each edge in at most two triangles, opposite directions), and the
// sign of phi comes from angle-weighted pseudo-normals (Baerentzen & Aanaes, "Signed
// distance computation using the angle weighted pseudonormal", IEEE TVCG 2005): the
// pseudo-normal of the closest feature (face, edge or vertex) N gives
// sign(phi) = sign((x - closest) . N), which is exact for a closed, consistently
// oriented mesh. Lengths in metres.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <unordered_map>

#include "contact/triangle_bvh.hpp"
#include "hybridmodal/colliders.hpp"

namespace hm {

struct TriangleMeshSdf::Impl {
    std::string source;
    std::vector<Eigen::Vector3d> verts;
    std::vector<std::array<int32_t, 3>> tris;
    std::vector<Eigen::Vector3d> face_normal;                 ///< unit
    std::vector<Eigen::Vector3d> vertex_normal;               ///< angle-weighted sum of face normals
    std::vector<Eigen::Vector3d> edge_normal;                 ///< sum of the (1 or 2) face normals
    std::vector<std::array<int32_t, 3>> tri_edges;            ///< edge ids of edges ab, bc, ca
    bool closed = false;
    double on_surface = 0;  ///< [m] distances below this count as on the surface (normal = pseudo-normal)
    contact::TriangleBvh bvh;
};

namespace {

std::string where(const SurfaceMesh& m) {
    return m.source.empty() ? std::string("triangle mesh") : m.source;
}

double corner_angle(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& r) {
    // angle at p between p->q and p->r [rad]
    const Eigen::Vector3d u = q - p, v = r - p;
    return std::atan2(u.cross(v).norm(), u.dot(v));
}

}  // namespace

Result<TriangleMeshSdf> TriangleMeshSdf::build(const SurfaceMesh& mesh) {
    const std::string w = where(mesh);
    if (mesh.triangles.empty()) return Status::error(w + ": mesh collider has no triangles");
    auto impl = std::make_shared<Impl>();
    impl->source = mesh.source;

    // Weld by exact position; -0.0 and 0.0 are the same.
    std::map<std::array<double, 3>, int32_t> index;
    std::vector<int32_t> remap(mesh.vertices.size(), -1);
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
        const Eigen::Vector3d& v = mesh.vertices[i];
        if (!v.allFinite()) return Status::error(w + ": vertex " + std::to_string(i) + " is not finite");
        const std::array<double, 3> key{v.x() + 0.0, v.y() + 0.0, v.z() + 0.0};
        const auto [it, fresh] = index.emplace(key, static_cast<int32_t>(impl->verts.size()));
        if (fresh) impl->verts.push_back(v);
        remap[i] = it->second;
    }
    const auto nv = static_cast<int64_t>(mesh.vertices.size());
    impl->tris.reserve(mesh.triangles.size());
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        std::array<int32_t, 3> tri{};
        for (int k = 0; k < 3; ++k) {
            const int32_t v = mesh.triangles[t][k];
            if (v < 0 || v >= nv)
                return Status::error(w + ": triangle " + std::to_string(t) + ": vertex index " + std::to_string(v) +
                                     " out of range (" + std::to_string(nv) + " vertices)");
            tri[k] = remap[v];
        }
        const Eigen::Vector3d &a = impl->verts[tri[0]], &b = impl->verts[tri[1]], &c = impl->verts[tri[2]];
        const Eigen::Vector3d n = (b - a).cross(c - a);
        const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
        if (!(n.norm() > 1e-12 * scale))
            return Status::error(w + ": triangle " + std::to_string(t) + " is degenerate (zero area)");
        impl->tris.push_back(tri);
        impl->face_normal.push_back(n.normalized());
    }

    // Edges: undirected key -> id; count uses and directions.
    struct EdgeUse {
        int32_t id;
        int uses;
        int forward;  // uses as (lo -> hi)
    };
    std::unordered_map<uint64_t, EdgeUse> edges;
    impl->tri_edges.resize(impl->tris.size());
    for (size_t t = 0; t < impl->tris.size(); ++t) {
        for (int k = 0; k < 3; ++k) {
            const int32_t i = impl->tris[t][k], j = impl->tris[t][(k + 1) % 3];
            const auto lo = static_cast<uint64_t>(std::min(i, j)), hi = static_cast<uint64_t>(std::max(i, j));
            auto [it, fresh] = edges.try_emplace((lo << 32) | hi, EdgeUse{static_cast<int32_t>(edges.size()), 0, 0});
            EdgeUse& e = it->second;
            ++e.uses;
            e.forward += i < j ? 1 : 0;
            const std::string edge = "edge (" + std::to_string(lo) + ", " + std::to_string(hi) + ") of triangle " +
                                     std::to_string(t);
            if (e.uses > 2) return Status::error(w + ": " + edge + " is shared by more than two triangles (non-manifold)");
            if (e.uses == 2 && e.forward != 1)
                return Status::error(w + ": " + edge + " has the same direction in both its triangles (inconsistent orientation)");
            impl->tri_edges[t][k] = e.id;
        }
    }
    impl->edge_normal.assign(edges.size(), Eigen::Vector3d::Zero());
    impl->vertex_normal.assign(impl->verts.size(), Eigen::Vector3d::Zero());
    impl->closed = true;
    for (const auto& [key, e] : edges) impl->closed = impl->closed && e.uses == 2;
    for (size_t t = 0; t < impl->tris.size(); ++t) {
        const auto& tri = impl->tris[t];
        const Eigen::Vector3d& n = impl->face_normal[t];
        for (int k = 0; k < 3; ++k) {
            impl->edge_normal[impl->tri_edges[t][k]] += n;
            const auto& p = impl->verts[tri[k]];
            impl->vertex_normal[tri[k]] +=
                corner_angle(p, impl->verts[tri[(k + 1) % 3]], impl->verts[tri[(k + 2) % 3]]) * n;
        }
    }
    Eigen::AlignedBox3d bounds;
    for (const auto& v : impl->verts) bounds.extend(v);
    impl->on_surface = 1e-12 * bounds.diagonal().norm();
    impl->bvh.build(impl->verts, impl->tris);
    TriangleMeshSdf out;
    out.impl_ = std::move(impl);
    return out;
}

MeshClosest TriangleMeshSdf::closest(const Eigen::Vector3d& x) const {
    const auto h = impl_->bvh.closest(x);
    return {h.point, h.triangle, h.distance_sq};
}

MeshClosest TriangleMeshSdf::closest_brute_force(const Eigen::Vector3d& x) const {
    MeshClosest best;
    best.distance_sq = std::numeric_limits<double>::infinity();
    for (size_t t = 0; t < impl_->tris.size(); ++t) {
        const auto& tri = impl_->tris[t];
        const auto c = contact::closest_on_triangle(x, impl_->verts[tri[0]], impl_->verts[tri[1]], impl_->verts[tri[2]]);
        const double d2 = (c.point - x).squaredNorm();
        if (d2 < best.distance_sq) best = {c.point, static_cast<int>(t), d2};
    }
    return best;
}

ContactQuery TriangleMeshSdf::signed_distance(const Eigen::Vector3d& x) const {
    using contact::TriFeature;
    ContactQuery q;
    if (!x.allFinite()) {
        const double nan = std::numeric_limits<double>::quiet_NaN();
        q.phi = nan;
        q.normal = q.point = q.velocity = Eigen::Vector3d::Constant(nan);
        return q;
    }
    const auto h = impl_->bvh.closest(x);
    const auto& tri = impl_->tris[h.triangle];
    const auto& te = impl_->tri_edges[h.triangle];
    Eigen::Vector3d pseudo;
    switch (h.feature) {
        case TriFeature::Face: pseudo = impl_->face_normal[h.triangle]; break;
        case TriFeature::VertexA: pseudo = impl_->vertex_normal[tri[0]]; break;
        case TriFeature::VertexB: pseudo = impl_->vertex_normal[tri[1]]; break;
        case TriFeature::VertexC: pseudo = impl_->vertex_normal[tri[2]]; break;
        case TriFeature::EdgeAB: pseudo = impl_->edge_normal[te[0]]; break;
        case TriFeature::EdgeBC: pseudo = impl_->edge_normal[te[1]]; break;
        case TriFeature::EdgeCA: pseudo = impl_->edge_normal[te[2]]; break;
    }
    const Eigen::Vector3d r = x - h.point;
    const double d = std::sqrt(h.distance_sq);
    const double sign = r.dot(pseudo) >= 0 ? 1.0 : -1.0;
    q.phi = sign * d;
    q.point = h.point;
    if (d > impl_->on_surface) {
        q.normal = sign * r / d;
    } else {
        const double len = pseudo.norm();
        q.normal = len > 0 ? Eigen::Vector3d(pseudo / len) : impl_->face_normal[h.triangle];
    }
    return q;
}

std::optional<double> TriangleMeshSdf::first_hit(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1) const {
    return impl_->bvh.first_hit(x0, x1 - x0);
}

bool TriangleMeshSdf::closed() const { return impl_->closed; }
size_t TriangleMeshSdf::vertex_count() const { return impl_->verts.size(); }
size_t TriangleMeshSdf::triangle_count() const { return impl_->tris.size(); }
size_t TriangleMeshSdf::bvh_node_count() const { return impl_->bvh.node_count(); }
const std::string& TriangleMeshSdf::source() const { return impl_->source; }

}  // namespace hm
