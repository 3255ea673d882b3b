// "Baked on first use": the tools (simulate, render, view) bake a scene once and
// keep the .hmodel in a cache folder, keyed by everything the bake reads (the
// bake-relevant scene settings, the mesh and surface file contents, and the
// library's bake revision). A corrupt or stale entry is rebaked; a cache folder
// that cannot be written just means baking every time.
//
// Folder: $HM_CACHE_DIR, else $XDG_CACHE_HOME/hybridmodal, else ~/.cache/hybridmodal.
// HM_CACHE_DIR=off disables the cache.
#pragma once
#include <string>

#include "hybridmodal/bake.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"

namespace hm::cli {

/// Hex key of the bake inputs (scene settings + mesh/surface bytes + bake revision).
Result<std::string> bake_cache_key(const SceneDesc& scene);

/// The cached model for `scene`, or a fresh bake (stored in the cache when it can be).
/// `note` (optional) is set to "cache hit <path>", "baked, cached at <path>" or "baked (no cache: why)".
Result<Model> bake_scene_cached(const SceneDesc& scene, std::string* note = nullptr);

}  // namespace hm::cli
