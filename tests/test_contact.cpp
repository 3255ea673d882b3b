// Contact (docs/CONTACT.md): checked against analytic rigid-body results (Coulomb's sliding
// acceleration on an incline, static friction, the rebound height of a restitution
// coefficient), and for the properties a game needs: no tunnelling, resting without
// sinking or jitter, energy never gained, stacking, a moving platform carrying a body.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "test_util.hpp"

namespace {

constexpr double kG = 9.81;

// A free rigid block [0,a] x [0,b] x [0,c] (2 x 2 x 2 cells), density rho.
hm::ModelPtr rigid_block(double a, double b, double c, double rho = 1000) {
    const auto mesh = hmtest::box_mesh(2, 2, 2, a, b, c);
    hm::SceneDesc s;
    s.materials["m"] = hm::Material{0, 0, rho};
    s.regions.push_back(hmtest::rigid_region("block", "m"));
    s.lumped_mass = true;
    return hmtest::share(hm::bake(mesh, nullptr, s));
}

hm::Collider ground(double friction = 0.5, double restitution = 0, const Eigen::Vector3d& n = Eigen::Vector3d::UnitY()) {
    auto c = hm::Collider::plane(Eigen::Vector3d::Zero(), n, {friction, restitution});
    REQUIRE_MESSAGE(c.is_ok(), c.message());
    return *c;
}

// Lowest world node height and mass-weighted centre.
struct Pose {
    double min_y = 1e300;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
};
Pose pose_of(hm::World& w, hm::BodyId b) {
    std::vector<Eigen::Vector3d> x;
    REQUIRE(w.node_positions(b, x).is_ok());
    Pose p;
    for (const auto& v : x) p.min_y = std::min(p.min_y, v.y()), p.com += v;
    p.com /= static_cast<double>(x.size());
    return p;
}

// Total energy: kinetic + elastic + gravity from the world node positions and lumped masses.
double total_energy(hm::World& w, hm::BodyId b) {
    const auto& m = *w.model(b);
    std::vector<Eigen::Vector3d> x;
    REQUIRE(w.node_positions(b, x).is_ok());
    double pe = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        double mi = 0;
        for (const auto& [r, l] : m.node_copies[i]) mi += m.regions[r].node_mass[l];
        pe += mi * kG * x[i].y();
    }
    auto s = w.stats(b);
    REQUIRE(s.is_ok());
    return s->kinetic_energy + s->elastic_energy + pe;
}

// Sleeping off: these tests measure the contact solve itself at rest (no jitter, creep or
// sinking while it keeps stepping); sleeping has its own test.
hm::WorldDesc awake_desc() {
    hm::WorldDesc d{Eigen::Vector3d(0, -kG, 0), nullptr, 1, {}};
    d.contact.sleep = false;
    return d;
}

hm::BodyDesc placed(const Eigen::Vector3d& at, const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity()) {
    hm::BodyDesc bd;
    bd.transform.linear() = R;
    bd.transform.translation() = at;
    return bd;
}

}  // namespace

TEST_CASE("contact: a rigid block slides down a 30 degree incline with Coulomb's acceleration, or sticks") {
    const double theta = M_PI / 6;
    const Eigen::Vector3d n(-std::sin(theta), std::cos(theta), 0);  // rises towards +x
    const Eigen::Vector3d down = -Eigen::Vector3d(std::cos(theta), std::sin(theta), 0);
    const auto model = rigid_block(0.2, 0.1, 0.2);
    for (double mu : {0.3, 0.7}) {
        hm::World world(awake_desc());
        REQUIRE(world.add_collider(ground(mu, 0, n)).is_ok());
        const Eigen::Matrix3d R = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        auto body = world.create_body(model, placed(Eigen::Vector3d::Zero(), R));
        REQUIRE(body.is_ok());
        const double h = 0.005;
        std::vector<double> t, v;
        Eigen::Vector3d start = world.frame(*body)->position;
        double max_pen = 0;
        for (int s = 1; s <= 400; ++s) {
            REQUIRE(world.step(h).is_ok());
            auto f = world.frame(*body);
            t.push_back(s * h);
            v.push_back(f->velocity.dot(down));
            max_pen = std::max(max_pen, world.stats(*body)->max_penetration);
        }
        const double moved = (world.frame(*body)->position - start).norm();
        if (mu < std::tan(theta)) {
            const double expect = kG * (std::sin(theta) - mu * std::cos(theta));
            const double a = (v[399] - v[199]) / (t[399] - t[199]);
            MESSAGE("mu " << mu << ": sliding acceleration " << a << " m/s^2, Coulomb " << expect << " (" << 100 * (a / expect - 1)
                          << "%), max penetration " << max_pen << " m");
            CHECK(std::abs(a / expect - 1) < 0.02);
        } else {
            MESSAGE("mu " << mu << ": moved " << moved * 1e3 << " mm in 2 s, max penetration " << max_pen << " m");
            CHECK(moved < 1e-4);
        }
        CHECK(max_pen < 1e-3 * model->bbox_diagonal);
    }
}

