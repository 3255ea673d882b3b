// Cross-build consumer (scripts/cross.sh): links hybridmodal::runtime and hybridmodal::vulkan
// alone, as an engine that ships baked models would, and is compiled for Windows with
// mingw-w64 to show that the runtime and the Vulkan backend (its LoadLibrary path) build
// there. It builds a model in memory (no bake, no file): one rigid tetrahedron (4 nodes of
// 0.25 kg at the corners of a regular tetrahedron, 0.1 m from its centre along each
// diagonal), free, with its 6 rigid modes, and drops it for 0.1 s under gravity. Exit 0 when
// the body fell as a rigid body does (centre of mass within 2 % of g t^2 / 2, shape kept to
// 1e-9 m), 1 otherwise. `--vulkan` also asks for the Vulkan backend (loader present or not,
// the call must return, not crash): the factory is referenced, so the backend is linked.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <memory>
#include <vector>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/vulkan_backend.hpp"
#include "hybridmodal/world.hpp"

namespace {

hm::Result<hm::Model> rigid_tet() {
    const double s = 0.1 / std::sqrt(3.0);  // corner (+-s, +-s, +-s): 0.1 m from the centre
    const double node_mass = 0.25;          // [kg]
    hm::Model m;
    m.rest_positions = {{s, s, s}, {s, -s, -s}, {-s, s, -s}, {-s, -s, s}};
    m.tets = {{0, 1, 2, 3}};
    m.tet_region = {0};
    hm::RegionModel r;
    r.name = "tet";
    r.kind = hm::RegionKind::Rigid;
    r.nodes = {0, 1, 2, 3};
    r.tets = {0};
    r.anchored = {0, 0, 0, 0};
    r.node_mass = Eigen::VectorXd::Constant(4, node_mass);
    r.mass = 4 * node_mass;
    // Point masses at the corners of a regular tetrahedron: isotropic inertia about the
    // centre, J = sum m (|X|^2 I - X X^T) = (2/3) * 4 * m * |X|^2 I.
    const double j = 2.0 / 3.0 * 4 * node_mass * 3 * s * s;  // [kg m^2]
    r.inertia = j * Eigen::Matrix3d::Identity();
    // 6 M-orthonormal rigid modes: 3 translations (1/sqrt(mass)), 3 rotations about the
    // centre (1/sqrt(j)); psi: the rotation a unit mode coordinate gives every node.
    r.phi = Eigen::MatrixXd::Zero(12, 6);
    r.psi = Eigen::MatrixXd::Zero(12, 6);
    for (int a = 0; a < 3; ++a) {
        const Eigen::Vector3d axis = Eigen::Vector3d::Unit(a);
        for (int i = 0; i < 4; ++i) {
            r.phi.block<3, 1>(3 * i, a) = axis / std::sqrt(r.mass);
            r.phi.block<3, 1>(3 * i, 3 + a) = axis.cross(m.rest_positions[i]) / std::sqrt(j);
            r.psi.block<3, 1>(3 * i, 3 + a) = axis / std::sqrt(j);
        }
    }
    r.eigenvalues = Eigen::VectorXd::Zero(6);
    r.rigid_modes = 6;
    m.regions.push_back(std::move(r));
    // Render mesh: the tet's 4 faces, outward, each vertex at its node.
    m.render.rest = m.rest_positions;
    m.render.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    for (int i = 0; i < 4; ++i) {
        hm::EmbeddedVertex v;
        v.copy = {i, 0, 0, 0};
        v.weight = {1, 0, 0, 0};
        m.render.embedding.push_back(v);
        m.render.node_of_vertex.push_back(i);
    }
    if (auto st = m.finalize(); !st) return st;
    return m;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc > 1 && std::strcmp(argv[1], "--vulkan") == 0) {
        auto vk = hm::make_vulkan_backend();
        std::printf("vulkan backend: %s\n", vk ? "created" : vk.message().c_str());
    }
    auto model = rigid_tet();
    if (!model) {
        std::fprintf(stderr, "cross_consumer: %s\n", model.message().c_str());
        return 1;
    }
    hm::WorldDesc wd;
    wd.gravity = {0, 0, -9.81};  // [m/s^2]
    wd.threads = 2;
    const std::vector<Eigen::Vector3d> rest = model.value().rest_positions;
    hm::World world(wd);
    world.set_backend(hm::make_cpu_backend(2));
    auto body = world.create_body(std::make_shared<const hm::Model>(std::move(model.value())));
    if (!body) {
        std::fprintf(stderr, "cross_consumer: %s\n", body.message().c_str());
        return 1;
    }
    const double dt = 0.001;  // [s]
    const int steps = 100;
    for (int k = 0; k < steps; ++k)
        if (auto st = world.step(dt); !st) {
            std::fprintf(stderr, "cross_consumer: step %d: %s\n", k, st.message().c_str());
            return 1;
        }
    std::vector<Eigen::Vector3d> x;
    hm::HostVertices hv;
    if (auto st = world.node_positions(*body, x); !st) {
        std::fprintf(stderr, "cross_consumer: %s\n", st.message().c_str());
        return 1;
    }
    if (auto st = world.render_vertices(*body, hv); !st) {
        std::fprintf(stderr, "cross_consumer: %s\n", st.message().c_str());
        return 1;
    }
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : x) c += p / 4;
    const double t = steps * dt, expect = -0.5 * 9.81 * t * t;  // free fall [m]
    double shape = 0;  // largest change of a pairwise node distance [m]
    for (int a = 0; a < 4; ++a)
        for (int b = a + 1; b < 4; ++b)
            shape = std::max(shape, std::abs((x[a] - x[b]).norm() - (rest[a] - rest[b]).norm()));
    std::printf("cross_consumer: fell %.6f m in %.3f s (free fall %.6f m), %zu render vertices, shape change %.2e m\n",
                c.z(), t, expect, hv.positions.size() / 3, shape);
    const bool ok = std::abs(c.z() - expect) <= 0.02 * std::abs(expect) && shape <= 1e-9 && hv.positions.size() == 12;
    return ok ? 0 : 1;
}
