// Tests for tet-mesh / surface-mesh input and validation (include/hybridmodal/mesh.hpp).
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <string_view>

#include "hybridmodal/mesh.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using hm::Result;
using hm::SurfaceMesh;
using hm::TetMesh;

namespace {

std::string mesh_data(const std::string& name) { return std::string(HM_MESH_DATA) + "/" + name; }
std::string fixture(const std::string& name) { return std::string(HM_TEST_DATA) + "/mesh_io/" + name; }

/// A fresh directory under the system temp dir, removed at the end of the test.
struct TempDir {
    fs::path dir;
    TempDir() {
        dir = hmtest::unique_temp_dir("hm_mesh_io_");
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    std::string write(const std::string& name, const std::string& text) const {
        const fs::path p = dir / name;
        std::ofstream(p, std::ios::binary) << text;
        return p.string();
    }
    std::string path(const std::string& name) const { return (dir / name).string(); }
};

template <class R>
void check_error(const R& r, std::string_view needle) {
    INFO("expected an error containing: ", needle);
    REQUIRE_FALSE(r.is_ok());
    const std::string& msg = r.message();
    INFO("message: ", msg);
    CHECK(msg.find(needle) != std::string::npos);
    CHECK(msg.find('\n') == std::string::npos);
    CHECK(msg.find('\r') == std::string::npos);
}

double tet_volume_sum(const TetMesh& m) {
    double v = 0;
    for (const auto& t : m.tets) {
        const auto& x0 = m.nodes[t[0]];
        v += (m.nodes[t[1]] - x0).cross(m.nodes[t[2]] - x0).dot(m.nodes[t[3]] - x0) / 6;
    }
    return v;
}

/// Volume enclosed by triangles (divergence theorem); positive when outward.
template <class V>
double enclosed_volume(const V& verts, const std::vector<std::array<int32_t, 3>>& tris) {
    double v = 0;
    for (const auto& t : tris) v += verts[t[0]].dot(verts[t[1]].cross(verts[t[2]])) / 6;
    return v;
}

/// Every directed edge appears once and its reverse once: closed and consistently oriented.
bool closed_and_oriented(const std::vector<std::array<int32_t, 3>>& tris) {
    std::map<std::pair<int32_t, int32_t>, int> edges;
    for (const auto& t : tris) {
        for (int k = 0; k < 3; ++k) ++edges[{t[k], t[(k + 1) % 3]}];
    }
    for (const auto& [e, n] : edges) {
        if (n != 1) return false;
        const auto it = edges.find({e.second, e.first});
        if (it == edges.end() || it->second != 1) return false;
    }
    return true;
}

void check_same_mesh(const TetMesh& a, const TetMesh& b) {
    REQUIRE(a.nodes.size() == b.nodes.size());
    for (std::size_t i = 0; i < a.nodes.size(); ++i) CHECK(a.nodes[i] == b.nodes[i]);
    CHECK(a.tets == b.tets);
    CHECK(a.tet_attribute == b.tet_attribute);
}

// One positively oriented tet.
const std::string kNode = "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
const std::string kEle = "1 4 0\n0 0 1 2 3\n";

Result<TetMesh> tetgen(const TempDir& d, const std::string& node, const std::string& ele) {
    d.write("bad.ele", ele);
    return hm::read_tetgen(d.write("bad.node", node));
}

Result<TetMesh> gmsh(const TempDir& d, const std::string& text) { return hm::read_gmsh(d.write("bad.msh", text)); }

const std::string kFormat2 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
const std::string kNodes2 = "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n";  // lines 4-10

}  // namespace

// ---- real meshes -------------------------------------------------------------------

TEST_CASE("read bar1 TetGen mesh") {
    const auto r = hm::read_tetgen(mesh_data("bar1.node"));
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    CHECK(r->nodes.size() == 152);
    CHECK(r->tets.size() == 325);
    CHECK(r->tet_attribute == std::vector<int32_t>(325, 0));
    CHECK(r->source == mesh_data("bar1.node"));
    CHECK(r->nodes[0] == Eigen::Vector3d(-0.5, -0.10000000000000001, -0.10000000000000001));
    CHECK(r->tets[0] == std::array<int32_t, 4>{126, 95, 138, 142});
    CHECK(tet_volume_sum(*r) == doctest::Approx(0.04).epsilon(1e-12));
    CHECK(hm::validate_tet_mesh(*r).is_ok());
}

TEST_CASE("all shipped meshes read, validate, and share vertices with their .obj") {
    const std::map<std::string, std::pair<std::size_t, std::size_t>> counts = {
        {"bar1", {152, 325}},      {"bar2", {1529, 5446}},    {"bunny", {745, 2542}},
        {"spot", {1893, 7006}},    {"armadillo", {3749, 13837}}, {"dragon", {8672, 32914}},
        {"gargoyle", {2761, 9961}}};
    for (const auto& entry : counts) {
        const std::string& name = entry.first;
        const auto& nm = entry.second;
        CAPTURE(name);
        hm::MeshReport report;
        const auto r = hm::read_tet_mesh(mesh_data(name + ".node"), &report);
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        CHECK(r->nodes.size() == nm.first);
        CHECK(r->tets.size() == nm.second);
        CHECK(report.components == 1);
        CHECK(report.warnings.empty());
        CHECK(hm::validate_tet_mesh(*r).is_ok());
        // X.obj has the same vertices, in the same order, as the first nodes of X.node.
        const auto s = hm::read_surface(mesh_data(name + ".obj"));
        REQUIRE_MESSAGE(s.is_ok(), s.message());
        REQUIRE(s->vertices.size() <= r->nodes.size());
        bool same = true;
        for (std::size_t i = 0; i < s->vertices.size(); ++i) same = same && s->vertices[i] == r->nodes[i];
        CHECK(same);
        CHECK(enclosed_volume(s->vertices, s->triangles) == doctest::Approx(tet_volume_sum(*r)).epsilon(1e-7));
    }
}

TEST_CASE("read_tet_mesh dispatches on the extension") {
    const auto from_ele = hm::read_tet_mesh(mesh_data("bar1.ele"));
    REQUIRE_MESSAGE(from_ele.is_ok(), from_ele.message());
    CHECK(from_ele->tets.size() == 325);
    const auto msh = hm::read_tet_mesh(fixture("cube_v4.msh"));
    REQUIRE_MESSAGE(msh.is_ok(), msh.message());
    CHECK(msh->tets.size() == 6);
    check_error(hm::read_tet_mesh(mesh_data("bar1.obj")), "bar1.obj: unsupported mesh format");
}

// ---- TetGen / Gmsh variants of the same cube ------------------------------------------

TEST_CASE("cube: TetGen with node attributes, markers and regions; 1-based; Gmsh 2.2 and 4.1") {
    const auto ref = hm::read_tetgen(fixture("cube.node"));
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    CHECK(ref->nodes.size() == 8);
    CHECK(ref->tets.size() == 6);
    CHECK(ref->tet_attribute == std::vector<int32_t>{1, 1, 1, 2, 2, 2});
    CHECK(ref->nodes[5] == Eigen::Vector3d(1, 0, 1));
    CHECK(tet_volume_sum(*ref) == doctest::Approx(1.0));

    for (const char* other : {"cube1.node", "cube_v2.msh", "cube_v4.msh"}) {
        CAPTURE(other);
        const auto r = hm::read_tet_mesh(fixture(other));
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        check_same_mesh(*ref, *r);
        CHECK(r->source == fixture(other));
    }
    const auto b = hm::boundary_faces(*ref);
    CHECK(b.size() == 12);
    CHECK(closed_and_oriented(b));
    CHECK(enclosed_volume(ref->nodes, b) == doctest::Approx(1.0));
}

TEST_CASE("TetGen: explicit .ele path, short headers and Windows line ends") {
    TempDir d;
    const std::string node = d.write("a.node", "4 3\r\n0 0 0 0\r\n1 1 0 0\r\n2 0 1 0\r\n3 0 0 1\r\n");
    d.write("other.ele", "1\r\n0 0 1 2 3\r\n");
    const auto r = hm::read_tetgen(node, d.path("other.ele"));
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    CHECK(r->tets.size() == 1);
    CHECK(r->tet_attribute == std::vector<int32_t>{0});
    check_error(hm::read_tetgen(node), "a.ele: cannot open");
}

TEST_CASE("Gmsh 4.1: volume entity without physical tag gives attribute 0; no $Entities gives 0") {
    TempDir d;
    const std::string head = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
    const std::string nodes =
        "$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n";
    const std::string elems = "$Elements\n1 1 1 1\n3 1 4 1\n1 1 2 3 4\n$EndElements\n";
    const auto r = gmsh(d, head + "$Entities\n0 0 0 1\n1 0 0 0 1 1 1 0 0\n$EndEntities\n" + nodes + elems);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    CHECK(r->tet_attribute == std::vector<int32_t>{0});
    const auto r2 = gmsh(d, head + nodes + elems);
    REQUIRE_MESSAGE(r2.is_ok(), r2.message());
    CHECK(r2->tet_attribute == std::vector<int32_t>{0});
    // Physical tag in v2 with no tags at all.
    const auto r3 = gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n1 4 0 1 2 3 4\n$EndElements\n");
    REQUIRE_MESSAGE(r3.is_ok(), r3.message());
    CHECK(r3->tet_attribute == std::vector<int32_t>{0});
}

// ---- TetGen errors -------------------------------------------------------------------

TEST_CASE("TetGen: missing files") {
    TempDir d;
    check_error(hm::read_tetgen(d.path("missing.node")), "missing.node: cannot open");
    check_error(hm::read_tetgen(d.write("lonely.node", kNode)), "lonely.ele: cannot open");
    check_error(hm::read_tet_mesh(d.path("missing.ele")), "missing.node: cannot open");
    check_error(hm::read_tetgen(d.dir.string() + "/"), "cannot open");
}

TEST_CASE("TetGen: bad numbers in .node") {
    TempDir d;
    const auto with_line3 = [&](const std::string& l3) {
        return tetgen(d, "4 3 0 0\n0 0 0 0\n" + l3 + "\n2 0 1 0\n3 0 0 1\n", kEle);
    };
    check_error(with_line3("1 1 abc 0"), "bad.node:3: bad coordinate 'abc'");
    check_error(with_line3("1 1.0x 0 0"), "bad.node:3: bad coordinate '1.0x'");
    check_error(with_line3("1 nan 0 0"), "bad.node:3: bad coordinate 'nan'");
    check_error(with_line3("1 1 NaN 0"), "bad.node:3");
    check_error(with_line3("1 inf 0 0"), "bad.node:3: bad coordinate 'inf'");
    check_error(with_line3("1 -Infinity 0 0"), "bad.node:3");
    check_error(with_line3("1 1e999 0 0"), "bad.node:3");
    check_error(with_line3("1 0x10 0 0"), "bad.node:3");
    check_error(with_line3("1 1 0 0 7"), "bad.node:3: node: expected 4 values, got 5");
    check_error(with_line3("1 1 0"), "bad.node:3: node: expected 4 values, got 3");
    check_error(with_line3("1.0 1 0 0"), "bad.node:3: bad node id '1.0'");
}

TEST_CASE("TetGen: bad .node headers") {
    TempDir d;
    const std::string body = "0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
    check_error(tetgen(d, "4 2 0 0\n" + body, kEle), "bad.node:1: dimension must be 3, got 2");
    check_error(tetgen(d, "-4 3 0 0\n" + body, kEle), "bad.node:1: node count -4 out of range");
    check_error(tetgen(d, "four 3 0 0\n" + body, kEle), "bad.node:1: bad node count 'four'");
    check_error(tetgen(d, "4 3 0 0 0\n" + body, kEle), "bad.node:1");
    check_error(tetgen(d, "4 3 0 2\n" + body, kEle), "bad.node:1: boundary marker count 2 out of range");
    check_error(tetgen(d, "0 3 0 0\n", kEle), "bad.node:1: no nodes");
    check_error(tetgen(d, "", kEle), "bad.node:1: unexpected end of file");
    check_error(tetgen(d, "# only a comment\n\n", kEle), "bad.node:2: unexpected end of file");
}

TEST_CASE("TetGen: truncated files") {
    TempDir d;
    check_error(tetgen(d, "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n", kEle),
                "bad.node:4: unexpected end of file, expected 4 nodes, got 3");
    check_error(tetgen(d, kNode, "2 4 0\n0 0 1 2 3\n"), "bad.ele:2: unexpected end of file, expected 2 tets, got 1");
    check_error(tetgen(d, kNode, ""), "bad.ele:1: unexpected end of file");
}

TEST_CASE("TetGen: node ids") {
    TempDir d;
    check_error(tetgen(d, "4 3 0 0\n0 0 0 0\n1 1 0 0\n1 0 1 0\n3 0 0 1\n", kEle), "bad.node:4: duplicate node id 1");
    check_error(tetgen(d, "4 3 0 0\n0 0 0 0\n1 1 0 0\n3 0 1 0\n4 0 0 1\n", kEle),
                "bad.node:4: node ids must be consecutive: expected 2, got 3");
    check_error(tetgen(d, "4 3 0 0\n2 0 0 0\n3 1 0 0\n4 0 1 0\n5 0 0 1\n", kEle),
                "bad.node:2: first node id must be 0 or 1, got 2");
    check_error(tetgen(d, kNode + "4 1 1 1\n", kEle), "bad.node:6: unexpected data after the last node");
    check_error(tetgen(d, kNode, "2 4 0\n0 0 1 2 3\n0 0 1 3 2\n"), "bad.ele:3: duplicate tet id 0");
    check_error(tetgen(d, kNode, "2 4 0\n1 0 1 2 3\n3 0 1 3 2\n"), "bad.ele:3: tet ids must be consecutive");
}

TEST_CASE("TetGen: .ele errors") {
    TempDir d;
    check_error(tetgen(d, kNode, "1 4 0\n0 0 1 2 4\n"), "bad.ele:2: node index 4 out of range (0..3)");
    check_error(tetgen(d, kNode, "1 4 0\n0 -1 1 2 3\n"), "bad.ele:2: node index -1 out of range");
    check_error(tetgen(d, kNode, "1 10 0\n0 0 1 2 3 0 1 2 3 0 1\n"), "bad.ele:1: quadratic tets not supported");
    check_error(tetgen(d, kNode, "1 5 0\n0 0 1 2 3 1\n"), "bad.ele:1: nodes per tet must be 4, got 5");
    check_error(tetgen(d, kNode, "1 4 0\n0 0 1 2\n"), "bad.ele:2: tet: expected 5 values, got 4");
    check_error(tetgen(d, kNode, "1 4 0\n0 0 1 2 3 1\n"), "bad.ele:2: tet: expected 5 values, got 6");
    check_error(tetgen(d, kNode, "1 4 0\n0 0 1 2 x\n"), "bad.ele:2: bad node index 'x'");
    check_error(tetgen(d, kNode, "1 4 1\n0 0 1 2 3 1.5\n"), "bad.ele:2: region attribute 1.5 is not a 32-bit integer");
    check_error(tetgen(d, kNode, "1 4 1\n0 0 1 2 3 nan\n"), "bad.ele:2: bad tet attribute 'nan'");
    check_error(tetgen(d, kNode, "1 4 1\n0 0 1 2 3 1e10\n"), "bad.ele:2: region attribute 1e10");
    check_error(tetgen(d, kNode, "0 4 0\n"), "bad.ele:1: no tets");
    check_error(tetgen(d, kNode, kEle + "1 0 1 2 3\n"), "bad.ele:3: unexpected data after the last tet");
    // 1-based nodes: node references are 1-based too.
    const std::string node1 = "4 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n";
    check_error(tetgen(d, node1, "1 4 0\n1 0 1 2 3\n"), "bad.ele:2: node index 0 out of range (1..4)");
    const auto ok = tetgen(d, node1, "1 4 0\n1 1 2 3 4\n");
    REQUIRE_MESSAGE(ok.is_ok(), ok.message());
    CHECK(ok->tets[0] == std::array<int32_t, 4>{0, 1, 2, 3});
}

TEST_CASE("TetGen: attributes and markers are checked") {
    TempDir d;
    check_error(tetgen(d, "4 3 1 1\n0 0 0 0 0.5 1\n1 1 0 0 inf 1\n2 0 1 0 0 0\n3 0 0 1 0 0\n", kEle),
                "bad.node:3: bad node attribute 'inf'");
    check_error(tetgen(d, "4 3 1 1\n0 0 0 0 0.5 1\n1 1 0 0 0 1.5\n2 0 1 0 0 0\n3 0 0 1 0 0\n", kEle),
                "bad.node:3: bad boundary marker '1.5'");
    const auto ok = tetgen(d, "4 3 1 1\n0 0 0 0 0.5 1\n1 1 0 0 2 -1\n2 0 1 0 0 0\n3 0 0 1 0 0\n",
                           "1 4 2\n0 0 1 2 3 -7 0.25\n");
    REQUIRE_MESSAGE(ok.is_ok(), ok.message());
    CHECK(ok->tet_attribute == std::vector<int32_t>{-7});
}

TEST_CASE("TetGen: element errors found by validation name the file id") {
    TempDir d;
    check_error(tetgen(d, kNode, "1 4 0\n0 0 2 1 3\n"), "bad.ele: tet 0: inverted (volume -0.167)");
    check_error(tetgen(d, kNode, "1 4 0\n0 0 1 1 3\n"), "bad.ele: tet 0: node 1 appears twice");
    check_error(tetgen(d, "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 1 1 0\n", kEle), "bad.ele: tet 0: degenerate");
    check_error(tetgen(d, "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1e-13\n", kEle), "bad.ele: tet 0: degenerate");
    check_error(tetgen(d, kNode, "2 4 0\n0 0 1 2 3\n1 1 0 3 2\n"), "bad.ele: tet 1: same nodes as tet 0");
    check_error(tetgen(d, "5 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n4 5 5 5\n", kEle),
                "bad.node: node 4 is not used by any tet");
    // 1-based files: messages use the file's ids.
    check_error(tetgen(d, "5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 5 5 5\n", "1 4 0\n1 1 2 3 4\n"),
                "bad.node: node 5 is not used by any tet");
    check_error(tetgen(d, "4 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n", "1 4 0\n1 1 3 2 4\n"),
                "bad.ele: tet 1: inverted");
}

TEST_CASE("two disconnected pieces are a warning") {
    TempDir d;
    const std::string node = d.write("mesh.node",
                                     "8 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n"
                                     "4 5 0 0\n5 6 0 0\n6 5 1 0\n7 5 0 1\n");
    d.write("mesh.ele", "2 4 0\n0 0 1 2 3\n1 4 5 6 7\n");
    hm::MeshReport report;
    report.warnings.push_back("stale");
    const auto r = hm::read_tet_mesh(node, &report);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    CHECK(report.components == 2);
    REQUIRE(report.warnings.size() == 1);
    CHECK(report.warnings[0].find("mesh.node: 2 disconnected pieces") != std::string::npos);
    hm::MeshReport again;
    CHECK(hm::validate_tet_mesh(*r, &again).is_ok());
    CHECK(again.components == 2);
}

// ---- Gmsh errors ---------------------------------------------------------------------

TEST_CASE("Gmsh: format errors") {
    TempDir d;
    check_error(hm::read_gmsh(d.path("missing.msh")), "missing.msh: cannot open");
    // Binary files are read (tests/test_gmsh_binary.cpp); this one has no mesh.
    check_error(gmsh(d, std::string("$MeshFormat\n4.1 1 8\n\x01\0\0\0\n$EndMeshFormat\n", 40)),
                "bad.msh: no $Nodes section");
    check_error(gmsh(d, "$MeshFormat\n4 0 8\n$EndMeshFormat\n"), "bad.msh:2: MSH 4.0 is not supported");
    check_error(gmsh(d, "$MeshFormat\n3.0 0 8\n$EndMeshFormat\n"), "bad.msh:2: unsupported MSH version 3.0");
    check_error(gmsh(d, "$MeshFormat\n2.2 0\n$EndMeshFormat\n"), "bad.msh:2: $MeshFormat");
    check_error(gmsh(d, "$MeshFormat\n2.2 0 8\n$End\n"), "bad.msh:3: expected $EndMeshFormat");
    check_error(gmsh(d, "$NOD\n1\n1 0 0 0\n$ENDNOD\n"), "bad.msh:1: MSH version 1 is not supported");
    check_error(gmsh(d, "hello\n"), "bad.msh:1: expected a section header");
    check_error(gmsh(d, kNodes2), "bad.msh:1: expected $MeshFormat first");
    check_error(gmsh(d, ""), "bad.msh: no $MeshFormat section");
    check_error(gmsh(d, kFormat2), "bad.msh: no $Nodes section");
    check_error(gmsh(d, kFormat2 + kNodes2), "bad.msh: no $Elements section");
    check_error(gmsh(d, kFormat2 + "$Comments\nno end\n"), "bad.msh:5: unexpected end of file, expected $EndComments");
    check_error(gmsh(d, kFormat2 + "$Elements\n0\n$EndElements\n" + kNodes2), "bad.msh:4: $Elements before $Nodes");
    check_error(gmsh(d, "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PartitionedEntities\n$EndPartitionedEntities\n"),
                "bad.msh:4: partitioned meshes are not supported");
}

TEST_CASE("Gmsh 2.2: node and element errors") {
    TempDir d;
    const std::string tet = "$Elements\n1\n1 4 2 1 1 1 2 3 4\n$EndElements\n";  // lines 11-14
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n" + tet),
                "bad.msh:9: node 'tag x y z': expected 4 values, got 1");
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n"),
                "bad.msh:8: unexpected end of file, expected 4 nodes, got 3");
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n"),
                "bad.msh:9: unexpected end of file, expected $EndNodes");
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n1 0 0 0\n2 1 zero 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n" + tet),
                "bad.msh:7: bad coordinate 'zero'");
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n1 0 0 0\n2 1 nan 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n" + tet),
                "bad.msh:7: bad coordinate 'nan'");
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n1 0 0 0\n2 1 0 0\n2 0 1 0\n4 0 0 1\n$EndNodes\n" + tet),
                "bad.msh:8: duplicate node tag 2");
    check_error(gmsh(d, kFormat2 + "$Nodes\n4\n0 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n" + tet),
                "bad.msh:6: node tag 0 out of range");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n1 11 2 1 1 1 2 3 4 5 6 7 8 9 10\n$EndElements\n"),
                "bad.msh:13: quadratic tets not supported");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n7 4 2 1 1 1 2 3 99\n$EndElements\n"),
                "bad.msh:13: element 7 uses unknown node 99");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n7 4 2 1 1 1 2 3\n$EndElements\n"),
                "bad.msh:13: 4-node tet: expected 9 values, got 8");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n7 4 9 1 1 1 2 3 4\n$EndElements\n"),
                "bad.msh:13: tag count 9 out of range");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n2\n7 4 2 1 1 1 2 3 4\n$EndElements\n"),
                "bad.msh:14: element line is too short");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n7 2 2 1 1 1 2 3\n$EndElements\n"),
                "bad.msh: no 4-node tetrahedra");
    check_error(gmsh(d, kFormat2 + kNodes2 + "$Elements\n1\n17 4 2 1 1 1 3 2 4\n$EndElements\n"),
                "bad.msh: tet 17: inverted (volume -0.167)");
    check_error(gmsh(d, kFormat2 + "$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n42 9 9 9\n$EndNodes\n" + tet),
                "bad.msh: node 42 is not used by any tet");
}

