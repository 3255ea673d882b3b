// Contact of the full-space reference (hm::reference::CorotationalFem with colliders;
// docs/CONTACT.md, "Reference"): checked against analytic rigid-body results with a
// near-rigid (stiff) block — resting without sinking, Coulomb's sliding acceleration on an
// incline and static friction, the rebound height of a restitution coefficient, no
// tunnelling at 10x the block's thickness per step, no energy gained — and against the
// reduced runtime (hm::World) for a soft body resting on a plane.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

namespace {

using hm::reference::CorotationalFem;
using Eigen::Vector3d;

constexpr double kG = 9.81;

// A free block [0,a] x [0,b] x [0,c] of one material (lumped mass), with colliders.
CorotationalFem block_fem(const hm::TetMesh& mesh, double E, double nu, double rho, std::vector<hm::Collider> colliders,
                          double alpha = 0) {
    CorotationalFem::Desc d;
    d.E.assign(mesh.tets.size(), E);
    d.nu.assign(mesh.tets.size(), nu);
    d.rho.assign(mesh.tets.size(), rho);
    d.lumped = true;
    d.alpha = alpha;
    d.contact.colliders = std::move(colliders);
    auto f = CorotationalFem::create(mesh, d);
    REQUIRE_MESSAGE(f.is_ok(), f.message());
    return std::move(f.value());
}

hm::Collider plane(const Vector3d& n, double mu, double e = 0, const Vector3d& p = Vector3d::Zero()) {
    auto c = hm::Collider::plane(p, n, {mu, e});
    REQUIRE_MESSAGE(c.is_ok(), c.message());
    return *c;
}

// Places the block's rest nodes rigidly (x = R X + t) with velocity v.
void place(CorotationalFem& f, const Eigen::Matrix3d& R, const Vector3d& t, const Vector3d& v = Vector3d::Zero()) {
    const Eigen::VectorXd& X = f.rest_positions();
    Eigen::VectorXd x(X.size()), vv(X.size());
    for (Eigen::Index i = 0; i < X.size() / 3; ++i) {
        x.segment<3>(3 * i) = R * X.segment<3>(3 * i) + t;
        vv.segment<3>(3 * i) = v;
    }
    f.set_state(x, vv);
}

Eigen::VectorXd gravity(const CorotationalFem& f) {
    Eigen::VectorXd g(3 * f.lumped_mass().size());
    for (Eigen::Index i = 0; i < f.lumped_mass().size(); ++i) g.segment<3>(3 * i) = f.lumped_mass()[i] * Vector3d(0, -kG, 0);
    return g;
}

Vector3d com(const CorotationalFem& f, const Eigen::VectorXd& x) {
    Vector3d c = Vector3d::Zero();
    double m = 0;
    for (Eigen::Index i = 0; i < f.lumped_mass().size(); ++i) c += f.lumped_mass()[i] * x.segment<3>(3 * i), m += f.lumped_mass()[i];
    return c / m;
}

// Kinetic + gravity + elastic energy [J]. Elastic: 1/2 u^T K0 u with u = x - X, exact for a body
// that translates without turning (K0 annihilates translations), as in the drop tests.
double energy(const CorotationalFem& f) {
    const auto& m = f.lumped_mass();
    double e = 0;
    for (Eigen::Index i = 0; i < m.size(); ++i)
        e += 0.5 * m[i] * f.velocity().segment<3>(3 * i).squaredNorm() + m[i] * kG * f.positions()[3 * i + 1];
    const Eigen::VectorXd u = f.positions() - f.rest_positions();
    return e + 0.5 * u.dot(f.rest_stiffness() * u);
}

// Deepest node inside a collider [m].
double penetration(const CorotationalFem& f, const hm::Collider& c) {
    double d = 0;
    for (const auto& p : f.node_positions()) d = std::max(d, -c.signed_distance(p));
    return d;
}

}  // namespace

