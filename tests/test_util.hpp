// Shared helpers for the tests: small structured meshes, scenes, random numbers.
#pragma once
#include <random>

#include "hybridmodal/hybridmodal.hpp"

namespace hmtest {

/// Box [0,L] x [0,W] x [0,H] split into nx*ny*nz cubes of 6 (Kuhn) tets, positively oriented.
inline hm::TetMesh box_mesh(int nx, int ny, int nz, double L, double W, double H) {
    hm::TetMesh m;
    auto id = [&](int i, int j, int k) { return (k * (ny + 1) + j) * (nx + 1) + i; };
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i) m.nodes.emplace_back(L * i / nx, W * j / ny, H * k / nz);
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i)
                for (const auto& p : perms) {
                    int c[3] = {0, 0, 0};
                    std::array<int32_t, 4> t{};
                    t[0] = id(i, j, k);
                    for (int s = 0; s < 3; ++s) {
                        c[p[s]] = 1;
                        t[s + 1] = id(i + c[0], j + c[1], k + c[2]);
                    }
                    const auto& x = m.nodes;
                    if ((x[t[1]] - x[t[0]]).dot((x[t[2]] - x[t[0]]).cross(x[t[3]] - x[t[0]])) < 0) std::swap(t[1], t[2]);
                    m.tets.push_back(t);
                }
    m.tet_attribute.assign(m.tets.size(), 0);
    m.source = "box";
    return m;
}

inline hm::SceneDesc one_region_scene(double E, double nu, double rho, int modes, bool all = false) {
    hm::SceneDesc s;
    s.materials["m"] = hm::Material{E, nu, rho};
    hm::RegionDesc r;
    r.name = "body";
    r.material = "m";
    r.modes = modes;
    r.all_modes = all;
    s.regions.push_back(r);
    return s;
}

inline std::mt19937_64 rng() {
    static std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    return std::mt19937_64(seed);
}

inline std::string path_in(const char* dir, const std::string& f) { return std::string(dir) + "/" + f; }

}  // namespace hmtest
