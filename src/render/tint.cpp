// hybridmodal renderer — per render-vertex colours from the model's regions.
#include "render/scene_renderer.hpp"

namespace hm::render {

MeshShading default_shading(const hm::Model& model) {
    return model.render.from_tet_boundary ? MeshShading::Flat : MeshShading::Smooth;
}

std::vector<float> render_vertex_tint(const hm::Model& model, const TintColors& colors) {
    const size_t n = model.render.rest.size();
    std::vector<float> tint(n * 3);
    for (size_t v = 0; v < n; ++v) {
        const std::array<float, 3>* c = &colors.deformable;
        if (v < model.render.embedding.size()) {
            const auto& e = model.render.embedding[v];
            if (e.region >= 0 && static_cast<size_t>(e.region) < model.regions.size()) {
                const auto& R = model.regions[e.region];
                if (R.kind == RegionKind::Rigid) c = &colors.rigid;
                if (colors.anchored_shade && e.tet < 0 && e.weight[0] > 0) {
                    const int copy = e.copy[0];
                    if (copy >= 0 && static_cast<size_t>(copy) < model.copy_region.size()) {
                        const auto& Rc = model.regions[model.copy_region[copy]];
                        const int local = model.copy_local[copy];
                        if (local >= 0 && static_cast<size_t>(local) < Rc.anchored.size() && Rc.anchored[local])
                            c = &colors.anchored;
                    }
                }
            }
        }
        for (int k = 0; k < 3; ++k) tint[3 * v + k] = (*c)[k];
    }
    return tint;
}

}  // namespace hm::render
