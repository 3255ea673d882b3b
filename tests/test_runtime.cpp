// Runtime: reduced dynamics against a full-space solver, rigid regions, fortified
// boundary, integrator energy behaviour, constraints, extremes, bad input.
#include <doctest/doctest.h>

#include <Eigen/Dense>

#include "hybridmodal/fem.hpp"
#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {

ModelPtr share(Result<Model> m) {
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    return std::make_shared<const Model>(std::move(m.value()));
}

using hmtest::hybrid_bar_scene;

double max_pairwise_distortion(const std::vector<Eigen::Vector3d>& X, const std::vector<Eigen::Vector3d>& x) {
    double worst = 0;
    for (size_t i = 0; i < X.size(); ++i)
        for (size_t j = i + 1; j < X.size(); ++j) {
            const double d0 = (X[i] - X[j]).norm();
            worst = std::max(worst, std::abs((x[i] - x[j]).norm() - d0) / d0);
        }
    return worst;
}

}  // namespace

TEST_CASE("all modes, warping off: the trajectory equals a full-space backward-Euler solve") {
    const auto mesh = hmtest::box_mesh(4, 1, 1, 0.8, 0.2, 0.2);
    for (bool lumped : {false, true}) {
        auto scene = hmtest::one_region_scene(2e5, 0.35, 1000, 0, true);
        scene.lumped_mass = lumped;
        Box anchor{{-0.01, -1, -1}, {0.01, 1, 1}};
        scene.anchors.push_back(anchor);
        const auto model = share(bake(mesh, nullptr, scene));
        const double alpha = 0.3, beta = 1e-4, h = 1e-3;
        const Eigen::Vector3d g(0, -9.81, 0);
        WorldDesc wd;
        wd.gravity = g;
        World world(wd);
        BodyDesc bd;
        bd.warping = false;
        bd.alpha = alpha;
        bd.beta = beta;
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        reference::LinearFem::Desc rd;
        rd.E.assign(mesh.tets.size(), 2e5);
        rd.nu.assign(mesh.tets.size(), 0.35);
        rd.rho.assign(mesh.tets.size(), 1000);
        rd.lumped = lumped;
        rd.alpha = alpha;
        rd.beta = beta;
        for (const auto& p : mesh.nodes) rd.anchored.push_back(anchor.contains(p));
        reference::LinearFem ref(mesh, rd);
        const int tip = static_cast<int>(mesh.nodes.size()) - 1;
        const Eigen::Vector3d push(0.5, 2.0, -1.0);
        double worst = 0, scale = 0;
        std::vector<Eigen::Vector3d> x;
        for (int step = 0; step < 200; ++step) {
            Eigen::VectorXd f(3 * mesh.nodes.size());
            for (size_t i = 0; i < mesh.nodes.size(); ++i) f.segment<3>(3 * i) = ref.lumped_mass()[i] * g;
            if (step < 100) {
                f.segment<3>(3 * tip) += push;
                REQUIRE(world.add_node_force(*body, tip, push).is_ok());
            }
            ref.step(h, f);
            REQUIRE(world.step(h).is_ok());
            REQUIRE(world.node_positions(*body, x).is_ok());
            for (size_t i = 0; i < mesh.nodes.size(); ++i) {
                const Eigen::Vector3d ur = ref.displacement().segment<3>(3 * i);
                worst = std::max(worst, (x[i] - mesh.nodes[i] - ur).norm());
                scale = std::max(scale, ur.norm());
            }
        }
        CHECK(scale > 1e-4);
        CHECK(worst <= 1e-8 * scale);
    }
}

