// Hard position constraints under modal warping (the Gauss-Newton solve of
// src/runtime/step.cpp), the true constraint residual, and models that cannot move
// (docs/RUNTIME.md, docs/STABILITY.md).
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cstdio>
#include <random>

#include "test_util.hpp"

using namespace hm;

namespace {

using hmtest::share;


Eigen::Vector3d random_axis(std::mt19937_64& g) {
    std::normal_distribution<double> n(0, 1);
    Eigen::Vector3d a(n(g), n(g), n(g));
    return a.normalized();
}

// Nearest input node to p.
int node_near(const Model& m, const Eigen::Vector3d& p) {
    int best = 0;
    for (int i = 0; i < static_cast<int>(m.rest_positions.size()); ++i)
        if ((m.rest_positions[i] - p).norm() < (m.rest_positions[best] - p).norm()) best = i;
    return best;
}

// sqrt(sum_i |x(node_i) - target_i|^2) from the world's reconstructed node positions.
double reconstructed_miss(World& w, BodyId b, const std::vector<int>& nodes, const std::vector<Eigen::Vector3d>& targets) {
    std::vector<Eigen::Vector3d> x;
    REQUIRE(w.node_positions(b, x).is_ok());
    double r2 = 0;
    for (size_t i = 0; i < nodes.size(); ++i) r2 += (x[nodes[i]] - targets[i]).squaredNorm();
    return std::sqrt(r2);
}

// An anchored 1.0 x 0.2 x 0.2 m bar (8 x 2 x 2 cells), one deformable region.
ModelPtr anchored_bar(int modes) {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    auto s = hmtest::one_region_scene(1e6, 0.45, 1000, modes);
    s.anchors.push_back({{-1e-6, -1, -1}, {1e-6, 1, 1}});
    return share(bake(mesh, nullptr, s));
}

}  // namespace

TEST_CASE("warping: dW/dw matches central differences of W(w) uL on both sides of the series switch") {
    auto g = hmtest::rng("dW/dw");
    std::normal_distribution<double> n(0, 1);
    const double ts = warp::series_switch<double>();
    double worst = 0;
    for (double t : {0.0, 1e-6, 0.1, 0.3, ts - 1e-9, ts, ts + 1e-9, 0.9, 2.0, 3.1, 5.0, 9.0})
        for (int trial = 0; trial < 5; ++trial) {
            const Eigen::Vector3d w = t * random_axis(g), uL(n(g), n(g), n(g));
            const Eigen::Matrix3d D = warp::dW_dw<double>(w, uL);
            const double e = 1e-6;
            for (int c = 0; c < 3; ++c) {
                Eigen::Vector3d wp = w, wm = w;
                wp[c] += e, wm[c] -= e;
                const Eigen::Vector3d fd = (warp::apply_W<double>(wp, uL) - warp::apply_W<double>(wm, uL)) / (2 * e);
                worst = std::max(worst, (fd - D.col(c)).norm() / uL.norm());
            }
        }
    MESSAGE("max |dW/dw - central difference| / |uL| = " << worst);
    CHECK(worst < 1e-8);
    // The two branches of the derivative coefficients agree at the switch, and match the
    // closed forms a little below it (where the closed forms are still accurate to ~1e-12).
    CHECK(std::abs(warp::coef_da_over_t(std::nextafter(ts, 0.0)) - warp::coef_da_over_t(ts)) < 1e-14);
    CHECK(std::abs(warp::coef_db_over_t(std::nextafter(ts, 0.0)) - warp::coef_db_over_t(ts)) < 1e-14);
    const double t = 0.45;
    CHECK(warp::coef_da_over_t(t) == doctest::Approx((t * std::sin(t) - 2 * (1 - std::cos(t))) / std::pow(t, 4)).epsilon(1e-11));
    CHECK(warp::coef_db_over_t(t) ==
          doctest::Approx((t * (1 - std::cos(t)) - 3 * (t - std::sin(t))) / std::pow(t, 5)).epsilon(1e-9));
    CHECK(warp::coef_da_over_t(0.0) == doctest::Approx(-1.0 / 12));
    CHECK(warp::coef_db_over_t(0.0) == doctest::Approx(-1.0 / 60));
}

