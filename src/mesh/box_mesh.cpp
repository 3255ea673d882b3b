// make_box_tet_mesh: the structured box meshes used by the tests, benchmarks and the
// stability atlas (one definition; mesh.hpp documents the layout).
#include <Eigen/Geometry>
#include <Eigen/Geometry>
#include <string>

#include "hybridmodal/mesh.hpp"

namespace hm {

Result<TetMesh> make_box_tet_mesh(int nx, int ny, int nz, const Eigen::Vector3d& size, BoxSplit split) {
    for (int n : {nx, ny, nz})
        if (n < 1 || n > 1000)
            return Result<TetMesh>::failure("make_box_tet_mesh: cell counts must be in [1, 1000] (got " + std::to_string(nx) +
                                            " x " + std::to_string(ny) + " x " + std::to_string(nz) + ")");
    if (!size.allFinite() || !(size.minCoeff() > 0))
        return Result<TetMesh>::failure("make_box_tet_mesh: the box size must be finite and > 0 in x, y and z");
    TetMesh m;
    m.source = "box " + std::to_string(nx) + "x" + std::to_string(ny) + "x" + std::to_string(nz) +
               (split == BoxSplit::Five ? " (5 tets per cell)" : " (6 tets per cell)");
    auto id = [&](int i, int j, int k) { return static_cast<int32_t>((k * (ny + 1) + j) * (nx + 1) + i); };
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i)
                m.nodes.emplace_back(size.x() * i / nx, size.y() * j / ny, size.z() * k / nz);
    const auto& x = m.nodes;
    auto oriented = [&](std::array<int32_t, 4> t, int a, int b) {
        if ((x[t[1]] - x[t[0]]).dot((x[t[2]] - x[t[0]]).cross(x[t[3]] - x[t[0]])) < 0) std::swap(t[a], t[b]);
        return t;
    };
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i) {
                if (split == BoxSplit::Six) {
                    // One tet per permutation of the axes: the path (0,0,0) -> ... -> (1,1,1).
                    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
                    for (const auto& p : perms) {
                        int c[3] = {0, 0, 0};
                        std::array<int32_t, 4> t{};
                        t[0] = id(i, j, k);
                        for (int s = 0; s < 3; ++s) {
                            c[p[s]] = 1;
                            t[s + 1] = id(i + c[0], j + c[1], k + c[2]);
                        }
                        m.tets.push_back(oriented(t, 1, 2));
                    }
                    continue;
                }
                std::array<std::array<int, 3>, 4> even{}, odd{};
                int ne = 0, no = 0;
                for (int c = 0; c < 8; ++c) {
                    const std::array<int, 3> o{c & 1, (c >> 1) & 1, (c >> 2) & 1};
                    if ((i + j + k + o[0] + o[1] + o[2]) % 2 == 0) even[ne++] = o;
                    else odd[no++] = o;
                }
                auto node = [&](const std::array<int, 3>& o) { return id(i + o[0], j + o[1], k + o[2]); };
                m.tets.push_back(oriented({node(even[0]), node(even[1]), node(even[2]), node(even[3])}, 2, 3));
                for (const auto& tip : odd) {
                    std::array<int32_t, 4> t{node(tip), 0, 0, 0};
                    for (int a = 0; a < 3; ++a) {
                        std::array<int, 3> nb = tip;
                        nb[a] ^= 1;  // the 3 edge neighbours of a corner have the other parity
                        t[a + 1] = node(nb);
                    }
                    m.tets.push_back(oriented(t, 2, 3));
                }
            }
    m.tet_attribute.assign(m.tets.size(), 0);
    return m;
}

}  // namespace hm
