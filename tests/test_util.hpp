// Shared helpers for the tests: small structured meshes, scenes, random numbers.
#pragma once
#include <random>
#include <stdexcept>

#include "hybridmodal/hybridmodal.hpp"

namespace hmtest {

/// Box [0,L] x [0,W] x [0,H] split into nx*ny*nz cubes of 6 (Kuhn) tets, positively oriented
/// (hm::make_box_tet_mesh; a bad argument fails the test).
inline hm::TetMesh box_mesh(int nx, int ny, int nz, double L, double W, double H) {
    auto m = hm::make_box_tet_mesh(nx, ny, nz, Eigen::Vector3d(L, W, H));
    if (!m) throw std::invalid_argument(m.message());
    return std::move(m.value());
}

/// The model as a shared pointer (fails the test when the bake failed).
inline hm::ModelPtr share(hm::Result<hm::Model> m) {
    if (!m) throw std::runtime_error(m.message());
    return std::make_shared<const hm::Model>(std::move(m.value()));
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

// A hybrid bar along x: deformable rubber with a rigid block at x >= x_rigid, anchored at x = 0.
inline hm::SceneDesc hybrid_bar_scene(int modes, int cap, double x_rigid = 0.75, bool anchored = true) {
    auto s = one_region_scene(1e5, 0.4, 1000, modes);
    s.materials["bone"] = hm::Material{1e9, 0.3, 1500};
    hm::RegionDesc rig;
    rig.name = "block";
    rig.kind = hm::RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = hm::RegionSelect::Type::Box;
    rig.select.box = {{x_rigid, -1, -1}, {9, 1, 1}};
    s.regions.push_back(rig);
    s.max_constrained_nodes = cap;
    if (anchored) s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    return s;
}

inline std::mt19937_64 rng() {
    static std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    return std::mt19937_64(seed);
}

inline std::string path_in(const char* dir, const std::string& f) { return std::string(dir) + "/" + f; }

}  // namespace hmtest
