// hybridmodal — TetGen .node / .ele reader.
//
// .node: header "N dim nattr nbmark" (trailing fields may be left out, as TetGen
//        allows), then N lines "i x y z [attr...] [marker]".
// .ele:  header "M nodes_per_tet nattr", then M lines "i n0 n1 n2 n3 [attr...]".
// '#' starts a comment; blank lines are skipped. The first node id (0 or 1) sets
// the numbering of the node references in .ele. Node and tet ids must be
// consecutive. The first tet attribute is the region id (must be an integer).
#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <limits>

#include "hybridmodal/mesh.hpp"
#include "mesh/mesh_internal.hpp"
#include "mesh/text_reader.hpp"

namespace hm {
namespace {

using detail::LineReader;

constexpr int64_t kMaxCount = std::numeric_limits<int32_t>::max();
constexpr int64_t kMaxAttributes = 1 << 20;

/// Checks that the id on the current line is the next consecutive id.
/// `base` is set from the first record (must be 0 or 1).
Status check_id(const LineReader& r, const char* what, int64_t count_so_far, int64_t& base) {
    int64_t id = 0;
    if (auto s = r.get_int(0, id, std::string(what) + " id"); !s) return s;
    if (count_so_far == 0) {
        if (id != 0 && id != 1) {
            return r.error(std::string("first ") + what + " id must be 0 or 1, got " + std::to_string(id));
        }
        base = id;
        return Status::ok();
    }
    const int64_t expected = base + count_so_far;
    if (id >= base && id < expected) return r.error("duplicate " + std::string(what) + " id " + std::to_string(id));
    if (id != expected) {
        return r.error(std::string(what) + " ids must be consecutive: expected " + std::to_string(expected) +
                       ", got " + std::to_string(id));
    }
    return Status::ok();
}

Status read_nodes(LineReader& r, TetMesh& mesh, int64_t& base) {
    if (!r.next()) return r.eof("expected the header 'N dim nattr nbmark'");
    if (r.size() > 4) return r.expect_size(4, "header 'N dim nattr nbmark'");
    int64_t n = 0, dim = 3, nattr = 0, nbmark = 0;
    if (auto s = r.get_int(0, n, "node count", 0, kMaxCount); !s) return s;
    if (r.size() > 1) {
        if (auto s = r.get_int(1, dim, "dimension"); !s) return s;
    }
    if (dim != 3) return r.error("dimension must be 3, got " + std::to_string(dim));
    if (r.size() > 2) {
        if (auto s = r.get_int(2, nattr, "attribute count", 0, kMaxAttributes); !s) return s;
    }
    if (r.size() > 3) {
        if (auto s = r.get_int(3, nbmark, "boundary marker count", 0, 1); !s) return s;
    }
    if (n == 0) return r.error("no nodes");
    const auto per_line = static_cast<std::size_t>(4 + nattr + nbmark);
    mesh.nodes.reserve(detail::reserve_cap(n, r.bytes_left()));
    for (int64_t k = 0; k < n; ++k) {
        if (!r.next()) {
            return r.eof("expected " + std::to_string(n) + " nodes, got " + std::to_string(k));
        }
        if (auto s = r.expect_size(per_line, "node"); !s) return s;
        if (auto s = check_id(r, "node", k, base); !s) return s;
        Eigen::Vector3d x;
        for (int c = 0; c < 3; ++c) {
            if (auto s = r.get_double(1 + c, x[c], "coordinate"); !s) return s;
        }
        double attr = 0;
        for (std::size_t a = 0; a < static_cast<std::size_t>(nattr); ++a) {
            if (auto s = r.get_double(4 + a, attr, "node attribute"); !s) return s;
        }
        int64_t marker = 0;
        if (nbmark != 0) {
            if (auto s = r.get_int(per_line - 1, marker, "boundary marker"); !s) return s;
        }
        mesh.nodes.push_back(x);
    }
    if (r.next()) return r.error("unexpected data after the last node");
    return Status::ok();
}

/// Converts a region attribute to an int; it must be integer-valued.
Status region_of(const LineReader& r, std::size_t token, int32_t& out) {
    double a = 0;
    if (auto s = r.get_double(token, a, "tet attribute"); !s) return s;
    const double rounded = std::round(a);
    if (std::abs(a - rounded) > 1e-6 * std::max(1.0, std::abs(a)) ||
        rounded < std::numeric_limits<int32_t>::min() || rounded > std::numeric_limits<int32_t>::max()) {
        return r.error("region attribute " + detail::printable(r[token]) + " is not a 32-bit integer");
    }
    out = static_cast<int32_t>(rounded);
    return Status::ok();
}

Status read_tets(LineReader& r, TetMesh& mesh, int64_t node_base, int64_t& tet_base) {
    if (!r.next()) return r.eof("expected the header 'M nodes_per_tet nattr'");
    if (r.size() > 3) return r.expect_size(3, "header 'M nodes_per_tet nattr'");
    int64_t m = 0, per_tet = 4, nattr = 0;
    if (auto s = r.get_int(0, m, "tet count", 0, kMaxCount); !s) return s;
    if (r.size() > 1) {
        if (auto s = r.get_int(1, per_tet, "nodes per tet"); !s) return s;
    }
    if (per_tet == 10) return r.error("quadratic tets not supported (10 nodes per tet)");
    if (per_tet != 4) return r.error("nodes per tet must be 4, got " + std::to_string(per_tet));
    if (r.size() > 2) {
        if (auto s = r.get_int(2, nattr, "attribute count", 0, kMaxAttributes); !s) return s;
    }
    if (m == 0) return r.error("no tets");
    const auto per_line = static_cast<std::size_t>(5 + nattr);
    const auto node_count = static_cast<int64_t>(mesh.nodes.size());
    const std::size_t cap = detail::reserve_cap(m, r.bytes_left());
    mesh.tets.reserve(cap);
    mesh.tet_attribute.reserve(cap);
    for (int64_t k = 0; k < m; ++k) {
        if (!r.next()) return r.eof("expected " + std::to_string(m) + " tets, got " + std::to_string(k));
        if (auto s = r.expect_size(per_line, "tet"); !s) return s;
        if (auto s = check_id(r, "tet", k, tet_base); !s) return s;
        std::array<int32_t, 4> t{};
        for (std::size_t c = 0; c < 4; ++c) {
            int64_t v = 0;
            if (auto s = r.get_int(1 + c, v, "node index", node_base, node_base + node_count - 1); !s) return s;
            t[c] = static_cast<int32_t>(v - node_base);
        }
        int32_t region = 0;
        if (nattr > 0) {
            if (auto s = region_of(r, 5, region); !s) return s;
            double ignored = 0;
            for (std::size_t a = 1; a < static_cast<std::size_t>(nattr); ++a) {
                if (auto s = r.get_double(5 + a, ignored, "tet attribute"); !s) return s;
            }
        }
        mesh.tets.push_back(t);
        mesh.tet_attribute.push_back(region);
    }
    if (r.next()) return r.error("unexpected data after the last tet");
    return Status::ok();
}

}  // namespace

namespace detail {

Result<TetMesh> read_tetgen_report(const std::string& node_path, const std::string& ele_path,
                                   MeshReport* report) {
    try {
        std::string ele = ele_path;
        if (ele.empty()) ele = std::filesystem::path(node_path).replace_extension(".ele").string();
        TetMesh mesh;
        mesh.source = node_path;
        MeshIds ids;
        {
            auto text = read_file_text(node_path);
            if (!text) return text.status();
            LineReader r(node_path, std::move(*text), '#');
            if (auto s = read_nodes(r, mesh, ids.node_base); !s) return s;
        }
        {
            auto text = read_file_text(ele);
            if (!text) return text.status();
            LineReader r(ele, std::move(*text), '#');
            if (auto s = read_tets(r, mesh, ids.node_base, ids.tet_base); !s) return s;
        }
        // Node errors name the .node file, tet errors the .ele file.
        ids.node_file = node_path;
        ids.tet_file = ele;
        if (auto s = validate_tet_mesh_ids(mesh, report, ids); !s) return s;
        return mesh;
    } catch (const std::exception& e) {
        return Status::error(printable(node_path, 400) + ": " + printable(e.what(), 200));
    }
}

}  // namespace detail

Result<TetMesh> read_tetgen(const std::string& node_path, const std::string& ele_path) {
    return detail::read_tetgen_report(node_path, ele_path, nullptr);
}

}  // namespace hm
