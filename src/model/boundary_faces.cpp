// hybridmodal — boundary triangles of a tet mesh (mesh.hpp). In the runtime library: a
// model computes its boundary triangles (normals of the tet-node target) with it.
#include <algorithm>
#include <exception>

#include "hybridmodal/mesh.hpp"
#include "model/tet_volume.hpp"

namespace hm {

using detail::six_volume;

std::vector<std::array<int32_t, 3>> boundary_faces(const TetMesh& mesh) {
    // Faces of a positively oriented tet (0,1,2,3), each counter-clockwise seen
    // from outside: the opposite node lies on the negative side of the normal.
    static constexpr int kFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
    std::vector<std::array<int32_t, 3>> out;
    try {
        const auto n = static_cast<int64_t>(mesh.nodes.size());
        struct Entry {
            std::array<int32_t, 3> key;
            std::size_t id;  // tet * 4 + local face
        };
        std::vector<Entry> entries;
        entries.reserve(mesh.tets.size() * 4);
        for (std::size_t i = 0; i < mesh.tets.size(); ++i) {
            const auto& t = mesh.tets[i];
            if (std::any_of(t.begin(), t.end(), [n](int32_t v) { return v < 0 || v >= n; })) continue;
            for (std::size_t f = 0; f < 4; ++f) {
                std::array<int32_t, 3> key{t[kFace[f][0]], t[kFace[f][1]], t[kFace[f][2]]};
                std::sort(key.begin(), key.end());
                entries.push_back({key, i * 4 + f});
            }
        }
        std::sort(entries.begin(), entries.end(),
                  [](const Entry& a, const Entry& b) { return a.key < b.key || (a.key == b.key && a.id < b.id); });
        std::vector<std::size_t> single;
        for (std::size_t i = 0; i < entries.size();) {
            std::size_t j = i + 1;
            while (j < entries.size() && entries[j].key == entries[i].key) ++j;
            if (j == i + 1) single.push_back(entries[i].id);
            i = j;
        }
        std::sort(single.begin(), single.end());
        out.reserve(single.size());
        for (const std::size_t id : single) {
            const auto& t = mesh.tets[id / 4];
            const int* f = kFace[id % 4];
            std::array<int32_t, 3> tri{t[f[0]], t[f[1]], t[f[2]]};
            if (six_volume(mesh, t) < 0) std::swap(tri[1], tri[2]);  // keep outward for inverted input
            out.push_back(tri);
        }
    } catch (const std::exception&) {
        out.clear();
    }
    return out;
}

}  // namespace hm