TEST_CASE("a rigid region stays rigid at 10, 90, 180 and 350 degrees (and past 2 pi)") {
    const auto mesh = hmtest::box_mesh(6, 2, 2, 1.0, 0.3, 0.2);
    const auto model = share(bake(mesh, nullptr, hybrid_bar_scene(20, 2, 0.5, false)));
    const auto& R = model->regions[1];
    REQUIRE(R.kind == RegionKind::Rigid);
    World world;
    auto body = world.create_body(model);
    REQUIRE(body.is_ok());
    auto g = hmtest::rng();
    std::normal_distribution<double> n(0, 1);
    std::vector<Eigen::Vector3d> X;
    for (int gi : R.nodes) X.push_back(model->rest_positions[gi]);
    for (double deg : {10.0, 90.0, 180.0, 350.0, 725.0}) {
        Eigen::Vector3d axis(n(g), n(g), n(g));
        axis.normalize();
        const Eigen::Vector3d w = deg * M_PI / 180 * axis;
        // rotational coordinates: rot * q = w; translations random
        const Eigen::MatrixXd rot = R.psi.topRows(3);
        Eigen::VectorXd qr = rot.completeOrthogonalDecomposition().solve(w);
        Eigen::VectorXd trans(6);
        for (int i = 0; i < 6; ++i) trans[i] = 0.1 * n(g);
        const Eigen::MatrixXd N = rot.fullPivLu().kernel();
        qr += N * (N.transpose() * trans);
        Eigen::VectorXd q = Eigen::VectorXd::Zero(model->total_modes), v = q;
        q.segment(R.offset, 6) = qr;
        REQUIRE(world.set_state(*body, q, v).is_ok());
        std::vector<double> cp;
        reconstruct_copies(*model, q.data(), true, cp);
        std::vector<Eigen::Vector3d> x;
        for (int i = 0; i < R.local_nodes(); ++i) x.emplace_back(cp[3 * (R.copy_offset + i)], cp[3 * (R.copy_offset + i) + 1], cp[3 * (R.copy_offset + i) + 2]);
        CHECK(max_pairwise_distortion(X, x) < 1e-6);
        auto st = world.stats(*body);
        CHECK(st->rigid_distortion < 1e-6);
        // and it really rotated by the requested angle: R(w) maps rest edges to deformed edges
        const Eigen::Matrix3d Rw = warp::R<double>(w);
        CHECK(((x[1] - x[0]) - Rw * (X[1] - X[0])).norm() < 1e-9);
    }
}

TEST_CASE("fortified boundary: constrained interface nodes agree exactly over a twisting, dragged run") {
    const auto mesh = hmtest::box_mesh(10, 2, 2, 1.0, 0.2, 0.2);
    const auto model = share(bake(mesh, nullptr, hybrid_bar_scene(30, 3)));
    World world;
    auto body = world.create_body(model);
    REQUIRE(body.is_ok());
    auto oc = world.add_region_orientation_constraint(*body, 1, Eigen::Vector3d::Zero());
    REQUIRE(oc.is_ok());
    const auto& I = model->interfaces[0];
    double worst = 0;
    for (int step = 1; step <= 400; ++step) {
        const double t = step * 0.005;
        REQUIRE(world.set_constraint_target(*oc, Eigen::Vector3d(std::min(1.0, t) * M_PI, 0, 0)).is_ok());
        REQUIRE(world.step(0.005).is_ok());
        Eigen::VectorXd q, v;
        REQUIRE(world.get_state(*body, q, v).is_ok());
        std::vector<double> cp;
        reconstruct_copies(*model, q.data(), true, cp);
        for (int c : I.constrained) {
            const int a = model->regions[I.region_a].copy_offset + I.local_a[c];
            const int b = model->regions[I.region_b].copy_offset + I.local_b[c];
            for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(cp[3 * a + k] - cp[3 * b + k]));
        }
    }
    CHECK(worst < 1e-9);
}