TEST_CASE("reference contact: a stiff block dropped on a plane comes to rest on it, no sinking, no energy gained") {
    const auto mesh = hmtest::box_mesh(4, 2, 4, 0.2, 0.1, 0.2);
    const double diag = std::sqrt(0.2 * 0.2 + 0.1 * 0.1 + 0.2 * 0.2);
    const auto ground = plane(Vector3d::UnitY(), 0.5);
    auto f = block_fem(mesh, 1e8, 0.3, 1000, {ground});
    place(f, Eigen::Matrix3d::Identity(), Vector3d(0, 0.05, 0));  // bottom 5 cm above the plane
    const Eigen::VectorXd g = gravity(f);
    const double h = 0.005;
    double e_prev = energy(f), max_pen = 0, max_gain = 0;
    for (int s = 0; s < 300; ++s) {  // 1.5 s
        REQUIRE(f.step(h, g).is_ok());
        const double e = energy(f);
        max_gain = std::max(max_gain, e - e_prev);
        e_prev = e;
        if (s > 60) max_pen = std::max(max_pen, penetration(f, ground));
    }
    const Vector3d c = com(f, f.positions());
    INFO("com y " << c.y() << ", max penetration " << max_pen << ", contacts " << f.last_contact().active);
    CHECK(max_pen < 0.002 * diag);
    CHECK(std::abs(c.y() - 0.05) < 0.002 * diag);   // resting on its face: centre at half its height
    CHECK(std::abs(c.x() - 0.1) < 1e-6);            // no sideways drift
    CHECK(f.velocity().cwiseAbs().maxCoeff() < 1e-3);
    CHECK(f.last_contact().active >= 4);            // on its bottom face, not a point
    CHECK(f.last_contact().converged);
    // Every step: energy never grows, to the solver's tolerance (1e-5 J of the 2 J dropped; pushing
    // the block out of the plane by its slop would gain m g slop = 1.2e-3 J).
    CHECK(max_gain <= 1e-5);
}

TEST_CASE("reference contact: a stiff block on a 30 degree incline slides with g (sin - mu cos) at mu 0.3, sticks at mu 0.7") {
    const double theta = M_PI / 6;
    const Vector3d n(-std::sin(theta), std::cos(theta), 0);  // rises towards +x
    const Vector3d down = -Vector3d(std::cos(theta), std::sin(theta), 0);
    const auto mesh = hmtest::box_mesh(4, 2, 4, 0.2, 0.1, 0.2);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(theta, Vector3d::UnitZ()).toRotationMatrix();
    for (double mu : {0.3, 0.7}) {
        CAPTURE(mu);
        auto f = block_fem(mesh, 1e8, 0.3, 1000, {plane(n, mu)});
        place(f, R, Vector3d::Zero());  // bottom face on the incline
        const Eigen::VectorXd g = gravity(f);
        const double h = 0.005;
        const Vector3d c0 = com(f, f.positions());
        double v_a = 0, t_a = 0.2;
        Vector3d c_prev = c0;
        for (int s = 1; s <= 200; ++s) {  // 1 s
            REQUIRE(f.step(h, g).is_ok());
            const Vector3d c = com(f, f.positions());
            if (s == 40) v_a = (c - c_prev).dot(down) / h;
            c_prev = c;
            if (s == 200) {
                const double v_b = com(f, f.velocity()).dot(down);
                const double travel = (c - c0).norm();
                if (mu < 0.5) {
                    const double a = (v_b - v_a) / (1.0 - t_a);
                    const double a_exact = kG * (std::sin(theta) - mu * std::cos(theta));
                    INFO("a " << a << " exact " << a_exact);
                    CHECK(std::abs(a - a_exact) < 0.03 * a_exact);
                    CHECK(std::abs((c - c0).z()) < 1e-6);  // straight down the slope
                } else {
                    INFO("travel " << travel);
                    CHECK(travel < 1e-4);
                    CHECK(f.last_contact().sliding == 0);
                }
            }
        }
    }
}

