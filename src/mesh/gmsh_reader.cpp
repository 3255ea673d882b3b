// hybridmodal — Gmsh .msh reader (MSH 2.x and 4.1, ASCII and binary).
//
// Kept from the file: 4-node tetrahedra (element type 4) and their nodes.
// * Tet attribute: v2 = first element tag (the physical tag); v4.1 = first
//   physical tag of the tet's volume entity in $Entities (0 if it has none, or
//   if the file has no $Entities section).
// * Node rule: the mesh keeps every node that a tet uses, in ascending tag
//   order (tags may be non-contiguous and are remapped to 0..N-1). Nodes used
//   only by other elements (points, lines, triangles) are dropped. Nodes used by
//   no element at all are kept too, so validation reports them
//   ("node <tag> is not used by any tet").
// * Other element types and other sections ($PhysicalNames, $Comments, ...) are
//   skipped (up to their $End line). MSH 4.0, partitioned meshes and 10-node
//   tets (type 11) are errors.
// ASCII records are read one per line, as Gmsh writes them.
// Binary files (file-type 1; data-size must be 8) follow the "one" int after
// the format line in either byte order: the payloads of $Nodes, $Elements (and
// $Entities in 4.1) are then binary -- 2.2: int tags and counts; 4.1: size_t
// counts and tags, int entity dims/tags/types -- and every value is byte-swapped
// when the file was written on a machine of the other byte order. Binary
// elements carry no length, so element types must be among Gmsh's fixed-size
// types (1-31, 92, 93). Errors in binary payloads name the section and the byte
// offset.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <map>

#include "hybridmodal/mesh.hpp"
#include "mesh/binary_values.hpp"
#include "mesh/mesh_internal.hpp"
#include "mesh/text_reader.hpp"

namespace hm {
namespace {

using detail::BinaryValues;
using detail::LineReader;

constexpr int64_t kMaxCount = std::numeric_limits<int32_t>::max();
constexpr int64_t kI32Min = std::numeric_limits<int32_t>::min();
constexpr int64_t kI32Max = std::numeric_limits<int32_t>::max();
constexpr int kTet4 = 4;
constexpr int kTet10 = 11;

/// Nodes of a Gmsh element type (the fixed-size types of the MSH documentation), 0 if unknown.
int64_t nodes_of_type(int64_t type) {
    static constexpr int kNodes[32] = {0, 2,  3,  4,  4,  8,  6,  5,  3,  6,  9,  10, 27, 18, 14, 1,
                                       8, 20, 15, 13, 9,  10, 12, 15, 15, 21, 4,  5,  6,  20, 35, 56};
    if (type >= 0 && type < 32) return kNodes[type];
    if (type == 92) return 64;   // 64-node third order hexahedron
    if (type == 93) return 125;  // 125-node fourth order hexahedron
    return 0;
}

class GmshReader {
public:
    explicit GmshReader(LineReader& r) : r_(r), b_(r) {}

    Status parse() {
        while (r_.next()) {
            if (r_.size() != 1 || r_[0].empty() || r_[0][0] != '$') {
                return r_.error("expected a section header such as $Nodes, got '" + detail::printable(r_[0]) + "'");
            }
            const std::string name(r_[0]);
            Status s;
            if (name == "$MeshFormat") {
                s = format();
            } else if (name == "$NOD" || name == "$ELM") {
                s = r_.error("MSH version 1 is not supported (save as MSH 2.2 or 4.1)");
            } else if (!have_format_) {
                s = r_.error("expected $MeshFormat first, got " + detail::printable(name));
            } else if (name == "$Nodes") {
                s = binary_ ? (v2_ ? nodes_v2_bin() : nodes_v4_bin()) : (v2_ ? nodes_v2() : nodes_v4());
            } else if (name == "$Elements") {
                s = binary_ ? (v2_ ? elements_v2_bin() : elements_v4_bin()) : (v2_ ? elements_v2() : elements_v4());
            } else if (name == "$Entities" && !v2_) {
                s = binary_ ? entities_bin() : entities();
            } else if (name == "$PartitionedEntities") {
                s = r_.error("partitioned meshes are not supported");
            } else {
                s = skip(name);
            }
            if (!s) return s;
        }
        if (!have_format_) return Status::error(r_.path() + ": no $MeshFormat section (not a Gmsh file?)");
        if (!have_nodes_) return Status::error(r_.path() + ": no $Nodes section");
        if (!have_elements_) return Status::error(r_.path() + ": no $Elements section");
        if (tets_.empty()) return Status::error(r_.path() + ": no 4-node tetrahedra (element type 4)");
        return Status::ok();
    }