TEST_CASE("hybrid bar2, 50 modes: boundary deviation stays within 0.5% of the model size over 10,000 steps") {
    auto mesh = read_tet_mesh(hmtest::path_in(HM_MESH_DATA, "bar2.node"));
    REQUIRE_MESSAGE(mesh.is_ok(), mesh.message());
    auto scene = hybrid_bar_scene(50, -1, 0.3);
    scene.anchors = {{{-0.51, -1, -1}, {-0.49, 1, 1}}};
    const auto model = share(bake(*mesh, nullptr, scene));
    World world;
    BodyDesc bd;
    bd.alpha = 0.5;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    auto oc = world.add_region_orientation_constraint(*body, 1, Eigen::Vector3d::Zero());
    double worst = 0;
    for (int step = 1; step <= 10000; ++step) {
        const double t = step / 60.0;
        REQUIRE(world.set_constraint_target(*oc, Eigen::Vector3d(0.8 * std::sin(t), 0.3 * std::sin(0.7 * t), 0)).is_ok());
        REQUIRE(world.step(1.0 / 60).is_ok());
        if (step % 10 == 0) worst = std::max(worst, world.stats(*body)->boundary_deviation);
    }
    const double rel = worst / model->bbox_diagonal;
    MESSAGE("bar2 hybrid, 50 modes, cap " << model->interfaces[0].constrained.size() << " of "
                                           << model->interfaces[0].nodes.size() << ": max boundary deviation "
                                           << 100 * rel << "% of the bbox diagonal");
    CHECK(rel < 0.005);
}

TEST_CASE("Newmark: undamped, unforced energy drift below 1e-6 over 10,000 steps (2e-5 with exact rigid kinematics); backward Euler never gains energy") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    const auto model = share(bake(mesh, nullptr, hybrid_bar_scene(24, 2)));
    auto g = hmtest::rng();
    std::normal_distribution<double> n(0, 1);
    Eigen::VectorXd v0(model->total_modes);
    for (int i = 0; i < v0.size(); ++i) v0[i] = 0.01 * n(g);
    // start consistent with the boundary constraints: remove the constrained directions
    v0 -= model->boundary_G.transpose() * (model->boundary_G * v0);
    // The paper's rigid kinematics keep the reduced system linear: Newmark conserves its energy
    // to rounding. Exact rigid kinematics add the explicit Euler-Poincare term and the SE(3)
    // pose update (docs/RUNTIME.md): measured 5.5e-6 here, bounded by 2e-5.
    for (auto in_kin : {std::pair{Integrator::Newmark, RigidKinematics::Warped}, std::pair{Integrator::Newmark, RigidKinematics::Exact},
                           std::pair{Integrator::BackwardEuler, RigidKinematics::Warped}, std::pair{Integrator::BackwardEuler, RigidKinematics::Exact}}) {
        const Integrator in = in_kin.first;  // not a structured binding: clang 14 cannot capture one
        const RigidKinematics kin = in_kin.second;
        WorldDesc wd;
        wd.gravity.setZero();
        World world(wd);
        BodyDesc bd;
        bd.integrator = in;
        bd.rigid_kinematics = kin;
        auto body = world.create_body(model, bd);
        REQUIRE(world.set_state(*body, Eigen::VectorXd::Zero(v0.size()), v0).is_ok());
        auto energy = [&] {
            auto s = world.stats(*body);
            return s->kinetic_energy + s->elastic_energy;
        };
        const double e0 = energy();
        double prev = e0, maxdrift = 0;
        bool increased = false;
        for (int step = 0; step < 10000; ++step) {
            REQUIRE(world.step(1e-3).is_ok());
            const double e = energy();
            maxdrift = std::max(maxdrift, std::abs(e - e0) / e0);
            if (e > prev * (1 + 1e-12)) increased = true;
            prev = e;
        }
        if (in == Integrator::Newmark) {
            MESSAGE("Newmark relative energy drift over 10,000 steps (" << std::string(kin == RigidKinematics::Exact ? "exact" : "warped")
                                                                     << " rigid kinematics): " << maxdrift);
            CHECK(maxdrift < (kin == RigidKinematics::Exact ? 2e-5 : 1e-6));
        } else {
            CHECK(!increased);
            CHECK(prev < e0);
        }
    }
}

