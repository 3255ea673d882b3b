// hybridmodal — Vulkan backend against the CPU reference, on whatever Vulkan
// device the machine has (Mesa lavapipe without a GPU), validation layers on.
//
// Synthetic hybrid models (a grid of Kuhn tets, a deformable and a rigid region
// with interface nodes, a UV sphere embedded with barycentric weights) and random q
// (hmtest::test_seed(): a fixed default, printed; HM_TEST_SEED=<n> replays a run,
// HM_TEST_SEED=random draws a fresh one). Rotations near 0, around the series switch t = 0.5, near pi
// and past 2 pi; tet nodes and render vertices (both embedding paths), normals,
// 1 and 17 bodies with different transforms; an adopted engine device, and
// backends sharing one device. Every test ends with zero validation errors and
// warnings. No Vulkan device => FAIL, unless HM_ALLOW_NO_VULKAN=1.
#include <doctest/doctest.h>

#include <vulkan/vulkan.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/vulkan_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "test_util.hpp"

namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;

template <class T>
T vk_struct(VkStructureType type) {
    T v{};
    v.sType = type;
    return v;
}

void set_env(const char* name, const char* value) {
#if defined(_WIN32)
    _putenv_s(name, value ? value : "");
#else
    if (value)
        setenv(name, value, 1);
    else
        unsetenv(name);
#endif
}

uint64_t test_seed() { return hmtest::test_seed(); }

std::mt19937_64& rng() {
    static std::mt19937_64 g = hmtest::rng("vulkan backend");
    return g;
}

double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng()); }
double normal(double s = 1.0) { return std::normal_distribution<double>(0.0, s)(rng()); }
Vector3d random_unit() {
    Vector3d v(normal(), normal(), normal());
    return v.norm() > 1e-12 ? Vector3d(v.normalized()) : Vector3d(1, 0, 0);
}

bool allow_no_vulkan() {
    const char* s = std::getenv("HM_ALLOW_NO_VULKAN");
    return s && std::strcmp(s, "1") == 0;
}

// Worst agreement seen over the whole run (reported at the end of the suite),
// per shader arithmetic: [0] double, [1] float.
struct Worst {
    double pos = 0, nrm = 0;
} g_worst[2];
int g_bucket = 0;  // which of g_worst compare() updates

// ---- synthetic model ---------------------------------------------------------------
struct SmoothField {  // v(X) = A sin(f . (X - o) + phase)
    Vector3d A, f, o;
    double phase;
    Vector3d operator()(const Vector3d& X) const { return A * std::sin(f.dot(X - o) + phase); }
};

SmoothField random_field(double amplitude, double L, const Vector3d& origin) {
    return {amplitude * random_unit(), (kPi / L) * uniform(0.5, 2.0) * random_unit(), origin, uniform(0, 2 * kPi)};
}

