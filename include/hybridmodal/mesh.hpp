// hybridmodal — tetrahedral and surface mesh input.
//
// Readers validate everything they read and return a one-line error naming the
// file and the line or element on bad input. They never throw or abort.
// The readers, validate_tet_mesh and make_box_tet_mesh are in hybridmodal::bake; the types
// and boundary_faces are in hybridmodal::runtime (which never links a mesh reader).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/status.hpp"

namespace hm {

/// A linear tetrahedral mesh. Lengths in metres.
struct TetMesh {
    std::vector<Eigen::Vector3d> nodes;          ///< rest positions [m], 0-based
    std::vector<std::array<int32_t, 4>> tets;    ///< node indices, positively oriented
    std::vector<int32_t> tet_attribute;          ///< region attribute / physical tag per tet (0 if none)
    std::string source;                          ///< file the mesh was read from (for messages)
};

/// A triangle surface (render mesh). Lengths in metres.
struct SurfaceMesh {
    std::vector<Eigen::Vector3d> vertices;
    std::vector<std::array<int32_t, 3>> triangles;  ///< counter-clockwise seen from outside
    std::string source;
};

/// What validation found that is not an error.
struct MeshReport {
    int components = 1;                  ///< connected pieces (by shared nodes)
    std::vector<std::string> warnings;   ///< e.g. "mesh has 2 disconnected pieces"
};

/// Reads a TetGen mesh. `node_path` is the .node file; the .ele file is found next
/// to it (same stem) unless `ele_path` is given. 0- or 1-based indices, optional
/// node attributes/boundary markers, optional tet region attribute column.
Result<TetMesh> read_tetgen(const std::string& node_path, const std::string& ele_path = "");

/// Reads a Gmsh .msh file: MSH 2.x or 4.1, ASCII or binary (either byte order,
/// data size 8). Only 4-node tetrahedra (element type 4) are kept; their physical
/// tag becomes the tet attribute (0 if none).
Result<TetMesh> read_gmsh(const std::string& path);

/// Dispatches on the extension: .node / .ele -> TetGen, .msh -> Gmsh.
/// The result is validated (validate_tet_mesh) before it is returned.
Result<TetMesh> read_tet_mesh(const std::string& path, MeshReport* report = nullptr);

/// Checks a mesh: finite coordinates, indices in range, no degenerate or inverted
/// tets (relative volume tolerance), no unreferenced nodes, no duplicate tets.
/// Disconnected pieces are not an error: they are counted and warned about.
Status validate_tet_mesh(const TetMesh& mesh, MeshReport* report = nullptr);

/// How read_surface treats the vertices of formats read through assimp.
struct SurfaceReadOptions {
    /// Merge vertices at identical positions (exact equality; -0.0 == 0.0), in
    /// first-occurrence order, triangles remapped (none dropped). STL lists every
    /// triangle's 3 corners on their own, so a closed STL surface of T triangles
    /// arrives as 3T vertices, about 6x what it shares. Applies to every format read
    /// through assimp (STL, PLY, glTF, ...); OBJ and OFF are indexed and read as the
    /// file lists them, whatever this says. false: keep assimp's vertices as they come
    /// (for STL: 3 per triangle, in file order). Scene key "surface_weld" (docs/SCENE.md).
    bool weld = true;
};

/// Reads a triangle surface: OBJ and OFF by the library's own parsers (the file's
/// vertex order and count are kept, nothing is merged), other formats (PLY, STL,
/// glTF, ...) through assimp, welded unless options.weld is false. Faces are
/// triangulated.
Result<SurfaceMesh> read_surface(const std::string& path, const SurfaceReadOptions& options = {});

/// Boundary triangles of a tet mesh (faces used by one tet), oriented outward.
std::vector<std::array<int32_t, 3>> boundary_faces(const TetMesh& mesh);

/// How make_box_tet_mesh splits each cube into tets.
enum class BoxSplit {
    Six,   ///< 6 tets around the main diagonal (Kuhn / Freudenthal): every cube alike
    Five,  ///< 5 tets: a central tet on the 4 corners of even global parity (i + j + k), 4 corner tets;
           ///< neighbouring cubes split their shared face along the same diagonal (conforming)
};

/// A structured box mesh of [0, size.x] x [0, size.y] x [0, size.z] [m], split into
/// nx x ny x nz equal cells of 5 or 6 tets. Node (i, j, k) (0 <= i <= nx, ...) is at
/// (size.x i / nx, size.y j / ny, size.z k / nz) and has index (k (ny + 1) + j) (nx + 1) + i.
/// Tets are positively oriented, cell by cell in the same (i fastest) order; attribute 0.
/// Errors: a cell count < 1 or > 1000, or a size that is not finite and > 0.
Result<TetMesh> make_box_tet_mesh(int nx, int ny, int nz, const Eigen::Vector3d& size, BoxSplit split = BoxSplit::Six);

}  // namespace hm
