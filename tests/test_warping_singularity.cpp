// Hard constraints that hold a warped body where modal warping is singular. W(w) loses rank
// where a node's rotation |w| reaches 2 pi. A face of the stability atlas's bar driven by hard
// position constraints to a full turn then sat on that singularity: its energy grew 23-790x and
// the step diverged. Two mechanisms keep such runs finite and their energy bounded:
// - relax_singular_constraints: a step whose hard targets hold still may not gain energy (they
//   do no work); one that does is re-solved with the rows' near-singular directions free;
// - max_step_rotation: a step that would turn a node by more than the limit is refused, with
//   the node and the amount, and the state is left unchanged.
// Each test also runs with the mechanism off, to show that it is what makes the difference.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "hybridmodal/hybridmodal.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {

// The atlas's bar: 1 x 0.2 x 0.2 m, 8 x 2 x 2 cells, anchored at x = 0, E 1 MPa, nu 0.45.
ModelPtr atlas_bar(int modes) {
    auto s = hmtest::one_region_scene(1e6, 0.45, 1000, modes);
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    return hmtest::share(bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2), nullptr, s));
}

struct FaceRun {
    int steps = 0;             // steps that succeeded
    std::string failure;       // the refused step's message
    bool unchanged = true;     // the refused step left q and v as they were
    double e_ramp = 0;         // largest energy while the face turns [J]
    double e_hold = 0;         // largest energy while it is held [J]
    int relaxed = 0;           // steps with constraints_relaxed
    double worst_miss = 0;     // largest driven-node miss after a step [m]
};

// The end face's 9 nodes held by hard position constraints whose targets turn the face about
// its centre by `angle` about `axis`, ramped over 120 steps of 10 ms, then held for 80.
FaceRun drive_face(const ModelPtr& model, const Eigen::Vector3d& axis, double angle, const BodyDesc& d0) {
    WorldDesc wd;
    wd.gravity.setZero();
    wd.threads = 1;
    World world(wd);
    BodyDesc d = d0;
    d.alpha = 3.0;
    auto body = world.create_body(model, d);
    REQUIRE(body);
    const Eigen::Vector3d c(1.0, 0.1, 0.1);
    std::vector<int> face;
    for (int i = 0; i < static_cast<int>(model->rest_positions.size()); ++i)
        if (std::abs(model->rest_positions[i].x() - 1.0) < 1e-9) face.push_back(i);
    REQUIRE(face.size() == 9);
    std::vector<ConstraintId> cs;
    for (int n : face) {
        auto id = world.add_position_constraint(*body, n, model->rest_positions[n]);
        REQUIRE(id);
        cs.push_back(*id);
    }
    FaceRun r;
    for (int s = 1; s <= 200; ++s) {
        const double t = std::min(1.0, s / 120.0);
        const Eigen::Matrix3d R = Eigen::AngleAxisd(angle * t, axis).toRotationMatrix();
        for (size_t j = 0; j < face.size(); ++j)
            REQUIRE(world.set_constraint_target(cs[j], c + R * (model->rest_positions[face[j]] - c)));
        Eigen::VectorXd q0, v0, q1, v1;
        REQUIRE(world.get_state(*body, q0, v0));
        if (auto st = world.step(0.01); !st) {
            r.failure = st.message();
            REQUIRE(world.get_state(*body, q1, v1));
            r.unchanged = q1 == q0 && v1 == v0;
            break;
        }
        r.steps = s;
        auto st = world.stats(*body);
        REQUIRE(st);
        const double E = st->kinetic_energy + st->elastic_energy;
        (s <= 120 ? r.e_ramp : r.e_hold) = std::max(s <= 120 ? r.e_ramp : r.e_hold, E);
        r.relaxed += st->constraints_relaxed ? 1 : 0;
        r.worst_miss = std::max(r.worst_miss, st->constraint_residual);
    }
    return r;
}

}  // namespace

TEST_CASE("a face twisted to a full turn and held: the relaxed solve keeps the energy bounded") {
    const auto model = atlas_bar(120);
    const Eigen::Vector3d x(1, 0, 0);
    BodyDesc on;
    const FaceRun r = drive_face(model, x, 2 * M_PI, on);
    MESSAGE("relaxed: " << r.steps << " steps, " << r.relaxed << " relaxed, energy ramp " << r.e_ramp << " J, hold "
                        << r.e_hold << " J, worst miss " << r.worst_miss << " m; " << r.failure);
    CHECK(r.steps == 200);
    CHECK(r.relaxed > 0);
    CHECK(r.e_hold <= 1.05 * r.e_ramp);  // held still: bounded (before: 22x, see below)
    CHECK(r.worst_miss < 5e-3);          // the relaxed rows miss by millimetres, not more

    BodyDesc off;
    off.relax_singular_constraints = false;
    const FaceRun o = drive_face(model, x, 2 * M_PI, off);
    MESSAGE("as before: " << o.steps << " steps, energy ramp " << o.e_ramp << " J, hold " << o.e_hold << " J; " << o.failure);
    CHECK(o.relaxed == 0);
    CHECK((o.steps < 200 || o.e_hold > 5 * o.e_ramp));  // the old solve gains energy and is stopped
    CHECK(o.e_hold > 5 * o.e_ramp);

    // Turns that do not sit on the singularity never relax (a 1.5 pi twist, and 3 pi, which
    // passes 2 pi while the face moves).
    for (double turns : {1.5, 3.0}) {
        const FaceRun k = drive_face(model, x, turns * M_PI, on);
        CAPTURE(turns);
        CHECK(k.steps == 200);
        CHECK(k.relaxed == 0);
    }
}