TEST_CASE("reference contact: restitution 0.5 rebounds a dropped stiff block to a quarter of its drop height") {
    const auto mesh = hmtest::box_mesh(4, 2, 4, 0.2, 0.1, 0.2);
    const auto ground = plane(Vector3d::UnitY(), 0.5, 0.5);
    auto f = block_fem(mesh, 1e9, 0.3, 1000, {ground});
    const double drop = 0.2;
    place(f, Eigen::Matrix3d::Identity(), Vector3d(0, drop, 0));
    const Eigen::VectorXd g = gravity(f);
    const double h = 0.001;
    bool landed = false;
    double apex = 0;
    for (int s = 0; s < 450; ++s) {  // fall 0.2 s, up 0.1 s
        REQUIRE(f.step(h, g).is_ok());
        const double y = com(f, f.positions()).y() - 0.05;  // bottom height
        const double vy = com(f, f.velocity()).y();
        if (!landed && vy > 0) landed = true;
        if (landed) apex = std::max(apex, y);
    }
    INFO("apex " << apex << " of a drop of " << drop);
    REQUIRE(landed);
    CHECK(std::abs(apex - 0.25 * drop) < 0.1 * 0.25 * drop);
}

TEST_CASE("reference contact: a block moving 10x its thickness per step does not pass a plane or a thin box") {
    const double H = 0.05;
    const auto mesh = hmtest::box_mesh(4, 1, 4, 0.2, H, 0.2);
    const double diag = std::sqrt(0.2 * 0.2 + H * H + 0.2 * 0.2);
    const double h = 0.001;
    auto thin = hm::Collider::box(Vector3d(0.1, -0.005, 0.1), Vector3d(1, 0.005, 1), Vector3d::Zero(), {0.5, 0});
    REQUIRE(thin.is_ok());
    for (int which = 0; which < 2; ++which) {
        CAPTURE(which);
        const hm::Collider c = which == 0 ? plane(Vector3d::UnitY(), 0.5) : *thin;
        auto f = block_fem(mesh, 1e9, 0.3, 1000, {c});
        place(f, Eigen::Matrix3d::Identity(), Vector3d(0, 0.02, 0), Vector3d(0, -10 * H / h, 0));
        const Eigen::VectorXd g = gravity(f);
        double max_pen = 0, min_y = 1e300;
        for (int s = 0; s < 100; ++s) {
            REQUIRE(f.step(h, g).is_ok());
            max_pen = std::max(max_pen, penetration(f, c));
            for (const auto& p : f.node_positions()) min_y = std::min(min_y, p.y());
        }
        INFO("max penetration " << max_pen << ", lowest node " << min_y);
        CHECK(max_pen < 0.002 * diag);
        CHECK(min_y > -0.002 * diag);  // above the plane / on the box's top face, not below it
        CHECK(std::abs(com(f, f.velocity()).y()) < 0.05);  // stopped (e = 0), not bouncing away
    }
}

