// The viewer's simulation layer (src/viewer/viewer_sim): a free body on a ground plane is
// grabbed at a node, dragged up and sideways quickly, released, and flies (docs/VIEWER.md,
// "Throwing"). Runs headless (ViewerSim with the CPU backend, no window): ctest viewer_sim.
//
// The drag is played as the viewer plays a mouse drag at 50 frames/s with 2 steps per frame
// (dt 10 ms): one move_drag per frame, spread_drag(2), two steps. Without spreading the target
// over a frame's steps a hard drag moves the node in the first step and holds it still in the
// second, and the body is let go nearly at rest; the sub-case "unspread" shows it.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "viewer/viewer_sim.hpp"

namespace {

using hm::viewer::ViewerSim;

// BodyStats::asleep where this build has sleeping (ContactSettings::sleep), else nullopt.
template <class S>
std::optional<bool> asleep_of(const S& s) {
    if constexpr (requires { s.asleep; }) return bool(s.asleep);
    else return std::nullopt;
}

struct Snapshot {
    double lowest = 0;  ///< lowest node's y [m]
    Eigen::Vector3d com = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
    double speed = 0, spin = 0;
};

Snapshot snap(ViewerSim& s) {
    Snapshot o;
    std::vector<Eigen::Vector3d> x;
    REQUIRE(s.world().node_positions(s.body(), x));
    o.lowest = 1e30;
    for (const auto& p : x) o.lowest = std::min(o.lowest, p.y());
    auto fr = s.world().frame(s.body());
    REQUIRE(fr);
    REQUIRE(fr->floating);
    o.com = fr->position;
    o.v = fr->velocity;
    o.speed = fr->velocity.norm();
    o.spin = fr->angular_velocity.norm();
    return o;
}

bool is_asleep(ViewerSim& s, bool& known) {
    auto st = s.world().stats(s.body());
    REQUIRE(st);
    const auto a = asleep_of(*st);
    known = a.has_value();
    return a.value_or(false);
}

// Steps until the body has been at rest (speed < 2 mm/s, spin < 0.02 rad/s) for 0.5 s, or
// asleep; at most max_steps. Returns the steps taken, -1 if it never came to rest.
int settle(ViewerSim& s, int max_steps, double& lowest_min) {
    int calm = 0;
    for (int i = 0; i < max_steps; ++i) {
        REQUIRE(s.step());
        const Snapshot o = snap(s);
        lowest_min = std::min(lowest_min, o.lowest);
        bool known = false;
        if (is_asleep(s, known)) return i + 1;
        calm = (o.speed < 2e-3 && o.spin < 2e-2) ? calm + 1 : 0;
        if (calm * s.dt() >= 0.5) return i + 1;
    }
    return -1;
}

struct Throw {
    Eigen::Vector3d v_release = Eigen::Vector3d::Zero();
    double node_speed = 0;  ///< the dragged node's speed in the last step before the release [m/s]
};

// Drags `node` from where it is along `dir` (unit) at `speed` [m/s] for `frames` frames of
// `steps` steps each, then lets go.
Throw drag_and_release(ViewerSim& s, int node, const Eigen::Vector3d& dir, double speed, int frames, int steps,
                       bool spread) {
    std::vector<Eigen::Vector3d> x;
    REQUIRE(s.world().node_positions(s.body(), x));
    const Eigen::Vector3d start = x[node];
    REQUIRE(s.begin_drag(node, start, false));
    Eigen::Vector3d before = start;
    for (int f = 1; f <= frames; ++f) {
        REQUIRE(s.move_drag(start + dir * (speed * f * steps * s.dt())));
        if (spread) s.spread_drag(steps);
        for (int k = 0; k < steps; ++k) {
            REQUIRE(s.world().node_positions(s.body(), x));
            before = x[node];
            REQUIRE(s.step());
        }
    }
    REQUIRE(s.world().node_positions(s.body(), x));
    Throw t;
    t.node_speed = (x[node] - before).norm() / s.dt();
    s.end_manipulation();  // the release: the constraint goes, nothing else
    t.v_release = snap(s).v;
    return t;
}

}  // namespace

