// libFuzzer target for the mesh readers (TetGen, Gmsh, OBJ, OFF).
//
// The input is written to temporary files: up to the first 0 byte (or the first
// half if there is none) becomes a .node file and the rest the .ele file; the
// whole input also becomes a .msh, an .obj and an .off file. The readers must
// return (ok or a one-line error) without crashing, and what they accept must
// satisfy the TetMesh / SurfaceMesh invariants.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "hybridmodal/mesh.hpp"

namespace {

namespace fs = std::filesystem;

struct Scratch {
    fs::path dir;
    Scratch() {
        // Prefer RAM-backed /dev/shm (many times faster) unless TMPDIR is set.
        std::error_code ec;
        const bool shm = std::getenv("TMPDIR") == nullptr && fs::is_directory("/dev/shm", ec);
        dir = (shm ? fs::path("/dev/shm") : fs::temp_directory_path()) /
              ("hm_fuzz_mesh_" + std::to_string(::getpid()));
        fs::create_directories(dir);
    }
    ~Scratch() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
    std::string write(const char* name, const uint8_t* data, size_t size) const {
        const fs::path p = dir / name;
        std::ofstream out(p, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
        return p.string();
    }
};

void check_message(const std::string& m) {
    if (m.empty() || m.find('\n') != std::string::npos) __builtin_trap();
}

void check(const hm::Result<hm::TetMesh>& r) {
    if (!r) return check_message(r.message());
    const hm::TetMesh& m = *r;
    if (m.tets.empty() || m.tet_attribute.size() != m.tets.size()) __builtin_trap();
    for (const auto& t : m.tets) {
        for (const int32_t v : t) {
            if (v < 0 || static_cast<size_t>(v) >= m.nodes.size()) __builtin_trap();
        }
    }
    if (!hm::validate_tet_mesh(m).is_ok()) __builtin_trap();  // readers return validated meshes
    for (const auto& f : hm::boundary_faces(m)) {
        for (const int32_t v : f) {
            if (v < 0 || static_cast<size_t>(v) >= m.nodes.size()) __builtin_trap();
        }
    }
}

void check(const hm::Result<hm::SurfaceMesh>& r) {
    if (!r) return check_message(r.message());
    if (r->triangles.empty()) __builtin_trap();
    for (const auto& t : r->triangles) {
        for (const int32_t v : t) {
            if (v < 0 || static_cast<size_t>(v) >= r->vertices.size()) __builtin_trap();
        }
    }
    for (const auto& x : r->vertices) {
        if (!x.allFinite()) __builtin_trap();
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const Scratch scratch;
    const void* zero = size > 0 ? std::memchr(data, 0, size) : nullptr;
    const size_t split = zero ? static_cast<size_t>(static_cast<const uint8_t*>(zero) - data) : size / 2;
    const size_t ele_start = zero ? split + 1 : split;

    const std::string node = scratch.write("in.node", data, split);
    scratch.write("in.ele", data + ele_start, size - ele_start);
    hm::MeshReport report;
    const auto tetgen = hm::read_tet_mesh(node, &report);
    check(tetgen);
    if (tetgen && report.components < 1) __builtin_trap();

    check(hm::read_tet_mesh(scratch.write("in.msh", data, size), &report));
    check(hm::read_surface(scratch.write("in.obj", data, size)));
    check(hm::read_surface(scratch.write("in.off", data, size)));
    return 0;
}