TEST_CASE("Gmsh 4.1: errors") {
    TempDir d;
    const std::string head = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
    const std::string ent = "$Entities\n0 0 0 1\n5 0 0 0 1 1 1 1 3 0\n$EndEntities\n";  // lines 4-7
    const std::string nodes =
        "$Nodes\n1 4 1 4\n3 5 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n";  // lines 8-19
    const std::string elems = "$Elements\n1 1 1 1\n3 5 4 1\n1 1 2 3 4\n$EndElements\n";  // lines 20-24
    const auto ok = gmsh(d, head + ent + nodes + elems);
    REQUIRE_MESSAGE(ok.is_ok(), ok.message());
    CHECK(ok->tet_attribute == std::vector<int32_t>{3});

    check_error(gmsh(d, head + ent + nodes + "$Elements\n1 1 1 1\n3 6 4 1\n1 1 2 3 4\n$EndElements\n"),
                "bad.msh:22: element block refers to unknown volume entity 6");
    check_error(gmsh(d, head + ent + nodes + "$Elements\n1 1 1 1\n2 5 4 1\n1 1 2 3 4\n$EndElements\n"),
                "bad.msh:22: tetrahedra in an entity of dimension 2");
    check_error(gmsh(d, head + ent + nodes + "$Elements\n1 1 1 1\n3 5 11 1\n1 1 2 3 4 5 6 7 8 9 10\n$EndElements\n"),
                "bad.msh:23: quadratic tets not supported");
    check_error(gmsh(d, head + ent + nodes + "$Elements\n1 2 1 1\n3 5 4 1\n1 1 2 3 4\n$EndElements\n"),
                "bad.msh:23: $Elements header says 2 elements, blocks hold 1");
    check_error(gmsh(d, head + ent + nodes + "$Elements\n1 1 1 1\n3 5 4 1\n1 1 2 3 4 5\n$EndElements\n"),
                "bad.msh:23: 4-node tet: expected 5 values, got 6");
    check_error(gmsh(d, head + ent + "$Nodes\n1 5 1 4\n3 5 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n" +
                            elems),
                "bad.msh:18: $Nodes header says 5 nodes, blocks hold 4");
    check_error(gmsh(d, head + ent + "$Nodes\n1 3 1 4\n3 5 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n" +
                            elems),
                "bad.msh:10: node blocks hold more nodes than the $Nodes header says (3)");
    check_error(gmsh(d, head + ent + "$Nodes\n1 4 1 4\n3 5 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 inf 0\n0 0 1\n$EndNodes\n" +
                            elems),
                "bad.msh:17: bad coordinate 'inf'");
    check_error(gmsh(d, head + ent + "$Nodes\n1 4 1 4\n3 5 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n"),
                "bad.msh:17: unexpected end of file, expected 4 node coordinates");
    check_error(gmsh(d, head + "$Entities\n0 0 0 1\n5 0 0 0 1 1 1 2 3\n$EndEntities\n"),
                "bad.msh:6: physical tag count 2 out of range");
    check_error(gmsh(d, head + "$Entities\n0 0 0 2\n5 0 0 0 1 1 1 1 3 0\n5 0 0 0 1 1 1 0 0\n$EndEntities\n"),
                "bad.msh:7: duplicate volume entity 5");
    check_error(gmsh(d, head + "$Entities\n0 0 0 1\n5 0 0 0 1 1 1 1 3 0 9\n$EndEntities\n"),
                "bad.msh:6: entity: expected 10 values, got 11");
    check_error(gmsh(d, head + ent + nodes + "$Elements\n1 1 1 1\n3 5 4 1\n1 1 2 3 77\n$EndElements\n"),
                "bad.msh:23: element 1 uses unknown node 77");
    check_error(gmsh(d, head + nodes + elems + ent), "bad.msh:21: $Entities after $Elements");
    check_error(gmsh(d, head + ent + ent), "bad.msh:8: second $Entities section");
    check_error(gmsh(d, head + ent + nodes + nodes), "bad.msh:20: second $Nodes section");
}

