// Shared helpers for the tests: small structured meshes, scenes, random numbers.
#pragma once
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <stdexcept>
#include <filesystem>
#include <string>
#include <unistd.h>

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

/// A rigid region of `material`; with `box`, only the tets the box selects (else every tet).
inline hm::RegionDesc rigid_region(const std::string& name, const std::string& material, const hm::Box* box = nullptr) {
    hm::RegionDesc r;
    r.name = name;
    r.kind = hm::RegionKind::Rigid;
    r.material = material;
    if (box) {
        r.select.type = hm::RegionSelect::Type::Box;
        r.select.box = *box;
    }
    return r;
}

/// A free soft box (0.4 x 0.2 x 0.2 m, 8 x 4 x 4 cells, E 2e5 Pa, 16 modes) with a rigid core
/// 0.2 x 0.1 x 0.1 m inside (the contact tests' hybrid body).
/// nonlinear: baked for the nonlinear tier with the rotation-aware kinematics (modal derivatives
/// in the basis).
inline hm::ModelPtr soft_box_with_core(bool nonlinear = false) {
    const auto mesh = box_mesh(8, 4, 4, 0.4, 0.2, 0.2);
    auto s = one_region_scene(2e5, 0.35, 1000, 16);
    s.materials["bone"] = hm::Material{0, 0, 2000};
    const hm::Box core{{0.1, 0.05, 0.05}, {0.3, 0.15, 0.15}};
    s.regions.push_back(rigid_region("core", "bone", &core));
    s.simulation.nonlinear = nonlinear;
    s.simulation.warping = true;
    return share(hm::bake(mesh, nullptr, s));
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

/// The seed of every test's random numbers: $HM_TEST_SEED (a decimal number; "random" draws
/// a fresh one from std::random_device), else a fixed default, so that runs are
/// reproducible. Printed once to stderr, with how to replay it.
inline uint64_t test_seed() {
    static const uint64_t seed = [] {
        uint64_t s = 20261216;
        const char* e = std::getenv("HM_TEST_SEED");
        if (e && *e) {
            if (std::string(e) == "random") {
                std::random_device rd;
                s = (uint64_t(rd()) << 32) ^ rd();
            } else {
                char* end = nullptr;
                s = std::strtoull(e, &end, 10);
                if (end == e || *end) throw std::invalid_argument("HM_TEST_SEED: not a number: " + std::string(e));
            }
        }
        std::fprintf(stderr, "[hm tests] random seed %llu (HM_TEST_SEED=%llu replays it)\n",
                     static_cast<unsigned long long>(s), static_cast<unsigned long long>(s));
        return s;
    }();
    return seed;
}

/// A generator seeded with test_seed() and `what` (a name per use, so that each use has
/// its own stream, independent of which tests ran before it).
inline std::mt19937_64 rng(const char* what = "") {
    uint64_t h = 1469598103934665603ull;  // FNV-1a of `what`
    for (const char* c = what; *c; ++c) h = (h ^ static_cast<unsigned char>(*c)) * 1099511628211ull;
    std::seed_seq seq{static_cast<uint32_t>(test_seed()), static_cast<uint32_t>(test_seed() >> 32),
                      static_cast<uint32_t>(h), static_cast<uint32_t>(h >> 32)};
    return std::mt19937_64(seq);
}

/// A new, empty directory under the system temp dir, unique to this process and call
/// (named by the pid and a counter: no randomness to replay).
inline std::filesystem::path unique_temp_dir(const std::string& prefix) {
    static std::atomic<int> counter{0};
    const auto d = std::filesystem::temp_directory_path() /
                   (prefix + std::to_string(static_cast<long>(::getpid())) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d;
}

inline std::string path_in(const char* dir, const std::string& f) { return std::string(dir) + "/" + f; }

}  // namespace hmtest