TEST_CASE("four hard drags turn the tip face of an anchored bar past 2 pi: finite, and the nodes stay on target") {
    // The atlas's face-twist case, with 4 of the 9 face nodes: warping must represent the twist,
    // and the constrained solve must put the reconstructed nodes where the targets are.
    const auto m = anchored_bar(40);
    World world(WorldDesc{Eigen::Vector3d::Zero(), nullptr, 1, {}});
    auto body = world.create_body(m);
    REQUIRE(body.is_ok());
    const Eigen::Vector3d c(1.0, 0.1, 0.1);
    std::vector<int> nodes;
    for (const auto& p : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 0.2, 0), Eigen::Vector3d(1, 0.2, 0.2), Eigen::Vector3d(1, 0, 0.2)})
        nodes.push_back(node_near(*m, p));
    std::vector<ConstraintId> cs;
    for (int n : nodes) cs.push_back(*world.add_position_constraint(*body, n, m->rest_positions[n]));
    const int steps = 300;
    const double total = 2.5 * M_PI, diag = m->bbox_diagonal;
    double worst_miss = 0, worst_report = 0, max_w = 0;
    int max_it = 0;
    std::vector<Eigen::Vector3d> targets(nodes.size());
    for (int s = 1; s <= steps; ++s) {
        const Eigen::Matrix3d R = Eigen::AngleAxisd(total * s / steps, Eigen::Vector3d::UnitX()).toRotationMatrix();
        for (size_t i = 0; i < nodes.size(); ++i) {
            targets[i] = c + R * (m->rest_positions[nodes[i]] - c);
            REQUIRE(world.set_constraint_target(cs[i], targets[i]).is_ok());
        }
        REQUIRE(world.step(0.01).is_ok());
        const auto st = world.stats(*body);
        REQUIRE(st.is_ok());
        REQUIRE(std::isfinite(st->kinetic_energy + st->elastic_energy));
        const double miss = reconstructed_miss(world, *body, nodes, targets);
        worst_miss = std::max(worst_miss, miss / diag);
        worst_report = std::max(worst_report, std::abs(st->constraint_residual - miss));
        max_w = std::max(max_w, st->max_modal_rotation);
        max_it = std::max(max_it, st->constraint_iterations);
    }
    MESSAGE("tip face turned 2.5 pi by 4 hard drags: max |w| " << max_w << " rad, worst true miss " << worst_miss
                                                               << " of the diagonal, at most " << max_it
                                                               << " passes per step, |reported - true| <= " << worst_report);
    CHECK(max_w > 2 * M_PI);  // the modes really carry the turn
    CHECK(worst_miss < 1e-3);
    CHECK(worst_report < 1e-9);
}

TEST_CASE("four hard drags carry a free box through a rigid turn past 2 pi about a random axis") {
    auto g = hmtest::rng("free box turn");
    const Eigen::Vector3d axis = random_axis(g);
    MESSAGE("axis " << axis.transpose());
    const auto mesh = hmtest::box_mesh(4, 2, 2, 0.6, 0.3, 0.2);
    const auto m = share(bake(mesh, nullptr, hmtest::one_region_scene(2e5, 0.4, 1000, 16)));
    REQUIRE(m->floating);
    World world;  // with gravity: the drags hold the body up as well
    auto body = world.create_body(m);
    REQUIRE(body.is_ok());
    const std::vector<int> nodes{node_near(*m, {0, 0, 0}), node_near(*m, {0.6, 0, 0}), node_near(*m, {0, 0.3, 0.2}),
                                 node_near(*m, {0.6, 0.3, 0.2})};
    std::vector<ConstraintId> cs;
    for (int n : nodes) cs.push_back(*world.add_position_constraint(*body, n, m->rest_positions[n]));
    const Eigen::Vector3d offset(0.5, 1.0, -0.2), c = m->frame_com;
    const int steps = 400;
    const double total = 2.25 * M_PI, diag = m->bbox_diagonal;
    double worst = 0, worst_report = 0;
    std::vector<Eigen::Vector3d> targets(nodes.size());
    for (int s = 1; s <= steps; ++s) {
        const double f = static_cast<double>(s) / steps;
        const Eigen::Matrix3d R = Eigen::AngleAxisd(total * f, axis).toRotationMatrix();
        for (size_t i = 0; i < nodes.size(); ++i) {
            targets[i] = c + R * (m->rest_positions[nodes[i]] - c) + f * offset;
            REQUIRE(world.set_constraint_target(cs[i], targets[i]).is_ok());
        }
        REQUIRE(world.step(0.01).is_ok());
        const auto st = world.stats(*body);
        REQUIRE(std::isfinite(st->kinetic_energy + st->elastic_energy));
        const double miss = reconstructed_miss(world, *body, nodes, targets);
        worst = std::max(worst, miss / diag);
        worst_report = std::max(worst_report, std::abs(st->constraint_residual - miss));
    }
    const auto fr = world.frame(*body);
    const Eigen::AngleAxisd turned(fr->orientation);
    MESSAGE("free box: worst true miss " << worst << " of the diagonal, |reported - true| <= " << worst_report
                                         << ", final frame rotation " << turned.angle() << " rad");
    CHECK(worst < 1e-3);
    CHECK(worst_report < 1e-9);
}