/// Grid nx x ny x nz of cubes (edge h, corner `origin`), 6 Kuhn tets per cube.
/// Tets with centroid x below the split are deformable (region 0: 6 rigid-like
/// modes + `extra` smooth random modes), the others rigid (region 1: 6 modes).
/// A UV sphere (render mesh) is embedded with barycentric weights.
hm::Model make_model(int nx, int ny, int nz, double h, const Vector3d& origin, int extra, int sphere_rings = 10,
                     int sphere_segments = 16) {
    hm::Model m;
    auto id = [&](int i, int j, int k) { return (k * (ny + 1) + j) * (nx + 1) + i; };
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i) m.rest_positions.push_back(origin + h * Vector3d(i, j, k));
    static constexpr int kuhn[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
    const double split = origin.x() + h * nx * 0.6;
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i) {
                int v[8];
                for (int c = 0; c < 8; ++c) v[c] = id(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
                for (const auto& t : kuhn) {
                    std::array<int32_t, 4> tet{v[t[0]], v[t[1]], v[t[2]], v[t[3]]};
                    const auto& P = m.rest_positions;
                    const double vol = (P[tet[1]] - P[tet[0]]).cross(P[tet[2]] - P[tet[0]]).dot(P[tet[3]] - P[tet[0]]);
                    if (vol < 0) std::swap(tet[2], tet[3]);
                    Vector3d cen = Vector3d::Zero();
                    for (int a = 0; a < 4; ++a) cen += P[tet[a]] / 4.0;
                    m.tets.push_back(tet);
                    m.tet_region.push_back(cen.x() < split ? 0 : 1);
                }
            }
    const double L = h * std::max({nx, ny, nz});
    for (int r = 0; r < 2; ++r) {
        hm::RegionModel R;
        R.name = r == 0 ? "soft" : "hard";
        R.kind = r == 0 ? hm::RegionKind::Deformable : hm::RegionKind::Rigid;
        R.material_name = R.name;
        std::set<int> nodes;
        for (size_t e = 0; e < m.tets.size(); ++e)
            if (m.tet_region[e] == r) {
                R.tets.push_back(static_cast<int32_t>(e));
                for (int a : m.tets[e]) nodes.insert(a);
            }
        R.nodes.assign(nodes.begin(), nodes.end());
        const int n = R.local_nodes();
        const int k = 6 + (r == 0 ? extra : 0);
        Vector3d c = Vector3d::Zero();
        for (int g : R.nodes) c += m.rest_positions[g] / n;
        R.center_of_mass = c;
        R.phi.setZero(3 * n, k);
        R.psi.setZero(3 * n, k);
        std::vector<SmoothField> uf, wf;
        for (int j = 6; j < k; ++j) {
            uf.push_back(random_field(0.3 * L, L, origin));
            wf.push_back(random_field(1.0, L, origin));
        }
        for (int i = 0; i < n; ++i) {
            const Vector3d X = m.rest_positions[R.nodes[i]];
            for (int a = 0; a < 3; ++a) {
                R.phi(3 * i + a, a) = 1.0;  // translations
                const Vector3d rot = Vector3d::Unit(a).cross(X - c);  // infinitesimal rotation about c
                R.phi.block<3, 1>(3 * i, 3 + a) = rot;
                R.psi(3 * i + a, 3 + a) = 1.0;
            }
            for (int j = 6; j < k; ++j) {
                R.phi.block<3, 1>(3 * i, j) = uf[j - 6](X);
                R.psi.block<3, 1>(3 * i, j) = wf[j - 6](X);
            }
        }
        R.eigenvalues.setZero(k);
        for (int j = 6; j < k; ++j) R.eigenvalues[j] = 100.0 * (j - 5);
        R.node_mass = Eigen::VectorXd::Ones(n);
        R.anchored.assign(static_cast<size_t>(n), 0);
        R.rigid_modes = 6;
        R.mass = n;
        m.regions.push_back(std::move(R));
    }
    hm::InterfaceModel I;
    I.region_a = 0;
    I.region_b = 1;
    {
        std::set<int> b(m.regions[1].nodes.begin(), m.regions[1].nodes.end());
        for (size_t i = 0; i < m.regions[0].nodes.size(); ++i) {
            const int g = m.regions[0].nodes[i];
            if (!b.count(g)) continue;
            I.nodes.push_back(g);
            I.local_a.push_back(static_cast<int32_t>(i));
            const auto& nb = m.regions[1].nodes;
            I.local_b.push_back(static_cast<int32_t>(std::lower_bound(nb.begin(), nb.end(), g) - nb.begin()));
        }
        if (!I.nodes.empty()) I.constrained = {0, static_cast<int32_t>(I.nodes.size() - 1)};
    }
    m.interfaces.push_back(I);
    const hm::Status first = m.finalize();
    REQUIRE_MESSAGE(first.is_ok(), first.message());

    // Render mesh: a UV sphere inside the grid, across both regions.
    const Vector3d lo = origin, hi = origin + h * Vector3d(nx, ny, nz);
    const Vector3d centre = 0.5 * (lo + hi) + Vector3d(0.03 * h, -0.02 * h, 0.01 * h);
    const Vector3d radii = 0.42 * (hi - lo);
    auto& rm = m.render;
    rm.from_tet_boundary = false;
    rm.rest.push_back(centre + Vector3d(0, 0, radii.z()));
    for (int i = 1; i < sphere_rings; ++i) {
        const double th = kPi * i / sphere_rings;
        for (int j = 0; j < sphere_segments; ++j) {
            const double ph = 2 * kPi * j / sphere_segments;
            rm.rest.push_back(centre + Vector3d(radii.x() * std::sin(th) * std::cos(ph),
                                                radii.y() * std::sin(th) * std::sin(ph), radii.z() * std::cos(th)));
        }
    }
    rm.rest.push_back(centre - Vector3d(0, 0, radii.z()));
    const int S = sphere_segments, last = static_cast<int>(rm.rest.size()) - 1;
    auto ring = [&](int i, int j) { return 1 + (i - 1) * S + ((j % S) + S) % S; };
    for (int j = 0; j < S; ++j) rm.triangles.push_back({0, ring(1, j), ring(1, j + 1)});
    for (int i = 1; i + 1 < sphere_rings; ++i)
        for (int j = 0; j < S; ++j) {
            rm.triangles.push_back({ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)});
            rm.triangles.push_back({ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)});
        }
    for (int j = 0; j < S; ++j) rm.triangles.push_back({last, ring(sphere_rings - 1, j + 1), ring(sphere_rings - 1, j)});
    for (const Vector3d& p : rm.rest) {
        int best = -1;
        double best_min = -1e300;
        Eigen::Vector4d best_b;
        for (size_t e = 0; e < m.tets.size(); ++e) {
            const auto& t = m.tets[e];
            Eigen::Matrix3d T;
            for (int a = 0; a < 3; ++a) T.col(a) = m.rest_positions[t[a + 1]] - m.rest_positions[t[0]];
            const Vector3d l = T.inverse() * (p - m.rest_positions[t[0]]);
            const Eigen::Vector4d b(1 - l.sum(), l.x(), l.y(), l.z());
            if (b.minCoeff() > best_min) {
                best_min = b.minCoeff();
                best = static_cast<int>(e);
                best_b = b;
            }
        }
        hm::EmbeddedVertex ev;
        ev.tet = best;
        ev.region = m.tet_region[best];
        for (int a = 0; a < 4; ++a) {
            ev.copy[a] = m.regions[ev.region].copy_offset + m.local_index(ev.region, m.tets[best][a]);
            ev.weight[a] = best_b[a];
        }
        rm.embedding.push_back(ev);
    }
    const hm::Status second = m.finalize();
    REQUIRE_MESSAGE(second.is_ok(), second.message());
    return m;
}

// ---- q regimes ----------------------------------------------------------------------
struct Regime {
    const char* name;
    double theta;   ///< rotation angle of the rotational modes [rad]
    double spread;  ///< node-to-node variation of |w| from the smooth modes [rad]
};
const Regime kRegimes[] = {
    {"tiny |w| ~ 1e-4", 1e-4, 3e-5},
    {"series switch |w| ~ 0.49..0.51", 0.5, 0.02},
    {"near pi", kPi - 2e-3, 0.01},
    {"past 2 pi", 2 * kPi + 0.4, 0.05},
    {"generic", -1.0, 0.1},
};

/// q of one body: one rigid motion shared by both regions (rotation w about the
/// model centre C, translation T: region r gets q_t = T + w x (c_r - C), q_rot = w,
/// which warps both regions onto the same rigid motion for any angle), plus the
/// deformable region's smooth modes, which vary |w| from node to node by ~spread.
std::vector<double> random_q(const hm::Model& m, const Regime& g) {
    std::vector<double> q(static_cast<size_t>(m.total_modes), 0.0);
    const double L = m.bbox_diagonal;
    const double theta = g.theta >= 0 ? g.theta : uniform(0.0, 3.0);
    const Vector3d w = theta * random_unit();
    const Vector3d T(normal(0.05 * L), normal(0.05 * L), normal(0.05 * L));
    Vector3d lo = m.rest_positions[0], hi = lo;
    for (const auto& p : m.rest_positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const Vector3d C = 0.5 * (lo + hi);
    for (const auto& R : m.regions) {
        double* qr = q.data() + R.offset;
        const Vector3d t = T + w.cross(R.center_of_mass - C);
        for (int a = 0; a < 3; ++a) {
            qr[a] = t[a];
            qr[3 + a] = w[a];
        }
        const int extra = R.modes() - 6;
        for (int j = 6; j < R.modes(); ++j) qr[j] = normal(g.spread / std::sqrt(std::max(extra, 1)));
    }
    return q;
}

std::vector<double> random_transforms(int bodies, double L, bool identity_first = false) {
    std::vector<double> T(12 * static_cast<size_t>(bodies));
    for (int b = 0; b < bodies; ++b) {
        Eigen::Matrix3d R = Eigen::Quaterniond(normal(), normal(), normal(), normal()).normalized().toRotationMatrix();
        Vector3d t(uniform(-5, 5) * L, uniform(-5, 5) * L, uniform(-5, 5) * L);
        if (identity_first && b == 0) R.setIdentity(), t.setZero();
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) T[12 * b + 4 * r + c] = R(r, c);
            T[12 * b + 4 * r + 3] = t[r];
        }
    }
    return T;
}

