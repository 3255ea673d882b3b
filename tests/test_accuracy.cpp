// The reduced model against the full-space co-rotational reference on an
// anchored rubber cantilever with a large deflection (docs/ACCURACY.md).
#include <doctest/doctest.h>

#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {

struct Cantilever {
    TetMesh mesh;
    SceneDesc scene;
    std::vector<int> tip_nodes;
    int tip = 0;  // centre of the free end
    double length = 0;
    Eigen::Vector3d g{0, -9.81, 0};
    Eigen::Vector3d tip_force;  // total, spread over the end face nodes
    double dt = 0.01;
    int steps = 100;
};

// Rubber (E 1e5, nu 0.4, rho 1000) bar along x, anchored at x = 0, gravity and a downward end force.
Cantilever cantilever(double L, double tip_force_total) {
    Cantilever c;
    c.mesh = hmtest::box_mesh(12, 2, 2, L, 0.2, 0.2);
    c.length = L;
    c.scene = hmtest::one_region_scene(1e5, 0.4, 1000, 10);
    c.scene.anchors.push_back({{-1e-6, -1, -1}, {1e-6, 1, 1}});
    c.scene.simulation.alpha = 0.5;
    c.tip_force = Eigen::Vector3d(0, tip_force_total, 0);
    for (int i = 0; i < static_cast<int>(c.mesh.nodes.size()); ++i) {
        const auto& p = c.mesh.nodes[i];
        if (p.x() > L - 1e-9) {
            c.tip_nodes.push_back(i);
            if (std::abs(p.y() - 0.1) < 1e-9 && std::abs(p.z() - 0.1) < 1e-9) c.tip = i;
        }
    }
    return c;
}

metrics::Trajectory run_reference(const Cantilever& c) {
    std::vector<int32_t> tet_region(c.mesh.tets.size(), 0);
    auto desc = reference::CorotationalFem::from_scene(c.mesh, c.scene, tet_region);
    REQUIRE_MESSAGE(desc.is_ok(), desc.message());
    reference::CorotationalFem ref(c.mesh, *desc);
    REQUIRE(ref.status().is_ok());
    const int n = static_cast<int>(c.mesh.nodes.size());
    Eigen::VectorXd f(3 * n);
    for (int i = 0; i < n; ++i) f.segment<3>(3 * i) = ref.lumped_mass()[i] * c.g;
    for (int i : c.tip_nodes) f.segment<3>(3 * i) += c.tip_force / static_cast<double>(c.tip_nodes.size());
    metrics::Trajectory traj;
    for (int s = 0; s < c.steps; ++s) {
        REQUIRE(ref.step(c.dt, f).is_ok());
        traj.push_back(ref.node_positions());
    }
    return traj;
}

metrics::Trajectory run_reduced(const Cantilever& c, int modes, bool warping) {
    SceneDesc sc = c.scene;
    sc.regions[0].modes = modes;
    auto model = bake(c.mesh, nullptr, sc);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    const auto shared = std::make_shared<const Model>(std::move(model.value()));
    WorldDesc wd;
    wd.gravity = c.g;
    wd.threads = 1;
    World world(wd);
    BodyDesc bd;
    bd.alpha = c.scene.simulation.alpha;
    bd.warping = warping;
    auto body = world.create_body(shared, bd);
    REQUIRE(body.is_ok());
    metrics::Trajectory traj;
    std::vector<Eigen::Vector3d> x;
    for (int s = 0; s < c.steps; ++s) {
        for (int i : c.tip_nodes)
            REQUIRE(world.add_node_force(*body, i, c.tip_force / static_cast<double>(c.tip_nodes.size()))
                        .is_ok());
        REQUIRE(world.step(c.dt).is_ok());
        REQUIRE(world.node_positions(*body, x).is_ok());
        traj.push_back(x);
    }
    return traj;
}

}  // namespace

TEST_CASE(
    "accuracy: 50 modes beat 10 modes against the co-rotational reference on a large-deflection cantilever") {
    // 0.3 x 0.2 x 0.2 m rubber bar, gravity + 10 N down at the end: the end drops ~17% of the length.
    // (The brief's 1.0 m bar of this rubber sags past vertical under gravity alone; see the next test.)
    const Cantilever c = cantilever(0.3, -10.0);
    const auto ref = run_reference(c);
    double defl = 0;
    for (const auto& fr : ref) defl = std::max(defl, (fr[c.tip] - c.mesh.nodes[c.tip]).norm());
    const double diag = metrics::bbox_diagonal(c.mesh.nodes);
    auto err = [&](int k, bool warping) {
        auto e = metrics::trajectory_error(run_reduced(c, k, warping), ref, diag);
        REQUIRE(e.is_ok());
        return *e;
    };
    const auto e10 = err(10, true), e50 = err(50, true), lin50 = err(50, false), lin10 = err(10, false);
    MESSAGE("cantilever 0.3 m, end deflection "
            << 100 * defl / c.length << "% of the length; RMS node error over " << c.steps
            << " steps (mean / max over frames, % of the bbox diagonal):");
    MESSAGE("  warping, 10 modes: " << 100 * e10.mean_rms << " / " << 100 * e10.max_rms);
    MESSAGE("  warping, 50 modes: " << 100 * e50.mean_rms << " / " << 100 * e50.max_rms);
    MESSAGE("  linear,  10 modes: " << 100 * lin10.mean_rms << " / " << 100 * lin10.max_rms);
    MESSAGE("  linear,  50 modes: " << 100 * lin50.mean_rms << " / " << 100 * lin50.max_rms);
    CHECK(defl > 0.1 * c.length);
    CHECK(e50.mean_rms < e10.mean_rms);
    CHECK(e50.max_max < e10.max_max);
    CHECK(e50.mean_rms <
          lin50.mean_rms);        // modal warping is closer to the co-rotational solution than linear modes
    CHECK(e50.mean_rms < 0.002);  // measured 0.077% of the diagonal
}

TEST_CASE("accuracy: 1.0 m rubber cantilever (sags past vertical): warping still far better than linear") {
    const Cantilever c = cantilever(1.0, -5.0);
    const auto ref = run_reference(c);
    const double diag = metrics::bbox_diagonal(c.mesh.nodes);
    double defl = 0;
    for (const auto& fr : ref) defl = std::max(defl, (fr[c.tip] - c.mesh.nodes[c.tip]).norm());
    auto e = metrics::trajectory_error(run_reduced(c, 50, true), ref, diag);
    auto l = metrics::trajectory_error(run_reduced(c, 50, false), ref, diag);
    auto e10 = metrics::trajectory_error(run_reduced(c, 10, true), ref, diag);
    REQUIRE(e.is_ok());
    REQUIRE(l.is_ok());
    REQUIRE(e10.is_ok());
    MESSAGE("cantilever 1.0 m, end displacement "
            << 100 * defl / c.length << "% of the length; RMS node error mean "
            << "(% of diagonal): warping 10 modes " << 100 * e10->mean_rms << ", 50 modes "
            << 100 * e->mean_rms << "; linear 50 modes " << 100 * l->mean_rms);
    CHECK(defl > 1.0 * c.length);
    CHECK(e->mean_rms < 0.5 * l->mean_rms);
}