// ---- validation of in-memory meshes ----------------------------------------------

TEST_CASE("validate_tet_mesh on hand-made meshes uses 0-based indices") {
    TetMesh m;
    check_error(hm::validate_tet_mesh(m), "mesh: mesh has no tets");
    m.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    m.tets = {{0, 1, 2, 3}};
    CHECK(hm::validate_tet_mesh(m).is_ok());  // tet_attribute may be empty
    m.source = "hand.node";
    m.tet_attribute = {1, 2};
    check_error(hm::validate_tet_mesh(m), "hand.node: 2 tet attributes for 1 tets");
    m.tet_attribute = {1};
    m.tets = {{0, 1, 2, 9}};
    check_error(hm::validate_tet_mesh(m), "hand.node: tet 0: node index 9 out of range (mesh has 4 nodes)");
    m.tets = {{0, 1, 2, 3}};
    m.nodes[2].y() = std::nan("");
    check_error(hm::validate_tet_mesh(m), "hand.node: node 2: coordinate is not finite");
    m.nodes[2].y() = 1;
    m.nodes.push_back({3, 3, 3});
    check_error(hm::validate_tet_mesh(m), "hand.node: node 4 is not used by any tet");
    m.nodes.pop_back();
    m.nodes[3] = {1e-3, 1e-3, -1e-3};
    check_error(hm::validate_tet_mesh(m), "hand.node: tet 0: inverted (volume -0.000167)");
}