/// |w| of every copy of every body, in double.
std::vector<double> copy_angles(const hm::Model& m, const std::vector<double>& q, int bodies) {
    std::vector<double> out;
    for (int b = 0; b < bodies; ++b)
        for (const auto& R : m.regions) {
            const Eigen::Map<const Eigen::VectorXd> qr(q.data() + static_cast<size_t>(b) * m.total_modes + R.offset,
                                                       R.modes());
            const Eigen::VectorXd w = R.psi * qr;
            for (int i = 0; i < R.local_nodes(); ++i) out.push_back(w.segment<3>(3 * i).norm());
        }
    return out;
}

struct Agreement {
    double pos = 0;  ///< max |gpu - cpu| / bbox diagonal
    double nrm = 0;  ///< max over vertices of |gpu - cpu| (per component) / max(1, kappa / 20)
    double kappa = 1;  ///< worst conditioning seen
};

/// Vertex-normal conditioning kappa = sum |n_t| / |sum n_t| over the triangles
/// around each vertex (1 on a flat patch; large where the deformed surface folds
/// and the area-weighted sum nearly cancels: there any float rounding of the
/// positions is amplified kappa-fold, in every implementation).
std::vector<double> normal_conditioning(const hm::HostVertices& h, int body,
                                        const std::vector<std::array<int32_t, 3>>& tris) {
    const int nv = h.vertices;
    std::vector<Vector3d> acc(static_cast<size_t>(nv), Vector3d::Zero());
    std::vector<double> sum(static_cast<size_t>(nv), 0.0);
    const float* P = h.positions.data() + 3 * static_cast<size_t>(nv) * body;
    auto p = [&](int i) { return Vector3d(P[3 * i], P[3 * i + 1], P[3 * i + 2]); };
    for (const auto& t : tris) {
        const Vector3d n = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
        for (int a = 0; a < 3; ++a) acc[t[a]] += n, sum[t[a]] += n.norm();
    }
    std::vector<double> k(static_cast<size_t>(nv), 1.0);
    for (int v = 0; v < nv; ++v)
        if (sum[v] > 0) k[v] = acc[v].norm() > 0 ? sum[v] / acc[v].norm() : 1e300;
    return k;
}

/// GPU vs CPU. Normal differences are divided by max(1, kappa / 20): a vertex
/// whose incident triangles fold over (kappa > 20) gets a proportionally larger
/// allowance; on a fold-free surface the bound is the plain absolute one.
Agreement compare(const hm::HostVertices& gpu, const hm::HostVertices& cpu, const hm::Model& m,
                  hm::ReconstructTarget target) {
    REQUIRE(gpu.bodies == cpu.bodies);
    REQUIRE(gpu.vertices == cpu.vertices);
    REQUIRE(gpu.positions.size() == cpu.positions.size());
    REQUIRE(gpu.normals.size() == cpu.normals.size());
    Agreement a;
    for (size_t i = 0; i < gpu.positions.size(); ++i)
        a.pos = std::max(a.pos, std::abs(static_cast<double>(gpu.positions[i]) - cpu.positions[i]) / m.bbox_diagonal);
    if (!gpu.normals.empty()) {
        const auto& tris = target == hm::ReconstructTarget::Render ? m.render.triangles : m.boundary_triangles;
        for (int b = 0; b < gpu.bodies; ++b) {
            const auto kappa = normal_conditioning(cpu, b, tris);
            for (int v = 0; v < gpu.vertices; ++v) {
                a.kappa = std::max(a.kappa, std::min(kappa[v], 1e12));
                const double allowance = std::max(1.0, kappa[v] / 20.0);
                for (int c = 0; c < 3; ++c) {
                    const size_t i = (static_cast<size_t>(b) * gpu.vertices + v) * 3 + c;
                    a.nrm = std::max(a.nrm, std::abs(static_cast<double>(gpu.normals[i]) - cpu.normals[i]) / allowance);
                }
            }
        }
    }
    g_worst[g_bucket].pos = std::max(g_worst[g_bucket].pos, a.pos);
    g_worst[g_bucket].nrm = std::max(g_worst[g_bucket].nrm, a.nrm);
    return a;
}