    /// Builds the mesh after a successful parse (see the node rule above).
    void build(TetMesh& mesh, detail::MeshIds& ids) const {
        std::vector<int32_t> remap(nodes_.size(), -1);
        for (std::size_t i = 0; i < nodes_.size(); ++i) {
            if (use_[i] == kUsedByOther) continue;
            remap[i] = static_cast<int32_t>(mesh.nodes.size());
            mesh.nodes.push_back(nodes_[i].x);
            ids.node_tags.push_back(nodes_[i].tag);
        }
        for (const Tet& t : tets_) {
            std::array<int32_t, 4> n{};
            for (std::size_t c = 0; c < 4; ++c) n[c] = remap[static_cast<std::size_t>(t.nodes[c])];
            mesh.tets.push_back(n);
            mesh.tet_attribute.push_back(t.attribute);
            ids.tet_tags.push_back(t.tag);
        }
    }

private:
    struct Node {
        int64_t tag;
        Eigen::Vector3d x;
        int64_t line;  // ASCII: line number; binary: byte offset of the record
    };
    struct Tet {
        int64_t tag;
        std::array<int32_t, 4> nodes;  // indices into nodes_
        int32_t attribute;
    };
    enum : char { kUnused = 0, kUsedByOther = 1, kUsedByTet = 2 };

    Status expect_end(const std::string& end) {
        if (!r_.next()) return r_.eof("expected " + end);
        if (r_.size() != 1 || r_[0] != end) {
            return r_.error("expected " + end + ", got '" + detail::printable(r_[0]) + "'");
        }
        return Status::ok();
    }

    Status skip(const std::string& name) {
        const std::string end = "$End" + name.substr(1);
        while (r_.next()) {
            if (r_[0] == end) return Status::ok();
        }
        return r_.eof("expected " + detail::printable(end));
    }

    Status format() {
        if (have_format_) return r_.error("second $MeshFormat section");
        if (!r_.next()) return r_.eof("expected 'version file-type data-size'");
        if (auto s = r_.expect_size(3, "$MeshFormat 'version file-type data-size'"); !s) return s;
        double version = 0;
        int64_t file_type = 0, data_size = 0;
        if (auto s = r_.get_double(0, version, "version"); !s) return s;
        if (auto s = r_.get_int(1, file_type, "file type"); !s) return s;
        if (file_type != 0 && file_type != 1) {
            return r_.error("file type must be 0 (ASCII) or 1 (binary), got " + std::to_string(file_type));
        }
        if (auto s = r_.get_int(2, data_size, "data size"); !s) return s;
        binary_ = file_type == 1;
        if (binary_ && data_size != 8) {
            return r_.error("data size must be 8 (sizeof(size_t) and sizeof(double)) in a binary file, got " +
                            std::to_string(data_size));
        }
        if (version >= 2 && version < 3) {
            v2_ = true;
        } else if (std::abs(version - 4.1) < 1e-9) {
            v2_ = false;
        } else if (version >= 4 && version < 4.1) {
            return r_.error("MSH 4.0 is not supported (save as MSH 4.1 or 2.2)");
        } else {
            return r_.error("unsupported MSH version " + detail::printable(r_[0]) + " (expected 2.x or 4.1)");
        }
        if (binary_) {
            // The int 1 in the writer's byte order, right after the format line.
            b_.begin("$MeshFormat");
            int32_t one = 0;
            if (!b_.raw(&one, sizeof one)) return b_.error("unexpected end of file, expected the binary int 1");
            if (one != 1) {
                b_.set_swap(true);
                int32_t swapped = 0;
                std::memcpy(&swapped, &one, sizeof one);
                auto* c = reinterpret_cast<unsigned char*>(&swapped);
                std::reverse(c, c + sizeof swapped);
                if (swapped != 1) {
                    return b_.error("the int after the format line is " + std::to_string(one) +
                                    ", expected 1 in either byte order (corrupt binary file?)");
                }
            }
        }
        have_format_ = true;
        return expect_end("$EndMeshFormat");
    }

    // ---- nodes -------------------------------------------------------------

    Status read_node_tag(std::size_t token, int64_t& tag) const {
        return r_.get_int(token, tag, "node tag", 1, INT64_MAX);
    }
    Status read_xyz(std::size_t first, Eigen::Vector3d& x) const {
        for (int c = 0; c < 3; ++c) {
            if (auto s = r_.get_double(first + static_cast<std::size_t>(c), x[c], "coordinate"); !s) return s;
        }
        return Status::ok();
    }