// ---- boundary -------------------------------------------------------------------------

TEST_CASE("boundary_faces of bar1: 292 outward triangles") {
    const auto r = hm::read_tetgen(mesh_data("bar1.node"));
    REQUIRE(r.is_ok());
    const auto b = hm::boundary_faces(*r);
    CHECK(b.size() == 292);
    CHECK(closed_and_oriented(b));
    CHECK(enclosed_volume(r->nodes, b) == doctest::Approx(tet_volume_sum(*r)).epsilon(1e-12));
    // All boundary faces lie on the box surface.
    bool on_box = true;
    for (const auto& t : b) {
        for (const int32_t v : t) {
            const auto& x = r->nodes[v];
            on_box = on_box && (std::abs(std::abs(x.x()) - 0.5) < 1e-12 || std::abs(std::abs(x.y()) - 0.1) < 1e-12 ||
                                std::abs(std::abs(x.z()) - 0.1) < 1e-12);
        }
    }
    CHECK(on_box);
    // Inverted input still gives outward faces.
    TetMesh one;
    one.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    one.tets = {{0, 2, 1, 3}};
    CHECK(enclosed_volume(one.nodes, hm::boundary_faces(one)) == doctest::Approx(1.0 / 6));
}

// ---- surfaces -------------------------------------------------------------------------