/// Double-precision reference (positions and area-weighted normals) through
/// hm::reconstruct_copies, independent of the CPU backend's float path: used
/// where the CPU backend's own float rounding (at the model's absolute
/// coordinates) would dominate the comparison, far from the origin.
hm::HostVertices reference_double(const hm::ReconstructBatch& batch) {
    const hm::Model& m = *batch.model;
    const bool render = batch.target == hm::ReconstructTarget::Render;
    const auto& emb = render ? m.render.embedding : m.node_embedding;
    const auto& tris = render ? m.render.triangles : m.boundary_triangles;
    const int nv = static_cast<int>(emb.size());
    hm::HostVertices out;
    out.bodies = batch.bodies;
    out.vertices = nv;
    out.positions.assign(3ull * nv * batch.bodies, 0.0f);
    if (batch.normals) out.normals.assign(3ull * nv * batch.bodies, 0.0f);
    std::vector<double> copies;
    for (int b = 0; b < batch.bodies; ++b) {
        const double* q = batch.q + static_cast<size_t>(b) * m.total_modes;
        const bool warping = batch.warping ? batch.warping[b] != 0 : true;
        Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
        Vector3d t = Vector3d::Zero();
        if (batch.transforms) {
            const double* T = batch.transforms + 12 * static_cast<size_t>(b);
            R << T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10];
            t << T[3], T[7], T[11];
        }
        hm::reconstruct_copies(m, q, warping, copies);
        std::vector<Vector3d> x(static_cast<size_t>(nv), Vector3d::Zero());
        for (int v = 0; v < nv; ++v) {
            if (render && batch.path == hm::EmbeddingPath::Direct) {
                Vector3d X = Vector3d::Zero(), w = Vector3d::Zero(), u = Vector3d::Zero();
                for (int j = 0; j < 4; ++j) {
                    const int c = emb[v].copy[j];
                    const auto& Rg = m.regions[m.copy_region[c]];
                    const int l = m.copy_local[c];
                    const Eigen::Map<const Eigen::VectorXd> qr(q + Rg.offset, Rg.modes());
                    X += emb[v].weight[j] * m.rest_positions[Rg.nodes[l]];
                    u += emb[v].weight[j] * (Rg.phi.middleRows<3>(3 * l) * qr);
                    w += emb[v].weight[j] * (Rg.psi.middleRows<3>(3 * l) * qr);
                }
                x[v] = X + (warping ? hm::warp::apply_W<double>(w, u) : u);
            } else {
                for (int j = 0; j < 4; ++j)
                    x[v] += emb[v].weight[j] * Eigen::Map<const Vector3d>(&copies[3 * emb[v].copy[j]]);
            }
            const Vector3d y = R * x[v] + t;
            for (int a = 0; a < 3; ++a) out.positions[(static_cast<size_t>(b) * nv + v) * 3 + a] = static_cast<float>(y[a]);
        }
        if (!batch.normals) continue;
        std::vector<Vector3d> acc(static_cast<size_t>(nv), Vector3d::Zero());
        for (const auto& tr : tris) {
            const Vector3d n = (x[tr[1]] - x[tr[0]]).cross(x[tr[2]] - x[tr[0]]);
            for (int a = 0; a < 3; ++a) acc[tr[a]] += n;
        }
        for (int v = 0; v < nv; ++v) {
            const double len = acc[v].norm();
            const Vector3d n = len > 0 ? Vector3d(R * (acc[v] / len)) : Vector3d::Zero();
            for (int a = 0; a < 3; ++a) out.normals[(static_cast<size_t>(b) * nv + v) * 3 + a] = static_cast<float>(n[a]);
        }
    }
    return out;
}

/// Own-device backend with validation on; nullptr (test skipped) only when no
/// Vulkan is available and HM_ALLOW_NO_VULKAN=1, otherwise the test fails.
std::unique_ptr<hm::VulkanBackend> make_backend(hm::VulkanBackendDesc desc = {}) {
    desc.validation = true;
    auto r = hm::make_vulkan_backend(desc);
    if (!r) {
        if (allow_no_vulkan()) {
            MESSAGE("no Vulkan (" << r.message() << "); skipped because HM_ALLOW_NO_VULKAN=1");
            return nullptr;
        }
        FAIL("no usable Vulkan device: " << r.message() << " (set HM_ALLOW_NO_VULKAN=1 to skip)");
    }
    return std::move(r.value());
}

struct Case {
    hm::ReconstructTarget target;
    hm::EmbeddingPath path;
    bool normals;
    const char* name;
};
const Case kCases[] = {
    {hm::ReconstructTarget::TetNodes, hm::EmbeddingPath::ThroughNodes, true, "tet nodes"},
    {hm::ReconstructTarget::Render, hm::EmbeddingPath::ThroughNodes, true, "render / through nodes"},
    {hm::ReconstructTarget::Render, hm::EmbeddingPath::Direct, true, "render / direct"},
    {hm::ReconstructTarget::Render, hm::EmbeddingPath::ThroughNodes, false, "render / no normals"},
};

/// Runs every case x regime on `vk` with `bodies` bodies and checks agreement.
/// Normal tolerance: 1e-5 with double shader arithmetic; 2e-5 with float (measured
/// worst 7.4e-6 over 60 x 17 bodies x every regime; the float rounding of the warp
/// is amplified by the small triangles of the render sphere, docs/VULKAN.md).
double normal_tolerance(const hm::VulkanBackend& vk) { return vk.double_precision() ? 1e-5 : 2e-5; }

void check_against_cpu(hm::VulkanBackend& vk, const hm::Model& m, int bodies, const char* label) {
    const double tolerance = normal_tolerance(vk);
    g_bucket = vk.double_precision() ? 0 : 1;
    auto cpu = hm::make_cpu_backend();
    for (const Regime& g : kRegimes) {
        std::vector<double> q;
        for (int b = 0; b < bodies; ++b) {
            // many bodies: mix the regimes, so one dispatch holds all of them
            const Regime& gb = (bodies > 1 && b % 3 == 1) ? kRegimes[(&g - kRegimes + b) % 5] : g;
            auto qb = random_q(m, gb);
            q.insert(q.end(), qb.begin(), qb.end());
        }
        const auto T = random_transforms(bodies, m.bbox_diagonal, bodies == 1);
        std::vector<uint8_t> warping(static_cast<size_t>(bodies), 1);
        for (int b = 1; b < bodies; b += 4) warping[b] = 0;
        for (const Case& c : kCases) {
            hm::ReconstructBatch batch;
            batch.model = &m;
            batch.target = c.target;
            batch.path = c.path;
            batch.normals = c.normals;
            batch.bodies = bodies;
            batch.q = q.data();
            batch.transforms = bodies == 1 ? nullptr : T.data();
            batch.warping = bodies == 1 ? nullptr : warping.data();
            hm::HostVertices a, b;
            REQUIRE(cpu->reconstruct(batch, &b).is_ok());
            const auto st = vk.reconstruct(batch, &a);
            REQUIRE_MESSAGE(st.is_ok(), st.message());
            const Agreement ag = compare(a, b, m, c.target);
            INFO(std::string(label) << ": " << std::string(g.name) << ", " << std::string(c.name) << ", " << bodies << " bodies: positions " << ag.pos
                       << " of the bbox diagonal, normals " << ag.nrm << " (worst kappa " << ag.kappa << ")");
            CHECK(ag.pos <= 1e-5);
            CHECK(ag.nrm <= tolerance);
            if (c.normals) {  // normals are unit (or zero for interior tet nodes)
                double worst = 0;
                for (size_t v = 0; v < a.normals.size(); v += 3) {
                    const double len = std::sqrt(a.normals[v] * a.normals[v] + a.normals[v + 1] * a.normals[v + 1] +
                                                 a.normals[v + 2] * a.normals[v + 2]);
                    if (len > 0) worst = std::max(worst, std::abs(len - 1));
                }
                CHECK(worst < 1e-5);
            }
        }
    }
}

}  // namespace

