// hybridmodal — 6 x the signed volume of a tet (positive for a positively oriented
// tet), shared by the mesh validation (bake) and boundary_faces (runtime). [m^3]
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>

#include <Eigen/Geometry>

#include "hybridmodal/mesh.hpp"

namespace hm::detail {

/// 6 x signed volume of a tet. Indices must be in range.
inline double six_volume(const TetMesh& m, const std::array<int32_t, 4>& t) {
    const Eigen::Vector3d& x0 = m.nodes[static_cast<std::size_t>(t[0])];
    return (m.nodes[static_cast<std::size_t>(t[1])] - x0)
        .cross(m.nodes[static_cast<std::size_t>(t[2])] - x0)
        .dot(m.nodes[static_cast<std::size_t>(t[3])] - x0);
}

}  // namespace hm::detail
