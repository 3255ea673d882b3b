// hybridmodal — the "colliders" array of a scene file (internal; docs/SCENE.md).
#pragma once
#include <string>
#include <vector>

#include "hybridmodal/scene.hpp"
#include "scene/json_util.hpp"

namespace hm::scene_json {

/// Parses "colliders"; throws scene_json::Error with the JSON path on bad input.
/// Mesh paths are resolved against `base_dir`; files are not read here.
std::vector<ColliderDesc> parse_colliders(const Value& v, const std::string& base_dir);

}  // namespace hm::scene_json