TEST_SUITE("vulkan") {

TEST_CASE("vulkan: devices are listed and exactly one is selected") {
    auto list = hm::list_vulkan_devices();
    if (!list && allow_no_vulkan()) return;
    REQUIRE_MESSAGE(list.is_ok(), list.message());
    REQUIRE_MESSAGE(!list->empty(), "no Vulkan device (set HM_ALLOW_NO_VULKAN=1 to skip)");
    int selected = 0;
    for (const auto& d : *list) {
        MESSAGE("device '" << d.name << "' discrete=" << d.discrete << " api=" << (d.api_version >> 22) << "."
                           << ((d.api_version >> 12) & 0x3ff) << " compute=" << d.has_compute
                           << " selected=" << d.selected);
        selected += d.selected;
    }
    CHECK(selected == 1);
}

TEST_CASE("vulkan: the series switch regime really straddles t = 0.5") {
    // The regime is random (a smooth random field on top of |w| = 0.5); a draw that happens to
    // fall on one side only is redrawn (up to 20 times): the property is of the generator.
    hm::Model m = make_model(5, 3, 3, 0.1, Vector3d(3.0, -2.0, 5.0), 8);
    std::ptrdiff_t below = 0, above = 0;
    for (int attempt = 0; attempt < 20 && (below == 0 || above == 0); ++attempt) {
        const auto q = random_q(m, kRegimes[1]);
        const auto t = copy_angles(m, q, 1);
        below = std::count_if(t.begin(), t.end(), [](double x) { return x >= 0.45 && x < 0.5; });
        above = std::count_if(t.begin(), t.end(), [](double x) { return x >= 0.5 && x <= 0.55; });
    }
    INFO("copies with |w| in [0.45, 0.5): " << below << ", in [0.5, 0.55]: " << above);
    CHECK(below > 0);
    CHECK(above > 0);
}

TEST_CASE("vulkan: backend matches the CPU reference (1 and 17 bodies)") {
    auto vk = make_backend();
    if (!vk) return;
    MESSAGE("backend: " << vk->name());
    if (!vk->double_precision()) MESSAGE("float shader arithmetic (a GPU, or no shaderFloat64): normals checked to 2e-5");
    hm::Model m = make_model(6, 3, 3, 0.1, Vector3d(3.0, -2.0, 1.5), 10);
    check_against_cpu(*vk, m, 1, "single body");
    check_against_cpu(*vk, m, 17, "17 bodies");
    CHECK(vk->validation_messages() == 0);
}

TEST_CASE("vulkan: a model far from the origin keeps float precision") {
    // The GPU stores rest positions relative to the model centre and folds the
    // centre into the world translation, so only the final world coordinate is
    // rounded at its own magnitude (as the CPU's float output is), and normals,
    // formed in centred model space, stay within 1e-5 of a double-precision
    // reference even 1 km from the origin. (The CPU backend's float path rounds
    // at the absolute coordinates; its own normal deviation is reported.)
    auto vk = make_backend();
    if (!vk) return;
    auto cpu = hm::make_cpu_backend();
    for (const Vector3d& origin : {Vector3d(40.0, -25.0, 13.0), Vector3d(1000.0, -500.0, 250.0)}) {
        hm::Model m = make_model(5, 3, 3, 0.1, origin, 8);
        double cpu_dev = 0;
        for (const Regime& g : kRegimes) {
            const auto q = random_q(m, g);
            for (const Case& c : kCases) {
                hm::ReconstructBatch batch;
                batch.model = &m;
                batch.target = c.target;
                batch.path = c.path;
                batch.normals = c.normals;
                batch.bodies = 1;
                batch.q = q.data();
                hm::HostVertices a, b;
                REQUIRE(cpu->reconstruct(batch, &b).is_ok());
                REQUIRE(vk->reconstruct(batch, &a).is_ok());
                const hm::HostVertices r = reference_double(batch);
                double pos_ulps = 0, nrm = 0;
                for (size_t i = 0; i < a.positions.size(); ++i) {
                    const float mag = std::abs(r.positions[i]);
                    const double ulp = std::nextafter(mag, std::numeric_limits<float>::infinity()) - mag;
                    pos_ulps = std::max(pos_ulps, std::abs(double(a.positions[i]) - r.positions[i]) / ulp);
                }
                for (size_t i = 0; i < a.normals.size(); ++i) {
                    nrm = std::max(nrm, std::abs(double(a.normals[i]) - r.normals[i]));
                    cpu_dev = std::max(cpu_dev, std::abs(double(b.normals[i]) - r.normals[i]));
                }
                INFO("origin " << origin.transpose() << ", " << std::string(g.name) << ", " << std::string(c.name)
                               << ": positions within " << pos_ulps << " float ulps, normals " << nrm);
                CHECK(pos_ulps <= 3.0);
                CHECK(nrm <= normal_tolerance(*vk));
                const int k = vk->double_precision() ? 0 : 1;
                g_worst[k].nrm = std::max(g_worst[k].nrm, nrm);
            }
        }
        MESSAGE("origin " << origin.transpose() << ": CPU backend normals vs the double reference: " << cpu_dev);
    }
    CHECK(vk->validation_messages() == 0);
}

TEST_CASE("vulkan: float arithmetic (VulkanPrecision::Float)") {
    // Float shaders (the default on GPUs): positions within 1e-5 of the bbox;
    // normals carry the float rounding of the warp, held to 2e-5. docs/VULKAN.md.
    hm::VulkanBackendDesc d;
    d.precision = hm::VulkanPrecision::Float;
    auto vk = make_backend(d);
    if (!vk) return;
    CHECK_FALSE(vk->double_precision());
    hm::Model m = make_model(6, 3, 3, 0.1, Vector3d(3.0, -2.0, 1.5), 10);
    check_against_cpu(*vk, m, 1, "float, single body");
    check_against_cpu(*vk, m, 17, "float, 17 bodies");
    CHECK(vk->validation_messages() == 0);
}

TEST_CASE("vulkan: both basis layouts and the staging upload path agree with the CPU") {
    hm::Model m = make_model(4, 3, 2, 0.25, Vector3d(-1.0, 0.5, 2.0), 6, 8, 12);
    for (int layout : {1, 2}) {
        for (bool staging : {false, true}) {
            set_env("HM_VK_FORCE_STAGING", staging ? "1" : nullptr);
            hm::VulkanBackendDesc d;
            d.basis_layout = layout;
            auto vk = make_backend(d);
            set_env("HM_VK_FORCE_STAGING", nullptr);
            if (!vk) return;
            CHECK(vk->mode_major() == (layout == 2));
            check_against_cpu(*vk, m, 3, layout == 1 ? "vertex-major" : "mode-major");
            CHECK(vk->validation_messages() == 0);
        }
    }
}

TEST_CASE("vulkan: batches grow and shrink; several models in one backend") {
    auto vk = make_backend();
    if (!vk) return;
    hm::Model a = make_model(3, 2, 2, 0.2, Vector3d(0, 0, 0), 4, 6, 8);
    hm::Model b = make_model(5, 2, 3, 0.1, Vector3d(1, 2, 3), 12, 9, 14);
    auto cpu = hm::make_cpu_backend();
    g_bucket = vk->double_precision() ? 0 : 1;
    for (int bodies : {1, 17, 5, 40, 2}) {
        for (const hm::Model* m : {&a, &b}) {
            std::vector<double> q;
            for (int i = 0; i < bodies; ++i) {
                auto qi = random_q(*m, kRegimes[4]);
                q.insert(q.end(), qi.begin(), qi.end());
            }
            const auto T = random_transforms(bodies, m->bbox_diagonal);
            hm::ReconstructBatch batch;
            batch.model = m;
            batch.bodies = bodies;
            batch.q = q.data();
            batch.transforms = T.data();
            hm::HostVertices g, c;
            REQUIRE(cpu->reconstruct(batch, &c).is_ok());
            REQUIRE(vk->reconstruct(batch, &g).is_ok());
            const Agreement ag = compare(g, c, *m, batch.target);
            CHECK(ag.pos <= 1e-5);
            CHECK(ag.nrm <= normal_tolerance(*vk));
        }
    }
    // a model destroyed and another built: release_model drops the GPU copy
    vk->release_model(a);
    CHECK_FALSE(vk->output_buffers(a, hm::ReconstructTarget::Render).is_ok());
    CHECK(vk->validation_messages() == 0);
}

TEST_CASE("vulkan: asynchronous reconstruct, output buffers, fence, timeline and read_back") {
    auto vk = make_backend();
    if (!vk) return;
    hm::Model m = make_model(4, 2, 2, 0.15, Vector3d(0.3, 0.1, -0.2), 6, 8, 12);
    const int bodies = 9;
    std::vector<double> q;
    for (int i = 0; i < bodies; ++i) {
        auto qi = random_q(m, kRegimes[i % 5]);
        q.insert(q.end(), qi.begin(), qi.end());
    }
    const auto T = random_transforms(bodies, m.bbox_diagonal);
    hm::ReconstructBatch batch;
    batch.model = &m;
    batch.bodies = bodies;
    batch.q = q.data();
    batch.transforms = T.data();
    CHECK_FALSE(vk->output_buffers(m, hm::ReconstructTarget::Render).is_ok());
    REQUIRE(vk->reconstruct(batch, nullptr).is_ok());
    auto ob = vk->output_buffers(m, hm::ReconstructTarget::Render);
    REQUIRE(ob.is_ok());
    CHECK(ob->positions != 0);
    CHECK(ob->normals != 0);
    CHECK(ob->fence != 0);
    CHECK(ob->bodies == bodies);
    CHECK(ob->vertices == static_cast<int>(m.render.rest.size()));
    CHECK(ob->positions_bytes == 12ull * bodies * m.render.rest.size());
    if (ob->timeline_semaphore) {
        CHECK(ob->timeline_value > 0);
        // the engine side: a host wait on the timeline value, through the loader
        auto sem = reinterpret_cast<VkSemaphore>(ob->timeline_semaphore);
        const uint64_t value = ob->timeline_value;
        auto wi = vk_struct<VkSemaphoreWaitInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_WAIT_INFO);
        wi.semaphoreCount = 1;
        wi.pSemaphores = &sem;
        wi.pValues = &value;
        const auto dev = vk->external_device().device;
        auto wait = reinterpret_cast<PFN_vkWaitSemaphores>(vkGetDeviceProcAddr(dev, "vkWaitSemaphores"));
        REQUIRE(static_cast<bool>(wait));
        CHECK(wait(dev, &wi, 10'000'000'000ull) == VK_SUCCESS);
    }
    hm::HostVertices g, c;
    REQUIRE(vk->read_back(m, hm::ReconstructTarget::Render, &g).is_ok());
    REQUIRE(hm::make_cpu_backend()->reconstruct(batch, &c).is_ok());
    g_bucket = vk->double_precision() ? 0 : 1;
    Agreement ag = compare(g, c, m, batch.target);
    CHECK(ag.pos <= 1e-5);
    CHECK(ag.nrm <= normal_tolerance(*vk));
    // a second frame that waits for an engine semaphore first (here: our own
    // timeline at the value already reached), and the timeline value grows
    const uint64_t before = ob->timeline_value;
    if (ob->timeline_semaphore) vk->wait_before_next_submit(ob->timeline_semaphore, ob->timeline_value);
    REQUIRE(vk->reconstruct(batch, nullptr).is_ok());
    auto ob2 = vk->output_buffers(m, hm::ReconstructTarget::Render);
    REQUIRE(ob2.is_ok());
    if (ob2->timeline_semaphore) CHECK(ob2->timeline_value > before);
    CHECK(vk->wait_idle().is_ok());
    CHECK(vk->validation_messages() == 0);
}

TEST_CASE("vulkan: errors are reported as Status") {
    auto vk = make_backend();
    if (!vk) return;
    hm::ReconstructBatch batch;
    CHECK_FALSE(vk->reconstruct(batch, nullptr).is_ok());  // no model
    hm::Model m = make_model(2, 2, 2, 0.1, Vector3d::Zero(), 2, 5, 6);
    batch.model = &m;
    batch.bodies = 2;  // q missing
    CHECK_FALSE(vk->reconstruct(batch, nullptr).is_ok());
    batch.bodies = -1;
    CHECK_FALSE(vk->reconstruct(batch, nullptr).is_ok());
    hm::Model raw;  // not finalized
    batch.model = &raw;
    batch.bodies = 0;
    CHECK_FALSE(vk->reconstruct(batch, nullptr).is_ok());
    hm::HostVertices out;
    CHECK_FALSE(vk->read_back(m, hm::ReconstructTarget::TetNodes, &out).is_ok());
    batch.model = &m;
    batch.bodies = 0;
    CHECK(vk->reconstruct(batch, &out).is_ok());
    CHECK(out.bodies == 0);

    hm::VulkanBackendDesc bad;
    bad.device_index = 1000;
    auto r = hm::make_vulkan_backend(bad);
    CHECK_FALSE(r.is_ok());
    MESSAGE("bad device index: " << r.message());
    hm::VulkanExternalDevice none;
    auto a = hm::adopt_vulkan_device(none);
    CHECK_FALSE(a.is_ok());
    CHECK(vk->validation_messages() == 0);
}

namespace {

std::atomic<uint64_t> g_engine_messages{0};

VKAPI_ATTR VkBool32 VKAPI_CALL engine_debug(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                            VkDebugUtilsMessageTypeFlagsEXT, const VkDebugUtilsMessengerCallbackDataEXT* d,
                                            void*) {
    if (severity & (VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT)) {
        ++g_engine_messages;
        std::fprintf(stderr, "[engine validation] %s\n", d->pMessage);
    }
    return VK_FALSE;
}

/// What an engine would do: its own instance (validation + messenger), device
/// and queue, created with the global loader.
struct EngineDevice {
    VkInstance instance = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger = VK_NULL_HANDLE;
    VkPhysicalDevice physical = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    uint32_t family = 0;
    bool timeline = false;
    bool fp64 = false;
    std::string error;

    bool create() {
        auto app = vk_struct<VkApplicationInfo>(VK_STRUCTURE_TYPE_APPLICATION_INFO);
        app.pApplicationName = "engine";
        app.apiVersion = VK_API_VERSION_1_2;
        const char* layers[] = {"VK_LAYER_KHRONOS_validation"};
        const char* exts[] = {VK_EXT_DEBUG_UTILS_EXTENSION_NAME};
        auto mci = vk_struct<VkDebugUtilsMessengerCreateInfoEXT>(VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT);
        mci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
        mci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                          VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
        mci.pfnUserCallback = engine_debug;
        auto ci = vk_struct<VkInstanceCreateInfo>(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO);
        ci.pNext = &mci;
        ci.pApplicationInfo = &app;
        ci.enabledLayerCount = 1;
        ci.ppEnabledLayerNames = layers;
        ci.enabledExtensionCount = 1;
        ci.ppEnabledExtensionNames = exts;
        if (VkResult r = vkCreateInstance(&ci, nullptr, &instance); r != VK_SUCCESS) {
            error = "vkCreateInstance " + std::to_string(r);
            instance = VK_NULL_HANDLE;
            return false;
        }
        auto cm = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(instance, "vkCreateDebugUtilsMessengerEXT"));
        if (cm) cm(instance, &mci, nullptr, &messenger);
        uint32_t n = 0;
        vkEnumeratePhysicalDevices(instance, &n, nullptr);
        std::vector<VkPhysicalDevice> pds(n);
        vkEnumeratePhysicalDevices(instance, &n, pds.data());
        for (VkPhysicalDevice pd : pds) {
            VkPhysicalDeviceProperties p;
            vkGetPhysicalDeviceProperties(pd, &p);
            if (p.apiVersion < VK_API_VERSION_1_2) continue;
            uint32_t nf = 0;
            vkGetPhysicalDeviceQueueFamilyProperties(pd, &nf, nullptr);
            std::vector<VkQueueFamilyProperties> fams(nf);
            vkGetPhysicalDeviceQueueFamilyProperties(pd, &nf, fams.data());
            for (uint32_t f = 0; f < nf && !physical; ++f)
                if (fams[f].queueFlags & VK_QUEUE_COMPUTE_BIT) physical = pd, family = f;
            if (physical) break;
        }
        if (!physical) {
            error = "no Vulkan 1.2 device with a compute queue";
            return false;
        }
        auto f12 = vk_struct<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
        auto f2 = vk_struct<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
        f2.pNext = &f12;
        vkGetPhysicalDeviceFeatures2(physical, &f2);
        auto en = vk_struct<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
        en.timelineSemaphore = f12.timelineSemaphore;
        timeline = f12.timelineSemaphore == VK_TRUE;
        VkPhysicalDeviceFeatures2 enable = vk_struct<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
        enable.pNext = &en;
        enable.features.shaderFloat64 = f2.features.shaderFloat64;
        fp64 = f2.features.shaderFloat64 == VK_TRUE;
        const float prio = 1.0f;
        auto qci = vk_struct<VkDeviceQueueCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO);
        qci.queueFamilyIndex = family;
        qci.queueCount = 1;
        qci.pQueuePriorities = &prio;
        auto dci = vk_struct<VkDeviceCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO);
        dci.pNext = &enable;
        dci.queueCreateInfoCount = 1;
        dci.pQueueCreateInfos = &qci;
        if (VkResult r = vkCreateDevice(physical, &dci, nullptr, &device); r != VK_SUCCESS) {
            error = "vkCreateDevice " + std::to_string(r);
            device = VK_NULL_HANDLE;
            return false;
        }
        return true;
    }

    hm::VulkanExternalDevice handles(std::mutex* mtx) const {
        hm::VulkanExternalDevice e;
        e.instance = instance;
        e.physical_device = physical;
        e.device = device;
        e.queue_family = family;
        e.queue_index = 0;
        e.get_instance_proc_addr = vkGetInstanceProcAddr;  // the engine's loader entry
        e.timeline_semaphores = timeline;
        e.shader_float64 = fp64;
        e.queue_mutex = mtx;
        return e;
    }

    ~EngineDevice() {
        if (device) vkDestroyDevice(device, nullptr);
        if (messenger) {
            auto dm = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
                vkGetInstanceProcAddr(instance, "vkDestroyDebugUtilsMessengerEXT"));
            if (dm) dm(instance, messenger, nullptr);
        }
        if (instance) vkDestroyInstance(instance, nullptr);
    }
};

}  // namespace

