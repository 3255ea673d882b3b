// hybridmodal — AABB tree over triangles (see triangle_bvh.hpp).
#include "contact/triangle_bvh.hpp"

#include <algorithm>
#include <limits>

namespace hm::contact {

void TriangleBvh::build(const std::vector<Eigen::Vector3d>& verts, const std::vector<std::array<int32_t, 3>>& tris) {
    verts_ = &verts;
    tris_ = &tris;
    nodes_.clear();
    order_.resize(tris.size());
    std::vector<Eigen::Vector3d> centroid(tris.size());
    for (size_t t = 0; t < tris.size(); ++t) {
        order_[t] = static_cast<int32_t>(t);
        centroid[t] = (verts[tris[t][0]] + verts[tris[t][1]] + verts[tris[t][2]]) / 3.0;
    }
    nodes_.reserve(2 * tris.size() / kLeafSize + 2);
    if (!tris.empty()) build_node(0, static_cast<int32_t>(tris.size()), centroid);
}

int32_t TriangleBvh::build_node(int32_t first, int32_t count, std::vector<Eigen::Vector3d>& centroid) {
    const auto id = static_cast<int32_t>(nodes_.size());
    nodes_.push_back({});
    Eigen::AlignedBox3d box, cbox;
    for (int32_t i = first; i < first + count; ++i) {
        const auto& t = (*tris_)[order_[i]];
        for (const int32_t v : t) box.extend((*verts_)[v]);
        cbox.extend(centroid[order_[i]]);
    }
    nodes_[id].box = box;
    if (count <= kLeafSize) {
        nodes_[id].first = first;
        nodes_[id].count = count;
        return id;
    }
    int axis = 0;
    cbox.sizes().maxCoeff(&axis);
    const int32_t half = count / 2;
    std::nth_element(order_.begin() + first, order_.begin() + first + half, order_.begin() + first + count,
                     [&](int32_t a, int32_t b) { return centroid[a][axis] < centroid[b][axis]; });
    const int32_t left = build_node(first, half, centroid);
    const int32_t right = build_node(first + half, count - half, centroid);
    nodes_[id].first = left;
    nodes_[id].count = 0;
    nodes_[id].right = right;
    return id;
}

TriangleBvh::Hit TriangleBvh::closest(const Eigen::Vector3d& x) const {
    Hit best;
    best.distance_sq = std::numeric_limits<double>::infinity();
    if (nodes_.empty()) return best;
    int32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const Node& n = nodes_[stack[--top]];
        if (n.box.squaredExteriorDistance(x) >= best.distance_sq) continue;
        if (n.count > 0) {
            for (int32_t i = n.first; i < n.first + n.count; ++i) {
                const int32_t t = order_[i];
                const auto& tri = (*tris_)[t];
                const TriClosest c = closest_on_triangle(x, (*verts_)[tri[0]], (*verts_)[tri[1]], (*verts_)[tri[2]]);
                const double d2 = (c.point - x).squaredNorm();
                if (d2 < best.distance_sq) best = {t, c.point, c.feature, d2};
            }
            continue;
        }
        const double dl = nodes_[n.first].box.squaredExteriorDistance(x);
        const double dr = nodes_[n.right].box.squaredExteriorDistance(x);
        // Push the farther child first so that the nearer one is searched first.
        if (dl <= dr) {
            stack[top++] = n.right;
            stack[top++] = n.first;
        } else {
            stack[top++] = n.first;
            stack[top++] = n.right;
        }
    }
    return best;
}

std::optional<double> TriangleBvh::first_hit(const Eigen::Vector3d& p0, const Eigen::Vector3d& d) const {
    std::optional<double> best;
    if (nodes_.empty()) return best;
    int32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const Node& n = nodes_[stack[--top]];
        if (!segment_hits_box(p0, d, n.box, best ? *best : 1.0)) continue;
        if (n.count > 0) {
            for (int32_t i = n.first; i < n.first + n.count; ++i) {
                const auto& tri = (*tris_)[order_[i]];
                const auto t =
                    segment_triangle(p0, d, (*verts_)[tri[0]], (*verts_)[tri[1]], (*verts_)[tri[2]], true);
                if (t && (!best || *t < *best)) best = t;
            }
            continue;
        }
        stack[top++] = n.right;
        stack[top++] = n.first;
    }
    return best;
}

}  // namespace hm::contact