TEST_CASE("read_surface: bar1.obj and spot_hires.obj") {
    const auto bar = hm::read_surface(mesh_data("bar1.obj"));
    REQUIRE_MESSAGE(bar.is_ok(), bar.message());
    CHECK(bar->vertices.size() == 8);
    CHECK(bar->triangles.size() == 12);
    CHECK(bar->vertices[0] == Eigen::Vector3d(-0.5, -0.1, -0.1));
    CHECK(bar->triangles[0] == std::array<int32_t, 3>{0, 1, 3});
    CHECK(bar->source == mesh_data("bar1.obj"));
    CHECK(closed_and_oriented(bar->triangles));
    CHECK(enclosed_volume(bar->vertices, bar->triangles) == doctest::Approx(0.04));

    const auto spot = hm::read_surface(mesh_data("spot_hires.obj"));
    REQUIRE_MESSAGE(spot.is_ok(), spot.message());
    CHECK(spot->vertices.size() == 11533);
    CHECK(spot->triangles.size() == 23062);
}

TEST_CASE("read_surface: OBJ corner forms, negative indices, polygons; OFF; STL through assimp") {
    TempDir d;
    const auto obj = hm::read_surface(d.write("q.obj",
                                              "# quad + triangle\nmtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\n"
                                              "v 0 1 0 0.5 0.5 0.5\nvt 0 0\nvn 0 0 1\ng part\n"
                                              "f 1/1/1 2/1/1 3//1 4/1\nf -4 -2 -1\n"));
    REQUIRE_MESSAGE(obj.is_ok(), obj.message());
    CHECK(obj->vertices.size() == 4);
    CHECK(obj->triangles == std::vector<std::array<int32_t, 3>>{{0, 1, 2}, {0, 2, 3}, {0, 2, 3}});

    const auto off = hm::read_surface(d.write("c.off",
                                              "OFF\n# cube\n8 6 12\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n0 0 1\n1 0 1\n0 1 1\n"
                                              "1 1 1\n4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n"
                                              "4 1 3 7 5 255 0 0\n"));
    REQUIRE_MESSAGE(off.is_ok(), off.message());
    CHECK(off->vertices.size() == 8);
    CHECK(off->triangles.size() == 12);
    CHECK(closed_and_oriented(off->triangles));
    CHECK(enclosed_volume(off->vertices, off->triangles) == doctest::Approx(1.0));
    const auto off2 = hm::read_surface(d.write("t.off", "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"));
    REQUIRE_MESSAGE(off2.is_ok(), off2.message());
    CHECK(off2->triangles.size() == 1);

    const auto stl = hm::read_surface(d.write("t.stl",
                                              "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                              "vertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\nouter loop\n"
                                              "vertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\n"
                                              "endsolid t\n"));
    REQUIRE_MESSAGE(stl.is_ok(), stl.message());
    CHECK(stl->triangles.size() == 2);
    CHECK(stl->vertices.size() >= 4);
}