TEST_CASE("contact: a dropped hybrid body comes to rest on the ground; no sinking, no rise, no energy gain") {
    const auto model = hmtest::soft_box_with_core();
    for (bool warping : {false, true}) {
    CAPTURE(warping);
    hm::World world(awake_desc());
    REQUIRE(world.add_collider(ground(0.5)).is_ok());
    auto bd = placed(Eigen::Vector3d(0, 0.3, 0));
    bd.warping = warping;
    bd.alpha = 2;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    const double diag = model->bbox_diagonal, h = 0.005;
    const double start_com = pose_of(world, *body).com.y();
    double worst_pen = 0, highest = -1e300, prev_e = total_energy(world, *body), gain = 0;
    bool touched = false;
    for (int s = 1; s <= 1600; ++s) {
        REQUIRE(world.step(h).is_ok());
        const auto st = world.stats(*body);
        worst_pen = std::max(worst_pen, st->max_penetration);
        const Pose p = pose_of(world, *body);
        worst_pen = std::max(worst_pen, -p.min_y);
        highest = std::max(highest, p.com.y());
        touched = touched || st->contacts > 0;
        const double e = total_energy(world, *body);
        if (touched) gain = std::max(gain, e - prev_e);
        prev_e = e;
    }
    const Pose rest = pose_of(world, *body);
    const auto st = world.stats(*body);
    const double ke = st->kinetic_energy;
    // At rest: the last 100 steps move the body by less than 0.01% of its size.
    std::vector<Eigen::Vector3d> x0, x1;
    REQUIRE(world.node_positions(*body, x0).is_ok());
    for (int s = 0; s < 100; ++s) REQUIRE(world.step(h).is_ok());
    REQUIRE(world.node_positions(*body, x1).is_ok());
    double drift = 0;
    Eigen::Vector3d mean_drift = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < x0.size(); ++i) drift = std::max(drift, (x1[i] - x0[i]).norm()), mean_drift += (x1[i] - x0[i]) / double(x0.size());
    MESSAGE("mean drift " << mean_drift.transpose() << ", frame angular velocity " << world.frame(*body)->angular_velocity.transpose());
    MESSAGE("dropped soft box (warping " << warping << "): worst penetration " << 100 * worst_pen / diag << "% of diag, at rest " << 100 * std::max(0.0, -rest.min_y) / diag
            << "%, kinetic energy " << ke << " J, drift over 0.5 s " << drift << " m, largest energy gain after contact " << gain
            << " J, contacts " << st->contacts);
    CHECK(touched);
    CHECK(worst_pen < 0.01 * diag);
    CHECK(-rest.min_y < 0.002 * diag);
    CHECK(highest <= start_com + 1e-9);
    // Contact impulses only remove relative velocity, but a soft free body relaxing on the ground
    // still showed a small per-step gain of total energy while it settled: 2e-6 J (linear) and
    // 6.4e-6 J (warped) per step on ~18 J (sweeps stopped early; rows linearised at the planned
    // step), 5.6e-7 and 3.5e-7 J with the exact active-set finish and the warped correction pass,
    // and now, with the finish no longer cycling between sticking and impending slip
    // (2026-12-21, docs/CONTACT.md "Solve"), 1.9e-12 J linear and 6.1e-7 J warped.
    CHECK(gain <= (warping ? 1e-7 : 1e-10) * std::abs(prev_e));
    // At rest: without warping the body stands still to rounding (5.0e-15 m over 0.5 s; 3e-7 m
    // before the exact finish). Warped it crept 1.15e-5 m per 0.5 s before the correction pass and
    // 5.2e-6 m with it while the finish cycled and was thrown away; 3.4e-10 m now.
    CHECK(drift < (warping ? 1e-8 : 1e-9) * diag);
    CHECK(rest.min_y < 0.01 * diag);  // it is on the ground, not hovering
    }
}

