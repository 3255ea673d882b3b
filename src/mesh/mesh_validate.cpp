// hybridmodal — tet-mesh validation and format dispatch (boundary_faces: model/boundary_faces.cpp).
//
// validate_tet_mesh names nodes and tets by 0-based index. The readers name them
// by the ids of their file instead (TetGen index, Gmsh tag), see MeshIds.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <exception>
#include <filesystem>
#include <numeric>

#include <Eigen/Geometry>

#include "hybridmodal/mesh.hpp"
#include "mesh/mesh_internal.hpp"
#include "mesh/text_reader.hpp"
#include "model/tet_volume.hpp"

namespace hm {
namespace {

using Key = std::array<int32_t, 4>;

using detail::six_volume;

struct UnionFind {
    std::vector<int32_t> parent;
    explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
    int32_t find(int32_t a) {
        while (parent[static_cast<std::size_t>(a)] != a) {
            auto& p = parent[static_cast<std::size_t>(a)];
            p = parent[static_cast<std::size_t>(p)];
            a = p;
        }
        return a;
    }
    void unite(int32_t a, int32_t b) { parent[static_cast<std::size_t>(find(a))] = find(b); }
};

class Validator {
public:
    Validator(const TetMesh& mesh, const detail::MeshIds& ids) : m_(mesh), ids_(ids) {
        const std::string& src = mesh.source.empty() ? std::string("mesh") : mesh.source;
        node_file_ = detail::printable(ids.node_file.empty() ? src : ids.node_file, 400);
        tet_file_ = detail::printable(ids.tet_file.empty() ? src : ids.tet_file, 400);
        src_ = detail::printable(src, 400);
    }

    /// Fills `report` (reset first) when the mesh is valid.
    Status run(MeshReport* report) {
        if (report != nullptr) *report = MeshReport{};
        if (m_.tets.empty()) return Status::error(tet_file_ + ": mesh has no tets");
        if (!m_.tet_attribute.empty() && m_.tet_attribute.size() != m_.tets.size()) {
            return Status::error(tet_file_ + ": " + std::to_string(m_.tet_attribute.size()) +
                                 " tet attributes for " + std::to_string(m_.tets.size()) + " tets");
        }
        for (std::size_t i = 0; i < m_.nodes.size(); ++i) {
            if (!m_.nodes[i].allFinite()) return node_error(i, ": coordinate is not finite");
        }
        for (std::size_t i = 0; i < m_.tets.size(); ++i) {
            if (auto s = check_tet(i); !s) return s;
        }
        if (auto s = check_duplicates(); !s) return s;
        std::vector<char> used(m_.nodes.size(), 0);
        for (const auto& t : m_.tets) {
            for (const int32_t v : t) used[static_cast<std::size_t>(v)] = 1;
        }
        for (std::size_t i = 0; i < used.size(); ++i) {
            if (!used[i]) return node_error(i, " is not used by any tet");
        }
        const int pieces = count_components();
        if (report != nullptr) {
            report->components = pieces;
            if (pieces > 1) report->warnings.push_back(src_ + ": " + std::to_string(pieces) + " disconnected pieces");
        }
        return Status::ok();
    }

private:
    Status node_error(std::size_t i, const std::string& what) const {
        return Status::error(node_file_ + ": node " + std::to_string(ids_.node(i)) + what);
    }
    Status tet_error(std::size_t i, const std::string& what) const {
        return Status::error(tet_file_ + ": tet " + std::to_string(ids_.tet(i)) + ": " + what);
    }

    Status check_tet(std::size_t i) const {
        const auto& t = m_.tets[i];
        for (std::size_t a = 0; a < 4; ++a) {
            if (t[a] < 0 || static_cast<std::size_t>(t[a]) >= m_.nodes.size()) {
                return tet_error(i, "node index " + std::to_string(t[a]) + " out of range (mesh has " +
                                        std::to_string(m_.nodes.size()) + " nodes)");
            }
            for (std::size_t b = 0; b < a; ++b) {
                if (t[a] == t[b]) {
                    return tet_error(i, "node " + std::to_string(ids_.node(static_cast<std::size_t>(t[a]))) +
                                            " appears twice");
                }
            }
        }
        double longest = 0;
        for (std::size_t a = 0; a < 4; ++a) {
            for (std::size_t b = a + 1; b < 4; ++b) {
                longest = std::max(longest, (m_.nodes[static_cast<std::size_t>(t[a])] -
                                             m_.nodes[static_cast<std::size_t>(t[b])]).norm());
            }
        }
        const double v6 = six_volume(m_, t);
        if (!(std::abs(v6) > 1e-12 * longest * longest * longest)) {
            return tet_error(i, "degenerate (volume " + detail::format_number(v6 / 6) + ")");
        }
        if (v6 < 0) return tet_error(i, "inverted (volume " + detail::format_number(v6 / 6) + ")");
        return Status::ok();
    }

    Status check_duplicates() const {
        std::vector<std::pair<Key, std::size_t>> keys(m_.tets.size());
        for (std::size_t i = 0; i < m_.tets.size(); ++i) {
            keys[i] = {m_.tets[i], i};
            std::sort(keys[i].first.begin(), keys[i].first.end());
        }
        std::sort(keys.begin(), keys.end());
        for (std::size_t i = 1; i < keys.size(); ++i) {
            if (keys[i].first == keys[i - 1].first) {
                return tet_error(keys[i].second, "same nodes as tet " + std::to_string(ids_.tet(keys[i - 1].second)));
            }
        }
        return Status::ok();
    }

    int count_components() const {
        UnionFind uf(m_.nodes.size());
        for (const auto& t : m_.tets) {
            for (std::size_t a = 1; a < 4; ++a) uf.unite(t[0], t[a]);
        }
        int pieces = 0;
        for (std::size_t i = 0; i < m_.nodes.size(); ++i) {
            if (uf.find(static_cast<int32_t>(i)) == static_cast<int32_t>(i)) ++pieces;
        }
        return pieces;
    }

    const TetMesh& m_;
    const detail::MeshIds& ids_;
    std::string node_file_, tet_file_, src_;
};

std::string lower_extension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}

}  // namespace

namespace detail {
Status validate_tet_mesh_ids(const TetMesh& mesh, MeshReport* report, const MeshIds& ids) {
    try {
        return Validator(mesh, ids).run(report);
    } catch (const std::exception& e) {
        return Status::error(printable(mesh.source, 400) + ": validation failed (" + printable(e.what(), 200) + ")");
    }
}
}  // namespace detail

Status validate_tet_mesh(const TetMesh& mesh, MeshReport* report) {
    return detail::validate_tet_mesh_ids(mesh, report, detail::MeshIds{});
}

Result<TetMesh> read_tet_mesh(const std::string& path, MeshReport* report) {
    try {
        const std::string ext = lower_extension(path);
        if (ext == ".node") return detail::read_tetgen_report(path, "", report);
        if (ext == ".ele") {
            const std::string node = std::filesystem::path(path).replace_extension(".node").string();
            return detail::read_tetgen_report(node, path, report);
        }
        if (ext == ".msh") return detail::read_gmsh_report(path, report);
        return Status::error(detail::printable(path, 400) +
                             ": unsupported mesh format (expected .node, .ele or .msh)");
    } catch (const std::exception& e) {
        return Status::error(detail::printable(path, 400) + ": " + detail::printable(e.what(), 200));
    }
}

}  // namespace hm
