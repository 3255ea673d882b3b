// The nonlinear tier's energy bound (BodyDesc::bound_nonlinear_energy). The tier's step is
// linearly implicit: forces and tangent from the step's start, and with rotation-aware kinematics
// gravity's generalised force J(q)^T M g changes along the step as well. A bar too soft to hold
// its own weight (the stability atlas's E 100 Pa row) gained energy that way: 1.11x the work
// gravity put in. With the bound, a step that would raise H = KE + E_el + V_gravity without work
// put in has its modal velocities scaled so that H does not grow. Each case also runs with the
// bound off, to show the difference, and a healthy body's motion is shown unchanged.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "hybridmodal/hybridmodal.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {

// The atlas's bar: 1 x 0.2 x 0.2 m, 8 x 2 x 2 cells, anchored at x = 0, nu 0.45, rho 1000,
// baked for the nonlinear tier (modes and their derivatives).
ModelPtr soft_bar(double E) {
    auto s = hmtest::one_region_scene(E, 0.45, 1000, 20);
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    s.simulation.nonlinear = true;
    return hmtest::share(bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2), nullptr, s));
}

struct EnergyRun {
    double max_gain = 0;       // largest one-step rise of H [J]
    double max_ratio = 0;      // max over the run of (KE + E_el) / (work of gravity)
    double h_start = 0;        // H before the first step [J]
    double h_max = 0;          // largest H over the run [J]
    int bounded = 0;           // steps with energy_bounded
    std::vector<Eigen::VectorXd> q;  // the reduced state after each step
};

EnergyRun run(const ModelPtr& model, bool bound, int steps) {
    World world(WorldDesc{Eigen::Vector3d(0, -9.81, 0), nullptr, 1, {}});
    BodyDesc d;
    d.nonlinear = true;
    d.warping = true;  // the rotation-aware kinematics
    d.bound_nonlinear_energy = bound;
    auto b = world.create_body(model, d);
    REQUIRE(b.is_ok());
    EnergyRun r;
    auto H = [&]() {
        auto st = world.stats(*b);
        REQUIRE(st.is_ok());
        return std::make_pair(st->kinetic_energy + st->elastic_energy + st->potential_energy,
                              std::make_pair(st->kinetic_energy + st->elastic_energy, -st->potential_energy));
    };
    double h_prev = H().first;
    r.h_start = r.h_max = h_prev;
    for (int s = 0; s < steps; ++s) {
        REQUIRE(world.step(0.01).is_ok());
        const auto [h, parts] = H();
        r.max_gain = std::max(r.max_gain, h - h_prev);
        r.h_max = std::max(r.h_max, h);
        if (parts.second > 0) r.max_ratio = std::max(r.max_ratio, parts.first / parts.second);
        h_prev = h;
        auto st = world.stats(*b);
        r.bounded += st->energy_bounded ? 1 : 0;
        Eigen::VectorXd q, v;
        REQUIRE(world.get_state(*b, q, v).is_ok());
        r.q.push_back(q);
    }
    return r;
}

}  // namespace

TEST_CASE("nonlinear tier, rotation-aware: a bar too soft to hold its own weight gains no energy with the bound, and does without it") {
    const auto model = soft_bar(100);
    const EnergyRun on = run(model, true, 200), off = run(model, false, 200);
    MESSAGE("E 100 Pa, 200 steps of 10 ms: bound on: largest one-step rise of H " << on.max_gain << " J, (KE + E_el) / W_gravity up to "
            << on.max_ratio << ", " << on.bounded << " steps bounded; off: rise " << off.max_gain << " J, ratio " << off.max_ratio);
    // With the bound H never rises in a step, beyond rounding of the energies in play (the bound
    // leaves gains of 1e-12 of them alone; the stats evaluate them again: 1e-9 of them here).
    const double scale = std::max(std::abs(on.h_start), std::abs(on.h_max)) + 1.0;
    CHECK(on.max_gain <= 1e-9 * scale);
    CHECK(on.bounded > 0);
    CHECK(on.max_ratio <= 1.0 + 1e-9);
    // Without it the same run gains: H rises in single steps, and the energy exceeds the work.
    CHECK(off.bounded == 0);
    CHECK(off.max_gain > 1.0);
    CHECK(off.max_ratio > 1.05);
}

TEST_CASE("nonlinear tier: the energy bound leaves a body that does not gain energy as it was") {
    // E 1 MPa: the bar sags and swings without gaining energy; the bound must not change it
    // (its step then starts from the force and tangent the bound evaluated at q1: the same
    // numbers as evaluating them again).
    const auto model = soft_bar(1e6);
    const EnergyRun on = run(model, true, 150), off = run(model, false, 150);
    double worst = 0, size = 0;
    for (size_t s = 0; s < on.q.size(); ++s) worst = std::max(worst, (on.q[s] - off.q[s]).norm()), size = std::max(size, off.q[s].norm());
    MESSAGE("E 1 MPa: " << on.bounded << " steps bounded; largest difference in q " << worst << " of " << size);
    CHECK(size > 0);
    CHECK(on.bounded == 0);
    CHECK(worst == 0.0);  // bit for bit
}
