// Body-body contact of the full-space reference (CorotationalFem with ContactDesc::bodies;
// docs/CONTACT.md, "Reference"): two stiff boxes stacked on a plane rest at the analytic
// height without sinking and without gaining energy; two boxes colliding head-on keep their
// momentum and do not pass through each other; the evaluation harness runs a two-instance
// scene in both solvers and the stack's rest heights agree.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hybridmodal/evaluation.hpp"
#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

namespace {

using hm::reference::CorotationalFem;
using Eigen::Vector3d;

constexpr double kG = 9.81;
constexpr double kA = 0.2, kH = 0.1;  // box 0.2 x 0.1 x 0.2 m (4 x 2 x 4 cells)

// Two copies of the box, the second `lift` above the first (rest positions), as one reference.
struct Stack {
    hm::reference::BodyUnion u;
    CorotationalFem f;
};
Stack two_boxes(double E, double lift, std::vector<hm::Collider> colliders, double alpha = 0, double body_mu = 0.5) {
    const auto box = hmtest::box_mesh(4, 2, 4, kA, kH, kA);
    auto upper = box;
    for (auto& p : upper.nodes) p.y() += lift;
    auto u = hm::reference::make_body_union({box, upper});
    CorotationalFem::Desc d;
    d.E.assign(u.mesh.tets.size(), E);
    d.nu.assign(u.mesh.tets.size(), 0.3);
    d.rho.assign(u.mesh.tets.size(), 1000);
    d.lumped = true;
    d.alpha = alpha;
    d.contact.colliders = std::move(colliders);
    d.contact.bodies = u.body;
    d.contact.body_friction = body_mu;
    auto f = CorotationalFem::create(u.mesh, d);
    REQUIRE_MESSAGE(f.is_ok(), f.message());
    return {std::move(u), std::move(f.value())};
}

hm::Collider ground(double mu = 0.5) {
    auto c = hm::Collider::plane(Vector3d::Zero(), Vector3d::UnitY(), {mu, 0});
    REQUIRE_MESSAGE(c.is_ok(), c.message());
    return *c;
}

Eigen::VectorXd gravity(const CorotationalFem& f) {
    Eigen::VectorXd g(3 * f.lumped_mass().size());
    for (Eigen::Index i = 0; i < f.lumped_mass().size(); ++i) g.segment<3>(3 * i) = f.lumped_mass()[i] * Vector3d(0, -kG, 0);
    return g;
}

// Kinetic + gravity + elastic energy [J]; elastic 1/2 u^T K0 u (u = x - X), exact for bodies
// that translate without turning.
double energy(const CorotationalFem& f) {
    const auto& m = f.lumped_mass();
    double e = 0;
    for (Eigen::Index i = 0; i < m.size(); ++i)
        e += 0.5 * m[i] * f.velocity().segment<3>(3 * i).squaredNorm() + m[i] * kG * f.positions()[3 * i + 1];
    const Eigen::VectorXd u = f.positions() - f.rest_positions();
    return e + 0.5 * u.dot(f.rest_stiffness() * u);
}

// Mean y of the nodes [first, last) whose rest y equals y_rest (a face of a box).
double face_y(const std::vector<Vector3d>& X, const std::vector<Vector3d>& x, int first, int last, double y_rest) {
    double s = 0;
    int k = 0;
    for (int i = first; i < last; ++i)
        if (std::abs(X[i].y() - y_rest) < 1e-9) s += x[i].y(), ++k;
    return k ? s / k : 1e300;
}

}  // namespace