    /// Sorts nodes by tag (after $Nodes) and rejects duplicate tags.
    Status finish_nodes() {
        std::stable_sort(nodes_.begin(), nodes_.end(), [](const Node& a, const Node& b) { return a.tag < b.tag; });
        for (std::size_t i = 1; i < nodes_.size(); ++i) {
            if (nodes_[i].tag == nodes_[i - 1].tag) {
                const Node& later = nodes_[i].line > nodes_[i - 1].line ? nodes_[i] : nodes_[i - 1];
                const std::string where = binary_ ? ": $Nodes (binary, byte " + std::to_string(later.line) + ")"
                                                  : ":" + std::to_string(later.line);
                return Status::error(r_.path() + where + ": duplicate node tag " + std::to_string(later.tag));
            }
        }
        use_.assign(nodes_.size(), kUnused);
        have_nodes_ = true;
        return expect_end("$EndNodes");
    }

    Status nodes_v2() {
        if (have_nodes_) return r_.error("second $Nodes section");
        if (!r_.next()) return r_.eof("expected the node count");
        int64_t n = 0;
        if (auto s = r_.expect_size(1, "node count"); !s) return s;
        if (auto s = r_.get_int(0, n, "node count", 0, kMaxCount); !s) return s;
        nodes_.reserve(detail::reserve_cap(n, r_.bytes_left()));
        for (int64_t k = 0; k < n; ++k) {
            if (!r_.next()) return r_.eof("expected " + std::to_string(n) + " nodes, got " + std::to_string(k));
            Node node{0, {}, r_.line()};
            if (auto s = r_.expect_size(4, "node 'tag x y z'"); !s) return s;
            if (auto s = read_node_tag(0, node.tag); !s) return s;
            if (auto s = read_xyz(1, node.x); !s) return s;
            nodes_.push_back(node);
        }
        return finish_nodes();
    }

    Status nodes_v4() {
        if (have_nodes_) return r_.error("second $Nodes section");
        if (!r_.next()) return r_.eof("expected 'numEntityBlocks numNodes minNodeTag maxNodeTag'");
        if (auto s = r_.expect_size(4, "$Nodes header"); !s) return s;
        int64_t blocks = 0, total = 0;
        if (auto s = r_.get_int(0, blocks, "block count", 0, kMaxCount); !s) return s;
        if (auto s = r_.get_int(1, total, "node count", 0, kMaxCount); !s) return s;
        nodes_.reserve(detail::reserve_cap(total, r_.bytes_left()));
        std::vector<int64_t> tags;
        for (int64_t b = 0; b < blocks; ++b) {
            if (!r_.next()) return r_.eof("expected " + std::to_string(blocks) + " node blocks");
            if (auto s = r_.expect_size(4, "node block 'entityDim entityTag parametric numNodes'"); !s) return s;
            int64_t dim = 0, entity = 0, parametric = 0, n = 0;
            if (auto s = r_.get_int(0, dim, "entity dimension", 0, 3); !s) return s;
            if (auto s = r_.get_int(1, entity, "entity tag"); !s) return s;
            if (auto s = r_.get_int(2, parametric, "parametric flag", 0, 1); !s) return s;
            if (auto s = r_.get_int(3, n, "node count", 0, kMaxCount); !s) return s;
            if (static_cast<int64_t>(nodes_.size()) + n > total) {
                return r_.error("node blocks hold more nodes than the $Nodes header says (" + std::to_string(total) +
                                ")");
            }
            tags.clear();
            tags.reserve(detail::reserve_cap(n, r_.bytes_left()));
            for (int64_t k = 0; k < n; ++k) {
                if (!r_.next()) return r_.eof("expected " + std::to_string(n) + " node tags");
                int64_t tag = 0;
                if (auto s = r_.expect_size(1, "node tag"); !s) return s;
                if (auto s = read_node_tag(0, tag); !s) return s;
                tags.push_back(tag);
            }
            const std::size_t coords = 3 + static_cast<std::size_t>(parametric * dim);
            for (int64_t k = 0; k < n; ++k) {
                if (!r_.next()) return r_.eof("expected " + std::to_string(n) + " node coordinates");
                if (auto s = r_.expect_size(coords, "node coordinates"); !s) return s;
                Node node{tags[static_cast<std::size_t>(k)], {}, r_.line()};
                if (auto s = read_xyz(0, node.x); !s) return s;
                double param = 0;
                for (std::size_t p = 3; p < coords; ++p) {
                    if (auto s = r_.get_double(p, param, "parametric coordinate"); !s) return s;
                }
                nodes_.push_back(node);
            }
        }
        if (static_cast<int64_t>(nodes_.size()) != total) {
            return r_.error("$Nodes header says " + std::to_string(total) + " nodes, blocks hold " +
                            std::to_string(nodes_.size()));
        }
        return finish_nodes();
    }

    Status read_xyz_bin(Eigen::Vector3d& x) {
        for (int c = 0; c < 3; ++c) {
            if (auto s = b_.f64(x[c], "coordinate"); !s) return s;
        }
        return Status::ok();
    }

