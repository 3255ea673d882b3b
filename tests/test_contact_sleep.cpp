// Sleeping (docs/CONTACT.md, "Sleeping"): a body at rest on the ground stops being stepped and
// keeps its shape exactly; forces, collider changes, settings and awake bodies coming near wake it.
#include <doctest/doctest.h>

#include <cmath>

#include "test_util.hpp"

namespace {

constexpr double kG = 9.81;

hm::Collider flat_ground(double y = 0) {
    auto c = hm::Collider::plane(Eigen::Vector3d(0, y, 0), Eigen::Vector3d::UnitY(), {0.6, 0});
    REQUIRE_MESSAGE(c.is_ok(), c.message());
    return *c;
}

hm::BodyDesc at(const Eigen::Vector3d& p) {
    hm::BodyDesc bd;
    bd.transform.translation() = p;
    bd.alpha = 2;
    return bd;
}

std::vector<Eigen::Vector3d> nodes(hm::World& w, hm::BodyId b) {
    std::vector<Eigen::Vector3d> x;
    REQUIRE(w.node_positions(b, x).is_ok());
    return x;
}

double max_move(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
    double d = 0;
    for (size_t i = 0; i < a.size(); ++i) d = std::max(d, (a[i] - b[i]).norm());
    return d;
}

double lowest(const std::vector<Eigen::Vector3d>& x) {
    double y = 1e300;
    for (const auto& p : x) y = std::min(y, p.y());
    return y;
}

// Steps until the body sleeps; returns the step count (or -1 after `limit`).
int steps_to_sleep(hm::World& w, hm::BodyId b, double h, int limit) {
    for (int s = 1; s <= limit; ++s) {
        REQUIRE(w.step(h).is_ok());
        if (w.stats(b)->asleep) return s;
    }
    return -1;
}

}  // namespace

TEST_CASE("sleep: a dropped body falls asleep at rest, keeps its shape exactly, and a force wakes it") {
    const auto model = hmtest::soft_box_with_core();
    hm::WorldDesc wd{Eigen::Vector3d(0, -kG, 0), nullptr, 1, {}};
    hm::World world(wd);
    REQUIRE(world.add_collider(flat_ground()).is_ok());
    auto body = world.create_body(model, at(Eigen::Vector3d(0, 0.1, 0)));
    REQUIRE(body.is_ok());
    const double h = 0.005, diag = model->bbox_diagonal;
    const int slept = steps_to_sleep(world, *body, h, 2000);
    MESSAGE("asleep after " << slept * h << " s");
    REQUIRE(slept > 0);
    CHECK(slept * h >= wd.contact.sleep_time);  // not before it has rested for sleep_time
    const auto st = world.stats(*body);
    CHECK(st->kinetic_energy == 0.0);  // velocities zeroed
    CHECK(st->contacts > 0);
    const auto x0 = nodes(world, *body);
    CHECK(lowest(x0) > -2e-3 * diag);  // resting on the ground, not sunk
    for (int s = 0; s < 200; ++s) REQUIRE(world.step(h).is_ok());
    CHECK(max_move(x0, nodes(world, *body)) == 0.0);
    CHECK(world.stats(*body)->asleep);
    // A force wakes it and it moves.
    REQUIRE(world.add_node_force(*body, 0, Eigen::Vector3d(0, 50, 0)).is_ok());
    REQUIRE(world.step(h).is_ok());
    CHECK_FALSE(world.stats(*body)->asleep);
    for (int s = 0; s < 20; ++s) REQUIRE(world.step(h).is_ok());
    CHECK(max_move(x0, nodes(world, *body)) > 1e-4 * diag);
    // ... and falls asleep again once it rests.
    CHECK(steps_to_sleep(world, *body, h, 2000) > 0);
}