TEST_CASE("position constraints: a hard drag reaches its target; soft pulls toward it; removable at any frame") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(1e5, 0.4, 1000, 30);
    scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    const auto m = share(bake(mesh, nullptr, scene));
    World world;
    auto body = world.create_body(m);
    const int tip = static_cast<int>(mesh.nodes.size()) - 1;
    const Eigen::Vector3d target = mesh.nodes[tip] + Eigen::Vector3d(-0.1, 0.3, 0.0);
    auto c = world.add_position_constraint(*body, tip, target);
    REQUIRE(c.is_ok());
    std::vector<Eigen::Vector3d> x;
    for (int i = 0; i < 200; ++i) REQUIRE(world.step(0.01).is_ok());
    REQUIRE(world.node_positions(*body, x).is_ok());
    const double err = (x[tip] - target).norm();
    const double res = world.stats(*body)->constraint_residual;
    // The hard rows are iterated until the reconstructed node misses its target by at most
    // BodyDesc::constraint_tolerance of the bbox diagonal (docs/RUNTIME.md), and the body
    // reports that reconstructed miss.
    const double tol = BodyDesc{}.constraint_tolerance * m->bbox_diagonal;
    MESSAGE("hard drag: residual " << res << ", tip error " << err << " m, tolerance " << tol << " m");
    CHECK(res <= tol);
    CHECK(err <= tol);
    CHECK(std::abs(err - res) <= 1e-12);
    REQUIRE(world.remove_constraint(*c).is_ok());
    CHECK(!world.is_valid(*c));
    CHECK(!world.remove_constraint(*c).is_ok());
    auto s = world.add_position_constraint(*body, tip, target, 1e5);  // [N/m]
    REQUIRE(s.is_ok());
    for (int i = 0; i < 50; ++i) REQUIRE(world.step(0.01).is_ok());
    REQUIRE(world.node_positions(*body, x).is_ok());
    const double soft_err = (x[tip] - target).norm();
    MESSAGE("soft pull (1e5 N/m) after 0.5 s: tip " << soft_err << " m off the target");
    // Measured 2.5 mm: the spring holds the tip against the bar's pull back to rest (without it
    // the tip would spring back by ~0.3 m in these 0.5 s).
    CHECK(soft_err < 5e-3);
}