TEST_CASE("reference stack: two stiff boxes stacked on a plane rest at the analytic height, no sinking, no energy gained") {
    // Lower box 1 mm above the plane, upper box 1 mm above the lower (same footprint: its bottom
    // corners land on the lower box's top corners, the edge/corner tie of the nearest face).
    // Analytic rest: the upper box's bottom at H = 0.1 m; each contact closes to at most its slop
    // (1e-4 of the box's diagonal, 3e-5 m), so the bottom is in [H - 2 slop, H] up to the
    // elastic shortening of the lower box, the 1-D column (m_u g / A + m_l g / (2 A)) H / E =
    // 1.5 rho g H^2 / E = 1.5e-6 m at E 1e8 (allowed twice: the faces' nodes are not a column).
    // Measured: the bottom at H - 6.13e-5 m (2 slop + 1.3e-6), 3.0e-5 m (the slop) into the
    // lower box's top.
    const double diag = std::sqrt(kA * kA + kH * kH + kA * kA), slop = 1e-4 * diag;
    const double column = 1.5 * 1000 * kG * kH * kH / 1e8;
    auto st = two_boxes(1e8, kH + 0.001, {ground()});
    CorotationalFem& f = st.f;
    {
        Eigen::VectorXd x = f.rest_positions();
        for (Eigen::Index i = 0; i < x.size() / 3; ++i) x[3 * i + 1] += 0.001;
        f.set_state(x, Eigen::VectorXd::Zero(x.size()));
    }
    const int n = st.u.node_offset[1], N = st.u.node_offset[2];
    const auto& X = st.u.mesh.nodes;
    const Eigen::VectorXd g = gravity(f);
    const double h = 0.005;
    double e_prev = energy(f), max_gain = 0, bottom_half = 0, max_body_pen = 0;
    for (int s = 1; s <= 300; ++s) {  // 1.5 s: settled after 0.5 s, then 1 s at rest
        REQUIRE(f.step(h, g).is_ok());
        const double e = energy(f);
        max_gain = std::max(max_gain, e - e_prev);
        e_prev = e;
        if (s > 20) max_body_pen = std::max(max_body_pen, f.last_contact().max_body_penetration);
        if (s == 100) bottom_half = face_y(X, f.node_positions(), n, N, kH + 0.001);
    }
    const auto x = f.node_positions();
    const double upper_bottom = face_y(X, x, n, N, kH + 0.001), lower_top = face_y(X, x, 0, n, kH);
    INFO("upper bottom " << upper_bottom << " m (H " << kH << "), lower top " << lower_top << ", sink 0.5 -> 1.5 s "
                         << bottom_half - upper_bottom << " m, energy gain per step <= " << max_gain << " J, body contacts "
                         << f.last_contact().body_active << ", deepest in the other body " << max_body_pen);
    CHECK(upper_bottom > kH - 2 * slop - 2 * column);
    CHECK(upper_bottom < kH + 1e-6);
    CHECK(upper_bottom - lower_top > -slop - column);  // within the slop of the lower box's top
    CHECK(upper_bottom - lower_top < 1e-6);          // touching, not hovering
    CHECK(std::abs(bottom_half - upper_bottom) < 0.1 * slop);  // no sinking over 1 s
    CHECK(max_gain <= 1e-5);                                   // of 8 J dropped; m g slop = 1.2e-3 J
    CHECK(max_body_pen < 1.5 * slop);
    CHECK(f.last_contact().body_active >= 4);
    CHECK(f.last_contact().converged);
    CHECK(f.velocity().cwiseAbs().maxCoeff() < 1e-3);
    // The stack stays centred (no sideways push from the corner ties).
    Vector3d cu = Vector3d::Zero();
    for (int i = n; i < N; ++i) cu += x[i];
    cu /= N - n;
    CHECK(std::abs(cu.x() - 0.5 * kA) < 1e-6);
    CHECK(std::abs(cu.z() - 0.5 * kA) < 1e-6);
}

