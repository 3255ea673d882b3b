// The reference's prescribed nodes (ReferenceOptions::prescribed): hard constraints inside each
// step, as the reduced run's hard position constraints are. The stability atlas drives a bar's
// end face around its centre this way. Until 2026-12-25 its reference stepped the face nodes
// freely and then overwrote them with the path, injecting the miss as velocity: a different
// problem, under which even a complete basis was 1 % of the diagonal "off" at a 9 degree turn.
// Independent check: the nonlinear tier with every mode and every tet is the co-rotational
// reference in other coordinates (docs/ACCURACY.md), so with the same constraint semantics the
// two runs must agree to rounding; with the overwritten state they must not.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hybridmodal/evaluation.hpp"
#include "hybridmodal/hybridmodal.hpp"
#include "test_util.hpp"

using namespace hm;
using namespace hm::eval;

TEST_CASE("reference: prescribed nodes hold their path inside the step; the complete nonlinear tier then matches it to rounding") {
    const double L = 1.0, W = 0.2, tol = 1e-6;
    auto s = hmtest::one_region_scene(1e6, 0.45, 1000, 0, /*all=*/true);
    s.anchors.push_back({Eigen::Vector3d(-tol, -W, -W), Eigen::Vector3d(tol, 2 * W, 2 * W)});
    s.lumped_mass = true;
    s.simulation.dt = 0.01;
    s.simulation.alpha = 3;
    s.simulation.gravity = Eigen::Vector3d::Zero();
    s.simulation.warping = false;
    s.simulation.nonlinear = true;
    s.simulation.cubature_tolerance = 0;  // every tet
    const SceneCase sc = SceneCase::from_memory(s, hmtest::box_mesh(4, 1, 1, L, W, W), "prescribed face");
    auto model = bake_case(sc, Knobs{}, nullptr);
    REQUIRE(model.is_ok());
    const Model& m = **model;
    std::vector<int> face;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (int i = 0; i < static_cast<int>(m.rest_positions.size()); ++i)
        if (m.rest_positions[i].x() >= L - tol) face.push_back(i), centre += m.rest_positions[i];
    REQUIRE(face.size() == 4);
    centre /= static_cast<double>(face.size());
    const int steps = 120;
    const double ramp = 0.8, angle = 0.25 * M_PI;  // turned 45 degrees about y over 0.8 s, then held
    auto path = [&](int p, double t) {
        const Eigen::Matrix3d R = Eigen::AngleAxisd(angle * std::min(1.0, t / ramp), Eigen::Vector3d::UnitY()).toRotationMatrix();
        return Eigen::Vector3d(centre + R * (m.rest_positions[p] - centre));
    };

    // The reduced run: every face node held on the path by a hard position constraint.
    std::vector<ConstraintId> held;
    RunOptions ro;
    ro.frames = steps;
    ro.setup = [&](World& w, BodyId b, const Model& mm) -> Status {
        for (int p : face) {
            auto c = w.add_position_constraint(b, p, mm.rest_positions[p]);
            if (!c) return c.status();
            held.push_back(*c);
        }
        return Status::ok();
    };
    ro.per_frame = [&](World& w, BodyId, int, double t1) {
        for (size_t j = 0; j < face.size(); ++j) REQUIRE(w.set_constraint_target(held[j], path(face[j], t1)).is_ok());
    };
    auto reduced = run_reduced(sc, *model, Knobs{}, ro);
    REQUIRE(reduced.is_ok());
    REQUIRE(reduced->finite);
    REQUIRE(reduced->steps == steps);

    // The reference with the face prescribed.
    ReferenceOptions rf;
    rf.frames = steps;
    for (int p : face) rf.prescribed.emplace_back(p, [&, p](double t1) { return path(p, t1); });
    auto ref = run_reference(sc, m.tet_region, rf);
    REQUIRE(ref.is_ok());
    REQUIRE(ref->steps == steps);
    // The old form: a free step, then the face overwritten with the path (miss / h as velocity).
    ReferenceOptions old;
    old.frames = steps;
    old.post_step = [&](reference::CorotationalFem& r, int, double t1) {
        Eigen::VectorXd x = r.positions(), v = r.velocity();
        for (int p : face) {
            const Eigen::Vector3d xn = path(p, t1);
            v.segment<3>(3 * p) = (xn - x.segment<3>(3 * p)) / s.simulation.dt;
            x.segment<3>(3 * p) = xn;
        }
        r.set_state(x, v);
    };
    auto snapped = run_reference(sc, m.tet_region, old);
    REQUIRE(snapped.is_ok());

    // The prescribed nodes end every step on the path.
    double miss = 0, motion = 0;
    for (int st = 0; st < steps; ++st)
        for (int p : face) {
            miss = std::max(miss, (ref->nodes[st][p] - path(p, (st + 1) * s.simulation.dt)).norm());
            motion = std::max(motion, (ref->nodes[st][p] - m.rest_positions[p]).norm());
        }
    const auto cmp = compare(m, *reduced, *ref, face[0]);
    const auto cmp_old = compare(m, *reduced, *snapped, face[0]);
    REQUIRE(cmp.is_ok());
    REQUIRE(cmp_old.is_ok());
    MESSAGE("face turned 45 degrees (" << m.total_modes << " coordinates, every tet): prescribed nodes off their path by at most "
            << miss << " m (they move " << motion << " m); complete nonlinear tier vs the reference: RMS " << cmp->rms_mean
            << ", worst node " << cmp->max_node << " of the diagonal; vs the overwritten reference: RMS " << cmp_old->rms_mean);
    CHECK(motion > 0.03);
    CHECK(miss < 1e-9 * motion);
    CHECK(cmp->rms_mean < 1e-8);
    CHECK(cmp->max_node < 1e-7);
    CHECK(cmp_old->rms_mean > 1e-3);  // a different problem
}