// ---- welding of surfaces read through assimp (SurfaceReadOptions::weld, docs/SCENE.md) -----

namespace {

// A unit cube: 8 corners, 12 outward triangles. Every STL facet carries its true normal, so a
// weld that also compares normals (assimp's JoinIdenticalVertices) leaves 24 vertices, not 8.
const std::array<Eigen::Vector3d, 8> kCubeV = {
    Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(1, 1, 0),
    Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 1), Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(1, 1, 1)};
const std::array<std::array<int, 3>, 12> kCubeF = {{{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                                                   {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}}};

Eigen::Vector3d cube_normal(const std::array<int, 3>& t) {
    return (kCubeV[t[1]] - kCubeV[t[0]]).cross(kCubeV[t[2]] - kCubeV[t[0]]).normalized();
}

// The corner as the file writes it: the first corner of triangle 5 (corner 0 at the origin)
// is written as -0 0 -0, the same position as 0 0 0.
std::string ascii_coord(int tri, int corner, double x) {
    if (tri == 5 && corner == 0 && x == 0) return "-0";
    char b[32];
    std::snprintf(b, sizeof b, "%.17g", x);
    return b;
}

std::string cube_stl_ascii() {
    std::string s = "solid cube\n";
    for (int t = 0; t < 12; ++t) {
        const Eigen::Vector3d n = cube_normal(kCubeF[t]);
        s += "  facet normal " + std::to_string(n.x()) + " " + std::to_string(n.y()) + " " + std::to_string(n.z()) +
             "\n    outer loop\n";
        for (int c = 0; c < 3; ++c) {
            const Eigen::Vector3d& p = kCubeV[kCubeF[t][c]];
            s += "      vertex " + ascii_coord(t, c, p.x()) + " " + ascii_coord(t, c, p.y()) + " " +
                 ascii_coord(t, c, p.z()) + "\n";
        }
        s += "    endloop\n  endfacet\n";
    }
    return s + "endsolid cube\n";
}

std::string cube_stl_binary() {
    std::string s(80, '\0');
    s.replace(0, 11, "binary cube");  // must not start with "solid"
    auto put = [&s](const void* p, std::size_t n) { s.append(static_cast<const char*>(p), n); };
    const uint32_t count = 12;
    put(&count, 4);
    for (int t = 0; t < 12; ++t) {
        const Eigen::Vector3f n = cube_normal(kCubeF[t]).cast<float>();
        put(n.data(), 12);
        for (int c = 0; c < 3; ++c) {
            Eigen::Vector3f p = kCubeV[kCubeF[t][c]].cast<float>();
            if (t == 5 && c == 0) p = Eigen::Vector3f(-0.0f, 0.0f, -0.0f);
            put(p.data(), 12);
        }
        const uint16_t attr = 0;
        put(&attr, 2);
    }
    return s;
}

/// Every triangle's corners are at the file's positions, corner by corner.
void check_cube_positions(const SurfaceMesh& m) {
    REQUIRE(m.triangles.size() == 12);
    for (std::size_t t = 0; t < 12; ++t)
        for (int c = 0; c < 3; ++c) {
            const int32_t v = m.triangles[t][c];
            REQUIRE(v >= 0);
            REQUIRE(static_cast<std::size_t>(v) < m.vertices.size());
            INFO("triangle ", t, " corner ", c);
            CHECK(m.vertices[v] == kCubeV[kCubeF[t][c]]);  // -0 == 0
        }
}

}  // namespace

