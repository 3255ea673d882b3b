// hybridmodal renderer — triangle meshes that draw the scene's colliders (issue 11):
// what `hybridmodal render` shows of the kinematic shapes the bodies touch. Drawn
// flat-shaded in a neutral grey (the bodies keep their tints).
//
//   plane   a square of side 2 * plane_half_size [m] on the plane, centred at the point of
//           the plane nearest `focus` (the scene's centre). A horizontal plane facing up is
//           better shown by the renderer's ground grid: see horizontal_ground().
//   sphere  a UV sphere (24 x 12 segments)
//   box     the 12 triangles of the oriented box
//   capsule a cylinder (24 segments) with two hemispherical caps
//   mesh    the collider's own surface (read from its file by the caller)
//
// Every mesh is in world coordinates at the collider's current pose [m]. Nothing throws.
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/colliders.hpp"
#include "hybridmodal/mesh.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"

namespace hm::render {

struct ColliderMesh {
    std::vector<std::array<int32_t, 3>> triangles;
    std::vector<float> positions;  ///< 3 floats per vertex, world [m]
};

/// The collider as triangles at its pose. `surface` is the mesh collider's surface in its
/// file coordinates (required for a mesh collider, ignored otherwise). Errors: a mesh collider
/// without a surface, non-positive plane_half_size.
Result<ColliderMesh> collider_mesh(const Collider& c, const SurfaceMesh* surface, const Eigen::Vector3f& focus,
                                   float plane_half_size);

/// For a plane whose normal is within ~1 degree of +y: its height y [m] (the ground grid can
/// be drawn there). Empty for any other collider.
std::optional<float> horizontal_ground(const Collider& c);

/// Flat grey tint for a collider mesh with `vertices` vertices (3 floats each).
std::vector<float> collider_tint(size_t vertices);

class SceneRenderer;

/// A collider mesh given to a renderer: its slot and world positions (upload them with
/// set_vertices_host(slot, positions, {}) every frame; the colliders do not move).
struct DrawnCollider {
    int slot = 0;
    std::vector<float> positions;  ///< world [m], 3 floats per vertex
};

/// The scene's colliders in `renderer` (what `render` and `view` show): the first plane facing
/// up sets the style's ground height (the grid is drawn there); every other collider becomes
/// a flat grey mesh in slot first_slot + i (i: its index in `colliders`); planes as squares
/// of side 4 * the largest side of [lo, hi], centred near its centre. Mesh colliders are read
/// from their files. Errors start with the collider's JSON path (ColliderDesc::where).
Result<std::vector<DrawnCollider>> add_collider_meshes(SceneRenderer& renderer, const std::vector<ColliderDesc>& colliders,
                                                       const Eigen::Vector3f& lo, const Eigen::Vector3f& hi,
                                                       int first_slot);

}  // namespace hm::render