TEST_CASE("the reported residual is the reconstructed miss: a linearisation that looks met can miss by a lot") {
    // One linearise-and-solve pass (max_constraint_iterations = 1) of a large turn in one step:
    // the linearised rows are met, the reconstructed nodes are not, and the body reports the
    // reconstructed miss. With the default passes the same step meets the targets.
    auto g = hmtest::rng("stale residual");
    std::uniform_real_distribution<double> U(0.6, 1.0);
    const Eigen::Vector3d axis = random_axis(g);
    const double angle = U(g);
    MESSAGE("axis " << axis.transpose() << ", angle " << angle << " rad in one step");
    const auto m = anchored_bar(30);
    const Eigen::Vector3d c(1.0, 0.1, 0.1);
    const std::vector<int> nodes{node_near(*m, {1, 0, 0}), node_near(*m, {1, 0.2, 0.2}), node_near(*m, {1, 0.2, 0})};
    // Pre-turn the tip about x by 0.6 rad (so that W at the start of the big step is not I).
    auto run = [&](int passes, double& miss, double& reported, double& lin_miss) {
        World world(WorldDesc{Eigen::Vector3d::Zero(), nullptr, 1, {}});
        BodyDesc bd;
        bd.max_constraint_iterations = passes;
        auto body = world.create_body(m, bd);
        REQUIRE(body.is_ok());
        std::vector<ConstraintId> cs;
        for (int n : nodes) cs.push_back(*world.add_position_constraint(*body, n, m->rest_positions[n]));
        std::vector<Eigen::Vector3d> targets(nodes.size());
        for (int s = 1; s <= 40; ++s) {
            const Eigen::Matrix3d R = Eigen::AngleAxisd(0.6 * std::min(1.0, s / 20.0), Eigen::Vector3d::UnitX()).toRotationMatrix();
            for (size_t i = 0; i < nodes.size(); ++i) {
                targets[i] = c + R * (m->rest_positions[nodes[i]] - c);
                REQUIRE(world.set_constraint_target(cs[i], targets[i]).is_ok());
            }
            REQUIRE(world.step(0.01).is_ok());
        }
        Eigen::VectorXd q0, v0, q1, v1;
        REQUIRE(world.get_state(*body, q0, v0).is_ok());
        const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis).toRotationMatrix() *
                                  Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()).toRotationMatrix();
        for (size_t i = 0; i < nodes.size(); ++i) {
            targets[i] = c + R * (m->rest_positions[nodes[i]] - c);
            REQUIRE(world.set_constraint_target(cs[i], targets[i]).is_ok());
        }
        REQUIRE(world.step(0.01).is_ok());
        REQUIRE(world.get_state(*body, q1, v1).is_ok());
        miss = reconstructed_miss(world, *body, nodes, targets);
        reported = world.stats(*body)->constraint_residual;
        // The linearisation the pass used (about the predicted state qp = q0 + h v0, backward Euler),
        // by central differences of the reconstruction (independent of the runtime's analytic
        // Jacobian): x_lin = x(qp) + J (q1 - qp).
        const Eigen::VectorXd qp = q0 + 0.01 * v0;
        auto positions = [&](const Eigen::VectorXd& q) {
            std::vector<double> cp;
            reconstruct_copies(*m, q.data(), true, cp);
            Eigen::VectorXd x(3 * nodes.size());
            for (size_t i = 0; i < nodes.size(); ++i) {
                const auto [r, l] = m->node_copies[nodes[i]].front();
                const int copy = m->regions[r].copy_offset + l;
                x.segment<3>(3 * i) = Eigen::Vector3d(cp[3 * copy], cp[3 * copy + 1], cp[3 * copy + 2]);
            }
            return x;
        };
        Eigen::MatrixXd J(3 * nodes.size(), q0.size());
        for (int j = 0; j < q0.size(); ++j) {
            Eigen::VectorXd a = qp, z = qp;
            a[j] += 1e-6, z[j] -= 1e-6;
            J.col(j) = (positions(a) - positions(z)) / 2e-6;
        }
        const Eigen::VectorXd x_lin = positions(qp) + J * (q1 - qp);
        double l2 = 0;
        for (size_t i = 0; i < nodes.size(); ++i) l2 += (x_lin.segment<3>(3 * i) - targets[i]).squaredNorm();
        lin_miss = std::sqrt(l2);
    };
    double miss1, rep1, lin1, missN, repN, linN;
    run(1, miss1, rep1, lin1);
    run(BodyDesc{}.max_constraint_iterations, missN, repN, linN);
    MESSAGE("one pass: linearised miss " << lin1 << " m, reconstructed miss " << miss1 << " m, reported " << rep1
                                          << " m; default passes: reconstructed miss " << missN << " m, reported " << repN);
    CHECK(miss1 > 1e-3);                 // a real miss (the bar is 1 m long) ...
    CHECK(lin1 < 1e-3 * miss1);          // ... that a residual of the linearised rows would not show ...
    CHECK(std::abs(rep1 - miss1) < 1e-9);  // ... and that the body reports
    CHECK(missN < 1e-6 * m->bbox_diagonal + 1e-12);
    CHECK(std::abs(repN - missN) < 1e-9);
}