TEST_CASE("viewer: a quick drag and release throws a free body, which flies, lands on the ground and comes to rest") {
    auto made = ViewerSim::create(std::string(HM_SCENE_DIR) + "/bunny_ground.json", "", nullptr);
    REQUIRE(made);
    ViewerSim& s = *made.value();
    REQUIRE(s.model()->floating);
    REQUIRE(s.scene().colliders.size() == 1);  // the plane y = 0
    const double ground = 0.0;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
    for (const auto& p : s.model()->rest_positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const double diag = (hi - lo).norm();

    // The scene throws the bunny onto the plane; let it come to rest there first.
    REQUIRE(s.set_actions(false));
    double lowest_min = 1e30;
    const int settled = settle(s, 1200, lowest_min);
    MESSAGE("the scene's own throw came to rest after " << settled * s.dt() << " s");
    REQUIRE(settled > 0);
    const Snapshot rest = snap(s);
    CHECK(std::abs(rest.lowest - ground) < 0.01 * diag);
    // Where the runtime has sleeping (ContactSettings::sleep, on by default) the body falls
    // asleep at rest: step on until it does (at most 3 s more).
    bool sleep_known = false;
    bool slept = is_asleep(s, sleep_known);
    for (int i = 0; sleep_known && !slept && i < 300; ++i) {
        REQUIRE(s.step());
        slept = is_asleep(s, sleep_known);
    }

    // Grab the bunny on its back: the boundary node nearest a point 1 m above its centre of
    // mass (the mouse picks boundary nodes). Grabbed there the pull goes near the centre of
    // mass and the throw carries little spin.
    std::vector<Eigen::Vector3d> x;
    REQUIRE(s.world().node_positions(s.body(), x));
    int top = -1;
    double best = 1e30;
    for (const auto& tri : s.model()->boundary_triangles)
        for (const int i : tri)
            if (const double d = (x[i] - (rest.com + Eigen::Vector3d::UnitY())).norm(); d < best) best = d, top = i;
    REQUIRE(top >= 0);
    MESSAGE("grabbed node " << top << " at " << (x[top] - rest.com).transpose() << " m from the centre of mass");
    REQUIRE_FALSE(s.anchored(top));

    SUBCASE("thrown up and sideways") {
        if (sleep_known) {
            MESSAGE("asleep at rest before the drag: " << slept);
            REQUIRE(slept);
            // The drag's constraint wakes a sleeping body at once (World::add_position_constraint).
            REQUIRE(s.begin_drag(top, x[top], false));
            bool k = false;
            CHECK_FALSE(is_asleep(s, k));
            s.end_manipulation();
        }
        const Eigen::Vector3d dir = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();  // up and along +x
        const double mouse_speed = 2.5;  // [m/s], for 0.2 s: 0.5 m
        const Throw t = drag_and_release(s, top, dir, mouse_speed, 10, 2, true);
        const Eigen::Vector3d v = t.v_release;
        const double along = v.dot(dir);
        const double cosine = along / std::max(1e-12, v.norm());
        MESSAGE("release: frame velocity " << v.transpose() << " m/s (" << along << " m/s along the drag, cos "
                                           << cosine << "), dragged node " << t.node_speed << " m/s (mouse "
                                           << mouse_speed << ")");
        CHECK(along > 0.5);
        CHECK(cosine > 0.7);  // within ~45 degrees of the drag direction
        CHECK(v.y() > 0.3);   // going up
        CHECK(v.x() > 0.3);   // and sideways
        // A hard drag moves the node with the mouse in every step of a frame (spread_drag).
        CHECK(t.node_speed > 0.7 * mouse_speed);
        CHECK(t.node_speed < 1.3 * mouse_speed);

        // Ballistic flight: it rises after the release, comes down, lands and rests.
        const Snapshot r0 = snap(s);
        double apex = r0.com.y(), lowest_after = 1e30;
        int first_touch = -1;
        int calm = 0, steps = 0;
        bool at_rest = false;
        for (; steps < 1500 && !at_rest; ++steps) {
            REQUIRE(s.step());
            const Snapshot o = snap(s);
            apex = std::max(apex, o.com.y());
            lowest_after = std::min(lowest_after, o.lowest);
            if (first_touch < 0 && o.lowest < ground + 0.01 * diag) first_touch = steps + 1;
            bool k = false;
            calm = (o.speed < 2e-3 && o.spin < 2e-2) ? calm + 1 : 0;
            at_rest = is_asleep(s, k) || calm * s.dt() >= 0.5;
        }
        const Snapshot end = snap(s);
        MESSAGE("flight: the centre of mass rose " << apex - r0.com.y() << " m above the release, the body touched the "
                                                   << "ground " << first_touch * s.dt() << " s after the release, at rest after "
                                                   << steps * s.dt() << " s; it moved " << (end.com - rest.com).x()
                                                   << " m along x; lowest node over the flight " << lowest_after
                                                   << " m, at the end " << end.lowest << " m (1 % of the diagonal: "
                                                   << 0.01 * diag << " m); final speed " << end.speed << " m/s, spin "
                                                   << end.spin << " rad/s");
        CHECK(apex - r0.com.y() > 0.02);              // it flew up
        CHECK(first_touch * s.dt() > 0.1);            // in the air for a while before it came down
        CHECK(lowest_after > ground - 0.01 * diag);   // never through the ground
        CHECK(std::abs(end.lowest - ground) < 0.01 * diag);  // on the ground at the end
        CHECK((end.com - rest.com).x() > 0.1);        // thrown sideways, not dropped in place
        REQUIRE(at_rest);
        CHECK(end.speed < 0.01);
        CHECK(end.spin < 0.05);
        if (sleep_known) {  // and, resting on the ground, it falls asleep again
            bool asleep = is_asleep(s, sleep_known);
            for (int i = 0; !asleep && i < 300; ++i) {
                REQUIRE(s.step());
                asleep = is_asleep(s, sleep_known);
            }
            CHECK(asleep);
        }
    }

    SUBCASE("unspread: a hard drag with a frame's steps not spread lets go of the body nearly at rest") {
        // The same drag without spread_drag: the node jumps in the first step of each frame and
        // stands in the second, so at the release it (and the body there) hardly moves.
        const Eigen::Vector3d dir = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();
        const Throw t = drag_and_release(s, top, dir, 2.5, 10, 2, false);
        MESSAGE("unspread release: frame velocity " << t.v_release.transpose() << " m/s, dragged node "
                                                    << t.node_speed << " m/s");
        CHECK(t.node_speed < 0.5);
        CHECK(t.v_release.dot(dir) < 1.0);  // the spread drag above gives ~2.4 m/s
    }
}
