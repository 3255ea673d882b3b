// hybridmodal — reconstruction backends: turn reduced coordinates q into
// vertex positions and normals. The CPU backend (cpu_backend.hpp) is the
// reference; the Vulkan backend (vulkan_backend.hpp) runs the same maths in
// SPIR-V compute shaders. One test suite runs against every backend.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "hybridmodal/model.hpp"
#include "hybridmodal/status.hpp"

namespace hm {

/// Which vertices to reconstruct.
enum class ReconstructTarget : uint8_t {
    TetNodes = 0,  ///< the model's input nodes (an interface node: mean of its copies)
    Render = 1,    ///< the render mesh (model.render), through the embedding
};

/// How render vertices are reconstructed.
enum class EmbeddingPath : uint8_t {
    ThroughNodes = 0,  ///< warp the tet nodes, then x = sum_j b_j x_j
    Direct = 1,        ///< per vertex: w = sum b_j Psi_j q, u = sum b_j Phi_j q, x = X + W(w) u
};

/// A batch of bodies that share one model, reconstructed together.
struct ReconstructBatch {
    const Model* model = nullptr;
    ReconstructTarget target = ReconstructTarget::Render;
    EmbeddingPath path = EmbeddingPath::ThroughNodes;
    bool normals = true;         ///< also compute vertex normals (area-weighted, from the deformed triangles)
    int bodies = 0;
    const double* q = nullptr;   ///< bodies x model->total_modes, body-major
    const double* transforms = nullptr;  ///< bodies x 12: row-major 3x4 [R | t], model -> world; nullptr = identity
    const uint8_t* warping = nullptr;    ///< bodies flags; nullptr = all on
};

/// Host-side output, body-major: positions[(b * vertices + v) * 3 + c].
struct HostVertices {
    int bodies = 0;
    int vertices = 0;
    std::vector<float> positions;  ///< [m], world space
    std::vector<float> normals;    ///< unit, world space (empty if not requested)
};

/// Number of output vertices of a target for a model.
int target_vertex_count(const Model& model, ReconstructTarget target);

class ReconstructionBackend {
public:
    virtual ~ReconstructionBackend() = default;
    [[nodiscard]] virtual std::string name() const = 0;
    /// Reconstructs the batch. If `out` is not null the result is also read back
    /// to the host (the Vulkan backend otherwise keeps it in its output buffers).
    virtual Status reconstruct(const ReconstructBatch& batch, HostVertices* out) = 0;
};

}  // namespace hm