TEST_CASE("contact: a body moving 10x its thickness per step does not pass through a plane or a thin box") {
    const auto model = rigid_block(0.2, 0.05, 0.2);  // 5 cm thick
    const double h = 0.01, speed = 10 * 0.05 / h;    // 50 m/s: 0.5 m per step
    for (int kind = 0; kind < 2; ++kind) {
        hm::World world(awake_desc());
        if (kind == 0) {
            REQUIRE(world.add_collider(ground(0.5)).is_ok());
        } else {
            auto thin = hm::Collider::box(Eigen::Vector3d(0.1, -0.005, 0.1), Eigen::Vector3d(2, 0.005, 2));
            REQUIRE(thin.is_ok());
            REQUIRE(world.add_collider(*thin).is_ok());
        }
        auto bd = placed(Eigen::Vector3d(0, 1.23, 0));
        bd.linear_velocity = Eigen::Vector3d(0, -speed, 0);
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        double lowest = 1e300;
        for (int s = 0; s < 60; ++s) {
            REQUIRE(world.step(h).is_ok());
            lowest = std::min(lowest, pose_of(world, *body).min_y);
        }
        MESSAGE(std::string(kind == 0 ? "plane" : "thin box") << ": lowest node " << lowest << " m");
        CHECK(lowest > -0.01 * model->bbox_diagonal);
        CHECK(world.frame(*body)->position.y() > 0);
    }
}

TEST_CASE("contact: restitution 0.5 rebounds a dropped rigid block to a quarter of its drop height") {
    const auto model = rigid_block(0.1, 0.1, 0.1);
    hm::World world(awake_desc());
    REQUIRE(world.add_collider(ground(0.5, 0.5)).is_ok());
    const double H = 0.5, h = 1e-3;
    auto body = world.create_body(model, placed(Eigen::Vector3d(0, H, 0)));
    REQUIRE(body.is_ok());
    bool bounced = false;
    double apex = 0;
    for (int s = 0; s < 1200; ++s) {
        REQUIRE(world.step(h).is_ok());
        const double vy = world.frame(*body)->velocity.y();
        const double y = pose_of(world, *body).min_y;
        if (!bounced && vy > 0) bounced = true;
        if (bounced) {
            apex = std::max(apex, y);
            if (vy < 0) break;
        }
    }
    MESSAGE("rebound apex " << apex << " m after a drop of " << H << " m: ratio " << apex / H << " (e^2 = 0.25)");
    CHECK(bounced);
    CHECK(std::abs(apex / H - 0.25) < 0.025);
}

