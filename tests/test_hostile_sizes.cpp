// Hostile sizes (issue 14, 5.): a file whose header claims 10^12 nodes, tets, vertices or
// matrix entries is refused with a clear one-line error before anything that large is
// allocated. The readers run in a forked child whose address space is capped at what it
// already maps plus 512 MiB: an allocation sized by the claim (or a reserve of it) fails
// there and shows in the message (std::bad_alloc instead of the expected refusal). Under a
// sanitizer, which reserves terabytes of shadow memory, the cap is not set and only the
// messages are checked.
#include <doctest/doctest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "msh_bytes.hpp"
#include "test_util.hpp"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define HM_HOSTILE_NO_CAP 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define HM_HOSTILE_NO_CAP 1
#endif
#endif

namespace fs = std::filesystem;

namespace {

/// A reader call: the error message it gives, or "ok" when it accepts the input.
using Case = std::function<std::string()>;

template <class R>
std::string message_of(const R& r) {
    return r.is_ok() ? std::string("ok") : r.message();
}

/// Runs every case in a forked child under an address-space cap (see the top); returns
/// their messages in order, or one "child: ..." line when the child died.
std::vector<std::string> run_capped(const std::vector<Case>& cases) {
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    std::fflush(nullptr);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        close(fds[0]);
#ifndef HM_HOSTILE_NO_CAP
        long pages = 0;
        if (FILE* f = std::fopen("/proc/self/statm", "r")) {
            if (std::fscanf(f, "%ld", &pages) != 1) pages = 0;
            std::fclose(f);
        }
        if (pages > 0) {
            const rlim_t cap = static_cast<rlim_t>(pages) * static_cast<rlim_t>(sysconf(_SC_PAGESIZE)) + (rlim_t{512} << 20);
            const rlimit lim{cap, cap};
            setrlimit(RLIMIT_AS, &lim);
        }
#endif
        std::string out;
        for (const auto& c : cases) {
            std::string m;
            try {
                m = c();
            } catch (const std::exception& e) {
                m = std::string("exception: ") + e.what();
            }
            for (char& ch : m)
                if (ch == '\n') ch = ' ';
            out += m + "\n";
        }
        std::size_t done = 0;
        while (done < out.size()) {
            const ssize_t w = write(fds[1], out.data() + done, out.size() - done);
            if (w <= 0) break;
            done += static_cast<std::size_t>(w);
        }
        close(fds[1]);
        _exit(0);
    }
    close(fds[1]);
    std::string text;
    char buf[4096];
    for (ssize_t n; (n = read(fds[0], buf, sizeof buf)) > 0;) text.append(buf, static_cast<std::size_t>(n));
    close(fds[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        return {"child: died (" + std::string(WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status)) : "exit") +
                ")"};
    std::vector<std::string> lines;
    for (std::size_t at = 0, nl; (nl = text.find('\n', at)) != std::string::npos; at = nl + 1)
        lines.push_back(text.substr(at, nl - at));
    return lines;
}

/// Runs (needle, case) pairs capped and checks each message contains its needle.
void check_refused(const std::vector<std::pair<std::string, Case>>& expect) {
    std::vector<Case> cases;
    for (const auto& e : expect) cases.push_back(e.second);
    const auto got = run_capped(cases);
    REQUIRE_MESSAGE(got.size() == expect.size(), (got.empty() ? std::string("no output") : got[0]));
    for (std::size_t i = 0; i < got.size(); ++i) {
        const std::string needle = expect[i].first, msg = got[i];
        INFO("case ", i, ": expected an error containing: ", needle);
        INFO("message: ", msg);
        CHECK(msg.find(needle) != std::string::npos);
        CHECK(msg.find("bad_alloc") == std::string::npos);
    }
}

struct Dir {
    fs::path dir = hmtest::unique_temp_dir("hm_hostile_");
    ~Dir() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
    std::string write(const std::string& name, const std::string& bytes) const {
        std::ofstream(dir / name, std::ios::binary) << bytes;
        return (dir / name).string();
    }
};

const std::string kNodes = "0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
const std::string kEle = "1 4 0\n0 0 1 2 3\n";

}  // namespace

