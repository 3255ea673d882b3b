// The meshes that draw colliders (src/render/collider_mesh.cpp; no GPU needed): every
// vertex lies on the collider's surface at its current pose (|phi| ~ 0), the mesh spans
// the shape (its extent along each axis matches the shape's), and a plane's square is
// centred at the point of the plane nearest the focus.
#include <doctest/doctest.h>
#ifdef HM_HAS_RENDER
#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "render/collider_mesh.hpp"

namespace {

Eigen::Vector3d vertex(const hm::render::ColliderMesh& m, size_t i) {
    return {m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]};
}

// Worst |phi| over the mesh's vertices [m], and the vertices' bounding box.
double worst_phi(const hm::Collider& c, const hm::render::ColliderMesh& m, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
    lo = Eigen::Vector3d::Constant(1e300);
    hi = Eigen::Vector3d::Constant(-1e300);
    double worst = 0;
    for (size_t i = 0; i < m.positions.size() / 3; ++i) {
        const Eigen::Vector3d p = vertex(m, i);
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
        worst = std::max(worst, std::abs(c.signed_distance(p)));
    }
    return worst;
}

void check_mesh(const hm::render::ColliderMesh& m) {  // indices in range, at least one triangle
    REQUIRE(!m.triangles.empty());
    const int n = static_cast<int>(m.positions.size() / 3);
    for (const auto& t : m.triangles)
        for (int k = 0; k < 3; ++k) {
            CHECK(t[k] >= 0);
            CHECK(t[k] < n);
        }
}

}  // namespace

TEST_CASE("collider meshes: vertices on the surface at the collider's pose") {
    const Eigen::Vector3f focus(0.3f, 2.f, -0.4f);
    // float positions: ~1e-7 relative rounding of coordinates of order 1 m
    constexpr double kTol = 2e-6;
    Eigen::Vector3d lo, hi;
    SUBCASE("sphere, moved") {
        auto c = hm::Collider::sphere({0.5, 0.2, 0}, 0.25);
        REQUIRE(c);
        hm::ColliderPose pose;
        pose.position = {1, 2, 3};
        REQUIRE(c->set_pose(pose));
        auto m = hm::render::collider_mesh(*c, nullptr, focus, 1.f);
        REQUIRE_MESSAGE(m, m.message());
        check_mesh(*m);
        CHECK(worst_phi(*c, *m, lo, hi) < kTol);
        CHECK((hi - lo).minCoeff() == doctest::Approx(0.5).epsilon(0.03));  // the diameter, polygon inscribed
        CHECK((0.5 * (lo + hi) - Eigen::Vector3d(1, 2, 3)).norm() < 1e-3);
    }
    SUBCASE("box, rotated") {
        auto c = hm::Collider::box({-1, 0.1, 0}, {0.2, 0.1, 0.5}, {0, 0.4, 0});
        REQUIRE(c);
        auto m = hm::render::collider_mesh(*c, nullptr, focus, 1.f);
        REQUIRE_MESSAGE(m, m.message());
        check_mesh(*m);
        CHECK(m->triangles.size() == 12);
        CHECK(worst_phi(*c, *m, lo, hi) < kTol);
        CHECK(hi.y() - lo.y() == doctest::Approx(0.2).epsilon(1e-6));  // the rotation is about y
    }
    SUBCASE("capsule") {
        auto c = hm::Collider::capsule({0, 0.1, -1}, {0, 0.1, 1}, 0.05);
        REQUIRE(c);
        auto m = hm::render::collider_mesh(*c, nullptr, focus, 1.f);
        REQUIRE_MESSAGE(m, m.message());
        check_mesh(*m);
        CHECK(worst_phi(*c, *m, lo, hi) < kTol);
        CHECK(hi.z() - lo.z() == doctest::Approx(2.1).epsilon(1e-6));  // a-b plus both caps
    }
    SUBCASE("plane, tilted: a square on the plane around the focus") {
        const Eigen::Vector3d n = Eigen::Vector3d(0.4226, 0.9063, 0).normalized();
        auto c = hm::Collider::plane({0, 0.5, 0}, n);
        REQUIRE(c);
        auto m = hm::render::collider_mesh(*c, nullptr, focus, 3.f);
        REQUIRE_MESSAGE(m, m.message());
        check_mesh(*m);
        CHECK(worst_phi(*c, *m, lo, hi) < kTol);
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (size_t i = 0; i < m->positions.size() / 3; ++i) mean += vertex(*m, i);
        mean /= double(m->positions.size() / 3);
        const Eigen::Vector3d f = focus.cast<double>();
        const Eigen::Vector3d nearest = f - n.dot(f - Eigen::Vector3d(0, 0.5, 0)) * n;
        CHECK((mean - nearest).norm() < 1e-5);
        CHECK((hi - lo).maxCoeff() > 5.9);  // side 6 m (a diagonal direction may be longer)
        CHECK(!hm::render::horizontal_ground(*c));
        auto up = hm::Collider::plane({0, -0.5, 0}, {0, 1, 0});
        REQUIRE(up);
        REQUIRE(hm::render::horizontal_ground(*up));
        CHECK(*hm::render::horizontal_ground(*up) == doctest::Approx(-0.5));
    }
    SUBCASE("mesh collider: its surface, and an error without one") {
        hm::SurfaceMesh s;  // a tetrahedron, counter-clockwise seen from outside
        s.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
        s.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
        auto c = hm::Collider::mesh(s);
        REQUIRE_MESSAGE(c, c.message());
        hm::ColliderPose pose;
        pose.position = {0, 1, 0};
        pose.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()));
        REQUIRE(c->set_pose(pose));
        auto m = hm::render::collider_mesh(*c, &s, focus, 1.f);
        REQUIRE_MESSAGE(m, m.message());
        check_mesh(*m);
        CHECK(m->triangles.size() == 4);
        CHECK(worst_phi(*c, *m, lo, hi) < kTol);
        auto none = hm::render::collider_mesh(*c, nullptr, focus, 1.f);
        CHECK(!none);
    }
}

#endif  // HM_HAS_RENDER