TEST_CASE("one hard drag with small rotations: one pass per step, as before") {
    const auto m = anchored_bar(30);
    World world;
    auto body = world.create_body(m);
    REQUIRE(body.is_ok());
    const int tip = node_near(*m, {1.0, 0.1, 0.1});
    const Eigen::Vector3d X = m->rest_positions[tip];
    auto c = world.add_position_constraint(*body, tip, X);
    REQUIRE(c.is_ok());
    int multi = 0, steps = 300;
    double worst = 0;
    for (int s = 1; s <= steps; ++s) {
        const double t = s * 0.01;
        const Eigen::Vector3d target = X + Eigen::Vector3d(0, 0.1 * std::sin(2 * t), 0.05 * std::sin(3 * t));
        REQUIRE(world.set_constraint_target(*c, target).is_ok());
        REQUIRE(world.step(0.01).is_ok());
        const auto st = world.stats(*body);
        // From rest the first step has no velocity to predict with; after it, one pass.
        if (s > 1 && st->constraint_iterations > 1) {
            ++multi;
            MESSAGE("step " << s << ": " << st->constraint_iterations << " passes");
        }
        worst = std::max(worst, reconstructed_miss(world, *body, {tip}, {target}));
    }
    MESSAGE("one drag: " << multi << " of " << steps - 1 << " steps after the first needed a second pass; worst miss "
                         << worst << " m");
    CHECK(multi == 0);
    CHECK(worst < 1e-6 * m->bbox_diagonal);
}

TEST_CASE("warping off: hard position rows are linear, one pass, and the residual is the exact miss") {
    const auto m = anchored_bar(20);
    World world;
    BodyDesc bd;
    bd.warping = false;
    auto body = world.create_body(m, bd);
    const int tip = node_near(*m, {1.0, 0.1, 0.1}), mid = node_near(*m, {0.5, 0.2, 0.2});
    const Eigen::Vector3d tt = m->rest_positions[tip] + Eigen::Vector3d(0, 0.3, 0.1), tm = m->rest_positions[mid] + Eigen::Vector3d(0, 0.1, 0);
    REQUIRE(world.add_position_constraint(*body, tip, tt).is_ok());
    REQUIRE(world.add_position_constraint(*body, mid, tm).is_ok());
    for (int s = 0; s < 20; ++s) {
        REQUIRE(world.step(0.01).is_ok());
        const auto st = world.stats(*body);
        CHECK(st->constraint_iterations == 1);
        CHECK(std::abs(st->constraint_residual - reconstructed_miss(world, *body, {tip, mid}, {tt, tm})) < 1e-12);
    }
    CHECK(reconstructed_miss(world, *body, {tip, mid}, {tt, tm}) < 1e-12);
}

