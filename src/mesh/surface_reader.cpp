// hybridmodal — triangle surface reader.
//
// OBJ and OFF are read by the small parsers below: assimp's OBJ importer gives
// every face corner its own vertex, but the render mesh must keep the file's
// vertex order and count (X.obj vertices = the first tet-mesh nodes). Those two
// are indexed formats and are never welded: a position the file lists twice (an
// OBJ split on purpose) stays two vertices. Other formats (PLY, STL, glTF, ...) go
// through assimp; STL has no index at all (every triangle its own 3 corners), so by
// default (SurfaceReadOptions::weld) vertices at identical positions are merged
// here, in first-occurrence order. assimp's aiProcess_JoinIdenticalVertices is not
// used: it compares normals too, and the STL importer gives every corner its
// face's normal, so it would merge nothing on a curved surface.
// Polygons are fan-triangulated.
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string_view>
#include <unordered_map>
#include <utility>

#include "hybridmodal/mesh.hpp"
#include "mesh/text_reader.hpp"

namespace hm {
namespace {

using detail::LineReader;

constexpr int64_t kMaxVertices = std::numeric_limits<int32_t>::max();

Status parse_vertex(const LineReader& r, std::size_t first, std::size_t count, SurfaceMesh& mesh) {
    Eigen::Vector3d x;
    double extra = 0;
    for (std::size_t i = 0; i < count; ++i) {
        if (auto s = r.get_double(first + i, i < 3 ? x[static_cast<Eigen::Index>(i)] : extra, "coordinate"); !s) {
            return s;
        }
    }
    if (mesh.vertices.size() >= static_cast<std::size_t>(kMaxVertices)) return r.error("too many vertices");
    mesh.vertices.push_back(x);
    return Status::ok();
}

/// Appends the fan triangulation of polygon `poly`.
void add_polygon(const std::vector<int32_t>& poly, SurfaceMesh& mesh) {
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) mesh.triangles.push_back({poly[0], poly[i], poly[i + 1]});
}

/// OBJ face corner "v", "v/vt", "v//vn" or "v/vt/vn"; negative = relative.
Status obj_corner(const LineReader& r, std::size_t token, int32_t& out) {
    const std::string_view t = r[token];
    std::string_view parts[3];
    std::size_t count = 0, start = 0;
    for (std::size_t i = 0; i <= t.size(); ++i) {
        if (i == t.size() || t[i] == '/') {
            if (count == 3) return r.error("bad face corner '" + detail::printable(t) + "'");
            parts[count++] = t.substr(start, i - start);
            start = i + 1;
        }
    }
    int64_t v = 0, ignored = 0;
    if (!detail::parse_int(parts[0], v)) return r.error("bad face corner '" + detail::printable(t) + "'");
    for (std::size_t i = 1; i < count; ++i) {
        if (!(parts[i].empty() && i == 1 && count == 3) && !detail::parse_int(parts[i], ignored)) {
            return r.error("bad face corner '" + detail::printable(t) + "'");
        }
    }
    if (v < -kMaxVertices || v > kMaxVertices) {
        return r.error("vertex index " + detail::printable(parts[0]) + " out of range");
    }
    out = static_cast<int32_t>(v);
    return Status::ok();
}

Result<SurfaceMesh> read_obj(const std::string& path, std::string text) {
    LineReader r(path, std::move(text), '#');
    SurfaceMesh mesh;
    std::vector<int32_t> poly;
    while (r.next()) {
        if (r[0] == "v") {
            if (r.size() < 4 || r.size() > 8) return r.error("vertex: expected 3 to 7 values");
            if (auto s = parse_vertex(r, 1, r.size() - 1, mesh); !s) return s;
        } else if (r[0] == "f") {
            if (r.size() < 4) return r.error("face with fewer than 3 vertices");
            const auto count = static_cast<int64_t>(mesh.vertices.size());
            poly.clear();
            for (std::size_t i = 1; i < r.size(); ++i) {
                int32_t v = 0;
                if (auto s = obj_corner(r, i, v); !s) return s;
                const int64_t idx = v > 0 ? int64_t{v} - 1 : count + v;
                if (v == 0 || idx < 0 || idx >= count) {
                    return r.error("vertex index " + std::to_string(v) + " out of range (" + std::to_string(count) +
                                   " vertices so far)");
                }
                poly.push_back(static_cast<int32_t>(idx));
            }
            add_polygon(poly, mesh);
        }
        // vt, vn, g, o, s, usemtl, mtllib, l, p, ...: not needed.
    }
    return mesh;
}

Result<SurfaceMesh> read_off(const std::string& path, std::string text) {
    LineReader r(path, std::move(text), '#');
    if (!r.next()) return r.eof("expected the OFF header");
    const std::string_view head = r[0];
    const bool off_word = head.size() >= 3 && head.size() <= 6 && head.substr(head.size() - 3) == "OFF" &&
                          head.find_first_of("0123456789n") == std::string_view::npos;
    if (!off_word) return r.error("not an OFF file (first word '" + detail::printable(head) + "')");
    if (r.size() > 1 && r[1] == "BINARY") return r.error("binary OFF is not supported");
    std::size_t first = 1;
    if (r.size() == 1) {
        if (!r.next()) return r.eof("expected 'vertices faces edges'");
        first = 0;
    }
    if (r.size() - first < 2 || r.size() - first > 3) return r.error("expected 'vertices faces edges'");
    int64_t nv = 0, nf = 0, ne = 0;
    if (auto s = r.get_int(first, nv, "vertex count", 0, kMaxVertices); !s) return s;
    if (auto s = r.get_int(first + 1, nf, "face count", 0, kMaxVertices); !s) return s;
    if (r.size() - first == 3) {
        if (auto s = r.get_int(first + 2, ne, "edge count", 0, INT64_MAX); !s) return s;
    }
    SurfaceMesh mesh;
    mesh.vertices.reserve(detail::reserve_cap(nv, r.bytes_left()));
    for (int64_t k = 0; k < nv; ++k) {
        if (!r.next()) return r.eof("expected " + std::to_string(nv) + " vertices, got " + std::to_string(k));
        if (r.size() < 3) return r.error("vertex: expected at least 3 values");
        if (auto s = parse_vertex(r, 0, r.size(), mesh); !s) return s;
    }
    std::vector<int32_t> poly;
    for (int64_t k = 0; k < nf; ++k) {
        if (!r.next()) return r.eof("expected " + std::to_string(nf) + " faces, got " + std::to_string(k));
        int64_t n = 0;
        if (auto s = r.get_int(0, n, "face size", 3, static_cast<int64_t>(r.size()) - 1); !s) return s;
        if (r.size() > static_cast<std::size_t>(n) + 5) return r.error("face: too many values");
        poly.clear();
        for (std::size_t i = 1; i <= static_cast<std::size_t>(n); ++i) {
            int64_t v = 0;
            if (auto s = r.get_int(i, v, "vertex index", 0, nv - 1); !s) return s;
            poly.push_back(static_cast<int32_t>(v));
        }
        double color = 0;
        for (std::size_t i = static_cast<std::size_t>(n) + 1; i < r.size(); ++i) {
            if (auto s = r.get_double(i, color, "face color"); !s) return s;
        }
        add_polygon(poly, mesh);
    }
    if (r.next()) return r.error("unexpected data after the last face");
    return mesh;
}

/// Bytes one value of a PLY property type takes in a binary file (0: unknown type).
std::size_t ply_type_size(std::string_view t) {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
}

/// assimp's PLY importer reserves what the header's element counts say before it reads
/// a single element: a header claiming 10^12 vertices would be a 12 TB allocation. Any
/// file that starts like a PLY file (whatever its extension: assimp also picks an
/// importer by content) is checked here first: every element count must fit in the
/// bytes after the header (an element takes at least 2 bytes per property in ASCII, its
/// properties' sizes in binary, and at least 1 byte in any case).
Status check_ply_counts(const std::string& path, const std::string& where) {
    std::ifstream f(path, std::ios::binary);
    if (!f) return Status::ok();  // assimp says why
    constexpr std::size_t kMaxHeader = std::size_t{1} << 20;
    std::string head(kMaxHeader, '\0');
    f.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(f.gcount()));
    const auto lower = [](char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); };
    if (head.size() < 4 || lower(head[0]) != 'p' || lower(head[1]) != 'l' || lower(head[2]) != 'y' ||
        !std::isspace(static_cast<unsigned char>(head[3]))) {
        return Status::ok();  // not a PLY file
    }
    std::size_t end = std::string::npos;
    for (std::size_t at = head.find("end_header"); at != std::string::npos; at = head.find("end_header", at + 1)) {
        const std::size_t nl = head.find('\n', at);
        if ((at == 0 || head[at - 1] == '\n' || head[at - 1] == '\r') && nl != std::string::npos) {
            end = nl + 1;
            break;
        }
    }
    if (end == std::string::npos) return Status::error(where + ": PLY header without end_header in its first 1 MiB");
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    if (ec) return Status::ok();
    const uint64_t body = size > end ? size - end : 0;
    detail::LineReader r(where, head.substr(0, end));
    bool binary = false;
    struct Element {
        std::string name;
        uint64_t count = 0;
        uint64_t min_bytes = 0;  // per element
        int64_t line = 0;
    };
    std::vector<Element> elements;
    while (r.next()) {
        if (r[0] == "format" && r.size() >= 2) binary = r[1] != "ascii";
        if (r[0] == "element") {
            if (r.size() != 3) return r.error("PLY element: expected 'element NAME COUNT'");
            int64_t n = 0;
            if (auto st = r.get_int(2, n, "PLY element count", 0, INT64_MAX); !st) return st;
            elements.push_back({detail::printable(r[1]), static_cast<uint64_t>(n), 0, r.line()});
        } else if (r[0] == "property" && !elements.empty()) {
            const bool list = r.size() >= 2 && r[1] == "list";
            const std::size_t bytes = r.size() >= 2 ? ply_type_size(list && r.size() >= 3 ? r[2] : r[1]) : 0;
            elements.back().min_bytes += binary ? std::max<std::size_t>(bytes, 1) : 2;
        }
    }
    uint64_t need = 0;
    for (const auto& e : elements) {
        const uint64_t per = std::max<uint64_t>(e.min_bytes, 1);
        if (e.count > (body - need) / per) {
            return Status::error(where + ":" + std::to_string(e.line) + ": PLY element '" + e.name + "' claims " +
                                 std::to_string(e.count) + " elements, more than the " + std::to_string(body) +
                                 " bytes after the header hold");
        }
        need += e.count * per;
    }
    return Status::ok();
}