TEST_CASE("reference stack: two boxes colliding head-on keep their momentum and do not pass through each other") {
    // No gravity, no collider: the boxes approach along x at +-1 m/s (0.4 m apart, the step moves
    // each 5 mm). Body-body restitution 0 (the runtime's default): they end moving together at
    // the mean velocity, 0. Momentum is exact up to the solver's tolerance (the impulses are
    // equal and opposite).
    const double diag = std::sqrt(kA * kA + kH * kH + kA * kA);
    auto st = two_boxes(1e7, 0, {}, 0, 0.5);
    CorotationalFem& f = st.f;
    const int n = st.u.node_offset[1], N = st.u.node_offset[2];
    Eigen::VectorXd x = f.rest_positions(), v = Eigen::VectorXd::Zero(x.size());
    for (int i = n; i < N; ++i) x[3 * i] += kA + 0.2;  // the second box 0.2 m to the right
    for (int i = 0; i < N; ++i) v[3 * i] = i < n ? 1.0 : -1.0;
    f.set_state(x, v);
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(x.size());
    const auto& m = f.lumped_mass();
    auto momentum = [&]() {
        Vector3d p = Vector3d::Zero();
        for (int i = 0; i < N; ++i) p += m[i] * f.velocity().segment<3>(3 * i);
        return p;
    };
    double min_gap = 1e300, max_body_pen = 0;
    int touched = 0;
    for (int s = 0; s < 60; ++s) {  // 0.3 s: they meet at 0.1 s
        REQUIRE(f.step(0.005, zero).is_ok());
        double right_of_a = -1e300, left_of_b = 1e300;
        for (int i = 0; i < N; ++i) {
            if (i < n) right_of_a = std::max(right_of_a, f.positions()[3 * i]);
            else left_of_b = std::min(left_of_b, f.positions()[3 * i]);
        }
        min_gap = std::min(min_gap, left_of_b - right_of_a);
        max_body_pen = std::max(max_body_pen, f.last_contact().max_body_penetration);
        touched += f.last_contact().body_active > 0 ? 1 : 0;
    }
    double va = 0, vb = 0, ma = 0, mb = 0;
    for (int i = 0; i < N; ++i) (i < n ? va : vb) += m[i] * f.velocity()[3 * i], (i < n ? ma : mb) += m[i];
    va /= ma, vb /= mb;
    const Vector3d p = momentum();
    INFO("min gap " << min_gap << " m, deepest " << max_body_pen << " m, end velocities " << va << " / " << vb
                    << ", momentum " << p.transpose() << ", steps in contact " << touched);
    REQUIRE(touched > 0);
    CHECK(p.norm() < 1e-6 * ma);                     // started at 0: equal and opposite impulses
    CHECK(min_gap > -0.002 * diag);                  // they do not pass through each other
    CHECK(max_body_pen < 0.002 * diag);
    CHECK(std::abs(va) < 0.1);                       // inelastic: the approach speed is gone
    CHECK(std::abs(vb) < 0.1);
}

TEST_CASE("reference stack: bodies that share a tet or name no body are refused") {
    const auto box = hmtest::box_mesh(2, 1, 2, kA, kH, kA);
    CorotationalFem::Desc d;
    d.E.assign(box.tets.size(), 1e6);
    d.nu.assign(box.tets.size(), 0.3);
    d.rho.assign(box.tets.size(), 1000);
    d.contact.bodies.assign(box.nodes.size(), 0);
    d.contact.bodies[box.tets[0][1]] = 1;
    auto f = CorotationalFem::create(box, d);
    REQUIRE_FALSE(f.is_ok());
    CHECK(f.message().find("joins two bodies") != std::string::npos);
    d.contact.bodies.assign(3, 0);
    auto f2 = CorotationalFem::create(box, d);
    REQUIRE_FALSE(f2.is_ok());
    CHECK(f2.message().find("one body per node") != std::string::npos);
}

