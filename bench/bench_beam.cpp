// bench_beam — cantilever convergence table (docs/BEAM.md).
//
// A 1.0 x 0.1 x 0.1 m steel cantilever (E 2e11 Pa, nu 0.3, rho 7850), clamped
// at x = 0, meshed as nx x ny x nz cubes of 5 linear tets each (alternating
// split, conforming), consistent mass. Prints the first two bending
// frequencies against Euler-Bernoulli (81.54 / 510.99 Hz) and Timoshenko
// (80.91 / 485.19 Hz) theory.
//
//   bench_beam [--max-n N] [--budget SECONDS] [--markdown]
//   default: 20x2x2, 40x4x4, 80x8x8, then 160x16x16 if the 80x8x8 bake
//   suggests it finishes in under the budget (120 s); --max-n 160 forces it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "hybridmodal/bake.hpp"
#include "hybridmodal/mesh.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kEB1 = 81.54, kEB2 = 510.99, kT1 = 80.91, kT2 = 485.19;

struct BeamResult {
    double f1 = 0, f2 = 0, seconds = 0, eig_seconds = 0;
    int tets = 0, nodes = 0;
    std::string error;
};

// Bending modes: effective-mass fraction in y or z above 2% (torsion: ~0;
// axial: x). f1 = first bending mode, f2 = first bending mode above 2 f1.
BeamResult bake_beam(int nx, int ny, int nz, int modes) {
    BeamResult r;
    const double L = 1.0, W = 0.1, H = 0.1;
    auto box = hm::make_box_tet_mesh(nx, ny, nz, Eigen::Vector3d(L, W, H), hm::BoxSplit::Five);
    if (!box) {
        r.error = box.message();
        return r;
    }
    const hm::TetMesh& mesh = *box;
    r.tets = static_cast<int>(mesh.tets.size());
    r.nodes = static_cast<int>(mesh.nodes.size());
    hm::SceneDesc s;
    s.materials["steel"] = hm::Material{2e11, 0.3, 7850};
    hm::RegionDesc d;
    d.name = "beam";
    d.material = "steel";
    d.modes = modes;
    s.regions.push_back(d);
    hm::Box clamp;
    const double eps = 1e-6 * L / nx;
    clamp.lo = Eigen::Vector3d(-eps, -1, -1);
    clamp.hi = Eigen::Vector3d(eps, 1, 1);
    s.anchors.push_back(clamp);
    const auto t0 = std::chrono::steady_clock::now();
    auto model = hm::bake(mesh, nullptr, s);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!model) {
        r.error = model.message();
        return r;
    }
    for (const auto& [stage, sec] : model->info.stage_seconds)
        if (stage == "eigensolve") r.eig_seconds = sec;
    const auto& R = model->regions[0];
    const double mtot = R.node_mass.sum();
    std::vector<double> bending;
    for (int j = R.rigid_modes; j < R.modes(); ++j) {
        double py = 0, pz = 0;
        for (int i = 0; i < R.local_nodes(); ++i) {
            py += R.node_mass[i] * R.phi(3 * i + 1, j);
            pz += R.node_mass[i] * R.phi(3 * i + 2, j);
        }
        if (std::max(py * py, pz * pz) / mtot > 0.02) bending.push_back(std::sqrt(R.eigenvalues[j]) / (2 * kPi));
    }
    if (!bending.empty()) r.f1 = bending.front();
    for (double f : bending)
        if (f > 2 * r.f1) {
            r.f2 = f;
            break;
        }
    return r;
}

std::string pct(double f, double ref) {
    char b[32];
    std::snprintf(b, sizeof b, "%+.2f%%", 100.0 * (f / ref - 1.0));
    return b;
}

}  // namespace

int main(int argc, char** argv) {
    int max_n = 0;  // 0: automatic
    double budget = 120;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--max-n" && i + 1 < argc) max_n = std::atoi(argv[++i]);
        else if (a == "--budget" && i + 1 < argc) budget = std::atof(argv[++i]);
        else {
            std::cout << "usage: bench_beam [--max-n 20|40|80|160] [--budget SECONDS]\n";
            return a == "--help" || a == "-h" ? 0 : 2;
        }
    }
    std::cout << "Cantilever 1.0 x 0.1 x 0.1 m steel (E 2e11, nu 0.3, rho 7850), clamped at x = 0, 5 tets per cube, "
                 "consistent mass, 10 modes\n\n"
                 "| cells | tets | nodes | bake s (eigensolve) | f1 Hz | vs E-B 81.54 | vs Timoshenko 80.91 | f2 Hz | vs E-B 510.99 | "
                 "vs Timoshenko 485.19 |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    double last_seconds = 0;
    for (int n : {20, 40, 80, 160}) {
        if (max_n > 0 && n > max_n) break;
        if (max_n == 0 && n == 160) {
            // Cost grows ~ (8x the tets) x (fill): skip if the estimate exceeds the budget.
            // 80x8x8 -> 160x16x16 measured ~40x here (8x the DOFs, sparse Cholesky fill).
            const double estimate = last_seconds * 40;
            if (estimate > budget) {
                std::cout << "\n(160x16x16 skipped: estimated " << static_cast<int>(estimate) << " s > budget "
                          << budget << " s; run with --max-n 160)\n";
                break;
            }
        }
        const BeamResult r = bake_beam(n, n / 10, n / 10, 10);
        if (!r.error.empty()) {
            std::cout << "| " << n << "x" << n / 10 << "x" << n / 10 << " | bake failed: " << r.error << " |\n";
            return 1;
        }
        last_seconds = r.seconds;
        std::printf("| %dx%dx%d | %d | %d | %.2f (%.2f) | %.2f | %s | %s | %.2f | %s | %s |\n", n, n / 10, n / 10, r.tets, r.nodes,
                    r.seconds, r.eig_seconds, r.f1, pct(r.f1, kEB1).c_str(), pct(r.f1, kT1).c_str(), r.f2, pct(r.f2, kEB2).c_str(),
                    pct(r.f2, kT2).c_str());
        std::fflush(stdout);
    }
    return 0;
}
