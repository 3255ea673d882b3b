// Beam convergence: a clamped steel cantilever meshed with 5-tet cubes must
// approach Timoshenko theory from above, monotonically, as the mesh is refined
// (docs/BEAM.md: conventions, reference values and the full table, made by bench/bench_beam).
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <vector>

#include "hybridmodal/bake.hpp"
#include "hybridmodal/fem.hpp"
#include "hybridmodal/mesh.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTimoshenkoF1 = 80.91;      // Hz, shear + rotary inertia
constexpr double kEulerBernoulliF1 = 81.54;  // Hz

// Box [0,L]x[0,W]x[0,H] of nx*ny*nz cubes, 5 tets each (hm::BoxSplit::Five: the central tet
// of a cube takes its 4 corners of even global parity, so neighbouring cubes split their
// shared face along the same diagonal).
hm::TetMesh box_mesh5(int nx, int ny, int nz, double L, double W, double H) {
    auto m = hm::make_box_tet_mesh(nx, ny, nz, Eigen::Vector3d(L, W, H), hm::BoxSplit::Five);
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    return std::move(m.value());
}

struct Bending {
    double f1 = 0;     // first bending frequency [Hz]
    double f1b = 0;    // its partner in the other transverse direction [Hz]
    bool ok = false;
};

// Clamped at x = 0, one deformable region, 10 modes; bending modes are those
// with an effective-mass fraction above 2% in y or z.
Bending cantilever(int nx, int ny, int nz) {
    const hm::TetMesh mesh = box_mesh5(nx, ny, nz, 1.0, 0.1, 0.1);
    hm::SceneDesc s;
    s.materials["steel"] = hm::Material{2e11, 0.3, 7850};
    hm::RegionDesc d;
    d.name = "beam";
    d.material = "steel";
    d.modes = 10;
    s.regions.push_back(d);
    hm::Box clamp;
    clamp.lo = Eigen::Vector3d(-1e-9, -1, -1);
    clamp.hi = Eigen::Vector3d(1e-9, 1, 1);
    s.anchors.push_back(clamp);
    auto model = hm::bake(mesh, nullptr, s);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    const auto& R = model->regions[0];
    CHECK(R.rigid_modes == 0);  // clamped: no rigid-body modes
    const double mtot = R.node_mass.sum();
    std::vector<double> f;
    for (int j = R.rigid_modes; j < R.modes(); ++j) {
        double py = 0, pz = 0;
        for (int i = 0; i < R.local_nodes(); ++i) {
            py += R.node_mass[i] * R.phi(3 * i + 1, j);
            pz += R.node_mass[i] * R.phi(3 * i + 2, j);
        }
        if (std::max(py * py, pz * pz) / mtot > 0.02) f.push_back(std::sqrt(R.eigenvalues[j]) / (2 * kPi));
    }
    Bending b;
    if (f.size() >= 2) {
        b.f1 = f[0];
        b.f1b = f[1];
        b.ok = true;
    }
    return b;
}

}  // namespace

TEST_CASE("beam: 5-tet box mesh is conforming and positively oriented") {
    for (const auto& n : std::vector<std::array<int, 3>>{{2, 1, 1}, {3, 2, 2}, {20, 2, 2}}) {
        const auto mesh = box_mesh5(n[0], n[1], n[2], 1.0, 0.1, 0.1);
        CHECK(mesh.tets.size() == static_cast<size_t>(5 * n[0] * n[1] * n[2]));
        double vol = 0;
        int non_positive = 0;
        for (const auto& t : mesh.tets) {
            const double v = hm::fem::tet_volume({mesh.nodes[t[0]], mesh.nodes[t[1]], mesh.nodes[t[2]], mesh.nodes[t[3]]});
            non_positive += !(v > 0);
            vol += v;
        }
        CHECK(non_positive == 0);
        CHECK(vol == doctest::Approx(0.01).epsilon(1e-12));
        CHECK(hm::validate_tet_mesh(mesh).is_ok());
        // Conforming: every triangle is used by at most 2 tets, and the ones used
        // once are exactly the boundary squares split in two.
        std::map<std::array<int32_t, 3>, int> faces;
        for (const auto& t : mesh.tets)
            for (int skip = 0; skip < 4; ++skip) {
                std::array<int32_t, 3> f{};
                for (int a = 0, c = 0; a < 4; ++a)
                    if (a != skip) f[c++] = t[a];
                std::sort(f.begin(), f.end());
                ++faces[f];
            }
        int boundary = 0, over = 0;
        for (const auto& [f, count] : faces) {
            over += count > 2;
            boundary += count == 1;
        }
        CHECK(over == 0);
        CHECK(boundary == 4 * (n[0] * n[1] + n[1] * n[2] + n[2] * n[0]));
        CHECK(hm::boundary_faces(mesh).size() == static_cast<size_t>(boundary));
    }
}

TEST_CASE("beam: first bending frequency converges to Timoshenko from above, monotonically") {
    // 1.0 x 0.1 x 0.1 m steel cantilever; Timoshenko f1 = 80.91 Hz, Euler-Bernoulli 81.54 Hz.
    const std::vector<std::array<int, 3>> meshes{{20, 2, 2}, {30, 3, 3}, {40, 4, 4}};
    std::vector<double> err;
    for (const auto& n : meshes) {
        const Bending b = cantilever(n[0], n[1], n[2]);
        REQUIRE(b.ok);
        const double e = b.f1 / kTimoshenkoF1 - 1.0;
        MESSAGE(n[0] << "x" << n[1] << "x" << n[2] << ": f1 = " << b.f1 << " Hz (" << 100 * e << "% vs Timoshenko, "
                      << 100 * (b.f1 / kEulerBernoulliF1 - 1) << "% vs Euler-Bernoulli), partner " << b.f1b << " Hz");
        CHECK(e > 0);  // linear tets are stiff: the consistent-mass FE frequency is an upper bound
        // The symmetric 5-tet split keeps the y/z bending pair together.
        CHECK(std::abs(b.f1b / b.f1 - 1.0) < 0.02);
        err.push_back(e);
    }
    for (size_t i = 1; i < err.size(); ++i) CHECK(err[i] < err[i - 1]);
    CHECK(err.back() < 0.10);   // docs/BEAM.md: +6.46% at 40x4x4
    CHECK(err.back() > 0.03);   // ... and not suspiciously better than linear tets can be
}
