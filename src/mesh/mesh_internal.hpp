// hybridmodal — internals shared by the tet-mesh readers and validation.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "hybridmodal/mesh.hpp"

namespace hm::detail {

/// How validation names nodes and tets in its messages: the ids of the file
/// they came from (TetGen index, Gmsh tag), or 0-based indices by default.
struct MeshIds {
    int64_t node_base = 0;
    int64_t tet_base = 0;
    std::vector<int64_t> node_tags;  ///< when not empty: the id of node i
    std::vector<int64_t> tet_tags;   ///< when not empty: the id of tet i
    std::string node_file;           ///< file named in node messages (default: mesh.source)
    std::string tet_file;            ///< file named in tet messages (default: mesh.source)
    [[nodiscard]] int64_t node(std::size_t i) const {
        return i < node_tags.size() ? node_tags[i] : node_base + static_cast<int64_t>(i);
    }
    [[nodiscard]] int64_t tet(std::size_t i) const {
        return i < tet_tags.size() ? tet_tags[i] : tet_base + static_cast<int64_t>(i);
    }
};

/// validate_tet_mesh, naming nodes and tets with `ids`.
Status validate_tet_mesh_ids(const TetMesh& mesh, MeshReport* report, const MeshIds& ids);

/// read_tetgen / read_gmsh, validating and filling `report` (may be null).
Result<TetMesh> read_tetgen_report(const std::string& node_path, const std::string& ele_path,
                                   MeshReport* report);
Result<TetMesh> read_gmsh_report(const std::string& path, MeshReport* report);

}  // namespace hm::detail