    /// Binary 2.2: ASCII node count, then per node an int tag and 3 doubles.
    Status nodes_v2_bin() {
        if (have_nodes_) return r_.error("second $Nodes section");
        if (!r_.next()) return r_.eof("expected the node count");
        int64_t n = 0;
        if (auto s = r_.expect_size(1, "node count"); !s) return s;
        if (auto s = r_.get_int(0, n, "node count", 0, kMaxCount); !s) return s;
        b_.begin("$Nodes");
        if (auto s = b_.need(n, 4 + 3 * 8, "nodes (int tag, 3 doubles)"); !s) return s;
        nodes_.reserve(static_cast<std::size_t>(n));
        for (int64_t k = 0; k < n; ++k) {
            Node node{0, {}, static_cast<int64_t>(r_.offset())};
            if (auto s = b_.i32(node.tag, "node tag", 1); !s) return s;
            if (auto s = read_xyz_bin(node.x); !s) return s;
            nodes_.push_back(node);
        }
        return finish_nodes();
    }

    /// Binary 4.1: size_t header; blocks of (int dim, int entity, int parametric,
    /// size_t count), the block's size_t tags, then its coordinates.
    Status nodes_v4_bin() {
        if (have_nodes_) return r_.error("second $Nodes section");
        b_.begin("$Nodes");
        int64_t blocks = 0, total = 0;
        uint64_t tag_bound = 0;
        if (auto s = b_.u64(blocks, "block count", 0, kMaxCount); !s) return s;
        if (auto s = b_.u64(total, "node count", 0, kMaxCount); !s) return s;
        for (const char* bound : {"minimum node tag", "maximum node tag"}) {  // not used
            if (!b_.raw(&tag_bound, sizeof tag_bound)) {
                return b_.error(std::string("unexpected end of file, expected the ") + bound);
            }
        }
        if (auto s = b_.need(total, 8 + 3 * 8, "nodes (size_t tag, 3 doubles)"); !s) return s;
        nodes_.reserve(static_cast<std::size_t>(total));
        std::vector<int64_t> tags;
        for (int64_t blk = 0; blk < blocks; ++blk) {
            int64_t dim = 0, entity = 0, parametric = 0, n = 0;
            if (auto s = b_.i32(dim, "entity dimension", 0, 3); !s) return s;
            if (auto s = b_.i32(entity, "entity tag"); !s) return s;
            if (auto s = b_.i32(parametric, "parametric flag", 0, 1); !s) return s;
            if (auto s = b_.u64(n, "node count", 0, kMaxCount); !s) return s;
            if (static_cast<int64_t>(nodes_.size()) + n > total) {
                return b_.error("node blocks hold more nodes than the $Nodes header says (" + std::to_string(total) +
                                ")");
            }
            const int64_t coords = 3 + parametric * dim;
            if (auto s = b_.need(n, 8 + coords * 8, "nodes of the block"); !s) return s;
            tags.assign(static_cast<std::size_t>(n), 0);
            for (auto& tag : tags) {
                if (auto s = b_.u64(tag, "node tag", 1); !s) return s;
            }
            for (const int64_t tag : tags) {
                Node node{tag, {}, static_cast<int64_t>(r_.offset())};
                if (auto s = read_xyz_bin(node.x); !s) return s;
                double param = 0;
                for (int64_t p = 3; p < coords; ++p) {
                    if (auto s = b_.f64(param, "parametric coordinate"); !s) return s;
                }
                nodes_.push_back(node);
            }
        }
        if (static_cast<int64_t>(nodes_.size()) != total) {
            return b_.error("$Nodes header says " + std::to_string(total) + " nodes, blocks hold " +
                            std::to_string(nodes_.size()));
        }
        return finish_nodes();
    }

    // ---- entities (v4.1) -------------------------------------------------------

    Status entities() {
        if (have_entities_) return r_.error("second $Entities section");
        if (have_elements_) return r_.error("$Entities after $Elements");
        if (!r_.next()) return r_.eof("expected 'numPoints numCurves numSurfaces numVolumes'");
        if (auto s = r_.expect_size(4, "$Entities header"); !s) return s;
        int64_t count[4] = {};
        for (std::size_t d = 0; d < 4; ++d) {
            if (auto s = r_.get_int(d, count[d], "entity count", 0, kMaxCount); !s) return s;
        }
        for (int dim = 0; dim < 4; ++dim) {
            for (int64_t k = 0; k < count[dim]; ++k) {
                if (!r_.next()) return r_.eof("expected " + std::to_string(count[dim]) + " entities of dimension " +
                                              std::to_string(dim));
                if (auto s = entity_line(dim); !s) return s;
            }
        }
        have_entities_ = true;
        return expect_end("$EndEntities");
    }