/// Any other format, through assimp. Node transforms are applied.
Result<SurfaceMesh> read_assimp(const std::string& path) {
    const std::string where = detail::printable(path, 400);
    if (auto st = check_ply_counts(path, where); !st) return st;
    Assimp::Importer importer;
    const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate);
    if (scene == nullptr || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0 || scene->mRootNode == nullptr) {
        return Status::error(where + ": cannot import (" + detail::printable(importer.GetErrorString(), 200) + ")");
    }
    SurfaceMesh mesh;
    std::vector<std::pair<const aiNode*, aiMatrix4x4>> stack{{scene->mRootNode, scene->mRootNode->mTransformation}};
    while (!stack.empty()) {
        const auto [node, xf] = stack.back();
        stack.pop_back();
        for (unsigned c = 0; c < node->mNumChildren; ++c) {
            stack.emplace_back(node->mChildren[c], xf * node->mChildren[c]->mTransformation);
        }
        const bool flip = xf.Determinant() < 0;
        for (unsigned k = 0; k < node->mNumMeshes; ++k) {
            if (node->mMeshes[k] >= scene->mNumMeshes) return Status::error(where + ": bad mesh reference");
            const aiMesh* m = scene->mMeshes[node->mMeshes[k]];
            const auto base = static_cast<int64_t>(mesh.vertices.size());
            if (base + m->mNumVertices > kMaxVertices) return Status::error(where + ": too many vertices");
            for (unsigned v = 0; v < m->mNumVertices; ++v) {
                const aiVector3D p = xf * m->mVertices[v];
                const Eigen::Vector3d x(p.x, p.y, p.z);
                if (!x.allFinite()) {
                    return Status::error(where + ": vertex " + std::to_string(base + v) + " is not finite");
                }
                mesh.vertices.push_back(x);
            }
            for (unsigned f = 0; f < m->mNumFaces; ++f) {
                const aiFace& face = m->mFaces[f];
                if (face.mNumIndices != 3) continue;  // points and lines
                std::array<int32_t, 3> t{};
                for (unsigned c = 0; c < 3; ++c) {
                    if (face.mIndices[c] >= m->mNumVertices) {
                        return Status::error(where + ": face " + std::to_string(f) + ": vertex index " +
                                             std::to_string(face.mIndices[c]) + " out of range");
                    }
                    t[c] = static_cast<int32_t>(base + face.mIndices[c]);
                }
                if (flip) std::swap(t[1], t[2]);
                mesh.triangles.push_back(t);
            }
        }
    }
    return mesh;
}

