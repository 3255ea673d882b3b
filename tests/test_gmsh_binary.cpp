// Binary Gmsh .msh (MSH 2.2 and 4.1, both byte orders): files Gmsh 4.8.4 wrote
// (tests/data/gmsh, see its README) must read as the same mesh as the ASCII files Gmsh
// wrote from the same .geo; truncated, corrupt and flipped-byte files give one-line
// errors naming the file (and, inside binary payloads, the section), never a crash.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "hybridmodal/mesh.hpp"
#include "msh_bytes.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using hm::TetMesh;
using hmtest::MshBytes;

namespace {

std::string gmsh_file(const std::string& name) { return std::string(HM_TEST_DATA) + "/gmsh/" + name; }

std::string bytes_of(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE_MESSAGE(in.good(), "cannot open ", path);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

struct Scratch {
    fs::path dir = hmtest::unique_temp_dir("hm_gmsh_bin_");
    ~Scratch() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
    std::string write(const std::string& name, const std::string& bytes) const {
        std::ofstream(dir / name, std::ios::binary) << bytes;
        return (dir / name).string();
    }
};

TetMesh read_ok(const std::string& path) {
    auto r = hm::read_gmsh(path);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    return std::move(r.value());
}

/// A one-line error that names `file` and contains `needle`.
void check_refused(const hm::Result<TetMesh>& r, const std::string& file, const std::string& needle) {
    INFO("expected an error containing: ", needle);
    REQUIRE_FALSE(r.is_ok());
    INFO("message: ", r.message());
    CHECK(r.message().find(file) != std::string::npos);
    CHECK(r.message().find(needle) != std::string::npos);
    CHECK(r.message().find('\n') == std::string::npos);
}

double volume(const TetMesh& m) {
    double v = 0;
    for (const auto& t : m.tets) {
        const auto& x0 = m.nodes[t[0]];
        v += (m.nodes[t[1]] - x0).cross(m.nodes[t[2]] - x0).dot(m.nodes[t[3]] - x0) / 6;
    }
    return v;
}

/// A valid one-tet binary MSH 4.1 file (the tet Gmsh writes for tests/data/gmsh/tet.geo:
/// nodes 1..4 at (0,0,0), (1,0,0), (0,1,0), (0,0,1), tet 1 3 4 2 in volume 1 of
/// physical group 5). Fields can be overridden to corrupt it.
struct Tet41 {
    bool big_endian = false;
    uint64_t node_blocks = 1, nodes = 4, block_nodes = 4, elem_blocks = 1, elems = 1, block_elems = 1;
    int32_t node_dim = 3, elem_dim = 3, elem_entity = 1, elem_type = 4, parametric = 0;
    uint64_t volumes = 1, phys_count = 1;
    uint64_t last_node_of_tet = 2;
    double x1 = 0;
    std::string bytes() const {
        MshBytes b;
        b.big_endian = big_endian;
        b.format("4.1").text("$Entities\n").u64(0).u64(0).u64(0).u64(volumes);
        for (uint64_t v = 0; v < volumes; ++v) {
            b.i32(1);
            for (int i = 0; i < 6; ++i) b.f64(i < 3 ? 0.0 : 1.0);
            b.u64(phys_count);
            for (uint64_t p = 0; p < std::min<uint64_t>(phys_count, 1); ++p) b.i32(5);
            b.u64(0);  // bounding surfaces (none listed)
        }
        b.text("\n$EndEntities\n$Nodes\n").u64(node_blocks).u64(nodes).u64(1).u64(4);
        b.i32(node_dim).i32(1).i32(parametric).u64(block_nodes);
        for (uint64_t t = 1; t <= 4; ++t) b.u64(t);
        const double x[4][3] = {{x1, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
        for (const auto& p : x) {
            for (const double c : p) b.f64(c);
            for (int k = 0; k < parametric * node_dim; ++k) b.f64(0.5);
        }
        b.text("\n$EndNodes\n$Elements\n").u64(elem_blocks).u64(elems).u64(1).u64(1);
        b.i32(elem_dim).i32(elem_entity).i32(elem_type).u64(block_elems);
        b.u64(1).u64(1).u64(3).u64(4).u64(last_node_of_tet);
        b.text("\n$EndElements\n");
        return b.bytes;
    }
};

/// The same tet as binary MSH 2.2 (element tags: physical 5, elementary 1).
struct Tet22 {
    bool big_endian = false;
    int32_t first_node_tag = 1, second_node_tag = 2, elem_type = 4, header_count = 1, ntags = 2;
    int32_t last_node_of_tet = 2;
    double y2 = 0;
    std::string bytes() const {
        MshBytes b;
        b.big_endian = big_endian;
        b.format("2.2").text("$Nodes\n4\n");
        const double x[4][3] = {{0, 0, 0}, {1, y2, 0}, {0, 1, 0}, {0, 0, 1}};
        for (int32_t t = 1; t <= 4; ++t) {
            b.i32(t == 1 ? first_node_tag : t == 2 ? second_node_tag : t);
            for (const double c : x[t - 1]) b.f64(c);
        }
        b.text("\n$EndNodes\n$Elements\n1\n").i32(elem_type).i32(header_count).i32(ntags);
        b.i32(1);
        for (int32_t k = 0; k < ntags; ++k) b.i32(k == 0 ? 5 : 1);
        b.i32(1).i32(3).i32(4).i32(last_node_of_tet);
        b.text("\n$EndElements\n");
        return b.bytes;
    }
};

}  // namespace

TEST_CASE(
    "Gmsh binary 2.2 / 4.1, both byte orders: the same nodes and tets as Gmsh's ASCII file of the same "
    ".geo") {
    struct Expect {
        const char* stem;
        std::size_t nodes, tets;  // counted in Gmsh's ASCII 2.2 file with awk (elements of type 4)
        int32_t attribute;
    };
    for (const Expect e : {Expect{"box", 81, 184, 0}, Expect{"cylinder", 86, 232, 7}}) {
        for (const char* version : {"22", "41"}) {
            const std::string stem = std::string(e.stem) + "_" + version;
            INFO(stem);
            const TetMesh ascii = read_ok(gmsh_file(stem + "_ascii.msh"));
            const TetMesh bin = read_ok(gmsh_file(stem + "_bin.msh"));
            const TetMesh be = read_ok(gmsh_file(stem + "_bin_be.msh"));
            CHECK(ascii.nodes.size() == e.nodes);
            CHECK(ascii.tets.size() == e.tets);
            REQUIRE(bin.nodes.size() == ascii.nodes.size());
            std::size_t bitwise = 0;
            double worst = 0;
            for (std::size_t i = 0; i < ascii.nodes.size(); ++i) {
                for (int c = 0; c < 3; ++c) {
                    const double a = ascii.nodes[i][c], b = bin.nodes[i][c];
                    bitwise += std::memcmp(&a, &b, sizeof a) == 0 ? 1 : 0;
                    worst = std::max(worst, std::abs(a - b) / std::max(1.0, std::abs(b)));
                }
            }
            MESSAGE(stem, ": ", bitwise, " of ", 3 * ascii.nodes.size(),
                    " coordinates bitwise equal to ASCII (%.16g), largest relative difference ", worst);
            CHECK(worst <= 1e-15);
            CHECK(bin.tets == ascii.tets);
            CHECK(bin.tet_attribute == ascii.tet_attribute);
            CHECK(std::all_of(bin.tet_attribute.begin(), bin.tet_attribute.end(),
                              [&](int32_t a) { return a == e.attribute; }));
            // The other byte order: every value the same, bit for bit.
            REQUIRE(be.nodes.size() == bin.nodes.size());
            for (std::size_t i = 0; i < be.nodes.size(); ++i)
                CHECK(std::memcmp(&be.nodes[i], &bin.nodes[i], 24) == 0);
            CHECK(be.tets == bin.tets);
            CHECK(be.tet_attribute == bin.tet_attribute);
            // Independent sanity: the box's volume is 1 m^3; the cylinder's inscribed
            // polyhedron holds a little less than pi r^2 h = 0.785 m^3.
            const double v = volume(bin);
            if (e.attribute == 0) {
                CHECK(v == doctest::Approx(1.0).epsilon(1e-12));
            } else {
                const double pi = std::acos(-1.0);
                CHECK(v < pi * 0.25);
                CHECK(v > 0.95 * pi * 0.25);
            }
        }
    }
    // The one-tet files: 4.1 with its $Entities (physical 5) and 2.2 agree.
    for (const char* name : {"tet_41_bin.msh", "tet_41_bin_be.msh", "tet_22_bin.msh", "tet_22_bin_be.msh"}) {
        INFO(name);
        const TetMesh m = read_ok(gmsh_file(name));
        REQUIRE(m.tets.size() == 1);
        CHECK(m.tet_attribute[0] == 5);
        CHECK(volume(m) == doctest::Approx(1.0 / 6).epsilon(1e-15));
    }
}

TEST_CASE("Gmsh binary: the test's own byte writer reproduces Gmsh's one-tet files") {
    // Ties the hand-built corruptions below to what Gmsh writes.
    const std::string gmsh22 = bytes_of(gmsh_file("tet_22_bin.msh"));
    CHECK(Tet22{}.bytes() == gmsh22);
    Tet22 be;
    be.big_endian = true;
    CHECK(be.bytes() == bytes_of(gmsh_file("tet_22_bin_be.msh")));
    Scratch d;
    const TetMesh a = read_ok(gmsh_file("tet_41_bin.msh"));
    const TetMesh b = read_ok(d.write("t41.msh", Tet41{}.bytes()));
    CHECK(a.nodes == b.nodes);
    CHECK(a.tets == b.tets);
    CHECK(a.tet_attribute == b.tet_attribute);
    Tet41 be41;
    be41.big_endian = true;
    const TetMesh c = read_ok(d.write("t41be.msh", be41.bytes()));
    CHECK(c.nodes == b.nodes);
    CHECK(c.tets == b.tets);
    Tet41 param;  // parametric coordinates (u v w for a volume node) are read past
    param.parametric = 1;
    CHECK(read_ok(d.write("t41p.msh", param.bytes())).nodes == b.nodes);
}

TEST_CASE("Gmsh binary: format line, data size and the byte-order int") {
    Scratch d;
    const auto rd = [&d](const std::string& name, const std::string& bytes) {
        return hm::read_gmsh(d.write(name, bytes));
    };
    const std::string tet = Tet22{}.bytes();
    const std::string rest = tet.substr(tet.find("$Nodes"));
    check_refused(rd("ds.msh", "$MeshFormat\n2.2 1 4\n\x01\0\0\0\n$EndMeshFormat\n" + rest), "ds.msh:2",
                  "data size must be 8 (sizeof(size_t) and sizeof(double)) in a binary file, got 4");
    check_refused(rd("ft.msh", "$MeshFormat\n2.2 2 8\n$EndMeshFormat\n"), "ft.msh:2",
                  "file type must be 0 (ASCII) or 1 (binary), got 2");
    check_refused(rd("one.msh", std::string("$MeshFormat\n4.1 1 8\n\x02\0\0\0\n$EndMeshFormat\n", 40) + rest),
                  "one.msh: $MeshFormat (binary, byte 20)",
                  "the int after the format line is 2, expected 1 in either byte order");
    check_refused(rd("short.msh", "$MeshFormat\n4.1 1 8\n\x01"), "short.msh: $MeshFormat (binary, byte 20)",
                  "unexpected end of file, expected the binary int 1");
    check_refused(rd("end.msh", std::string("$MeshFormat\n4.1 1 8\n\x01\0\0\0 x\n$EndMeshFormat\n", 42)),
                  "end.msh:3", "expected $EndMeshFormat, got 'x'");
    // Binary int 1 and no sections yet: the format is fine, the mesh is missing.
    check_refused(rd("empty.msh", std::string("$MeshFormat\n4.1 1 8\n\x01\0\0\0\n$EndMeshFormat\n", 40)),
                  "empty.msh", "no $Nodes section");
}

TEST_CASE("Gmsh binary: corrupt values name the file, the section and the byte") {
    Scratch d;
    int n = 0;
    const auto rd = [&d, &n](const auto& spec) {
        return hm::read_gmsh(d.write("c" + std::to_string(++n) + ".msh", spec.bytes()));
    };
    for (const bool be : {false, true}) {
        INFO("big endian: ", be);
        // MSH 2.2: the nodes start at byte 49 (after "4\n"), 28 bytes each; the element
        // header at 184, the first element at 196.
        Tet22 t;
        t.big_endian = be;
        CHECK(rd(t).is_ok());
        Tet22 c = t;
        c.first_node_tag = 0;
        check_refused(rd(c), "$Nodes (binary, byte 49)", "node tag 0 out of range (1..2147483647)");
        c = t;
        c.second_node_tag = 1;
        check_refused(rd(c), "$Nodes (binary, byte 77)", "duplicate node tag 1");
        c = t;
        c.y2 = std::nan("");
        check_refused(rd(c), "$Nodes (binary, byte 89)", "bad coordinate (not a finite number)");
        c = t;
        c.y2 = std::numeric_limits<double>::infinity() * (be ? -1 : 1);
        check_refused(rd(c), "$Nodes (binary, byte 89)", "bad coordinate (not a finite number)");
        c = t;
        c.elem_type = 99;
        check_refused(rd(c), "$Elements (binary, byte 184)", "unknown element type 99");
        c = t;
        c.elem_type = 11;
        check_refused(rd(c), "$Elements (binary, byte 184)",
                      "quadratic tets not supported (element type 11)");
        c = t;
        c.header_count = 2;
        check_refused(rd(c), "$Elements (binary, byte 188)",
                      "element count of the block header 2 out of range (1..1)");
        c = t;
        c.last_node_of_tet = 77;
        check_refused(rd(c), "$Elements (binary, byte 196)", "element 1 uses unknown node 77");
        c = t;
        c.last_node_of_tet = 1;  // a repeated node: validation refuses the degenerate tet
        check_refused(rd(c), ".msh", "tet 1");
        c = t;
        c.ntags = 0;  // no tags: the attribute is 0
        const auto zero = rd(c);
        REQUIRE_MESSAGE(zero.is_ok(), zero.message());
        CHECK(zero->tet_attribute == std::vector<int32_t>{0});

        // MSH 4.1: $Entities payload at byte 50 (104 bytes), $Nodes header at 175, its
        // first block at 207.
        Tet41 f;
        f.big_endian = be;
        CHECK(rd(f).is_ok());
        Tet41 g = f;
        g.nodes = 5;
        check_refused(rd(g), "$Nodes (binary, byte", "$Nodes header says 5 nodes, blocks hold 4");
        g = f;
        g.nodes = 3;
        check_refused(rd(g), "$Nodes (binary, byte",
                      "node blocks hold more nodes than the $Nodes header says (3)");
        g = f;
        g.node_dim = 7;
        check_refused(rd(g), "$Nodes (binary, byte 207)", "entity dimension 7 out of range (0..3)");
        g = f;
        g.parametric = 2;
        check_refused(rd(g), "$Nodes (binary, byte 215)", "parametric flag 2 out of range (0..1)");
        g = f;
        g.x1 = std::nan("");
        check_refused(rd(g), "$Nodes (binary", "bad coordinate (not a finite number)");
        g = f;
        g.elem_type = 99;
        check_refused(rd(g), "$Elements (binary", "unknown element type 99");
        g = f;
        g.elem_dim = 2;
        check_refused(rd(g), "$Elements (binary", "tetrahedra in an entity of dimension 2");
        g = f;
        g.elem_entity = 6;
        check_refused(rd(g), "$Elements (binary", "element block refers to unknown volume entity 6");
        g = f;
        g.elems = 2;
        check_refused(rd(g), "$Elements (binary", "$Elements header says 2 elements, blocks hold 1");
        g = f;
        g.last_node_of_tet = 9;
        check_refused(rd(g), "$Elements (binary", "element 1 uses unknown node 9");
        g = f;
        g.last_node_of_tet = uint64_t{1} << 63;
        check_refused(rd(g), "$Elements (binary",
                      "node tag 9223372036854775808 out of range (must be at least 1)");
        g = f;
        g.volumes = 2;
        check_refused(rd(g), "$Entities (binary", "duplicate volume entity 1");
        g = f;
        g.phys_count = 0;  // a volume without physical group: attribute 0
        const auto nophys = rd(g);
        REQUIRE_MESSAGE(nophys.is_ok(), nophys.message());
        CHECK(nophys->tet_attribute == std::vector<int32_t>{0});
        g = f;
        g.phys_count = 3;  // says 3, holds 1: the rest of the section is read misaligned
        CHECK_FALSE(rd(g).is_ok());
    }
}

TEST_CASE("Gmsh binary: truncated files are refused, naming the file and the section being read") {
    Scratch d;
    for (const char* stem : {"box_22_bin", "box_41_bin", "cylinder_22_bin", "cylinder_41_bin",
                             "box_41_bin_be", "cylinder_22_bin_be", "tet_41_bin", "tet_22_bin_be"}) {
        const std::string full = bytes_of(gmsh_file(std::string(stem) + ".msh"));
        const bool v2 = full.find("2.2 1 8") != std::string::npos;
        // Binary payload of each section: from after the header (4.1) or count line (2.2)
        // to the newline before its $End line.
        struct Payload {
            std::string name;
            std::size_t begin, end;
        };
        std::vector<Payload> payloads;
        for (const std::string name : {"$Entities", "$Nodes", "$Elements"}) {
            std::size_t at = full.find(name + "\n");
            if (at == std::string::npos) continue;
            at += name.size() + 1;
            if (v2) at = full.find('\n', at) + 1;
            payloads.push_back({name, at, full.find("\n$End" + name.substr(1))});
        }
        REQUIRE(payloads.size() == (v2 ? 2u : 3u));
        const std::size_t complete = full.rfind("$EndElements") + 5;  // shorter than this: incomplete
        int refused = 0, in_payload = 0;
        for (std::size_t cut = 0; cut < complete; cut += (cut < 300 ? 1 : 37)) {
            const std::string name = "cut_" + std::to_string(cut) + ".msh";
            const auto r = hm::read_gmsh(d.write(name, full.substr(0, cut)));
            INFO(stem, " cut at byte ", cut);
            REQUIRE_FALSE(r.is_ok());
            ++refused;
            CHECK(r.message().find(name) != std::string::npos);
            CHECK(r.message().find('\n') == std::string::npos);
            for (const auto& p : payloads) {
                if (cut >= p.begin && cut < p.end) {
                    ++in_payload;
                    INFO("message: ", r.message());
                    CHECK(r.message().find(name + ": " + p.name + " (binary, byte ") != std::string::npos);
                    CHECK(r.message().find("unexpected end of file") != std::string::npos);
                }
            }
        }
        MESSAGE(std::string(stem), ": ", refused, " truncations refused, ", in_payload,
                " of them inside a binary payload");
    }
}

TEST_CASE("Gmsh binary: flipped bytes give a mesh or a one-line error, never a crash") {
    Scratch d;
    const uint32_t seed = 14;
    MESSAGE("seed ", seed);
    std::mt19937 rng(seed);
    for (const char* stem : {"box_22_bin", "box_41_bin_be", "cylinder_41_bin", "cylinder_22_bin_be",
                             "tet_41_bin", "tet_22_bin"}) {
        const std::string full = bytes_of(gmsh_file(std::string(stem) + ".msh"));
        int refused = 0, read = 0;
        for (int trial = 0; trial < 150; ++trial) {
            std::string bad = full;
            const int flips = 1 + trial % 3;
            for (int k = 0; k < flips; ++k) {
                const std::size_t at = std::uniform_int_distribution<std::size_t>(0, bad.size() - 1)(rng);
                bad[at] = static_cast<char>(bad[at] ^ (1 << std::uniform_int_distribution<int>(0, 7)(rng)));
            }
            const auto r = hm::read_gmsh(d.write("flip.msh", bad));
            if (r.is_ok()) {
                ++read;
                CHECK(hm::validate_tet_mesh(*r).is_ok());
            } else {
                ++refused;
                INFO(stem, " trial ", trial, ": ", r.message());
                CHECK(r.message().find("flip.msh") != std::string::npos);
                CHECK(r.message().find('\n') == std::string::npos);
            }
        }
        MESSAGE(std::string(stem), ": ", refused, " corrupted copies refused, ", read,
                " read (the flips hit a coordinate or a value the reader skips)");
    }
}