TEST_CASE("conflicting and excess constraints give a least-squares answer, never NaN") {
    const auto mesh = hmtest::box_mesh(6, 1, 1, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(1e5, 0.4, 1000, 8);
    const auto m = share(bake(mesh, nullptr, scene));
    World world;
    auto body = world.create_body(m);
    // two hard constraints pulling one node to two places, plus more rows than the 8 DOFs
    REQUIRE(world.add_position_constraint(*body, 0, Eigen::Vector3d(0, 0, 0)).is_ok());
    REQUIRE(world.add_position_constraint(*body, 0, Eigen::Vector3d(0.5, 0, 0)).is_ok());
    for (int n = 1; n < 6; ++n) REQUIRE(world.add_position_constraint(*body, n * 3, m->rest_positions[n * 3]).is_ok());
    for (int i = 0; i < 20; ++i) REQUIRE(world.step(0.01).is_ok());
    auto st = world.stats(*body);
    CHECK(std::isfinite(st->constraint_residual));
    CHECK(st->constraint_residual > 0.1);  // the conflict is reported
    std::vector<Eigen::Vector3d> x;
    REQUIRE(world.node_positions(*body, x).is_ok());
    for (const auto& p : x) CHECK(p.allFinite());
}

TEST_CASE("extremes stay finite and sensible") {
    const auto mesh = hmtest::box_mesh(6, 1, 1, 1.0, 0.2, 0.2);
    auto run = [&](const SceneDesc& s, double dt, int steps, double force, Integrator in = Integrator::BackwardEuler,
                   bool warping = true) {
        const auto m = share(bake(mesh, nullptr, s));
        World world;
        BodyDesc bd;
        bd.integrator = in;
        bd.warping = warping;
        auto body = world.create_body(m, bd);
        REQUIRE(body.is_ok());
        for (int i = 0; i < steps; ++i) {
            if (force != 0)
                REQUIRE(world.add_node_force(*body, static_cast<int>(mesh.nodes.size()) - 1, Eigen::Vector3d(0, force, 0)).is_ok());
            REQUIRE(world.step(dt).is_ok());
        }
        std::vector<Eigen::Vector3d> x;
        REQUIRE(world.node_positions(*body, x).is_ok());
        for (const auto& p : x) REQUIRE(p.allFinite());
        auto st = world.stats(*body);
        REQUIRE(std::isfinite(st->kinetic_energy + st->elastic_energy));
        return x;
    };
    auto anchored = [](SceneDesc s) {
        s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
        return s;
    };
    for (double nu : {0.0, 0.25, 0.499}) run(anchored(hmtest::one_region_scene(1e5, nu, 1000, 12)), 0.01, 50, 0);
    for (double E : {1e2, 1e11}) {
        const auto x = run(anchored(hmtest::one_region_scene(E, 0.3, 1000, 12)), 0.01, 50, 0);
        double moved = 0;
        for (size_t i = 0; i < x.size(); ++i) moved = std::max(moved, (x[i] - mesh.nodes[i]).norm());
        MESSAGE("E " << E << ": max node displacement after 0.5 s under gravity " << moved << " m");
        // E 1e11: a 1 m steel-stiff bar sags q L^4 / (8 EI) = 3.7e-6 m (docs/BEAM.md; at most twice
        // that dynamically, and the coarse mesh is stiffer); E 1e2 (100 Pa) collapses.
        if (E > 1e10) CHECK(moved < 1e-5);
        else CHECK(moved > 0.1);
    }
    for (double dt : {1e-5, 0.1}) run(anchored(hmtest::one_region_scene(1e5, 0.3, 1000, 12)), dt, 30, 0);
    for (Integrator in : {Integrator::BackwardEuler, Integrator::Newmark}) {
        // 1 MN on the soft bar's tip: without warping pushed hard, moved, still finite; with warping
        // refused up front (past what warping carries; test_force_projection.cpp), nothing changed.
        const auto x = run(anchored(hmtest::one_region_scene(1e5, 0.3, 1000, 12)), 0.01, 30, 1e6, in, false);
        CHECK((x.back() - mesh.nodes.back()).norm() > 0.1);
        const auto m = share(bake(mesh, nullptr, anchored(hmtest::one_region_scene(1e5, 0.3, 1000, 12))));
        World world;
        auto body = world.create_body(m);
        REQUIRE(body.is_ok());
        CHECK_FALSE(world.add_node_force(*body, static_cast<int>(mesh.nodes.size()) - 1, Eigen::Vector3d(0, 1e6, 0)).is_ok());
    }
    // a rigid region touching the deformable one at a single node, and zero constrained nodes
    {
        TetMesh two;
        two.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-1, 0.2, 0.1}, {-0.5, 1, 0.3}, {-0.4, 0.1, 1.1}};
        two.tets = {{0, 1, 2, 3}, {0, 4, 5, 6}};
        if (fem::tet_volume({two.nodes[0], two.nodes[4], two.nodes[5], two.nodes[6]}) < 0) std::swap(two.tets[1][2], two.tets[1][3]);
        two.tet_attribute = {0, 0};
        auto s = hybrid_bar_scene(6, -1, 0, false);
        s.regions[1].select.box = {{-2, -2, -2}, {-0.01, 2, 2}};
        s.regions[0].select.type = RegionSelect::Type::Rest;
        for (int cap : {-1, 0}) {
            s.max_constrained_nodes = cap;
            const auto m = share(bake(two, nullptr, s));
            REQUIRE(m->interfaces.size() == 1);
            CHECK(m->interfaces[0].nodes.size() == 1);
            World world;
            auto b = world.create_body(m);
            for (int i = 0; i < 50; ++i) REQUIRE(world.step(0.01).is_ok());
            std::vector<Eigen::Vector3d> x;
            REQUIRE(world.node_positions(*b, x).is_ok());
            for (const auto& p : x) CHECK(p.allFinite());
        }
    }
}

