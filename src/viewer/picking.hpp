// hybridmodal viewer — picking: the mouse ray against the body's current
// tet-mesh boundary (World::node_positions, read only when a drag starts), the
// nearest node of the hit triangle, and the drag plane through that node.
#pragma once
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/model.hpp"
#include "viewer/orbit_camera.hpp"

namespace hm::viewer {

struct PickHit {
    double t = 0;                                   ///< ray parameter [m]
    Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< hit point, world
    int triangle = -1;                              ///< index into Model::boundary_triangles
    int node = -1;                                  ///< input node of the triangle nearest the hit
};

/// Ray / triangle (Moeller-Trumbore, both sides); nullopt on a miss or t <= 0.
std::optional<double> ray_triangle(const Ray& r, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c);

/// Nearest hit of the ray with the model's boundary triangles at world node positions `x`.
std::optional<PickHit> pick(const Model& m, const std::vector<Eigen::Vector3d>& x, const Ray& r);

/// Where the ray meets the plane through `p` with normal `n` (the drag plane); nullopt if parallel.
std::optional<Eigen::Vector3d> ray_plane(const Ray& r, const Eigen::Vector3d& p, const Eigen::Vector3d& n);

/// A rigid region holding input node `node` (-1 if the node is in no rigid region).
int rigid_region_of_node(const Model& m, int node);

}  // namespace hm::viewer
