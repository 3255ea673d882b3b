// Test helper: builds binary Gmsh .msh bytes value by value, in either byte order
// (independent of the reader; the layout is the Gmsh manual's, see tests/data/gmsh).
#pragma once
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>

namespace hmtest {

struct MshBytes {
    bool big_endian = false;
    std::string bytes;

    MshBytes& text(const std::string& s) {
        bytes += s;
        return *this;
    }
    template <class T>
    MshBytes& value(T v) {
        char b[sizeof(T)];
        std::memcpy(b, &v, sizeof(T));
        const uint16_t probe = 1;
        const bool host_little = *reinterpret_cast<const unsigned char*>(&probe) == 1;
        if (big_endian == host_little) std::reverse(b, b + sizeof(T));
        bytes.append(b, sizeof(T));
        return *this;
    }
    MshBytes& i32(int32_t v) { return value(v); }
    MshBytes& u64(uint64_t v) { return value(v); }
    MshBytes& f64(double v) { return value(v); }
    /// "$MeshFormat\n<version> 1 8\n" + the int 1 + "\n$EndMeshFormat\n".
    MshBytes& format(const std::string& version) {
        return text("$MeshFormat\n" + version + " 1 8\n").i32(1).text("\n$EndMeshFormat\n");
    }
};

}  // namespace hmtest
