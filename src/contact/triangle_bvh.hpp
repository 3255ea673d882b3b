// hybridmodal — axis-aligned bounding-box tree over triangles (internal; src/contact/).
// Built by median split of the triangle centroids along the longest box axis, at most
// kLeafSize triangles per leaf. Queries: closest point (branch and bound, nearer child
// first) and the first segment hit that enters through a triangle's front (outer) side.
// Lengths in metres.
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "contact/triangle_geometry.hpp"

namespace hm::contact {

class TriangleBvh {
public:
    static constexpr int kLeafSize = 4;

    struct Node {
        Eigen::AlignedBox3d box;
        int32_t first = 0;   ///< leaf: first entry of order_; inner: left child node
        int32_t count = 0;   ///< leaf: triangle count; inner: 0
        int32_t right = -1;  ///< inner: right child node
    };
    struct Hit {
        int triangle = -1;
        Eigen::Vector3d point = Eigen::Vector3d::Zero();
        TriFeature feature = TriFeature::Face;
        double distance_sq = 0;
    };

    /// `tris` index `verts`; both must outlive the tree (the owner keeps them).
    void build(const std::vector<Eigen::Vector3d>& verts, const std::vector<std::array<int32_t, 3>>& tris);

    [[nodiscard]] Hit closest(const Eigen::Vector3d& x) const;
    [[nodiscard]] std::optional<double> first_hit(const Eigen::Vector3d& p0, const Eigen::Vector3d& d) const;
    [[nodiscard]] size_t node_count() const { return nodes_.size(); }

private:
    int32_t build_node(int32_t first, int32_t count, std::vector<Eigen::Vector3d>& centroid);

    const std::vector<Eigen::Vector3d>* verts_ = nullptr;
    const std::vector<std::array<int32_t, 3>>* tris_ = nullptr;
    std::vector<Node> nodes_;
    std::vector<int32_t> order_;  ///< triangle indices, leaf ranges contiguous
};

}  // namespace hm::contact