TEST_CASE("contact: two instances of one model stack and rest; a moving platform carries a body") {
    const auto model = rigid_block(0.2, 0.1, 0.2);
    {
        hm::World world(awake_desc());
        REQUIRE(world.add_collider(ground(0.6)).is_ok());
        auto lower = world.create_body(model, placed(Eigen::Vector3d(0, 0.0, 0)));
        auto upper = world.create_body(model, placed(Eigen::Vector3d(0.03, 0.12, 0.02)));
        REQUIRE(lower.is_ok());
        REQUIRE(upper.is_ok());
        const double h = 0.005;
        for (int s = 0; s < 400; ++s) REQUIRE(world.step(h).is_ok());
        const Pose a0 = pose_of(world, *lower), b0 = pose_of(world, *upper);
        for (int s = 0; s < 200; ++s) REQUIRE(world.step(h).is_ok());
        const Pose a1 = pose_of(world, *lower), b1 = pose_of(world, *upper);
        MESSAGE("stack: lower bottom " << a1.min_y << " m, upper bottom " << b1.min_y << " m (lower top at 0.1), drift over 1 s: lower "
                << (a1.com - a0.com).norm() << " m, upper " << (b1.com - b0.com).norm() << " m, speeds "
                << world.frame(*lower)->velocity.norm() << ", " << world.frame(*upper)->velocity.norm());
        CHECK(std::abs(a1.min_y) < 1e-3);
        CHECK(std::abs(b1.min_y - 0.1) < 2e-3);  // resting on the lower block's top face
        CHECK((a1.com - a0.com).norm() < 1e-4);
        CHECK((b1.com - b0.com).norm() < 1e-4);
    }
    {
        hm::World world(awake_desc());
        auto plat = hm::Collider::box(Eigen::Vector3d(0.1, -0.05, 0.1), Eigen::Vector3d(0.5, 0.05, 0.5), Eigen::Vector3d::Zero(), {0.8, 0});
        REQUIRE(plat.is_ok());
        auto pid = world.add_collider(*plat);
        REQUIRE(pid.is_ok());
        auto body = world.create_body(model, placed(Eigen::Vector3d(0, 0.0, 0)));
        REQUIRE(body.is_ok());
        const double h = 0.005, vx = 0.3;
        // Let it settle, then move the platform sideways at vx (accelerating over 0.2 s).
        for (int s = 0; s < 100; ++s) REQUIRE(world.step(h).is_ok());
        const Eigen::Vector3d c0 = world.frame(*body)->position;
        hm::ColliderPose pose = world.collider(*pid)->pose();
        const Eigen::Vector3d p0 = pose.position;
        double t = 0;
        for (int s = 0; s < 400; ++s) {
            const double v = vx * std::min(1.0, t / 0.2);
            REQUIRE(world.set_collider_pose(*pid, pose, {Eigen::Vector3d(v, 0, 0), Eigen::Vector3d::Zero()}).is_ok());
            REQUIRE(world.step(h).is_ok());
            pose.position.x() += h * v;
            t += h;
        }
        const Eigen::Vector3d c1 = world.frame(*body)->position;
        const double carried = c1.x() - c0.x(), platform = pose.position.x() - p0.x();
        MESSAGE("platform moved " << platform << " m, the body on it " << carried << " m, height change " << c1.y() - c0.y());
        CHECK(std::abs(carried - platform) < 0.02 * platform);
        CHECK(std::abs(c1.y() - c0.y()) < 1e-3);
    }
}