    /// "tag x y z nphys phys..." (points) or
    /// "tag minx miny minz maxx maxy maxz nphys phys... nbound bound..." (others).
    Status entity_line(int dim) {
        const std::size_t first_count = dim == 0 ? 4 : 7;
        int64_t tag = 0, nphys = 0, nbound = 0;
        if (r_.size() <= first_count) return r_.error("entity line is too short");
        if (auto s = r_.get_int(0, tag, "entity tag"); !s) return s;
        double box = 0;
        for (std::size_t i = 1; i < first_count; ++i) {
            if (auto s = r_.get_double(i, box, "entity bounding box"); !s) return s;
        }
        const auto left = static_cast<int64_t>(r_.size() - first_count - 1);
        if (auto s = r_.get_int(first_count, nphys, "physical tag count", 0, left); !s) return s;
        const std::size_t phys0 = first_count + 1;
        int64_t phys = 0, first_phys = 0;
        for (std::size_t i = 0; i < static_cast<std::size_t>(nphys); ++i) {
            if (auto s = r_.get_int(phys0 + i, phys, "physical tag", kI32Min, kI32Max); !s) return s;
            if (i == 0) first_phys = phys;
        }
        std::size_t expected = phys0 + static_cast<std::size_t>(nphys);
        if (dim > 0) {
            const auto rest = static_cast<int64_t>(r_.size()) - static_cast<int64_t>(expected) - 1;
            if (auto s = r_.get_int(expected, nbound, "bounding entity count", 0, std::max<int64_t>(rest, 0)); !s) {
                return s;
            }
            int64_t bound = 0;
            for (std::size_t i = 0; i < static_cast<std::size_t>(nbound); ++i) {
                if (auto s = r_.get_int(expected + 1 + i, bound, "bounding entity tag"); !s) return s;
            }
            expected += 1 + static_cast<std::size_t>(nbound);
        }
        if (auto s = r_.expect_size(expected, "entity"); !s) return s;
        if (dim == 3 && !volume_phys_.emplace(tag, static_cast<int32_t>(first_phys)).second) {
            return r_.error("duplicate volume entity " + std::to_string(tag));
        }
        return Status::ok();
    }

    /// Binary 4.1: size_t counts; per entity an int tag, 3 (points) or 6 doubles,
    /// size_t + ints physical tags, and (not points) size_t + ints bounding entities.
    Status entities_bin() {
        if (have_entities_) return r_.error("second $Entities section");
        if (have_elements_) return r_.error("$Entities after $Elements");
        b_.begin("$Entities");
        int64_t count[4] = {};
        for (auto& c : count) {
            if (auto s = b_.u64(c, "entity count", 0, kMaxCount); !s) return s;
        }
        for (int dim = 0; dim < 4; ++dim) {
            const int64_t doubles = dim == 0 ? 3 : 6;
            if (auto s = b_.need(count[dim], 4 + doubles * 8 + 8, "entities"); !s) return s;
            for (int64_t k = 0; k < count[dim]; ++k) {
                int64_t tag = 0, nphys = 0, phys = 0, first_phys = 0, nbound = 0, bound = 0;
                double box = 0;
                if (auto s = b_.i32(tag, "entity tag"); !s) return s;
                for (int64_t i = 0; i < doubles; ++i) {
                    if (auto s = b_.f64(box, "entity bounding box"); !s) return s;
                }
                if (auto s = b_.u64(nphys, "physical tag count", 0, kMaxCount); !s) return s;
                if (auto s = b_.need(nphys, 4, "physical tags"); !s) return s;
                for (int64_t i = 0; i < nphys; ++i) {
                    if (auto s = b_.i32(phys, "physical tag"); !s) return s;
                    if (i == 0) first_phys = phys;
                }
                if (dim > 0) {
                    if (auto s = b_.u64(nbound, "bounding entity count", 0, kMaxCount); !s) return s;
                    if (auto s = b_.need(nbound, 4, "bounding entity tags"); !s) return s;
                    for (int64_t i = 0; i < nbound; ++i) {
                        if (auto s = b_.i32(bound, "bounding entity tag"); !s) return s;
                    }
                }
                if (dim == 3 && !volume_phys_.emplace(tag, static_cast<int32_t>(first_phys)).second) {
                    return b_.error("duplicate volume entity " + std::to_string(tag));
                }
            }
        }
        have_entities_ = true;
        return expect_end("$EndEntities");
    }

    // ---- elements ------------------------------------------------------------