/// Merges vertices at identical positions (-0.0 and 0.0 alike), keeping the first
/// occurrence's place; triangles are remapped, none is dropped.
void weld_identical(SurfaceMesh& mesh) {
    struct KeyHash {
        std::size_t operator()(const std::array<double, 3>& k) const {
            uint64_t h = 1469598103934665603ull;
            for (double d : k) {
                uint64_t b = 0;
                std::memcpy(&b, &d, sizeof b);
                h = (h ^ b) * 1099511628211ull;
                h ^= h >> 29;
            }
            return static_cast<std::size_t>(h);
        }
    };
    std::unordered_map<std::array<double, 3>, int32_t, KeyHash> index;
    index.reserve(mesh.vertices.size());
    std::vector<int32_t> remap(mesh.vertices.size());
    std::vector<Eigen::Vector3d> kept;
    kept.reserve(mesh.vertices.size());
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        const Eigen::Vector3d& v = mesh.vertices[i];
        const std::array<double, 3> key{v.x() + 0.0, v.y() + 0.0, v.z() + 0.0};
        const auto [it, fresh] = index.emplace(key, static_cast<int32_t>(kept.size()));
        if (fresh) kept.push_back(v);
        remap[i] = it->second;
    }
    if (kept.size() == mesh.vertices.size()) return;
    for (auto& t : mesh.triangles)
        for (auto& c : t) c = remap[static_cast<std::size_t>(c)];
    mesh.vertices = std::move(kept);
}

}  // namespace

Result<SurfaceMesh> read_surface(const std::string& path, const SurfaceReadOptions& options) {
    try {
        std::string ext = std::filesystem::path(path).extension().string();
        for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        Result<SurfaceMesh> result = Status::error("");
        if (ext == ".obj" || ext == ".off") {
            auto text = detail::read_file_text(path);
            if (!text) return text.status();
            result = ext == ".obj" ? read_obj(path, std::move(*text)) : read_off(path, std::move(*text));
        } else {
            std::error_code ec;
            if (!std::filesystem::is_regular_file(path, ec)) {
                return Status::error(detail::printable(path, 400) + ": cannot open (no such file)");
            }
            result = read_assimp(path);
            if (result && options.weld) weld_identical(*result);
        }
        if (!result) return result;
        if (result->triangles.empty()) return Status::error(detail::printable(path, 400) + ": no triangles");
        result->source = path;
        return result;
    } catch (const std::exception& e) {
        return Status::error(detail::printable(path, 400) + ": " + detail::printable(e.what(), 200));
    }
}

}  // namespace hm