TEST_CASE("vulkan: adopting an engine's device; two worlds share it") {
    g_engine_messages = 0;
    {
        EngineDevice engine;
        if (!engine.create()) {
            if (allow_no_vulkan()) return;
            FAIL("engine device: " << engine.error << " (set HM_ALLOW_NO_VULKAN=1 to skip)");
        }
        std::mutex queue_mutex;
        hm::Model m1 = make_model(5, 3, 2, 0.1, Vector3d(2, 2, 2), 8, 8, 12);
        hm::Model m2 = make_model(3, 3, 3, 0.2, Vector3d(-7, 1, 0), 5, 9, 10);
        {
            auto a = hm::adopt_vulkan_device(engine.handles(&queue_mutex));
            REQUIRE_MESSAGE(a.is_ok(), a.message());
            auto b = hm::adopt_vulkan_device(engine.handles(&queue_mutex));
            REQUIRE_MESSAGE(b.is_ok(), b.message());
            // interleave the two worlds on the one queue
            check_against_cpu(*a.value(), m1, 4, "adopted world A");
            check_against_cpu(*b.value(), m2, 3, "adopted world B");
            check_against_cpu(*a.value(), m2, 2, "adopted world A, second model");
            auto oa = a.value()->output_buffers(m2, hm::ReconstructTarget::Render);
            auto ob = b.value()->output_buffers(m2, hm::ReconstructTarget::Render);
            REQUIRE(oa.is_ok());
            REQUIRE(ob.is_ok());
            CHECK(oa->positions != ob->positions);  // each world has its own outputs
        }
        // the backends are gone; the engine's device is untouched and usable, and a
        // new world can start on it (regression: Mesa 22.3 lavapipe crashed here when
        // a timeline semaphore was destroyed before the host had waited on its value)
        CHECK(vkDeviceWaitIdle(engine.device) == VK_SUCCESS);
        for (int again = 0; again < 3; ++again) {
            auto c = hm::adopt_vulkan_device(engine.handles(&queue_mutex));
            REQUIRE_MESSAGE(c.is_ok(), c.message());
            check_against_cpu(*c.value(), m1, 2, "adopted again after the first worlds left");
        }
        auto bci = vk_struct<VkBufferCreateInfo>(VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO);
        bci.size = 256;
        bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
        VkBuffer buf = VK_NULL_HANDLE;
        CHECK(vkCreateBuffer(engine.device, &bci, nullptr, &buf) == VK_SUCCESS);
        vkDestroyBuffer(engine.device, buf, nullptr);
    }
    CHECK(g_engine_messages.load() == 0);
}

