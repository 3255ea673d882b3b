// Soft position constraints of the full-space reference (CorotationalFem::add_soft_constraint)
// and of the runtime (World::add_position_constraint with k > 0):
// a zero-length spring k [N/m] from a node to a target, integrated implicitly.
//  * statics: a free body hanging from one soft constraint under gravity settles with the
//    node below its target by exactly M g / k (the spring carries the whole weight: the
//    elastic forces sum to zero), for k = 1e3 and 1e9 N/m (the stiff one is stable at
//    h = 0.01 s only because the spring is implicit);
//  * the step is backward Euler in the spring too: re-running the step without the spring,
//    with the end-of-step spring force -k (x1 - p) applied as an external force, lands on
//    the same x1;
//  * bad arguments are refused and change nothing; on an anchored node it does nothing;
//  * the runtime's soft row is the same spring in N/m: a hung reduced body stretches it by M g / k.
#include <doctest/doctest.h>

#include "hybridmodal/hybridmodal.hpp"
#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

using namespace hm;
using reference::CorotationalFem;

namespace {

CorotationalFem::Desc soft_desc(const TetMesh& mesh, double E, double rho, double alpha) {
    CorotationalFem::Desc d;
    d.E.assign(mesh.tets.size(), E);
    d.nu.assign(mesh.tets.size(), 0.3);
    d.rho.assign(mesh.tets.size(), rho);
    d.alpha = alpha;
    return d;
}

Eigen::VectorXd gravity_force(const CorotationalFem& f, const Eigen::Vector3d& g) {
    Eigen::VectorXd out(f.positions().size());
    for (int i = 0; i < f.lumped_mass().size(); ++i) out.segment<3>(3 * i) = f.lumped_mass()[i] * g;
    return out;
}

}  // namespace

TEST_CASE("reference soft constraint: a free body hanging from it stretches the spring by M g / k") {
    // Box 0.2 x 0.1 x 0.1 m, rho 1000 (M = 2 kg), E 1e5 Pa, alpha 4 /s; hung by its corner node 0.
    const TetMesh mesh = hmtest::box_mesh(4, 2, 2, 0.2, 0.1, 0.1);
    const Eigen::Vector3d g(0, -9.81, 0);
    for (double k : {1e3, 1e9}) {
        CorotationalFem f(mesh, soft_desc(mesh, 1e5, 1000, 4.0));
        REQUIRE(f.status());
        const double M = f.lumped_mass().sum();
        CHECK(M == doctest::Approx(2.0).epsilon(1e-12));
        const Eigen::Vector3d p = mesh.nodes[0];
        auto id = f.add_soft_constraint(0, p, k);
        REQUIRE(id.is_ok());
        const Eigen::VectorXd fg = gravity_force(f, g);
        for (int s = 0; s < 1500; ++s) REQUIRE(f.step(0.01, fg));  // 15 s: settled (e^-30)
        const Eigen::Vector3d stretch = f.positions().segment<3>(0) - p;
        const Eigen::Vector3d expect = M * g / k;
        MESSAGE("k " << k << " N/m: stretch " << stretch.transpose() << " m, M g / k " << expect.transpose());
        CHECK((stretch - expect).norm() < 1e-6 * expect.norm());
        CHECK((f.soft_force(*id) + M * g).norm() < 1e-6 * M * g.norm());
        CHECK(f.velocity().norm() < 1e-8);
    }
}

TEST_CASE("reference soft constraint: implicit (backward Euler) in the spring force") {
    const TetMesh mesh = hmtest::box_mesh(4, 2, 2, 0.2, 0.1, 0.1);
    CorotationalFem::Desc d = soft_desc(mesh, 1e5, 1000, 0.5);
    d.anchored.assign(mesh.nodes.size(), 0);
    for (size_t i = 0; i < mesh.nodes.size(); ++i)
        if (mesh.nodes[i].x() < 1e-9) d.anchored[i] = 1;  // clamped at x = 0
    CorotationalFem a(mesh, d), b(mesh, d);
    REQUIRE(a.status());
    REQUIRE(b.status());
    int tip = 0;
    for (size_t i = 0; i < mesh.nodes.size(); ++i)
        if (mesh.nodes[i].x() > mesh.nodes[tip].x() + 1e-12) tip = static_cast<int>(i);
    const Eigen::Vector3d p = mesh.nodes[tip] + Eigen::Vector3d(0.01, 0.05, -0.02);
    const double k = 2e4, h = 0.01;
    REQUIRE(a.add_soft_constraint(tip, p, k).is_ok());
    const Eigen::VectorXd f0 = gravity_force(a, Eigen::Vector3d(0, -9.81, 0));
    for (int s = 0; s < 20; ++s) REQUIRE(a.step(h, f0));  // a moving, deformed state
    const Eigen::VectorXd x0 = a.positions(), v0 = a.velocity();
    b.set_state(x0, v0);
    REQUIRE(a.step(h, f0));
    const Eigen::Vector3d x1 = a.positions().segment<3>(3 * tip);
    Eigen::VectorXd f1 = f0;
    f1.segment<3>(3 * tip) += -k * (x1 - p);  // the end-of-step spring force as an external force
    REQUIRE(b.step(h, f1));
    const double diff = (a.positions() - b.positions()).norm();
    // The spring force of the start of the step (explicit) lands elsewhere: the check can tell.
    CorotationalFem c(mesh, d);
    REQUIRE(c.status());
    c.set_state(x0, v0);
    Eigen::VectorXd fx = f0;
    fx.segment<3>(3 * tip) += -k * (x0.segment<3>(3 * tip) - p);
    REQUIRE(c.step(h, fx));
    const double explicit_diff = (a.positions() - c.positions()).norm();
    MESSAGE("tip moved " << (x1 - x0.segment<3>(3 * tip)).norm() << " m this step; implicit replay differs by " << diff
                         << " m, explicit by " << explicit_diff << " m");
    CHECK(diff < 1e-12);
    CHECK(explicit_diff > 1e6 * diff);
    CHECK(explicit_diff > 1e-6);
}