    /// Index of the node with `tag`, or -1.
    int64_t find_node(int64_t tag) const {
        const auto it =
            std::lower_bound(nodes_.begin(), nodes_.end(), tag, [](const Node& n, int64_t t) { return n.tag < t; });
        return it != nodes_.end() && it->tag == tag ? it - nodes_.begin() : -1;
    }

    /// Reads the node tags in tokens [first, size()) and marks them used.
    Status element_nodes(int64_t elem_tag, std::size_t first, bool tet, std::array<int32_t, 4>* out) {
        for (std::size_t i = first; i < r_.size(); ++i) {
            int64_t tag = 0;
            if (auto s = read_node_tag(i, tag); !s) return s;
            const int64_t idx = find_node(tag);
            if (idx < 0) {
                return r_.error("element " + std::to_string(elem_tag) + " uses unknown node " + std::to_string(tag));
            }
            auto& u = use_[static_cast<std::size_t>(idx)];
            if (tet) {
                u = kUsedByTet;
                (*out)[i - first] = static_cast<int32_t>(idx);
            } else if (u == kUnused) {
                u = kUsedByOther;
            }
        }
        return Status::ok();
    }

    Status begin_elements() {
        if (have_elements_) return r_.error("second $Elements section");
        if (!have_nodes_) return r_.error("$Elements before $Nodes");
        return Status::ok();
    }

    /// One element line; `first` = token of the first node tag.
    Status element(int64_t type, int64_t elem_tag, std::size_t first, int32_t attribute) {
        if (type == kTet10) return r_.error("quadratic tets not supported (element type 11)");
        if (type == kTet4) {
            if (auto s = r_.expect_size(first + 4, "4-node tet"); !s) return s;
            Tet t{elem_tag, {}, attribute};
            if (auto s = element_nodes(elem_tag, first, true, &t.nodes); !s) return s;
            tets_.push_back(t);
            return Status::ok();
        }
        if (r_.size() <= first) return r_.error("element " + std::to_string(elem_tag) + " has no nodes");
        return element_nodes(elem_tag, first, false, nullptr);
    }

    Status elements_v2() {
        if (auto s = begin_elements(); !s) return s;
        if (!r_.next()) return r_.eof("expected the element count");
        int64_t m = 0;
        if (auto s = r_.expect_size(1, "element count"); !s) return s;
        if (auto s = r_.get_int(0, m, "element count", 0, kMaxCount); !s) return s;
        tets_.reserve(detail::reserve_cap(m, r_.bytes_left()));
        for (int64_t k = 0; k < m; ++k) {
            if (!r_.next()) return r_.eof("expected " + std::to_string(m) + " elements, got " + std::to_string(k));
            int64_t tag = 0, type = 0, ntags = 0, phys = 0;
            if (r_.size() < 3) return r_.error("element line is too short");
            if (auto s = r_.get_int(0, tag, "element tag", 1, INT64_MAX); !s) return s;
            if (auto s = r_.get_int(1, type, "element type"); !s) return s;
            if (auto s = r_.get_int(2, ntags, "tag count", 0, static_cast<int64_t>(r_.size()) - 3); !s) return s;
            int64_t other = 0;
            for (std::size_t i = 0; i < static_cast<std::size_t>(ntags); ++i) {
                if (auto s = r_.get_int(3 + i, i == 0 ? phys : other, "element tag value", kI32Min, kI32Max); !s) {
                    return s;
                }
            }
            if (auto s = element(type, tag, 3 + static_cast<std::size_t>(ntags), static_cast<int32_t>(phys)); !s) {
                return s;
            }
        }
        have_elements_ = true;
        return expect_end("$EndElements");
    }

    /// v4.1: the attribute of the tets of an element block (see the top); checks the block.
    Status block_attribute(int64_t dim, int64_t entity, int64_t type, int32_t& attribute) const {
        attribute = 0;
        const auto err = [this](const std::string& what) { return binary_ ? b_.error(what) : r_.error(what); };
        if ((type == kTet4 || type == kTet10) && dim != 3) {
            return err("tetrahedra in an entity of dimension " + std::to_string(dim));
        }
        if (type == kTet4 && have_entities_) {
            const auto it = volume_phys_.find(entity);
            if (it == volume_phys_.end()) {
                return err("element block refers to unknown volume entity " + std::to_string(entity));
            }
            attribute = it->second;
        }
        return Status::ok();
    }

