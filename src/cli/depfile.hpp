// `hybridmodal bake --depfile`: a Make-style dependency file naming every file the bake
// of a scene reads, so a build system (CMake's hybridmodal_bake(), Ninja, Make) rebakes
// when one of them changes (docs/INTEGRATION.md, "Baking as a build step").
#pragma once
#include <string>
#include <vector>

#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"

namespace hm::cli {

/// The files a bake of `scene` reads, absolute, in order, no duplicates: the scene file
/// (when it has one), the tet mesh (a TetGen .node with its .ele, or the other way round),
/// the render surface, and every mesh collider's file.
std::vector<std::string> scene_input_files(const SceneDesc& scene);

/// A path escaped for a Make-style rule: '\ ' for a space, '\#' for '#', '$$' for '$'.
std::string depfile_escape(const std::string& path);

/// Writes "<target>: <input> <input> ...\n" (one input per continued line) to `path`.
/// Errors name the path; a failed write leaves no file behind.
Status write_depfile(const std::string& path, const std::string& target, const std::vector<std::string>& inputs);

}  // namespace hm::cli