TEST_CASE("bad solver settings are refused at create_body") {
    const auto m = anchored_bar(8);
    World world;
    BodyDesc bd;
    bd.max_constraint_iterations = 0;
    auto r = world.create_body(m, bd);
    REQUIRE(!r.is_ok());
    CHECK(r.message().find("max_constraint_iterations") != std::string::npos);
    bd = BodyDesc{};
    bd.constraint_tolerance = std::numeric_limits<double>::quiet_NaN();
    r = world.create_body(m, bd);
    REQUIRE(!r.is_ok());
    CHECK(r.message().find("constraint_tolerance") != std::string::npos);
    CHECK(world.body_count() == 0);
}

// ---- models that cannot move --------------------------------------------------------------


TEST_CASE("create_body refuses a model that cannot move, says what and where, and leaves the world unchanged") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    const auto good = share(bake(mesh, nullptr, hmtest::hybrid_bar_scene(30, 2)));
    World world;
    auto keep = world.create_body(good);
    REQUIRE(keep.is_ok());
    for (int i = 0; i < 5; ++i) {
        REQUIRE(world.add_node_force(*keep, 40, {0, 1, 0}).is_ok());
        REQUIRE(world.step(0.01).is_ok());
    }
    Eigen::VectorXd q0, v0;
    REQUIRE(world.get_state(*keep, q0, v0).is_ok());

    // 1. The boundary rows take every mode: 5 flesh modes + 6 block modes, 9 constrained nodes.
    //    (Attachment modes off: with them the flesh can follow the block, so it is not locked.)
    auto locked_scene = hmtest::hybrid_bar_scene(5, 9);
    locked_scene.attachment_modes = false;
    const auto locked = share(bake(mesh, nullptr, locked_scene));
    REQUIRE(locked->free_dofs() == 0);
    auto r = world.create_body(locked);
    REQUIRE(!r.is_ok());
    MESSAGE(r.message());
    CHECK(r.message().find("create_body: the model cannot move") != std::string::npos);
    CHECK(r.message().find("fix all " + std::to_string(locked->total_modes) + " reduced coordinates") != std::string::npos);
    CHECK(r.message().find("max_constrained_nodes") != std::string::npos);

    // 2. Only one piece is locked: a second, separate bar-with-block whose flesh has too few modes
    //    for its cap, next to a free bar. The message names the region.
    TetMesh two = mesh;
    const auto other = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    const int off = static_cast<int>(two.nodes.size());
    for (const auto& p : other.nodes) two.nodes.push_back(p + Eigen::Vector3d(0, 0, 1.0));
    for (auto t : other.tets) two.tets.push_back({t[0] + off, t[1] + off, t[2] + off, t[3] + off});
    two.tet_attribute.assign(two.tets.size(), 0);
    auto s2 = hmtest::one_region_scene(1e6, 0.45, 1000, 30);
    s2.regions[0].name = "free bar";
    s2.regions[0].select.type = RegionSelect::Type::Box;
    s2.regions[0].select.box = {{-1, -1, -1}, {2, 1, 0.5}};
    RegionDesc flesh;
    flesh.name = "stub";
    flesh.material = "m";
    flesh.modes = 5;
    flesh.select.type = RegionSelect::Type::Box;
    flesh.select.box = {{-1, -1, 0.5}, {0.75, 1, 2}};
    s2.regions.push_back(flesh);
    s2.materials["bone"] = Material{1e9, 0.3, 1500};
    RegionDesc rig;
    rig.name = "stub block";
    rig.kind = RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = RegionSelect::Type::Rest;
    s2.regions.push_back(rig);
    s2.max_constrained_nodes = 9;
    s2.attachment_modes = false;  // as in 1.
    s2.anchors.push_back({{-1e-6, -1, -1}, {1e-6, 1, 3}});
    const auto partly = share(bake(two, nullptr, s2));
    REQUIRE(partly->free_dofs() > 0);
    r = world.create_body(partly);
    REQUIRE(!r.is_ok());
    MESSAGE(r.message());
    CHECK(r.message().find("cannot move") != std::string::npos);
    const bool names_region = r.message().find("region 'stub'") != std::string::npos ||
                              r.message().find("region 'stub block'") != std::string::npos;
    CHECK(names_region);

    // 3. Everything anchored: a rigid-only model held at three faces has no coordinate at all.
    auto s3 = hmtest::one_region_scene(1e6, 0.45, 1000, 6);
    s3.regions[0].kind = RegionKind::Rigid;
    s3.regions[0].material = "bone";
    s3.materials["bone"] = Material{1e9, 0.3, 1500};
    s3.anchors.push_back({{-1e-6, -1, -1}, {1e-6, 1, 1}});
    const auto held = share(bake(mesh, nullptr, s3));
    REQUIRE(held->total_modes == 0);
    r = world.create_body(held);
    REQUIRE(!r.is_ok());
    MESSAGE(r.message());
    CHECK(r.message().find("every region is held by its anchors") != std::string::npos);

    // The world is as it was.
    CHECK(world.body_count() == 1);
    Eigen::VectorXd q1, v1;
    REQUIRE(world.get_state(*keep, q1, v1).is_ok());
    CHECK(q1 == q0);
    CHECK(v1 == v0);
}