    Status elements_v4() {
        if (auto s = begin_elements(); !s) return s;
        if (!r_.next()) return r_.eof("expected 'numEntityBlocks numElements minTag maxTag'");
        if (auto s = r_.expect_size(4, "$Elements header"); !s) return s;
        int64_t blocks = 0, total = 0, seen = 0;
        if (auto s = r_.get_int(0, blocks, "block count", 0, kMaxCount); !s) return s;
        if (auto s = r_.get_int(1, total, "element count", 0, kMaxCount); !s) return s;
        for (int64_t b = 0; b < blocks; ++b) {
            if (!r_.next()) return r_.eof("expected " + std::to_string(blocks) + " element blocks");
            if (auto s = r_.expect_size(4, "element block 'entityDim entityTag elementType numElements'"); !s) {
                return s;
            }
            int64_t dim = 0, entity = 0, type = 0, n = 0;
            if (auto s = r_.get_int(0, dim, "entity dimension", 0, 3); !s) return s;
            if (auto s = r_.get_int(1, entity, "entity tag"); !s) return s;
            if (auto s = r_.get_int(2, type, "element type"); !s) return s;
            if (auto s = r_.get_int(3, n, "element count", 0, kMaxCount); !s) return s;
            if (seen + n > total) {
                return r_.error("element blocks hold more elements than the $Elements header says (" +
                                std::to_string(total) + ")");
            }
            seen += n;
            int32_t attribute = 0;
            if (auto s = block_attribute(dim, entity, type, attribute); !s) return s;
            for (int64_t k = 0; k < n; ++k) {
                if (!r_.next()) return r_.eof("expected " + std::to_string(n) + " elements in the block");
                int64_t tag = 0;
                if (auto s = r_.get_int(0, tag, "element tag", 1, INT64_MAX); !s) return s;
                if (auto s = element(type, tag, 1, attribute); !s) return s;
            }
        }
        if (seen != total) {
            return r_.error("$Elements header says " + std::to_string(total) + " elements, blocks hold " +
                            std::to_string(seen));
        }
        have_elements_ = true;
        return expect_end("$EndElements");
    }

    /// Nodes per element of the `type` of the binary element block at byte `at`; error
    /// if it has none known.
    Status binary_type(std::size_t at, int64_t type, int64_t& nodes) const {
        if (type == kTet10) return b_.error_at(at, "quadratic tets not supported (element type 11)");
        nodes = nodes_of_type(type);
        if (nodes == 0) {
            return b_.error_at(at, "unknown element type " + std::to_string(type) +
                                       " (a binary file's element size comes from its type)");
        }
        return Status::ok();
    }

    /// A binary element that starts at byte `at`: marks its nodes used, keeps it if a tet.
    Status binary_element(std::size_t at, int64_t type, int64_t tag, const std::vector<int64_t>& node_tags,
                          int32_t attribute) {
        const bool tet = type == kTet4;
        Tet t{tag, {}, attribute};
        for (std::size_t i = 0; i < node_tags.size(); ++i) {
            const int64_t idx = find_node(node_tags[i]);
            if (idx < 0) {
                return b_.error_at(at, "element " + std::to_string(tag) + " uses unknown node " +
                                           std::to_string(node_tags[i]));
            }
            auto& u = use_[static_cast<std::size_t>(idx)];
            if (tet) {
                u = kUsedByTet;
                t.nodes[i] = static_cast<int32_t>(idx);
            } else if (u == kUnused) {
                u = kUsedByOther;
            }
        }
        if (tet) tets_.push_back(t);
        return Status::ok();
    }

    /// Binary 2.2: ASCII element count, then blocks of an int header (type, count,
    /// ntags) and per element ints: tag, ntags tags, the type's node tags.
    Status elements_v2_bin() {
        if (auto s = begin_elements(); !s) return s;
        if (!r_.next()) return r_.eof("expected the element count");
        int64_t m = 0;
        if (auto s = r_.expect_size(1, "element count"); !s) return s;
        if (auto s = r_.get_int(0, m, "element count", 0, kMaxCount); !s) return s;
        b_.begin("$Elements");
        if (auto s = b_.need(m, 8, "elements"); !s) return s;  // at least a tag and one node each
        tets_.reserve(detail::reserve_cap(m, r_.bytes_left()));
        std::vector<int64_t> node_tags;
        for (int64_t seen = 0; seen < m;) {
            int64_t type = 0, n = 0, ntags = 0, npe = 0;
            const std::size_t header = r_.offset();
            if (auto s = b_.i32(type, "element type"); !s) return s;
            if (auto s = b_.i32(n, "element count of the block header", 1, m - seen); !s) return s;
            if (auto s = b_.i32(ntags, "tag count", 0); !s) return s;
            if (auto s = binary_type(header, type, npe); !s) return s;
            if (auto s = b_.need(n, 4 * (1 + ntags + npe), "elements of the block"); !s) return s;
            node_tags.assign(static_cast<std::size_t>(npe), 0);
            for (int64_t k = 0; k < n; ++k) {
                const std::size_t at = r_.offset();
                int64_t tag = 0, phys = 0, other = 0;
                if (auto s = b_.i32(tag, "element tag", 1); !s) return s;
                for (int64_t i = 0; i < ntags; ++i) {
                    if (auto s = b_.i32(i == 0 ? phys : other, "element tag value"); !s) return s;
                }
                for (auto& v : node_tags) {
                    if (auto s = b_.i32(v, "node tag", 1); !s) return s;
                }
                if (auto s = binary_element(at, type, tag, node_tags, static_cast<int32_t>(phys)); !s) return s;
            }
            seen += n;
        }
        have_elements_ = true;
        return expect_end("$EndElements");
    }

