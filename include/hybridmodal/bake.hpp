// hybridmodal — the offline bake: FEM assembly, generalised eigenproblem per
// region, rigid bases, Psi, interface selection, render-mesh embedding.
// Bake code is apart from runtime code: the runtime never includes this.
#pragma once
#include <functional>
#include <string>

#include "hybridmodal/mesh.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"

namespace hm {

/// Progress callback: stage name and fraction in [0, 1].
using BakeProgress = std::function<void(const std::string& stage, double fraction)>;

struct BakeOptions {
    BakeProgress progress;          ///< optional
    double rank_tolerance = 1e-9;   ///< relative singular-value cut for G
};

/// Bakes a model from an in-memory mesh (validated first), optional surface,
/// and a scene description (materials, regions, anchors, interface cap).
Result<Model> bake(const TetMesh& mesh, const SurfaceMesh* surface, const SceneDesc& scene,
                   const BakeOptions& options = {});

/// Reads the scene's mesh and surface and bakes.
Result<Model> bake_scene(const SceneDesc& scene, const BakeOptions& options = {});

/// Default constrained-node cap per interface piece for a deformable region with
/// k modes that is constrained by `pieces` connected interface pieces in all: the
/// region's budget of ~0.55 k boundary rows (6 per node) is split between them.
int default_constrained_cap(int k, int pieces = 1);

}  // namespace hm
