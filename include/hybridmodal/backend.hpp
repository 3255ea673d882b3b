// hybridmodal — reconstruction backends: turn reduced coordinates q into
// vertex positions and normals. The CPU backend (cpu_backend.hpp) is the
// reference; the Vulkan backend (vulkan_backend.hpp) runs the same maths in
// SPIR-V compute shaders. One test suite runs against every backend.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"  // ForceProjection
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

/// The engine may run parallel work on its own task system:
/// call fn(begin, end) over [0, count) split as it likes, and return when done.
using ParallelFor = std::function<void(int count, const std::function<void(int begin, int end)>& fn)>;

/// A uniform body-force field (model axes): every node i carries the force
/// m_i (accel - omega x (omega x (X_i - center))) [N] (gravity and the inertial forces
/// of a free body's frame). Backends that supports_projection() can project it onto the
/// modes while they reconstruct, as `projection` says (warped) or as Phi_i^T f_i (linear).
struct ForceField {
    Eigen::Vector3d accel = Eigen::Vector3d::Zero();   ///< [m/s^2]
    Eigen::Vector3d omega = Eigen::Vector3d::Zero();   ///< [rad/s]
    Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< [m], model space
    ForceProjection projection = ForceProjection::Consistent;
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
    /// Optional fused force projection (only if the backend supports_projection()): per body
    /// a field (nullptr entry or array: none) and the output, bodies x total_modes, set to the
    /// projection at q (float basis, ~1e-7 relative). The runtime uses it as the next step's
    /// body-force projection, so the basis streams once per frame.
    const ForceField* const* fields = nullptr;
    double* projections = nullptr;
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
    /// Whether reconstruct() also fills ReconstructBatch::projections.
    [[nodiscard]] virtual bool supports_projection() const { return false; }
};

}  // namespace hm