TEST_CASE("hostile sizes: TetGen .node / .ele headers claiming 10^12 (or 2^31 - 1) nodes, tets, attributes") {
    Dir d;
    auto tetgen = [&d](const std::string& stem, const std::string& node, const std::string& ele) {
        d.write(stem + ".ele", ele);
        const std::string path = d.write(stem + ".node", node);
        return Case([path] { return message_of(hm::read_tetgen(path)); });
    };
    check_refused({
        {"n1.node:1: node count 1000000000000 out of range", tetgen("n1", "1000000000000 3 0 0\n" + kNodes, kEle)},
        {"n2.node:1: node count 1000000000000000000 out of range",
         tetgen("n2", "1000000000000000000 3 0 0\n" + kNodes, kEle)},
        {"n3.node:1: bad node count '99999999999999999999999'",
         tetgen("n3", "99999999999999999999999 3 0 0\n" + kNodes, kEle)},
        {"n4.node:5: unexpected end of file, expected 2147483647 nodes, got 4",
         tetgen("n4", "2147483647 3 0 0\n" + kNodes, kEle)},
        {"n5.node:1: attribute count 1000000000000 out of range", tetgen("n5", "4 3 1000000000000 0\n" + kNodes, kEle)},
        {"e1.ele:1: tet count 1000000000000 out of range", tetgen("e1", "4 3 0 0\n" + kNodes, "1000000000000 4 0\n0 0 1 2 3\n")},
        {"e2.ele:2: unexpected end of file, expected 2147483647 tets, got 1",
         tetgen("e2", "4 3 0 0\n" + kNodes, "2147483647 4 0\n0 0 1 2 3\n")},
        {"e3.ele:1: attribute count 1000000000000 out of range",
         tetgen("e3", "4 3 0 0\n" + kNodes, "1 4 1000000000000\n0 0 1 2 3\n")},
        {"ok", tetgen("fine", "4 3 0 0\n" + kNodes, kEle)},  // the same files, honest: read
    });
}

TEST_CASE("hostile sizes: Gmsh 2.2 and 4.1 sections claiming 10^12 nodes, elements, blocks, entities") {
    Dir d;
    auto gmsh = [&d](const std::string& name, const std::string& text) {
        const std::string path = d.write(name, text);
        return Case([path] { return message_of(hm::read_gmsh(path)); });
    };
    const std::string v2 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
    const std::string nodes2 = "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n";
    const std::string v4 = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
    check_refused({
        {"a.msh:5: node count 1000000000000 out of range", gmsh("a.msh", v2 + "$Nodes\n1000000000000\n1 0 0 0\n$EndNodes\n")},
        {"b.msh:6: unexpected end of file, expected 2147483647 nodes, got 1",
         gmsh("b.msh", v2 + "$Nodes\n2147483647\n1 0 0 0\n")},
        {"c.msh:12: element count 1000000000000 out of range",
         gmsh("c.msh", v2 + nodes2 + "$Elements\n1000000000000\n1 4 2 1 1 1 2 3 4\n$EndElements\n")},
        {"d.msh:5: node count 1000000000000 out of range", gmsh("d.msh", v4 + "$Nodes\n1 1000000000000 1 4\n")},
        {"e.msh:5: block count 1000000000000 out of range", gmsh("e.msh", v4 + "$Nodes\n1000000000000 4 1 4\n")},
        {"f.msh:6: node count 1000000000000 out of range", gmsh("f.msh", v4 + "$Nodes\n1 4 1 4\n3 5 0 1000000000000\n")},
        {"g.msh:5: entity count 1000000000000 out of range", gmsh("g.msh", v4 + "$Entities\n0 0 0 1000000000000\n")},
        {"h.msh:17: element count 1000000000000 out of range",
         gmsh("h.msh", v4 + "$Nodes\n1 4 1 4\n3 5 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n" +
                           "$Elements\n1 1000000000000 1 1\n")},
    });
}