    /// Binary 4.1: size_t header; blocks of (int dim, int entity, int type, size_t
    /// count), then per element size_t tag and node tags.
    Status elements_v4_bin() {
        if (auto s = begin_elements(); !s) return s;
        b_.begin("$Elements");
        int64_t blocks = 0, total = 0, seen = 0;
        uint64_t tag_bound = 0;
        if (auto s = b_.u64(blocks, "block count", 0, kMaxCount); !s) return s;
        if (auto s = b_.u64(total, "element count", 0, kMaxCount); !s) return s;
        for (const char* bound : {"minimum element tag", "maximum element tag"}) {  // not used
            if (!b_.raw(&tag_bound, sizeof tag_bound)) {
                return b_.error(std::string("unexpected end of file, expected the ") + bound);
            }
        }
        if (auto s = b_.need(total, 16, "elements"); !s) return s;  // at least a tag and one node each
        tets_.reserve(detail::reserve_cap(total, r_.bytes_left()));
        std::vector<int64_t> node_tags;
        for (int64_t blk = 0; blk < blocks; ++blk) {
            int64_t dim = 0, entity = 0, type = 0, n = 0, npe = 0;
            const std::size_t header = r_.offset();
            if (auto s = b_.i32(dim, "entity dimension", 0, 3); !s) return s;
            if (auto s = b_.i32(entity, "entity tag"); !s) return s;
            if (auto s = b_.i32(type, "element type"); !s) return s;
            if (auto s = b_.u64(n, "element count", 0, kMaxCount); !s) return s;
            if (seen + n > total) {
                return b_.error("element blocks hold more elements than the $Elements header says (" +
                                std::to_string(total) + ")");
            }
            seen += n;
            int32_t attribute = 0;
            if (auto s = block_attribute(dim, entity, type, attribute); !s) return s;
            if (auto s = binary_type(header, type, npe); !s) return s;
            if (auto s = b_.need(n, 8 * (1 + npe), "elements of the block"); !s) return s;
            node_tags.assign(static_cast<std::size_t>(npe), 0);
            for (int64_t k = 0; k < n; ++k) {
                const std::size_t at = r_.offset();
                int64_t tag = 0;
                if (auto s = b_.u64(tag, "element tag", 1); !s) return s;
                for (auto& v : node_tags) {
                    if (auto s = b_.u64(v, "node tag", 1); !s) return s;
                }
                if (auto s = binary_element(at, type, tag, node_tags, attribute); !s) return s;
            }
        }
        if (seen != total) {
            return b_.error("$Elements header says " + std::to_string(total) + " elements, blocks hold " +
                            std::to_string(seen));
        }
        have_elements_ = true;
        return expect_end("$EndElements");
    }

    LineReader& r_;
    BinaryValues b_;
    bool binary_ = false;
    bool have_format_ = false, have_nodes_ = false, have_elements_ = false, have_entities_ = false;
    bool v2_ = true;
    std::vector<Node> nodes_;  // sorted by tag once $Nodes is read
    std::vector<char> use_;    // kUnused / kUsedByOther / kUsedByTet per node
    std::vector<Tet> tets_;
    std::map<int64_t, int32_t> volume_phys_;  // volume entity tag -> first physical tag (0 if none)
};

}  // namespace

namespace detail {

Result<TetMesh> read_gmsh_report(const std::string& path, MeshReport* report) {
    try {
        auto text = read_file_text(path);
        if (!text) return text.status();
        LineReader r(path, std::move(*text));
        GmshReader reader(r);
        if (auto s = reader.parse(); !s) return s;
        TetMesh mesh;
        mesh.source = path;
        MeshIds ids;
        reader.build(mesh, ids);
        if (auto s = validate_tet_mesh_ids(mesh, report, ids); !s) return s;
        return mesh;
    } catch (const std::exception& e) {
        return Status::error(printable(path, 400) + ": " + printable(e.what(), 200));
    }
}

}  // namespace detail

Result<TetMesh> read_gmsh(const std::string& path) { return detail::read_gmsh_report(path, nullptr); }

}  // namespace hm