TEST_CASE("read_surface: STL (ASCII and binary) is welded to its unique positions; weld = false keeps 3 per triangle") {
    TempDir d;
    for (const bool binary : {false, true}) {
        const std::string kind = binary ? "binary STL" : "ASCII STL";
        INFO(kind);
        const std::string path = d.write(binary ? "cube_b.stl" : "cube_a.stl", binary ? cube_stl_binary() : cube_stl_ascii());
        const auto w = hm::read_surface(path);
        REQUIRE_MESSAGE(w.is_ok(), w.message());
        CHECK(w->vertices.size() == 8);  // the unique positions
        check_cube_positions(*w);
        CHECK(closed_and_oriented(w->triangles));  // welded: the edges are shared
        CHECK(enclosed_volume(w->vertices, w->triangles) == doctest::Approx(1.0));
        // first-occurrence order: the corners as the triangles first reach them
        const std::vector<Eigen::Vector3d> expect_order = {kCubeV[0], kCubeV[2], kCubeV[3], kCubeV[1],
                                                           kCubeV[4], kCubeV[5], kCubeV[7], kCubeV[6]};
        CHECK(w->vertices == expect_order);
        // the same file read twice: the same result
        const auto again = hm::read_surface(path);
        REQUIRE(again.is_ok());
        CHECK(again->vertices == w->vertices);
        CHECK(again->triangles == w->triangles);

        const auto k = hm::read_surface(path, hm::SurfaceReadOptions{false});
        REQUIRE_MESSAGE(k.is_ok(), k.message());
        REQUIRE(k->vertices.size() == 36);  // 3 per triangle, in file order
        check_cube_positions(*k);
        for (int32_t t = 0; t < 12; ++t) CHECK(k->triangles[t] == std::array<int32_t, 3>{3 * t, 3 * t + 1, 3 * t + 2});
        CHECK_FALSE(closed_and_oriented(k->triangles));  // unwelded: no edge is shared
        CHECK(enclosed_volume(k->vertices, k->triangles) == doctest::Approx(1.0));
    }
}