TEST_CASE("a fully anchored rigid block is static: no NaN, the flesh moves, a drag on the block reports its miss") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    auto s = hmtest::hybrid_bar_scene(20, -1);
    s.anchors.push_back({{0.99, -1, -1}, {1.01, 1, 1}});  // the block's end face: it cannot move at all
    const auto m = share(bake(mesh, nullptr, s));
    REQUIRE(m->regions[1].kind == RegionKind::Rigid);
    REQUIRE(m->regions[1].modes() == 0);
    World world;
    auto body = world.create_body(m);
    REQUIRE_MESSAGE(body.is_ok(), body.message());
    const int block_node = node_near(*m, {1.0, 0.1, 0.1}), mid = node_near(*m, {0.5, 0.2, 0.1});
    const Eigen::Vector3d pull = m->rest_positions[block_node] + Eigen::Vector3d(0, 0.1, 0);
    REQUIRE(world.add_position_constraint(*body, block_node, pull).is_ok());
    std::vector<Eigen::Vector3d> x;
    for (int i = 0; i < 100; ++i) REQUIRE(world.step(0.01).is_ok());  // gravity sags the flesh
    REQUIRE(world.node_positions(*body, x).is_ok());
    for (const auto& p : x) REQUIRE(p.allFinite());
    // The block's own nodes stay put (interface nodes report the mean of both copies).
    int own = 0;
    for (int gi : m->regions[1].nodes)
        if (m->node_copies[gi].size() == 1) {
            CHECK((x[gi] - m->rest_positions[gi]).norm() < 1e-12);
            ++own;
        }
    CHECK(own > 0);
    CHECK((x[mid] - m->rest_positions[mid]).norm() > 1e-4);
    const auto st = world.stats(*body);
    CHECK(st->constraint_residual == doctest::Approx(0.1).epsilon(1e-9));
    // A drag on a constrained interface node: its flesh copy is held by the boundary rows to the
    // static block, so the drag has no freedom left there. After eliminating the boundary rows its
    // block is rounding noise; it must read as "no freedom" (least squares: the miss is reported),
    // not as a tiny pivot that flings the flesh (before: |v| ~ 500, 0.2 m boundary deviation).
    const auto& I = m->interfaces[0];
    const int held = I.nodes[I.constrained[0]];
    REQUIRE(m->node_copies[held].front().first == 0);  // the constraint acts on the flesh copy
    REQUIRE(world.add_position_constraint(*body, held, m->rest_positions[held] + Eigen::Vector3d(0, 0.1, 0)).is_ok());
    for (int i = 0; i < 100; ++i) REQUIRE(world.step(0.01).is_ok());
    Eigen::VectorXd q, v;
    REQUIRE(world.get_state(*body, q, v).is_ok());
    const auto st2 = world.stats(*body);
    MESSAGE("drag on a held interface node: |v| " << v.norm() << ", boundary deviation " << st2->boundary_deviation
                                                  << " m, residual " << st2->constraint_residual << " m, free DOFs "
                                                  << st2->free_dofs << " of " << m->free_dofs());
    CHECK(v.norm() < 0.1);
    CHECK(st2->boundary_deviation < 0.01);
    CHECK(st2->constraint_residual == doctest::Approx(std::sqrt(0.02)).epsilon(1e-6));
    CHECK(st2->free_dofs == m->free_dofs());
}