TEST_CASE("a face bent to a full turn: the step that would turn a node too far is refused, state unchanged") {
    const auto model = atlas_bar(40);
    const Eigen::Vector3d y(0, 1, 0);
    BodyDesc on;
    const FaceRun r = drive_face(model, y, 2 * M_PI, on);
    MESSAGE("limited: " << r.steps << " steps, energy ramp " << r.e_ramp << " J, hold " << r.e_hold << " J; " << r.failure);
    REQUIRE(!r.failure.empty());
    CHECK(r.failure.find("max_step_rotation") != std::string::npos);
    CHECK(r.failure.find("region 'body' node") != std::string::npos);
    CHECK(r.unchanged);
    CHECK(r.steps > 100);  // the bend runs most of the way

    BodyDesc off;
    off.max_step_rotation = std::numeric_limits<double>::infinity();
    const FaceRun o = drive_face(model, y, 2 * M_PI, off);
    MESSAGE("no limit: " << o.steps << " steps, energy ramp " << o.e_ramp << " J, hold " << o.e_hold << " J; " << o.failure);
    // Without the limit the same run goes on past that step and its energy explodes before
    // the coordinates check stops it.
    CHECK(o.steps > r.steps);
    CHECK(std::max(o.e_ramp, o.e_hold) > 100 * r.e_ramp);

    // The limit is an argument like any other.
    World world;
    BodyDesc bad;
    for (double v : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
        bad.max_step_rotation = v;
        auto id = world.create_body(model, bad);
        CHECK(!id);
        if (!id) CHECK(id.message().find("max_step_rotation") != std::string::npos);
    }
}

// The rotation-aware nonlinear tier takes its elastic forces through the exact Jacobian of the
// warped positions; its point forces then go the same way (J^T F, the consistent projection).
// The paper's rotated form Phi^T R^T F is no gradient: on the atlas's undamped 1e4 N tip force it
// gained 62-103x the work put in, the bar swinging its nodes past 2 pi of rotation.
TEST_CASE("rotation-aware tier: a 1e4 N tip force is energy-bounded with J^T F, not with the rotated projection") {
    auto s = hmtest::one_region_scene(1e6, 0.45, 1000, 20);
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    s.simulation.nonlinear = true;
    s.simulation.warping = true;
    const auto model = hmtest::share(bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2), nullptr, s));
    std::vector<int> face;
    for (int i = 0; i < static_cast<int>(model->rest_positions.size()); ++i)
        if (std::abs(model->rest_positions[i].x() - 1.0) < 1e-9) face.push_back(i);
    REQUIRE(face.size() == 9);
    const Eigen::Vector3d F(0, -1e4 / 9, 0);
    auto run = [&](ForceProjection fp, double& w_max) {
        WorldDesc wd;
        wd.gravity.setZero();
        wd.threads = 1;
        World world(wd);
        BodyDesc d;
        d.nonlinear = d.warping = true;
        d.force_projection = fp;
        auto body = world.create_body(model, d);
        REQUIRE(body);
        double e_max = 0, work_max = 0;
        w_max = 0;
        std::vector<Eigen::Vector3d> x;
        for (int step = 0; step < 200; ++step) {
            for (int n : face) REQUIRE(world.add_node_force(*body, n, F));
            if (!world.step(0.01)) return std::numeric_limits<double>::infinity();
            auto st = world.stats(*body);
            REQUIRE(st);
            REQUIRE(world.node_positions(*body, x));
            double work = 0;  // of the constant tip load: F . (x - X) summed over the face
            for (int n : face) work += F.dot(x[n] - model->rest_positions[n]);
            e_max = std::max(e_max, st->kinetic_energy + st->elastic_energy);
            work_max = std::max(work_max, work);
            w_max = std::max(w_max, st->max_modal_rotation);
        }
        return e_max / work_max;
    };
    double w_consistent = 0, w_rotated = 0;
    const double consistent = run(ForceProjection::Consistent, w_consistent);
    const double rotated = run(ForceProjection::Rotated, w_rotated);
    MESSAGE("E_max / W_in: J^T F " << consistent << " (max |w| " << w_consistent << " rad), rotated " << rotated
                                    << " (max |w| " << w_rotated << " rad)");
    CHECK(consistent <= 1.1);  // the atlas's bound (a step of the linearised forces is not exact)
    CHECK(rotated > 5);
}