TEST_CASE("read_surface: PLY through assimp is welded too; OBJ and OFF keep a position the file lists twice") {
    TempDir d;
    // A tetrahedron whose 4th corner is listed twice (vertices 3 and 4 at one position).
    const std::string ply = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                            "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n"
                            "0 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 4 2\n3 1 2 4\n";
    const auto w = hm::read_surface(d.write("t.ply", ply));
    REQUIRE_MESSAGE(w.is_ok(), w.message());
    CHECK(w->vertices.size() == 4);
    CHECK(closed_and_oriented(w->triangles));
    CHECK(enclosed_volume(w->vertices, w->triangles) == doctest::Approx(1.0 / 6));
    const auto k = hm::read_surface(d.path("t.ply"), hm::SurfaceReadOptions{false});
    REQUIRE_MESSAGE(k.is_ok(), k.message());
    CHECK(k->vertices.size() == 5);
    CHECK_FALSE(closed_and_oriented(k->triangles));

    // OBJ and OFF are indexed and read as written, weld or not (the render vertices are the
    // file's `v` lines: a split on purpose, e.g. at a UV seam, stays split).
    const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 0 0 1\nvt 0 0\nvt 1 1\n"
                            "f 1/1 3/1 2/1\nf 1/1 2/1 4/1\nf 1/2 5/2 3/2\nf 2/2 3/2 5/2\n";
    const std::string off = "OFF\n5 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 4 2\n3 1 2 4\n";
    for (const auto& file : {std::pair<std::string, std::string>{"t.obj", obj}, {"t.off", off}}) {
        const std::string name = file.first;
        INFO(name);
        for (const bool weld : {true, false}) {
            const auto r = hm::read_surface(d.write(name, file.second), hm::SurfaceReadOptions{weld});
            REQUIRE_MESSAGE(r.is_ok(), r.message());
            CHECK(r->vertices.size() == 5);
            CHECK(r->triangles == std::vector<std::array<int32_t, 3>>{{0, 2, 1}, {0, 1, 3}, {0, 4, 2}, {1, 2, 4}});
        }
    }
}

TEST_CASE("read_surface: errors") {
    TempDir d;
    check_error(hm::read_surface(d.path("missing.obj")), "missing.obj: cannot open");
    check_error(hm::read_surface(d.path("missing.stl")), "missing.stl: cannot open");
    check_error(hm::read_surface(d.write("empty.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")), "empty.obj: no triangles");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n")),
                "bad.obj:2: bad coordinate 'nan'");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 inf\nf 1 2 3\n")), "bad.obj:3");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 4\n")),
                "bad.obj:5: vertex index 4 out of range (3 vertices so far)");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")),
                "bad.obj:4: vertex index 0 out of range");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n")),
                "bad.obj:4: vertex index -4 out of range");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/x 2 3\n")),
                "bad.obj:4: bad face corner '1/x'");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n")), "bad.obj:4");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n")), "bad.obj:3: face with fewer");
    check_error(hm::read_surface(d.write("bad.obj", "v 0 0\n")), "bad.obj:1: vertex");
    check_error(hm::read_surface(d.write("bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n")),
                "bad.off:4: unexpected end of file, expected 3 vertices, got 2");
    check_error(hm::read_surface(d.write("bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")),
                "bad.off:6: vertex index 3 out of range (0..2)");
    check_error(hm::read_surface(d.write("bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n")),
                "bad.off:6: face size 2 out of range");
    check_error(hm::read_surface(d.write("bad.off", "PLY\n3 1 0\n")), "bad.off:1: not an OFF file");
    check_error(hm::read_surface(d.write("bad.stl", "this is not an stl file\n")), "bad.stl: cannot import");
}