TEST_CASE("hostile sizes: binary Gmsh 2.2 and 4.1 headers claiming 10^12 (or 2^31 - 1) nodes, elements, entities") {
    Dir d;
    auto gmsh = [&d](const std::string& name, const hmtest::MshBytes& b) {
        const std::string path = d.write(name, b.bytes);
        return Case([path] { return message_of(hm::read_gmsh(path)); });
    };
    const uint64_t T = 1000000000000ULL, I = 2147483647;
    // A 4.1 file up to $Nodes (no $Entities), in the byte order `be`.
    auto v4 = [](bool be) {
        hmtest::MshBytes b;
        b.big_endian = be;
        b.format("4.1").text("$Nodes\n");
        return b;
    };
    auto v4f = [](bool be) {  // a 4.1 file's format section only
        hmtest::MshBytes b;
        b.big_endian = be;
        b.format("4.1");
        return b;
    };
    auto v2 = [](bool be) {
        hmtest::MshBytes b;
        b.big_endian = be;
        b.format("2.2");
        return b;
    };
    // One 4.1 tet's $Nodes section, then "$Elements\n".
    auto v4_elems = [&v4](bool be) {
        auto b = v4(be);
        b.u64(1).u64(4).u64(1).u64(4).i32(3).i32(1).i32(0).u64(4);
        for (uint64_t t = 1; t <= 4; ++t) b.u64(t);
        for (int k = 0; k < 12; ++k) b.f64(k % 4 == 3 ? 1.0 : 0.0);
        b.text("\n$EndNodes\n$Elements\n");
        return b;
    };
    std::vector<std::pair<std::string, Case>> cases;
    for (const bool be : {false, true}) {
        const std::string e = be ? "be" : "le";
        cases.insert(cases.end(), {
            {"a" + e + ".msh: $Nodes (binary, byte 55): node count 1000000000000 out of range (0..2147483647)",
             gmsh("a" + e + ".msh", v4(be).u64(1).u64(T).u64(1).u64(T))},
            {"b" + e + ".msh: $Nodes (binary, byte 79): unexpected end of file, 2147483647 nodes (size_t tag, 3 doubles) "
             "need 68719476704 bytes, 20 left",
             gmsh("b" + e + ".msh", v4(be).u64(1).u64(I).u64(1).u64(I).i32(3).i32(1).i32(0).u64(I))},
            {"c" + e + ".msh: $Nodes (binary, byte 47): block count 1000000000000 out of range",
             gmsh("c" + e + ".msh", v4(be).u64(T).u64(4).u64(1).u64(4))},
            {"d" + e + ".msh: $Nodes (binary, byte 91): node count 1000000000000 out of range",
             gmsh("d" + e + ".msh",  // 128 bytes: room for the 4 nodes the header says
                  v4(be).u64(1).u64(4).u64(1).u64(4).i32(3).i32(1).i32(0).u64(T).text(std::string(128, '\0')))},
            {"e" + e + ".msh: $Entities (binary, byte 74): entity count 1000000000000 out of range",
             gmsh("e" + e + ".msh", v4f(be).text("$Entities\n").u64(0).u64(0).u64(0).u64(T))},
            {"f" + e + ".msh: $Entities (binary, byte 82): unexpected end of file, 2147483647 entities need",
             gmsh("f" + e + ".msh", v4f(be).text("$Entities\n").u64(0).u64(0).u64(0).u64(I))},
            {"g" + e + ".msh: $Elements (binary, byte 256): element count 1000000000000 out of range",
             gmsh("g" + e + ".msh", v4_elems(be).u64(1).u64(T).u64(1).u64(T))},
            {"h" + e + ".msh: $Elements (binary, byte 280): unexpected end of file, 2147483647 elements need",
             gmsh("h" + e + ".msh", v4_elems(be).u64(1).u64(I).u64(1).u64(I))},
            {"i" + e + ".msh: $Elements (binary, byte 292): element count 1000000000000 out of range",
             gmsh("i" + e + ".msh", v4_elems(be).u64(1).u64(1).u64(1).u64(1).i32(3).i32(1).i32(4).u64(T))},
            {"j" + e + ".msh:6: node count 1000000000000 out of range",
             gmsh("j" + e + ".msh", v2(be).text("$Nodes\n1000000000000\n"))},
            {"k" + e + ".msh: $Nodes (binary, byte 58): unexpected end of file, 2147483647 nodes (int tag, 3 doubles) need "
             "60129542116 bytes, 28 left",
             gmsh("k" + e + ".msh", v2(be).text("$Nodes\n2147483647\n").i32(1).f64(0).f64(0).f64(0))},
        });
        // 2.2 elements after one honest node block: a 2^31 - 1 element count, a block
        // header claiming more than the count, and one claiming 2^31 - 1 tags each.
        auto v2_elems = [&v2, be](const std::string& count) {
            auto b = v2(be).text("$Nodes\n4\n");
            for (int32_t t = 1; t <= 4; ++t) b.i32(t).f64(t == 2).f64(t == 3).f64(t == 4);
            b.text("\n$EndNodes\n$Elements\n" + count + "\n");
            return b;
        };
        cases.insert(cases.end(), {
            {"l" + e + ".msh: $Elements (binary, byte 193): unexpected end of file, 2147483647 elements need",
             gmsh("l" + e + ".msh", v2_elems("2147483647").i32(4).i32(1).i32(0).i32(1).i32(1).i32(2).i32(3).i32(4))},
            {"m" + e + ".msh: $Elements (binary, byte 188): element count of the block header 2147483647 out of range (1..1)",
             gmsh("m" + e + ".msh", v2_elems("1").i32(4).i32(I).i32(0).i32(1).i32(1).i32(2).i32(3).i32(4))},
            {"n" + e + ".msh: $Elements (binary, byte 196): unexpected end of file, 1 elements of the block need",
             gmsh("n" + e + ".msh", v2_elems("1").i32(4).i32(1).i32(I).i32(1).i32(1).i32(2).i32(3).i32(4))},
            {"o" + e + ".msh:10: element count 1000000000000 out of range", gmsh("o" + e + ".msh", v2_elems("1000000000000"))},
        });
    }
    check_refused(cases);
}

