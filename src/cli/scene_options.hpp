// The options `hybridmodal render` and `hybridmodal view` share: the scene, a pre-baked
// model, the reconstruction backend, the Vulkan device and validation layers.
#pragma once
#include <CLI/CLI.hpp>
#include <string>

namespace hm::cli {

struct SceneOptions {
    std::string scene;             ///< SCENE.json (positional, required)
    std::string model;             ///< --model: pre-baked .hmodel ("" = bake the scene)
    std::string backend = "vulkan";  ///< --backend: vulkan | cpu
    int device = -1;               ///< --device: Vulkan device index (-1 = the default pick)
    bool validation = false;       ///< --validation
};

/// Adds the positional scene and --model, --backend, --device, --validation to `c`,
/// bound to `o` (which must outlive the parse). The two help texts are the command's own.
void add_scene_options(CLI::App* c, SceneOptions& o, const std::string& backend_help,
                       const std::string& validation_help);

}  // namespace hm::cli