TEST_CASE("sleep: removing the ground wakes a sleeping body and it falls; set_state and wake() wake it") {
    const auto model = hmtest::soft_box_with_core();
    hm::World world(hm::WorldDesc{Eigen::Vector3d(0, -kG, 0), nullptr, 1, {}});
    auto ground = world.add_collider(flat_ground());
    REQUIRE(ground.is_ok());
    auto body = world.create_body(model, at(Eigen::Vector3d(0, 0.05, 0)));
    REQUIRE(body.is_ok());
    const double h = 0.005;
    REQUIRE(steps_to_sleep(world, *body, h, 2000) > 0);
    Eigen::VectorXd q, v;
    REQUIRE(world.get_state(*body, q, v).is_ok());
    REQUIRE(world.set_state(*body, q, v).is_ok());
    CHECK_FALSE(world.stats(*body)->asleep);
    REQUIRE(steps_to_sleep(world, *body, h, 2000) > 0);
    REQUIRE(world.wake(*body).is_ok());
    CHECK_FALSE(world.stats(*body)->asleep);
    REQUIRE(steps_to_sleep(world, *body, h, 2000) > 0);
    const double y0 = lowest(nodes(world, *body));
    REQUIRE(world.remove_collider(*ground).is_ok());
    for (int s = 0; s < 40; ++s) REQUIRE(world.step(h).is_ok());  // 0.2 s of free fall: ~0.196 m
    const double fell = y0 - lowest(nodes(world, *body));
    MESSAGE("fell " << fell << " m in 0.2 s after the ground was removed");
    CHECK(fell > 0.15);
    CHECK(fell < 0.25);
    CHECK_FALSE(world.wake(hm::BodyId{}).is_ok());
}

TEST_CASE("sleep: a body dropped onto a sleeping one wakes it and comes to rest on top of it") {
    const auto model = hmtest::soft_box_with_core();
    hm::World world(hm::WorldDesc{Eigen::Vector3d(0, -kG, 0), nullptr, 1, {}});
    REQUIRE(world.add_collider(flat_ground()).is_ok());
    auto lower = world.create_body(model, at(Eigen::Vector3d(0, 0.01, 0)));
    REQUIRE(lower.is_ok());
    const double h = 0.005;
    REQUIRE(steps_to_sleep(world, *lower, h, 2000) > 0);
    const auto rest = nodes(world, *lower);
    double top = -1e300;
    for (const auto& p : rest) top = std::max(top, p.y());
    auto upper = world.create_body(model, at(Eigen::Vector3d(0.01, top + 0.05, 0)));
    REQUIRE(upper.is_ok());
    bool woke = false;
    for (int s = 0; s < 600; ++s) {
        REQUIRE(world.step(h).is_ok());
        woke = woke || !world.stats(*lower)->asleep;
    }
    const auto up = nodes(world, *upper);
    MESSAGE("lower block top " << top << " m, upper block bottom at rest " << lowest(up) << " m");
    CHECK(woke);
    CHECK(std::abs(lowest(up) - top) < 0.01 * model->bbox_diagonal);  // on top, not through it
}

TEST_CASE("sleep: off, a resting body never sleeps; bad sleep settings are refused and change nothing") {
    const auto model = hmtest::soft_box_with_core();
    hm::WorldDesc wd{Eigen::Vector3d(0, -kG, 0), nullptr, 1, {}};
    wd.contact.sleep = false;
    hm::World world(wd);
    REQUIRE(world.add_collider(flat_ground()).is_ok());
    auto body = world.create_body(model, at(Eigen::Vector3d(0, 0.02, 0)));
    REQUIRE(body.is_ok());
    CHECK(steps_to_sleep(world, *body, 0.005, 600) == -1);
    for (double bad_time : {0.0, -1.0, std::nan("")}) {
        hm::WorldDesc bd = wd;
        bd.contact.sleep_time = bad_time;
        hm::World w2(bd);
        auto b2 = w2.create_body(model, at(Eigen::Vector3d(0, 0.02, 0)));
        REQUIRE(b2.is_ok());
        const auto before = nodes(w2, *b2);
        const auto st = w2.step(0.005);
        CHECK_FALSE(st.is_ok());
        CHECK(st.message().find("sleep_time") != std::string::npos);
        CHECK(max_move(before, nodes(w2, *b2)) == 0.0);
    }
    hm::WorldDesc bs = wd;
    bs.contact.sleep_speed = -1;
    hm::World w3(bs);
    CHECK(w3.step(0.005).message().find("sleep_speed") != std::string::npos);
}
