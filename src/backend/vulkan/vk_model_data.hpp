// hybridmodal — packing a Model into the GPU layouts (shaders/hm_layout.glsl).
// Pure host code (no Vulkan calls), shared by the backend and its tests.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "backend/vulkan/vk_common.hpp"
#include "hybridmodal/backend.hpp"
#include "hybridmodal/model.hpp"

namespace hm::vk {

/// Centre of the rest nodes' bounding box; the GPU stores rest positions
/// relative to it (float keeps its precision for models far from the origin).
Eigen::Vector3d model_centre(const Model& m);

/// Node copies and the basis: 6 floats (phi xyz, psi xyz) per (copy, mode),
/// vertex-major (copy, then mode) or mode-major (per region: mode, then copy).
Status pack_copies(const Model& m, bool mode_major, const Eigen::Vector3d& centre, std::vector<GpuCopy>& copies,
                   std::vector<float>& basis);

/// The static data of one target (TetNodes: node_embedding + boundary_triangles;
/// Render: render.embedding + render.triangles).
struct TargetData {
    int vertices = 0;
    std::vector<GpuEmbed> embed;
    std::vector<uint32_t> adj_off;     ///< vertices + 1
    std::vector<int32_t> adj;          ///< 2 per incidence: (next, prev)
    std::vector<float> rest_normals;   ///< 4 per vertex (xyz, 0)
};
Status pack_target(const Model& m, ReconstructTarget t, const Eigen::Vector3d& centre, TargetData& out);

const std::vector<EmbeddedVertex>& target_embedding(const Model& m, ReconstructTarget t);
const std::vector<std::array<int32_t, 3>>& target_triangles(const Model& m, ReconstructTarget t);

/// Per-body rows [R | R c + t] (float) and the warping flag.
void pack_bodies(const ReconstructBatch& batch, const Eigen::Vector3d& centre, std::vector<GpuBody>& bodies);

}  // namespace hm::vk