TEST_CASE("vulkan: a second backend shares an own-device backend's device") {
    auto first = make_backend();
    if (!first) return;
    auto second = hm::adopt_vulkan_device(first->external_device());
    REQUIRE_MESSAGE(second.is_ok(), second.message());
    hm::Model m = make_model(4, 2, 3, 0.12, Vector3d(5, 5, 5), 7, 8, 10);
    check_against_cpu(*first, m, 2, "own device");
    check_against_cpu(*second.value(), m, 5, "shared device");
    second.value().reset();
    check_against_cpu(*first, m, 1, "own device after the sharer left");
    CHECK(first->validation_messages() == 0);
}

TEST_CASE("vulkan: rotate-rest-normals mode (measured against recomputed normals)") {
    hm::VulkanBackendDesc d;
    d.rotate_rest_normals = true;
    auto vk = make_backend(d);
    if (!vk) return;
    hm::Model m = make_model(6, 3, 3, 0.1, Vector3d(0, 0, 0), 10);
    auto cpu = hm::make_cpu_backend();
    // q = 0: rotated rest normals are the recomputed ones
    std::vector<double> q0(static_cast<size_t>(m.total_modes), 0.0);
    hm::ReconstructBatch batch;
    batch.model = &m;
    batch.bodies = 1;
    batch.q = q0.data();
    hm::HostVertices g, c;
    REQUIRE(vk->reconstruct(batch, &g).is_ok());
    REQUIRE(cpu->reconstruct(batch, &c).is_ok());
    g_bucket = vk->double_precision() ? 0 : 1;
    CHECK(compare(g, c, m, batch.target).nrm <= normal_tolerance(*vk));
    // deformed: report how far the cheap normals are from the CPU definition
    for (const Regime& rg : kRegimes) {
        auto q = random_q(m, rg);
        batch.q = q.data();
        REQUIRE(vk->reconstruct(batch, &g).is_ok());
        REQUIRE(cpu->reconstruct(batch, &c).is_ok());
        double worst = 0, pos = 0;
        for (size_t i = 0; i < g.normals.size(); ++i) worst = std::max(worst, std::abs(double(g.normals[i]) - c.normals[i]));
        for (size_t i = 0; i < g.positions.size(); ++i)
            pos = std::max(pos, std::abs(double(g.positions[i]) - c.positions[i]) / m.bbox_diagonal);
        MESSAGE("rotate-rest-normals, " << std::string(rg.name) << ": max normal component difference " << worst);
        CHECK(pos <= 1e-5);  // positions are unaffected by the normals mode
    }
    CHECK(vk->validation_messages() == 0);
}

TEST_CASE("vulkan: worst agreement over the suite") {
    MESSAGE("worst Vulkan vs CPU agreement (seed " << test_seed() << "): double shader arithmetic: positions "
                                                   << g_worst[0].pos << " of the bbox diagonal, normals " << g_worst[0].nrm
                                                   << "; float: positions " << g_worst[1].pos << ", normals "
                                                   << g_worst[1].nrm);
    CHECK(g_worst[0].pos <= 1e-5);
    CHECK(g_worst[0].nrm <= 1e-5);
    CHECK(g_worst[1].pos <= 1e-5);
    CHECK(g_worst[1].nrm <= 2e-5);
}

}  // TEST_SUITE