TEST_CASE("reference soft constraint: bad arguments are refused; an anchored node stays put") {
    const TetMesh mesh = hmtest::box_mesh(2, 1, 1, 0.2, 0.1, 0.1);
    CorotationalFem::Desc d = soft_desc(mesh, 1e5, 1000, 0);
    d.anchored.assign(mesh.nodes.size(), 0);
    d.anchored[0] = 1;
    CorotationalFem f(mesh, d);
    REQUIRE(f.status());
    const Eigen::Vector3d p(0, 1, 0);
    const int n = static_cast<int>(mesh.nodes.size());
    auto bad_node = f.add_soft_constraint(n, p, 1e3);
    CHECK(!bad_node.is_ok());
    CHECK(bad_node.message().find("node " + std::to_string(n) + " is not a node") != std::string::npos);
    CHECK(!f.add_soft_constraint(-1, p, 1e3).is_ok());
    CHECK(!f.add_soft_constraint(1, p, 0.0).is_ok());
    CHECK(!f.add_soft_constraint(1, p, -5.0).is_ok());
    CHECK(!f.add_soft_constraint(1, p, std::nan("")).is_ok());
    CHECK(!f.add_soft_constraint(1, Eigen::Vector3d(0, std::nan(""), 0), 1e3).is_ok());
    CHECK(f.soft_constraints() == 0);
    auto id = f.add_soft_constraint(0, p, 1e6);  // anchored node: accepted, no effect
    REQUIRE(id.is_ok());
    CHECK(!f.set_soft_target(*id + 1, p));
    CHECK(!f.set_soft_target(*id, Eigen::Vector3d(std::nan(""), 0, 0)));
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(3 * n);
    for (int s = 0; s < 10; ++s) REQUIRE(f.step(0.01, zero));
    CHECK(f.positions() == f.rest_positions());  // no gravity, the only spring on the anchor
}

TEST_CASE("soft position constraint: the runtime's stiffness is N/m too (a hung body stretches it by M g / k)") {
    // The reference's spring and the runtime's soft row (World::add_position_constraint, k > 0)
    // are the same spring: a free 2 kg box (E 1e5 Pa, 12 modes, alpha 4 /s) hung by its
    // top-centre node (straight above the centre of mass) at dt 0.02 s settles with the node
    // M g / k below the target in the reduced model as in the reference (measured: the reduced
    // node 6e-5 of the stretch off, the reference 1e-14).
    const TetMesh mesh = hmtest::box_mesh(4, 2, 2, 0.2, 0.1, 0.1);
    SceneDesc s = hmtest::one_region_scene(1e5, 0.3, 1000, 12);
    s.simulation.alpha = 4.0;
    const auto model = hmtest::share(hm::bake(mesh, nullptr, s));
    const Eigen::Vector3d top(0.1, 0.1, 0.05), g(0, -9.81, 0);
    int node = -1;
    for (size_t i = 0; i < model->rest_positions.size(); ++i)
        if ((model->rest_positions[i] - top).norm() < 1e-12) node = static_cast<int>(i);
    REQUIRE(node >= 0);
    const double k = 1e3, h = 0.02, M = model->frame_mass;
    CHECK(M == doctest::Approx(2.0).epsilon(1e-9));
    const Eigen::Vector3d expect = M * g / k;
    WorldDesc wd;
    wd.gravity = g;
    wd.threads = 1;
    World world(wd);
    BodyDesc bd;
    bd.alpha = 4.0;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    REQUIRE(world.add_position_constraint(*body, node, top, k).is_ok());
    for (int st = 0; st < 1000; ++st) REQUIRE(world.step(h));  // 20 s
    std::vector<Eigen::Vector3d> x;
    REQUIRE(world.node_positions(*body, x));
    const Eigen::Vector3d red = x[static_cast<size_t>(node)] - top;
    // The reference, same box, same spring, same step.
    CorotationalFem f(mesh, soft_desc(mesh, 1e5, 1000, 4.0));
    REQUIRE(f.status());
    REQUIRE(f.add_soft_constraint(node, top, k).is_ok());
    const Eigen::VectorXd fg = gravity_force(f, g);
    for (int st = 0; st < 1000; ++st) REQUIRE(f.step(h, fg));
    const Eigen::Vector3d ref = f.positions().segment<3>(3 * node) - top;
    MESSAGE("M g / k " << expect.transpose() << " m; reduced node - target " << red.transpose() << "; reference "
                       << ref.transpose());
    CHECK((ref - expect).norm() < 1e-6 * expect.norm());
    CHECK((red - expect).norm() < 1e-3 * expect.norm());
}