TEST_CASE("contact: soft boxes stacked on the same footprint rest on the top face; edge nodes do not sink past it") {
    // The upper box stands exactly over the lower one, so its bottom edge nodes lie in the planes
    // of the lower box's side faces. Once pressed in by the slop they are nearer those side faces
    // than the top face; measured against the nearest face they would get a sideways normal and
    // no support, and sink (4.6 mm on a 1 m box in the atlas, 0.4 % of the diagonal here, before
    // the contact face was chosen at the start of the step and kept).
    const double L = 0.6, W = 0.2, H = 0.2;
    auto scene = hmtest::one_region_scene(1e6, 0.3, 1000, 12);
    scene.lumped_mass = true;
    const auto model = hmtest::share(hm::bake(hmtest::box_mesh(6, 2, 2, L, W, H), nullptr, scene));
    hm::World world(awake_desc());
    REQUIRE(world.add_collider(ground(0.8)).is_ok());
    // The box is [0, L] x [0, W] x [0, H] in model space: 1 mm above the plane, 1 mm above the
    // lower, and moved by 40 um in x and z: two of its bottom edges lie just inside the lower's
    // footprint, 40 um from its side faces (less than the slop they are pressed in by).
    const double off = 4e-5;
    auto lower = world.create_body(model, placed(Eigen::Vector3d(0, 1e-3, 0)));
    auto upper = world.create_body(model, placed(Eigen::Vector3d(off, W + 2e-3, off)));
    REQUIRE(lower.is_ok());
    REQUIRE(upper.is_ok());
    std::vector<int> bottom, top;
    for (size_t i = 0; i < model->rest_positions.size(); ++i) {
        if (model->rest_positions[i].y() < 1e-9) bottom.push_back(static_cast<int>(i));
        if (model->rest_positions[i].y() > W - 1e-9) top.push_back(static_cast<int>(i));
    }
    const double diag = model->bbox_diagonal, h = 1.0 / 60;
    double deepest = 0, deepest_edge = 0;
    std::vector<Eigen::Vector3d> xl, xu;
    Eigen::Vector3d c_half = Eigen::Vector3d::Zero();
    for (int s = 0; s < 120; ++s) {
        REQUIRE(world.step(h).is_ok());
        REQUIRE(world.node_positions(*lower, xl).is_ok());
        REQUIRE(world.node_positions(*upper, xu).is_ok());
        double top_y = 0;
        for (int i : top) top_y += xl[i].y();
        top_y /= static_cast<double>(top.size());
        for (int i : bottom) {
            const double d = top_y - xu[i].y();
            deepest = std::max(deepest, d);
            const auto& X = model->rest_positions[i];
            const bool edge = X.x() < 1e-9 || X.x() > L - 1e-9 || X.z() < 1e-9 || X.z() > H - 1e-9;
            if (edge) deepest_edge = std::max(deepest_edge, d);
        }
        if (s == 59) c_half = world.frame(*upper)->position;
    }
    const Eigen::Vector3d c_end = world.frame(*upper)->position;
    MESSAGE("same-footprint stack: deepest upper-bottom node below the lower's top " << deepest / diag
            << " of the diagonal (edge nodes " << deepest_edge / diag << "), upper frame drift over the last 1 s "
            << (c_end - c_half).norm() << " m");
    // The slop is 1e-4 of the diagonal; a quarter on top for the solver's tolerance.
    CHECK(deepest < 1.25e-4 * diag);
    CHECK(deepest_edge < 1.25e-4 * diag);
    CHECK((c_end - c_half).norm() < 1e-4 * diag);
    // Resting on the top face: no sideways push either.
    CHECK(std::abs(c_end.x() - off - model->frame_com.x()) < 1e-4 * diag);
    CHECK(std::abs(c_end.z() - off - model->frame_com.z()) < 1e-4 * diag);
}

TEST_CASE("contact: engine-supplied contacts hold a body like a collider; bad input is refused and changes nothing") {
    const auto model = rigid_block(0.2, 0.1, 0.2);
    hm::World world(awake_desc());
    auto body = world.create_body(model, placed(Eigen::Vector3d(0, 0.0, 0)));
    REQUIRE(body.is_ok());
    // The engine's ground at y = 0: every bottom node, each step, with its own depth.
    std::vector<int> bottom;
    for (int i = 0; i < static_cast<int>(model->rest_positions.size()); ++i)
        if (model->rest_positions[i].y() < 1e-9) bottom.push_back(i);
    REQUIRE(!bottom.empty());
    std::vector<Eigen::Vector3d> x;
    for (int s = 0; s < 200; ++s) {
        REQUIRE(world.node_positions(*body, x).is_ok());
        for (int i : bottom) {
            hm::ExternalContact c;
            c.node = i;
            c.normal = Eigen::Vector3d::UnitY();
            c.depth = -x[i].y();
            REQUIRE(world.add_contact(*body, c).is_ok());
        }
        REQUIRE(world.step(0.005).is_ok());
    }
    const double y = world.frame(*body)->position.y();
    MESSAGE("on the engine's ground after 1 s: com height " << y << " m (rest 0.05), contacts " << world.stats(*body)->contacts);
    CHECK(std::abs(y - 0.05) < 1e-3);
    CHECK(world.stats(*body)->contacts >= static_cast<int>(bottom.size()) / 2);

    // Bad contacts: each refused with what is wrong; the next step is as if none was given.
    hm::ExternalContact bad;
    bad.node = 0;
    auto refused = [&](hm::ExternalContact c, const char* what) {
        auto st = world.add_contact(*body, c);
        CHECK_MESSAGE(!st.is_ok(), what);
        CHECK_MESSAGE(st.message().find("add_contact") != std::string::npos, st.message());
    };
    hm::ExternalContact c = bad;
    c.normal = Eigen::Vector3d::Zero();
    refused(c, "zero normal");
    c = bad, c.normal.x() = NAN;
    refused(c, "NaN normal");
    c = bad, c.depth = NAN;
    refused(c, "NaN depth");
    c = bad, c.friction = -0.1;
    refused(c, "negative friction");
    c = bad, c.restitution = 1.5;
    refused(c, "restitution > 1");
    c = bad, c.node = 100000;
    refused(c, "node out of range");
    c = bad, c.node = -1, c.render_vertex = -1;
    refused(c, "no point");
    c = bad, c.other_velocity.y() = INFINITY;
    refused(c, "infinite velocity");
    // A bad collider pose leaves the collider as it was.
    auto cid = world.add_collider(ground());
    REQUIRE(cid.is_ok());
    hm::ColliderPose p;
    p.position.y() = NAN;
    CHECK(!world.set_collider_pose(*cid, p).is_ok());
    CHECK(world.collider(*cid)->pose().position.allFinite());
    CHECK(!world.set_collider_material(*cid, {0.5, -1}).is_ok());
    CHECK(world.collider(*cid)->material().restitution == 0);
    REQUIRE(world.remove_collider(*cid).is_ok());
    CHECK(!world.is_valid(*cid));
    CHECK(!world.remove_collider(*cid).is_ok());
}