TEST_CASE("bad input: NaN/Inf, unknown handles, wrong sizes -> clear errors, world unchanged") {
    const auto mesh = hmtest::box_mesh(3, 1, 1, 1.0, 0.3, 0.3);
    const auto m = share(bake(mesh, nullptr, hmtest::one_region_scene(1e5, 0.3, 1000, 8)));
    World world;
    auto body = world.create_body(m);
    REQUIRE(world.step(0.01).is_ok());
    Eigen::VectorXd q0, v0, q1, v1;
    REQUIRE(world.get_state(*body, q0, v0).is_ok());
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    auto e1 = world.add_node_force(*body, 0, Eigen::Vector3d(nan, 0, 0));
    CHECK(e1.message().find("non-finite force on node 0") != std::string::npos);
    CHECK(world.add_node_force(*body, 9999, Eigen::Vector3d::Zero()).message().find("node 9999 out of range") != std::string::npos);
    CHECK(!world.add_position_constraint(*body, 0, Eigen::Vector3d(inf, 0, 0)).is_ok());
    CHECK(!world.add_region_orientation_constraint(*body, 5, Eigen::Vector3d::Zero()).is_ok());
    CHECK(!world.step(nan).is_ok());
    CHECK(!world.step(-1).is_ok());
    CHECK(!world.step(0).is_ok());
    CHECK(!world.set_state(*body, Eigen::VectorXd::Zero(3), v0).is_ok());
    // A finite but absurd state (nodes moved by ~1e200 m) is refused up front, not left to make
    // the reconstruction NaN; so is a velocity that would get there at once. A large but
    // meaningful one (a displacement of a few body sizes) is accepted.
    {
        const Eigen::VectorXd huge = Eigen::VectorXd::Constant(q0.size(), 1e200);
        const auto e = world.set_state(*body, huge, v0);
        CHECK_FALSE(e.is_ok());
        CHECK(e.message().find("bounding-box diagonals") != std::string::npos);
        CHECK_FALSE(world.set_state(*body, q0, huge).is_ok());
        hm::World w2;
        auto b2 = w2.create_body(world.model(*body));
        REQUIRE(b2.is_ok());
        Eigen::VectorXd big = q0;
        big.setConstant(1.0);  // unit modal coordinates: O(1/sqrt(mass)) metres per mode
        REQUIRE(w2.set_state(*b2, big, v0).is_ok());
        REQUIRE(w2.step(0.01).is_ok());
        std::vector<Eigen::Vector3d> x;
        REQUIRE(w2.node_positions(*b2, x).is_ok());
        for (const auto& p : x) CHECK(p.allFinite());
    }
    BodyId bogus{42, 7};
    CHECK(world.add_node_force(bogus, 0, Eigen::Vector3d::Zero()).message().find("unknown or destroyed body handle") != std::string::npos);
    REQUIRE(world.get_state(*body, q1, v1).is_ok());
    CHECK(q1 == q0);
    CHECK(v1 == v0);
    // a destroyed handle is stale even when its slot is reused
    const BodyId old = *body;
    REQUIRE(world.destroy_body(old).is_ok());
    auto again = world.create_body(m);
    CHECK(again->index == old.index);
    CHECK(!world.is_valid(old));
    CHECK(!world.destroy_body(old).is_ok());
    CHECK(world.is_valid(*again));
}

TEST_CASE("parallel stepping gives the same result as serial stepping, and bodies share one model") {
    const auto mesh = hmtest::box_mesh(6, 1, 1, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(1e5, 0.4, 1000, 16);
    scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    const auto m = share(bake(mesh, nullptr, scene));
    auto run = [&](int threads) {
        WorldDesc wd;
        wd.threads = threads;
        World w(wd);
        std::vector<BodyId> ids;
        for (int b = 0; b < 5; ++b) {
            BodyDesc bd;
            bd.transform.translation() = Eigen::Vector3d(b, 0, 0);
            bd.transform.linear() = Eigen::AngleAxisd(0.3 * b, Eigen::Vector3d::UnitZ()).toRotationMatrix();
            ids.push_back(*w.create_body(m, bd));
        }
        for (int i = 0; i < 50; ++i) {
            REQUIRE(w.add_node_force(ids[2], 20, Eigen::Vector3d(0, 0, 1)).is_ok());
            REQUIRE(w.step(0.01).is_ok());
        }
        std::vector<Eigen::VectorXd> out;
        for (auto id : ids) {
            Eigen::VectorXd q, v;
            REQUIRE(w.get_state(id, q, v).is_ok());
            out.push_back(q);
        }
        return out;
    };
    const auto a = run(1), b = run(2);
    for (size_t i = 0; i < a.size(); ++i) CHECK(a[i] == b[i]);
    CHECK(m.use_count() == 1);
}