TEST_CASE("reference contact: a soft body resting on a plane: rest height and penetration against the reduced runtime") {
    // Soft box 0.2 x 0.1 x 0.2 m, E 2e4 Pa, nu 0.3, rho 1000, damped (alpha 8): after 1.5 s it
    // rests on the plane y = 0 compressed by its weight. Both solvers: the same plane, the
    // same start (bottom 1 mm above). Compared: the centre of mass height (the reference's
    // sink below H/2 must be near rho g H^2 / (3 E) = 1.6 mm, the 1-D column under its own
    // weight) and the penetration of the lowest node. Measured: reference sink 1.31 mm,
    // reduced (40 modes) 0.06 mm — the reduced body hardly sags on the ground (docs/CONTACT.md,
    // "Reference"), so the stated tolerance on the rest height is 0.5 % of the diagonal
    // (1.5 mm), and the sag itself is asserted for the reference only.
    const auto mesh = hmtest::box_mesh(4, 2, 4, 0.2, 0.1, 0.2);
    const double E = 2e4, nu = 0.3, rho = 1000, alpha = 8, h = 0.01;
    const double diag = std::sqrt(0.2 * 0.2 + 0.1 * 0.1 + 0.2 * 0.2);
    const auto ground = plane(Vector3d::UnitY(), 0.8);
    auto f = block_fem(mesh, E, nu, rho, {ground}, alpha);
    place(f, Eigen::Matrix3d::Identity(), Vector3d(0, 0.001, 0));
    const Eigen::VectorXd g = gravity(f);
    for (int s = 0; s < 150; ++s) REQUIRE(f.step(h, g).is_ok());
    const double ref_com = com(f, f.positions()).y();
    const double ref_pen = penetration(f, ground);

    auto scene = hmtest::one_region_scene(E, nu, rho, 40);
    scene.lumped_mass = true;
    const auto model = hmtest::share(hm::bake(mesh, nullptr, scene));
    hm::World world(hm::WorldDesc{Vector3d(0, -kG, 0), nullptr, 1, {}});
    REQUIRE(world.add_collider(ground).is_ok());
    hm::BodyDesc bd;
    bd.transform.translation() = Vector3d(0, 0.001, 0);
    bd.alpha = alpha;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    for (int s = 0; s < 150; ++s) REQUIRE(world.step(h).is_ok());
    std::vector<Vector3d> x;
    REQUIRE(world.node_positions(*body, x).is_ok());
    Vector3d red = Vector3d::Zero();
    double m = 0, red_pen = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        red += f.lumped_mass()[i] * x[i], m += f.lumped_mass()[i];
        red_pen = std::max(red_pen, -x[i].y());
    }
    red /= m;
    const double sink_ref = 0.05 - ref_com, sink_red = 0.05 - red.y();
    INFO("sink: reference " << sink_ref << " m, reduced " << sink_red << " m; penetration " << ref_pen << " / " << red_pen);
    CHECK(sink_ref > 0.5 * rho * kG * 0.01 / (3 * E));  // it does compress (not resting as a rigid block)
    CHECK(sink_ref < 2.0 * rho * kG * 0.01 / (3 * E));
    CHECK(std::abs(ref_com - red.y()) < 0.005 * diag);  // rest heights agree to 0.5 % of the diagonal
    CHECK(sink_red < sink_ref);                        // the known gap: the reduced body sags less
    CHECK(ref_pen < 0.002 * diag);
    CHECK(red_pen < 0.002 * diag);
}

TEST_CASE("reference contact: bad contact settings are refused with a message; a mesh collider works") {
    const auto mesh = hmtest::box_mesh(2, 1, 2, 0.2, 0.1, 0.2);
    CorotationalFem::Desc d;
    d.E.assign(mesh.tets.size(), 1e6);
    d.nu.assign(mesh.tets.size(), 0.3);
    d.rho.assign(mesh.tets.size(), 1000);
    d.lumped = true;
    SUBCASE("margin") {
        d.contact.margin = -1;
        auto f = CorotationalFem::create(mesh, d);
        REQUIRE_FALSE(f.is_ok());
        CHECK(f.message().find("contact.margin") != std::string::npos);
    }
    SUBCASE("node out of range") {
        d.contact.nodes = {0, 999};
        auto f = CorotationalFem::create(mesh, d);
        REQUIRE_FALSE(f.is_ok());
        CHECK(f.message().find("contact.nodes[1] = 999") != std::string::npos);
    }
    SUBCASE("collider index") {
        CorotationalFem f(mesh, d);
        REQUIRE(f.status().is_ok());
        CHECK_FALSE(f.set_collider_pose(0, {}).is_ok());
    }
    SUBCASE("mesh ground sheet") {
        // An open two-triangle sheet at y = 0 (counter-clockwise seen from above).
        hm::SurfaceMesh sheet;
        sheet.vertices = {Vector3d(-1, 0, -1), Vector3d(1, 0, -1), Vector3d(1, 0, 1), Vector3d(-1, 0, 1)};
        sheet.triangles = {{0, 2, 1}, {0, 3, 2}};
        auto c = hm::Collider::mesh(sheet, {0.5, 0});
        REQUIRE_MESSAGE(c.is_ok(), c.message());
        d.contact.colliders = {*c};
        auto f = CorotationalFem::create(mesh, d);
        REQUIRE(f.is_ok());
        place(*f, Eigen::Matrix3d::Identity(), Vector3d(0, 0.02, 0));
        const Eigen::VectorXd g = gravity(*f);
        for (int s = 0; s < 100; ++s) REQUIRE(f->step(0.01, g).is_ok());
        double min_y = 1e300;
        for (const auto& p : f->node_positions()) min_y = std::min(min_y, p.y());
        CHECK(min_y > -1e-3);
        CHECK(min_y < 1e-3);  // it fell onto the sheet
    }
}