TEST_CASE("reference stack: the harness runs a two-instance stack in both solvers; the rest heights agree") {
    // The scene: two stiff boxes (E 1e8, 20 modes) as two instances, the lower 1 mm above the
    // ground plane, the upper 1 mm above it, damped (alpha 4), 1 s at dt 0.01. run_reduced makes two
    // bodies, run_reference one FEM system with body-body contact. Analytic: the upper box's
    // bottom at H within the two slops (3e-5 m each) and twice the lower box's 1-D column
    // shortening (1.5e-6 m, as above). Measured: reduced H - 6.06e-5 m, reference H - 6.13e-5 m
    // (they agree to 1e-6 m, 3 % of the slop), RMS of all nodes 5.1e-6 of the diagonal (mean over
    // the run; 1.3e-4 at the worst frame; 2.8e-5 and 2.1e-3 before the runtime's active-set finish).
    const double diag = std::sqrt(kA * kA + kH * kH + kA * kA), slop = 1e-4 * diag;
    const double column = 1.5 * 1000 * kG * kH * kH / 1e8;
    auto scene = hmtest::one_region_scene(1e8, 0.3, 1000, 20);
    scene.lumped_mass = true;
    scene.simulation.dt = 0.01;
    scene.simulation.alpha = 4;
    scene.simulation.gravity = Vector3d(0, -kG, 0);
    hm::ColliderDesc plane;
    plane.type = hm::ColliderDesc::Type::Plane;
    scene.colliders.push_back(plane);
    hm::InitialState lower, upper;
    lower.position = Vector3d(0.5 * kA, 0.5 * kH + 0.001, 0.5 * kA);
    upper.position = Vector3d(0.5 * kA, 1.5 * kH + 0.002, 0.5 * kA);
    scene.instances = {lower, upper};
    scene.initial = lower;
    const auto mesh = hmtest::box_mesh(4, 2, 4, kA, kH, kA);
    const auto c = hm::eval::SceneCase::from_memory(scene, mesh, "stack");
    auto model = hm::eval::bake_case(c, hm::eval::Knobs{}, nullptr);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    hm::eval::RunOptions ro;
    ro.frames = 100;
    auto red = hm::eval::run_reduced(c, *model, hm::eval::Knobs{}, ro);
    REQUIRE_MESSAGE(red.is_ok(), red.message());
    hm::eval::ReferenceOptions rf;
    rf.frames = 100;
    auto ref = hm::eval::run_reference(c, (*model)->tet_region, rf);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    REQUIRE(red->finite);
    REQUIRE(ref->finite);
    const int n = static_cast<int>(mesh.nodes.size());
    REQUIRE(red->nodes.back().size() == static_cast<size_t>(2 * n));
    REQUIRE(ref->nodes.back().size() == static_cast<size_t>(2 * n));
    // The bottom face of the upper body: the mesh's y = 0 nodes, second copy.
    std::vector<Vector3d> X2(2 * n);
    for (int i = 0; i < 2 * n; ++i) X2[i] = mesh.nodes[i % n];
    const double red_bottom = face_y(X2, red->nodes.back(), n, 2 * n, 0.0);
    const double ref_bottom = face_y(X2, ref->nodes.back(), n, 2 * n, 0.0);
    const double red_lower_top = face_y(X2, red->nodes.back(), 0, n, kH);
    const double ref_lower_top = face_y(X2, ref->nodes.back(), 0, n, kH);
    auto cmp = hm::eval::compare(**model, *red, *ref, hm::eval::tip_node(**model));
    REQUIRE(cmp.is_ok());
    INFO("upper bottom y: reduced " << red_bottom << ", reference " << ref_bottom << " (H " << kH << "); lower top: "
                                    << red_lower_top << " / " << ref_lower_top << "; rms mean " << cmp->rms_mean
                                    << ", max " << cmp->rms_max << " of the diagonal");
    CHECK(std::abs(ref_bottom - kH) < 2 * slop + 2 * column);
    CHECK(std::abs(red_bottom - kH) < 2 * slop + 2 * column);
    CHECK(std::abs(red_bottom - ref_bottom) < 0.2 * slop);  // measured 0.03 slop
    CHECK(ref_bottom - ref_lower_top > -slop - column);
    CHECK(red_bottom - red_lower_top > -slop - column);
    CHECK(cmp->rms_mean < 1e-4);  // both fall 1-2 mm and settle the same way (measured 5.1e-6)
}
