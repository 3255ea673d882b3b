// The options render and view share (see scene_options.hpp).
#include "cli/scene_options.hpp"

namespace hm::cli {

void add_scene_options(CLI::App* c, SceneOptions& o, const std::string& backend_help,
                       const std::string& validation_help) {
    c->add_option("scene", o.scene, "SCENE.json")->required();
    c->add_option("--model", o.model, "pre-baked MODEL.hmodel (default: bake the scene)");
    c->add_option("--backend", o.backend, backend_help);
    c->add_option("--device", o.device, "Vulkan device index (see `hybridmodal devices`)");
    c->add_flag("--validation", o.validation, validation_help);
}

}  // namespace hm::cli