TEST_CASE("contact: the nonlinear tier with rotation-aware kinematics: a dropped hybrid body rests, its core rigid") {
    // The soft box with a rigid core of the test above, baked for the nonlinear tier (modal
    // derivatives) and run with the rotation-aware kinematics, the tier's only ones for rigid parts.
    const auto model = hmtest::soft_box_with_core(true);
    REQUIRE(model->regions[0].modes() > 16);  // the derivatives are in the basis
    hm::World world(awake_desc());
    REQUIRE(world.add_collider(ground(0.5)).is_ok());
    auto bd = placed(Eigen::Vector3d(0, 0.3, 0));
    bd.warping = true;
    bd.nonlinear = true;
    bd.alpha = 2;
    auto body = world.create_body(model, bd);
    REQUIRE_MESSAGE(body.is_ok(), body.message());
    const double diag = model->bbox_diagonal, h = 0.005;
    const double start_com = pose_of(world, *body).com.y();
    double worst_pen = 0, highest = -1e300, prev_e = total_energy(world, *body), gain = 0, distortion = 0;
    bool touched = false;
    for (int st = 1; st <= 1600; ++st) {
        REQUIRE(world.step(h).is_ok());
        const auto stats = world.stats(*body);
        worst_pen = std::max({worst_pen, stats->max_penetration, -pose_of(world, *body).min_y});
        highest = std::max(highest, pose_of(world, *body).com.y());
        distortion = std::max(distortion, stats->rigid_distortion);
        touched = touched || stats->contacts > 0;
        const double e = total_energy(world, *body);
        if (touched) gain = std::max(gain, e - prev_e);
        prev_e = e;
    }
    std::vector<Eigen::Vector3d> x0, x1;
    REQUIRE(world.node_positions(*body, x0).is_ok());
    for (int st = 0; st < 100; ++st) REQUIRE(world.step(h).is_ok());
    REQUIRE(world.node_positions(*body, x1).is_ok());
    double drift = 0, lowest = 1e300;
    for (size_t i = 0; i < x0.size(); ++i) drift = std::max(drift, (x1[i] - x0[i]).norm()), lowest = std::min(lowest, x1[i].y());
    MESSAGE("rotation-aware nonlinear, dropped soft box with a rigid core: worst penetration " << 100 * worst_pen / diag
            << "% of diag, at rest lowest node " << lowest << " m, drift over 0.5 s " << drift << " m, largest energy gain "
            << "after contact " << gain << " J of " << std::abs(prev_e) << ", rigid distortion " << distortion);
    CHECK(touched);
    CHECK(worst_pen < 0.01 * diag);
    CHECK(-lowest < 0.002 * diag);
    CHECK(lowest < 0.01 * diag);  // on the ground, not hovering
    CHECK(highest <= start_com + 1e-9);
    CHECK(distortion < 1e-12);
    // Measured 2026-12-25: a gain of 5.5e-9 J on 17.6 J (3e-10), drift 9.8e-12 m over 0.5 s.
    CHECK(gain <= 1e-8 * std::abs(prev_e));
    CHECK(drift < 1e-9 * diag);
}