TEST_CASE("hostile sizes: render surfaces claiming 10^12 vertices (OFF, PLY ASCII and binary, binary STL)") {
    Dir d;
    auto surface = [&d](const std::string& name, const std::string& bytes) {
        const std::string path = d.write(name, bytes);
        return Case([path] { return message_of(hm::read_surface(path)); });
    };
    const std::string ply_tail = "property float x\nproperty float y\nproperty float z\nelement face 1\n"
                                 "property list uchar int vertex_indices\nend_header\n";
    std::string binary_body;
    {
        const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
        binary_body.append(reinterpret_cast<const char*>(v), sizeof v);
        binary_body.push_back(3);
        const int32_t f[3] = {0, 1, 2};
        binary_body.append(reinterpret_cast<const char*>(f), sizeof f);
    }
    std::string stl(80, '\0');  // binary STL: 80-byte header, facet count, 50 bytes per facet
    {
        const uint32_t n = 0xffffffffu;
        stl.append(reinterpret_cast<const char*>(&n), 4);
        const float facet[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
        stl.append(reinterpret_cast<const char*>(facet), sizeof facet);
        stl.append(2, '\0');
    }
    check_refused({
        {"a.off:2: vertex count 1000000000000 out of range", surface("a.off", "OFF\n1000000000000 1 0\n0 0 0\n")},
        {"b.off:3: unexpected end of file, expected 2000000000 vertices, got 1",
         surface("b.off", "OFF\n2000000000 1 0\n0 0 0\n")},
        {"a.ply:3: PLY element 'vertex' claims 1000000000000 elements",
         surface("a.ply", "ply\nformat ascii 1.0\nelement vertex 1000000000000\n" + ply_tail + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")},
        {"b.ply:3: PLY element 'vertex' claims 2000000000 elements",
         surface("b.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\n" + ply_tail + binary_body)},
        {"c.ply:7: PLY element 'face' claims 1000000000000 elements",  // the second element
         surface("c.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 1000000000000\nproperty list uchar int vertex_indices\n"
                          "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")},
        {"hostile.dat:3: PLY element 'vertex' claims",  // PLY by content, whatever the extension
         surface("hostile.dat", "ply\nformat ascii 1.0\nelement vertex 1000000000000\n" + ply_tail + "0 0 0\n")},
        {"ok", surface("fine.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + ply_tail + binary_body)},
        {"s.stl: cannot import", surface("s.stl", stl)},
    });
}

namespace {

hm::Model small_model() {
    const auto mesh = hmtest::box_mesh(2, 1, 1, 1.0, 0.5, 0.5);
    auto scene = hmtest::one_region_scene(1e6, 0.4, 1000, 6);
    scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    auto m = hm::bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    return std::move(m.value());
}

uint64_t fnv1a(const uint8_t* d, std::size_t n) {
    uint64_t h = 1469598103934665603ull;
    for (std::size_t i = 0; i < n; ++i) h = (h ^ d[i]) * 1099511628211ull;
    return h;
}

constexpr std::size_t kHeader = 28;  // magic, version, payload size, checksum (docs/MODEL_FILE.md)

uint64_t get_u64(const std::vector<uint8_t>& b, std::size_t at) {
    uint64_t v = 0;
    std::memcpy(&v, b.data() + kHeader + at, 8);
    return v;
}

/// The payload size and checksum of the header made right again (so that the reader gets
/// past them and meets the claim itself).
std::vector<uint8_t> resealed(std::vector<uint8_t> b) {
    const uint64_t size = b.size() - kHeader, sum = fnv1a(b.data() + kHeader, b.size() - kHeader);
    std::memcpy(b.data() + 12, &size, 8);
    std::memcpy(b.data() + 20, &sum, 8);
    return b;
}

/// The file with the u64 at payload offset `at` set to `v`.
std::vector<uint8_t> patched(std::vector<uint8_t> b, std::size_t at, uint64_t v) {
    std::memcpy(b.data() + kHeader + at, &v, 8);
    return resealed(std::move(b));
}

}  // namespace

TEST_CASE("hostile sizes: a .hmodel claiming 10^12 positions, regions, string bytes or a 10^12-row matrix") {
    const hm::Model m = small_model();
    const std::vector<uint8_t> bytes = hm::serialize_model(m);
    REQUIRE(m.regions.size() == 1);
    const auto& R = m.regions[0];
    // Payload offsets (src/model/model_file.cpp, write_payload): each vector is a u64 count and its data.
    const std::size_t n = m.rest_positions.size(), t = m.tets.size();
    const std::size_t at_nreg = (8 + 24 * n) + (8 + 16 * t) + (8 + 4 * t);
    const std::size_t at_name = at_nreg + 8;
    const std::size_t at_phi = at_name + (8 + R.name.size()) + 1 + (8 + R.material_name.size()) + sizeof(hm::Material) +
                               (8 + 4 * R.nodes.size()) + (8 + 4 * R.tets.size()) + (8 + R.anchored.size());
    // The layout is what this test thinks it is.
    REQUIRE(get_u64(bytes, 0) == n);
    REQUIRE(get_u64(bytes, at_nreg) == 1);
    REQUIRE(get_u64(bytes, at_name) == R.name.size());
    REQUIRE(get_u64(bytes, at_phi) == static_cast<uint64_t>(R.phi.rows()));
    REQUIRE(get_u64(bytes, at_phi + 8) == static_cast<uint64_t>(R.phi.cols()));

    std::vector<std::pair<std::string, std::vector<uint8_t>>> files = {
        {"m.hmodel: corrupt model file: bad count 1000000000000 at byte 0", patched(bytes, 0, 1000000000000ull)},
        {"m.hmodel: corrupt model file: bad count 18446744073709551615 at byte 0", patched(bytes, 0, ~0ull)},
        {"m.hmodel: corrupt model file: bad count 1000000000000 at byte " + std::to_string(at_nreg),
         patched(bytes, at_nreg, 1000000000000ull)},
        {"m.hmodel: corrupt model file: bad count 1000000000000 at byte " + std::to_string(at_name),
         patched(bytes, at_name, 1000000000000ull)},
        {"m.hmodel: corrupt model file: bad matrix size at byte " + std::to_string(at_phi),
         patched(bytes, at_phi, 1000000000000ull)},
        {"m.hmodel: corrupt model file: bad matrix size at byte " + std::to_string(at_phi),
         patched(bytes, at_phi + 8, 1000000000000ull)},
        // 2^31 x 2^31: each side within the reader's limit, the product not within the file
        {"m.hmodel: corrupt model file: bad matrix size at byte " + std::to_string(at_phi),
         patched(patched(bytes, at_phi, 1ull << 31), at_phi + 8, 1ull << 31)},
    };
    {
        // 2^31 x 0 (phi's data taken out): nothing to allocate; the model's own check refuses the shape.
        auto b = patched(patched(bytes, at_phi, 1ull << 31), at_phi + 8, 0);
        const auto data = static_cast<std::ptrdiff_t>(kHeader + at_phi + 16);
        b.erase(b.begin() + data, b.begin() + data + static_cast<std::ptrdiff_t>(8 * R.phi.size()));
        files.push_back({"m.hmodel: model: region 0 'body': basis size mismatch", resealed(std::move(b))});
    }
    {
        auto b = bytes;  // the header's payload size claims 10^12 bytes
        const uint64_t big = 1000000000000ull;
        std::memcpy(b.data() + 12, &big, 8);
        files.push_back({"m.hmodel: truncated or padded model file", b});
    }
    files.push_back({"ok", bytes});
    std::vector<std::pair<std::string, Case>> expect;
    for (const auto& f : files) {
        const auto* data = &f.second;
        expect.push_back({f.first, [data] { return message_of(hm::deserialize_model(data->data(), data->size(), "m.hmodel")); }});
    }
    check_refused(expect);

    // The same through load_model, from a file.
    const fs::path dir = hmtest::unique_temp_dir("hm_hostile_model_");
    const std::string path = (dir / "huge.hmodel").string();
    {
        const auto b = patched(bytes, at_phi, 1000000000000ull);
        std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    }
    check_refused({{path + ": corrupt model file: bad matrix size", Case([path] { return message_of(hm::load_model(path)); })}});
    fs::remove_all(dir);
}
