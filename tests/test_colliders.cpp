// Tests for the collider geometry (src/contact/, include/hybridmodal/colliders.hpp,
// docs/CONTACT.md) and the scene keys "colliders", "instances", "contact_samples".
// Random points come from a fixed default seed, printed; HM_TEST_SEED overrides it.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "hybridmodal/colliders.hpp"
#include "hybridmodal/scene.hpp"

using Eigen::Vector3d;
using hm::Collider;
using hm::ContactQuery;
namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

uint64_t seed_for(const char* what) {
    uint64_t seed = 20261216;
    if (const char* env = std::getenv("HM_TEST_SEED"); env && *env) seed = std::strtoull(env, nullptr, 10);
    MESSAGE(std::string(what) << ": seed " << seed << " (set HM_TEST_SEED to replay another)");
    return seed;
}

Vector3d uniform3(std::mt19937_64& g, double lo, double hi) {
    std::uniform_real_distribution<double> u(lo, hi);
    return {u(g), u(g), u(g)};
}

Vector3d unit3(std::mt19937_64& g) {
    std::normal_distribution<double> n;
    Vector3d v(n(g), n(g), n(g));
    return v.normalized();
}

Collider ok(hm::Result<Collider> r) {
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    return std::move(r.value());
}

/// The message of a failed result, which must be one line and contain every part.
template <class T>
void expect_error(const hm::Result<T>& r, const std::vector<std::string>& parts) {
    REQUIRE_MESSAGE(!r.is_ok(), "succeeded but expected an error with: " << parts.front());
    const std::string& m = r.message();
    CHECK_MESSAGE(m.find('\n') == std::string::npos, m);
    for (const auto& p : parts) CHECK_MESSAGE(m.find(p) != std::string::npos, "'" << m << "' lacks '" << p << "'");
}
void expect_error(const hm::Status& s, const std::vector<std::string>& parts) {
    REQUIRE_MESSAGE(!s.is_ok(), "succeeded but expected an error with: " << parts.front());
    for (const auto& p : parts)
        CHECK_MESSAGE(s.message().find(p) != std::string::npos, "'" << s.message() << "' lacks '" << p << "'");
}

/// Checks that q is self-consistent for x: unit normal, closest point at |phi| along the normal.
void check_consistent(const ContactQuery& q, const Vector3d& x, double tol) {
    CHECK(std::abs(q.normal.norm() - 1) < 1e-12);
    CHECK((x - q.point).norm() == doctest::Approx(std::abs(q.phi)).epsilon(1e-9));
    CHECK((q.point + q.phi * q.normal - x).norm() < tol);
}

// ---- analytic references (written independently of src/contact) --------------------

/// Box [-h, h] distance: exact outside, minus the depth of the nearest face inside.
double box_phi(const Vector3d& p, const Vector3d& h) {
    double outside = 0, inside = -1e300;
    for (int k = 0; k < 3; ++k) {
        const double e = std::abs(p[k]) - h[k];
        if (e > 0) outside += e * e;
        inside = std::max(inside, e);
    }
    return outside > 0 ? std::sqrt(outside) : inside;
}

double segment_distance(const Vector3d& x, const Vector3d& a, const Vector3d& b) {
    // densest of: end points, and the perpendicular foot when it lies on the segment
    double best = std::min((x - a).norm(), (x - b).norm());
    const Vector3d ab = b - a;
    if (ab.squaredNorm() > 0) {
        const double t = (x - a).dot(ab) / ab.squaredNorm();
        if (t > 0 && t < 1) best = std::min(best, (x - (a + t * ab)).norm());
    }
    return best;
}

// ---- meshes written by the tests ---------------------------------------------------

/// Closed box [-h, h] with n x n quads (2 triangles each) per face, counter-clockwise seen from outside.
hm::SurfaceMesh box_surface(const Vector3d& h, int n) {
    hm::SurfaceMesh m;
    std::map<std::array<int, 3>, int32_t> index;
    auto vertex = [&](std::array<int, 3> g) {  // grid coordinates 0..n on each axis
        const auto [it, fresh] = index.emplace(g, static_cast<int32_t>(m.vertices.size()));
        if (fresh) {
            Vector3d x;
            for (int k = 0; k < 3; ++k) x[k] = -h[k] + 2 * h[k] * g[k] / n;
            m.vertices.push_back(x);
        }
        return it->second;
    };
    for (int k = 0; k < 3; ++k) {
        const int u = (k + 1) % 3, v = (k + 2) % 3;  // e_u x e_v = e_k
        for (const int side : {0, n}) {
            for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j) {
                    auto at = [&](int di, int dj) {
                        std::array<int, 3> g{};
                        g[k] = side;
                        g[u] = i + di;
                        g[v] = j + dj;
                        return vertex(g);
                    };
                    const int32_t a = at(0, 0), b = at(1, 0), c = at(1, 1), d = at(0, 1);
                    if (side == n) {
                        m.triangles.push_back({a, b, c});
                        m.triangles.push_back({a, c, d});
                    } else {
                        m.triangles.push_back({a, c, b});
                        m.triangles.push_back({a, d, c});
                    }
                }
        }
    }
    return m;
}

/// Icosphere of radius r (subdivided `levels` times), vertices on the sphere.
hm::SurfaceMesh ico_sphere(double r, int levels) {
    hm::SurfaceMesh m;
    const double t = (1 + std::sqrt(5.0)) / 2;
    for (const auto& p : std::vector<Vector3d>{{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                               {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}})
        m.vertices.push_back(p.normalized());
    m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                   {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                   {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    for (int l = 0; l < levels; ++l) {
        std::map<std::pair<int32_t, int32_t>, int32_t> mid;
        auto midpoint = [&](int32_t a, int32_t b) {
            const auto key = std::minmax(a, b);
            const auto [it, fresh] = mid.emplace(key, static_cast<int32_t>(m.vertices.size()));
            if (fresh) m.vertices.push_back((m.vertices[a] + m.vertices[b]).normalized());
            return it->second;
        };
        std::vector<std::array<int32_t, 3>> next;
        for (const auto& f : m.triangles) {
            const int32_t ab = midpoint(f[0], f[1]), bc = midpoint(f[1], f[2]), ca = midpoint(f[2], f[0]);
            next.push_back({f[0], ab, ca});
            next.push_back({f[1], bc, ab});
            next.push_back({f[2], ca, bc});
            next.push_back({ab, bc, ca});
        }
        m.triangles = std::move(next);
    }
    for (auto& v : m.vertices) v *= r;
    return m;
}

/// Boundary of a set of unit voxels (faces between a filled and an empty cell), outward.
hm::SurfaceMesh voxel_surface(const std::vector<std::array<int, 3>>& cells) {
    auto filled = [&](std::array<int, 3> c) { return std::find(cells.begin(), cells.end(), c) != cells.end(); };
    hm::SurfaceMesh m;
    for (const auto& c : cells)
        for (int k = 0; k < 3; ++k)
            for (const int s : {-1, 1}) {
                std::array<int, 3> nb = c;
                nb[k] += s;
                if (filled(nb)) continue;
                const int u = (k + 1) % 3, v = (k + 2) % 3;
                auto corner = [&](int du, int dv) {
                    Vector3d x(c[0], c[1], c[2]);
                    x[k] += s > 0 ? 1 : 0;
                    x[u] += du;
                    x[v] += dv;
                    m.vertices.push_back(x);  // welded by the mesh builder
                    return static_cast<int32_t>(m.vertices.size() - 1);
                };
                const int32_t a = corner(0, 0), b = corner(1, 0), cc = corner(1, 1), d = corner(0, 1);
                if (s > 0) {
                    m.triangles.push_back({a, b, cc});
                    m.triangles.push_back({a, cc, d});
                } else {
                    m.triangles.push_back({a, cc, b});
                    m.triangles.push_back({a, d, cc});
                }
            }
    return m;
}

std::string temp_dir() {
    const fs::path d = fs::temp_directory_path() / ("hm_test_colliders_" + std::to_string(std::random_device{}()));
    fs::create_directories(d);
    return d.string();
}

std::string write_obj(const std::string& path, const hm::SurfaceMesh& m) {
    std::ofstream f(path);
    char buf[128];
    for (const auto& v : m.vertices) {
        std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", v.x(), v.y(), v.z());
        f << buf;
    }
    for (const auto& t : m.triangles) f << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
    return path;
}

}  // namespace

// ---- analytic shapes -----------------------------------------------------------------

TEST_CASE("colliders: plane distance and normal at random points") {
    std::mt19937_64 g(seed_for("plane"));
    for (int trial = 0; trial < 20; ++trial) {
        const Vector3d p = uniform3(g, -2, 2), n = unit3(g);
        const Collider c = ok(Collider::plane(p, 3.0 * n));  // normalised by the factory
        CHECK((c.local_normal() - n).norm() < 1e-15);
        for (int i = 0; i < 50; ++i) {
            const Vector3d x = uniform3(g, -5, 5);
            const ContactQuery q = c.query(x);
            CHECK(q.phi == doctest::Approx(n.dot(x - p)).epsilon(1e-12).scale(1));
            CHECK((q.normal - n).norm() < 1e-12);
            CHECK(std::abs(n.dot(q.point - p)) < 1e-12);
            check_consistent(q, x, 1e-12);
        }
    }
}

TEST_CASE("colliders: sphere distance and normal at random points") {
    std::mt19937_64 g(seed_for("sphere"));
    std::uniform_real_distribution<double> ur(0.05, 2);
    int inside = 0;
    for (int trial = 0; trial < 20; ++trial) {
        const Vector3d center = uniform3(g, -2, 2);
        const double r = ur(g);
        const Collider c = ok(Collider::sphere(center, r));
        for (int i = 0; i < 50; ++i) {
            const Vector3d x = center + uniform3(g, -2.5, 2.5);
            const ContactQuery q = c.query(x);
            CHECK(q.phi == doctest::Approx((x - center).norm() - r).epsilon(1e-12).scale(1));
            CHECK((q.normal - (x - center).normalized()).norm() < 1e-12);
            CHECK(std::abs((q.point - center).norm() - r) < 1e-12);
            inside += q.phi < 0;
        }
    }
    CHECK(inside > 0);  // the samples cover both sides
}

TEST_CASE("colliders: rotated box distance and normal at random points") {
    std::mt19937_64 g(seed_for("box"));
    int inside = 0;
    for (int trial = 0; trial < 20; ++trial) {
        const Vector3d center = uniform3(g, -1, 1), h = uniform3(g, 0.1, 1), rv = uniform3(g, -2, 2);
        const Collider c = ok(Collider::box(center, h, rv));
        const Eigen::Matrix3d R = Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix();
        for (int i = 0; i < 50; ++i) {
            const Vector3d x = center + uniform3(g, -2, 2);
            const Vector3d p = R.transpose() * (x - center);
            const ContactQuery q = c.query(x);
            CHECK(q.phi == doctest::Approx(box_phi(p, h)).epsilon(1e-12).scale(1));
            // the closest point is on the box surface
            const Vector3d pl = R.transpose() * (q.point - center);
            CHECK((pl.cwiseAbs().array() <= h.array() + 1e-12).all());
            CHECK(std::abs(box_phi(pl, h)) < 1e-12);
            check_consistent(q, x, 1e-11);
            inside += q.phi < 0;
        }
    }
    CHECK(inside > 0);
}

TEST_CASE("colliders: capsule distance and normal at random points; a == b is a sphere") {
    std::mt19937_64 g(seed_for("capsule"));
    std::uniform_real_distribution<double> ur(0.05, 0.8);
    for (int trial = 0; trial < 20; ++trial) {
        const Vector3d a = uniform3(g, -1, 1), b = uniform3(g, -1, 1);
        const double r = ur(g);
        const Collider c = ok(Collider::capsule(a, b, r));
        for (int i = 0; i < 50; ++i) {
            const Vector3d x = uniform3(g, -2.5, 2.5);
            const ContactQuery q = c.query(x);
            CHECK(q.phi == doctest::Approx(segment_distance(x, a, b) - r).epsilon(1e-12).scale(1));
            CHECK(std::abs(segment_distance(q.point, a, b) - r) < 1e-12);
            check_consistent(q, x, 1e-11);
        }
    }
    const Vector3d a(0.3, -0.2, 0.1);
    const Collider cap = ok(Collider::capsule(a, a, 0.4));
    const Collider sph = ok(Collider::sphere(a, 0.4));
    for (int i = 0; i < 50; ++i) {
        const Vector3d x = uniform3(g, -2, 2);
        CHECK(cap.signed_distance(x) == doctest::Approx(sph.signed_distance(x)).epsilon(1e-14).scale(1));
    }
}

// ---- mesh collider --------------------------------------------------------------------

TEST_CASE("colliders: closed box mesh read from OBJ matches the analytic box") {
    std::mt19937_64 g(seed_for("box mesh"));
    const std::string dir = temp_dir();
    const Vector3d h(0.5, 0.3, 0.8);
    const std::string path = write_obj(dir + "/box.obj", box_surface(h, 3));
    const Collider mesh = ok(Collider::mesh_file(path));
    REQUIRE(mesh.mesh_sdf() != nullptr);
    CHECK(mesh.mesh_sdf()->closed());
    CHECK(mesh.mesh_sdf()->triangle_count() == 6 * 3 * 3 * 2);
    CHECK(mesh.mesh_sdf()->vertex_count() == 6 * 16 - 12 * 4 + 8);  // 16 per face, shared edges and corners once
    const Collider box = ok(Collider::box(Vector3d::Zero(), h));
    int inside = 0;
    for (int i = 0; i < 2000; ++i) {
        const Vector3d x = uniform3(g, -1.2, 1.2);
        const ContactQuery qm = mesh.query(x), qb = box.query(x);
        REQUIRE_MESSAGE(qm.phi == doctest::Approx(qb.phi).epsilon(1e-12).scale(1), "at " << x.transpose());
        inside += qm.phi < 0;
        // the normal is unique except where two faces are (nearly) equally deep inside
        Vector3d depth = (x.cwiseAbs() - h);
        std::sort(depth.data(), depth.data() + 3);
        if (qb.phi > 0 || depth[2] - depth[1] > 1e-9) CHECK((qm.normal - qb.normal).norm() < 1e-9);
    }
    CHECK(inside > 100);
    // points exactly on the surface: phi 0, normal the face normal
    const ContactQuery on = mesh.query(Vector3d(0.1, 0.3, -0.2));
    CHECK(std::abs(on.phi) < 1e-15);
    CHECK((on.normal - Vector3d::UnitY()).norm() < 1e-12);
    fs::remove_all(dir);
}

TEST_CASE("colliders: sphere-like mesh is within its facet error of the analytic sphere") {
    std::mt19937_64 g(seed_for("sphere mesh"));
    const double R = 0.7;
    const hm::SurfaceMesh ico = ico_sphere(R, 3);
    // largest circumradius of a facet -> how far a facet may lie inside the sphere
    double rho = 0;
    for (const auto& t : ico.triangles) {
        const Vector3d a = ico.vertices[t[0]], b = ico.vertices[t[1]], c = ico.vertices[t[2]];
        const double la = (b - c).norm(), lb = (c - a).norm(), lc = (a - b).norm();
        rho = std::max(rho, la * lb * lc / (2 * (b - a).cross(c - a).norm()));
    }
    const double sag = R - std::sqrt(R * R - rho * rho);
    const std::string dir = temp_dir();
    const Collider mesh = ok(Collider::mesh_file(write_obj(dir + "/ball.obj", ico)));
    CHECK(mesh.mesh_sdf()->closed());
    const Collider ball = ok(Collider::sphere(Vector3d::Zero(), R));
    double worst = 0;
    for (int i = 0; i < 2000; ++i) {
        const Vector3d x = uniform3(g, -1.5, 1.5);
        const double pm = mesh.signed_distance(x), ps = ball.signed_distance(x);
        worst = std::max(worst, std::abs(pm - ps));
        CHECK_MESSAGE(pm >= ps - 1e-12, "the mesh is inscribed: at " << x.transpose());
        CHECK_MESSAGE(pm <= ps + sag + 1e-12, "at " << x.transpose());
        if (std::abs(ps) > sag) CHECK((pm < 0) == (ps < 0));
    }
    MESSAGE("icosphere level 3: max |phi_mesh - phi_sphere| " << worst << " m, facet sag " << sag << " m");
    CHECK(worst > 0);  // faceted: not identical
    fs::remove_all(dir);
}

TEST_CASE("colliders: mesh sign by pseudo-normals is right at sharp and concave edges") {
    std::mt19937_64 g(seed_for("mesh sign"));
    SUBCASE("regular tetrahedron (dihedral angle 70.5 degrees)") {
        hm::SurfaceMesh tet;
        tet.vertices = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
        tet.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};  // outward
        const Collider c = ok(Collider::mesh(tet));
        CHECK(c.mesh_sdf()->closed());
        int near_edge_outside = 0;
        for (int i = 0; i < 4000; ++i) {
            const Vector3d x = uniform3(g, -1.6, 1.6);
            // inside <=> on the inner side of all four face planes
            bool inside = true;
            double plane_depth = -1e300;
            for (const auto& t : tet.triangles) {
                const Vector3d a = tet.vertices[t[0]];
                const Vector3d n = (tet.vertices[t[1]] - a).cross(tet.vertices[t[2]] - a).normalized();
                inside = inside && n.dot(x - a) < 0;
                plane_depth = std::max(plane_depth, n.dot(x - a));
            }
            const double phi = c.signed_distance(x);
            const double d = std::sqrt(c.mesh_sdf()->closest_brute_force(x).distance_sq);
            CHECK(std::abs(std::abs(phi) - d) < 1e-12);
            if (d > 1e-9) CHECK_MESSAGE((phi < 0) == inside, "at " << x.transpose());
            if (inside) CHECK(phi == doctest::Approx(plane_depth).epsilon(1e-12));
            near_edge_outside += !inside && plane_depth < 0.3 && plane_depth > -0.3;
        }
        CHECK(near_edge_outside > 100);
    }
    SUBCASE("a U of unit voxels (reflex edges)") {
        const std::vector<std::array<int, 3>> cells{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}, {2, 1, 0}};
        const Collider c = ok(Collider::mesh(voxel_surface(cells)));
        CHECK(c.mesh_sdf()->closed());
        int inside_count = 0;
        for (int i = 0; i < 4000; ++i) {
            const Vector3d x = uniform3(g, -0.7, 3.7);
            const std::array<int, 3> cell{int(std::floor(x[0])), int(std::floor(x[1])), int(std::floor(x[2]))};
            const bool inside = std::find(cells.begin(), cells.end(), cell) != cells.end();
            const double phi = c.signed_distance(x);
            const double d = std::sqrt(c.mesh_sdf()->closest_brute_force(x).distance_sq);
            CHECK(std::abs(std::abs(phi) - d) < 1e-12);
            if (d > 1e-9) CHECK_MESSAGE((phi < 0) == inside, "at " << x.transpose());
            inside_count += inside;
        }
        CHECK(inside_count > 100);
        // in the notch of the U, next to the reflex edges
        CHECK(c.signed_distance(Vector3d(1.5, 1.05, 0.5)) == doctest::Approx(0.05));
        CHECK(c.signed_distance(Vector3d(1.05, 0.95, 0.5)) == doctest::Approx(-0.05));
    }
}

TEST_CASE("colliders: BVH closest point equals brute force over all triangles") {
    std::mt19937_64 g(seed_for("bvh"));
    hm::SurfaceMesh ico = ico_sphere(1.0, 3);  // 1280 triangles
    // bumpy: move vertices radially so that the closest triangle is not obvious
    std::uniform_real_distribution<double> bump(0.8, 1.2);
    for (auto& v : ico.vertices) v *= bump(g);
    const auto sdf = hm::TriangleMeshSdf::build(ico);
    REQUIRE_MESSAGE(sdf.is_ok(), sdf.message());
    CHECK(sdf->triangle_count() == 1280);
    CHECK(sdf->bvh_node_count() > 1);
    for (int i = 0; i < 1000; ++i) {
        const Vector3d x = i % 2 ? uniform3(g, -3, 3) : Vector3d(unit3(g) * bump(g));  // far and near
        const hm::MeshClosest a = sdf->closest(x), b = sdf->closest_brute_force(x);
        REQUIRE(a.triangle >= 0);
        CHECK(a.distance_sq == doctest::Approx(b.distance_sq).epsilon(1e-12).scale(1e-300));
        CHECK((a.point - x).squaredNorm() == doctest::Approx(a.distance_sq).epsilon(1e-12).scale(1e-300));
    }
}

// ---- kinematics --------------------------------------------------------------------------

TEST_CASE("colliders: pose moves the shape; surface velocity is v + w x r") {
    std::mt19937_64 g(seed_for("kinematic"));
    Collider c = ok(Collider::box(Vector3d(1, 2, 3), Vector3d(0.2, 0.3, 0.4)));
    CHECK(c.pose().position == Vector3d(1, 2, 3));
    for (int trial = 0; trial < 20; ++trial) {
        const Vector3d p = uniform3(g, -3, 3), axis = unit3(g);
        const double angle = std::uniform_real_distribution<double>(-3, 3)(g);
        const Eigen::Quaterniond q(Eigen::AngleAxisd(angle, axis));
        REQUIRE(c.set_pose({p, q}).is_ok());
        const hm::ColliderVelocity vel{uniform3(g, -2, 2), uniform3(g, -2, 2)};
        REQUIRE(c.set_velocity(vel).is_ok());
        for (int i = 0; i < 20; ++i) {
            const Vector3d x = p + uniform3(g, -1, 1);
            CHECK((c.velocity_at(x) - (vel.linear + vel.angular.cross(x - p))).norm() < 1e-12);
            const ContactQuery qq = c.query(x);
            CHECK((qq.velocity - (vel.linear + vel.angular.cross(qq.point - p))).norm() < 1e-12);
            const Vector3d local = q.toRotationMatrix().transpose() * (x - p);
            CHECK(qq.phi == doctest::Approx(box_phi(local, Vector3d(0.2, 0.3, 0.4))).epsilon(1e-12).scale(1));
        }
    }
    // the velocity of a moved sphere's surface point under pure spin about its centre is tangential
    Collider s = ok(Collider::sphere(Vector3d(0, 1, 0), 0.5));
    REQUIRE(s.set_velocity({Vector3d::Zero(), Vector3d(0, 0, 2)}).is_ok());
    const ContactQuery top = s.query(Vector3d(1, 1, 0));
    CHECK((top.velocity - Vector3d(0, 1, 0)).norm() < 1e-12);  // w x r = (0,0,2) x (0.5,0,0)
}

// ---- swept queries ---------------------------------------------------------------------

TEST_CASE("colliders: swept query catches a point crossing a thin box at 10x its thickness per step") {
    std::mt19937_64 g(seed_for("thin box sweep"));
    const double half = 0.005;  // 1 cm thick wall along x
    const Collider wall = ok(Collider::box(Vector3d(0.3, 0, 0), Vector3d(half, 1, 1), Vector3d(0, 0, 0.2)));
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.2, Vector3d::UnitZ()).toRotationMatrix();
    const Vector3d nx = R.col(0);  // wall normal
    const double step = 10 * 2 * half;
    int caught = 0;
    for (int i = 0; i < 200; ++i) {
        const double before = std::uniform_real_distribution<double>(0.002, step - 2 * half - 0.002)(g);
        const Vector3d lateral = R * Vector3d(0, std::uniform_real_distribution<double>(-0.8, 0.8)(g),
                                              std::uniform_real_distribution<double>(-0.8, 0.8)(g));
        const Vector3d x0 = Vector3d(0.3, 0, 0) + lateral - (half + before) * nx;
        const Vector3d x1 = x0 + step * nx;
        REQUIRE(wall.signed_distance(x0) > 0);
        REQUIRE(wall.signed_distance(x1) > 0);  // both ends outside: a point test misses it
        const hm::SweepQuery s = wall.sweep(x0, x1, 0.0);
        CHECK(s.contact);
        CHECK(s.crosses);
        CHECK(s.toi == doctest::Approx(before / step).epsilon(1e-9));
        CHECK(std::abs(s.at.phi) < 1e-12);
        CHECK((s.at.normal + nx).norm() < 1e-9);  // entered through the -x face
        caught += s.crosses;
    }
    CHECK(caught == 200);
    // beside the wall: no contact; within the margin at the end: speculative contact only
    const Vector3d beside = Vector3d(0.3, 0, 0) + R * Vector3d(0, 1.5, 0);
    const hm::SweepQuery miss = wall.sweep(beside - step * nx, beside + step * nx, 0.01);
    CHECK(!miss.contact);
    CHECK(!miss.crosses);
    const Vector3d x0 = Vector3d(0.3, 0, 0) - 0.5 * nx;
    const hm::SweepQuery spec = wall.sweep(x0, Vector3d(0.3, 0, 0) - (half + 0.004) * nx, 0.005);
    CHECK(spec.contact);
    CHECK(!spec.crosses);
    CHECK(spec.at.phi == doctest::Approx(0.004));
    CHECK(!wall.sweep(x0, Vector3d(0.3, 0, 0) - (half + 0.004) * nx, 0.003).contact);
}

TEST_CASE("colliders: swept query of every shape agrees with dense sampling along the segment") {
    std::mt19937_64 g(seed_for("sweep all shapes"));
    const std::string dir = temp_dir();
    std::vector<std::pair<std::string, Collider>> shapes;
    shapes.emplace_back("plane", ok(Collider::plane(Vector3d(0, -0.2, 0), Vector3d(0.1, 1, 0.2))));
    shapes.emplace_back("sphere", ok(Collider::sphere(Vector3d(0.1, 0, 0), 0.5)));
    shapes.emplace_back("box", ok(Collider::box(Vector3d(0, 0.1, 0), Vector3d(0.4, 0.2, 0.5), Vector3d(0.3, 0.5, 0))));
    shapes.emplace_back("capsule", ok(Collider::capsule(Vector3d(-0.4, 0, 0), Vector3d(0.3, 0.3, 0.1), 0.25)));
    shapes.emplace_back("mesh", ok(Collider::mesh_file(write_obj(dir + "/ball.obj", ico_sphere(0.6, 2)))));
    for (auto& shape : shapes) {
        // (not a structured binding: clang 14 cannot capture one in the assertion macros' lambdas)
        const std::string& name = shape.first;
        const Collider& c = shape.second;
        int crossings = 0, misses = 0;
        for (int i = 0; i < 300; ++i) {
            const Vector3d x0 = uniform3(g, -1.5, 1.5), x1 = uniform3(g, -1.5, 1.5);
            if (c.signed_distance(x0) < 1e-6) continue;  // starts inside: toi 0, tested below
            const int n = 2000;
            double first_inside = -1, min_phi = 1e300;
            for (int k = 0; k <= n; ++k) {
                const double t = double(k) / n;
                const double phi = c.signed_distance(x0 + t * (x1 - x0));
                min_phi = std::min(min_phi, phi);
                if (phi < -1e-9 && first_inside < 0) first_inside = t;
            }
            const hm::SweepQuery s = c.sweep(x0, x1);
            if (first_inside >= 0) {
                CHECK_MESSAGE(s.crosses, name << ": " << x0.transpose() << " -> " << x1.transpose());
                CHECK(s.toi <= first_inside + 1e-12);
                CHECK(std::abs(s.at.phi) < 1e-9);
                ++crossings;
            } else if (min_phi > 1e-6) {
                CHECK_MESSAGE(!s.crosses, name << ": " << x0.transpose() << " -> " << x1.transpose());
                CHECK(!s.contact);
                ++misses;
            }
        }
        // leaving from the surface is no entry; coming back along the normal enters at phi = 0
        for (int i = 0; i < 50; ++i) {
            const Vector3d x = uniform3(g, -1.5, 1.5);
            const ContactQuery q = c.query(x);
            if (q.phi < 0.05) continue;
            const hm::SweepQuery out = c.sweep(q.point, q.point + 0.3 * q.normal);
            CHECK_MESSAGE(!out.crosses, name << ": leaving from " << q.point.transpose());
            const hm::SweepQuery back = c.sweep(q.point + 0.01 * q.normal, q.point - 0.05 * q.normal);
            CHECK_MESSAGE(back.crosses, name << ": entering at " << q.point.transpose());
            CHECK(back.toi * 0.06 == doctest::Approx(0.01).epsilon(1e-6));
        }
        MESSAGE(name << ": " << crossings << " crossings, " << misses << " misses");
        CHECK(crossings > 10);
        CHECK(misses > 10);
        // starting inside: contact at toi 0
        const Vector3d in = c.query(Vector3d(0.1, 0.05, 0)).phi < 0 ? Vector3d(0.1, 0.05, 0) : Vector3d(0, -5, 0);
        REQUIRE(c.signed_distance(in) < 0);
        const hm::SweepQuery s = c.sweep(in, in + Vector3d(3, 0, 0));
        CHECK(s.contact);
        CHECK(!s.crosses);
        CHECK(s.toi == 0);
    }
    fs::remove_all(dir);
}

// ---- bad input ------------------------------------------------------------------------

TEST_CASE("colliders: bad input gives an error naming what and where") {
    const Vector3d o = Vector3d::Zero(), nan3 = Vector3d(0, kNaN, 0);
    expect_error(Collider::plane(o, Vector3d::Zero()), {"plane collider", "normal", "zero"});
    expect_error(Collider::plane(o, nan3), {"plane collider", "normal", "finite"});
    expect_error(Collider::plane(nan3, Vector3d::UnitY()), {"plane collider", "point", "finite"});
    expect_error(Collider::sphere(o, -0.1), {"sphere collider", "radius", ">= 0", "-0.1"});
    expect_error(Collider::sphere(o, kNaN), {"sphere collider", "radius", "nan"});
    expect_error(Collider::sphere(nan3, 1), {"sphere collider", "center", "finite"});
    expect_error(Collider::box(o, Vector3d(1, 0, 1)), {"box collider", "half_extents", "> 0"});
    expect_error(Collider::box(o, Vector3d(1, -1, 1)), {"box collider", "half_extents", "> 0"});
    expect_error(Collider::box(o, nan3), {"box collider", "half_extents", "finite"});
    expect_error(Collider::box(o, Vector3d::Ones(), nan3), {"box collider", "rotation", "finite"});
    expect_error(Collider::capsule(nan3, o, 1), {"capsule collider", "a", "finite"});
    expect_error(Collider::capsule(o, nan3, 1), {"capsule collider", "b", "finite"});
    expect_error(Collider::capsule(o, o, -1), {"capsule collider", "radius", ">= 0"});
    CHECK(Collider::capsule(o, o, 0.0).is_ok());  // degenerate capsule: a point
    expect_error(Collider::sphere(o, 1, {-0.1, 0}), {"sphere collider", "friction", ">= 0", "-0.1"});
    expect_error(Collider::sphere(o, 1, {kNaN, 0}), {"sphere collider", "friction"});
    expect_error(Collider::sphere(o, 1, {0.5, 1.5}), {"sphere collider", "restitution", "[0, 1]", "1.5"});
    expect_error(Collider::plane(o, Vector3d::UnitY(), {0.5, -0.01}), {"plane collider", "restitution"});
    expect_error(Collider::plane(o, Vector3d::UnitY(), {0.5, kNaN}), {"plane collider", "restitution"});
    CHECK(Collider::sphere(o, 1, {0, 1}).is_ok());  // the bounds themselves are fine

    // setters: an error leaves the collider as it was
    Collider c = ok(Collider::sphere(Vector3d(1, 0, 0), 1, {0.3, 0.2}));
    expect_error(c.set_pose({nan3, Eigen::Quaterniond::Identity()}), {"sphere collider", "set_pose", "position"});
    expect_error(c.set_pose({o, Eigen::Quaterniond(0, 0, 0, 0)}), {"set_pose", "orientation"});
    CHECK(c.pose().position == Vector3d(1, 0, 0));
    expect_error(c.set_velocity({nan3, o}), {"set_velocity", "linear"});
    expect_error(c.set_velocity({o, nan3}), {"set_velocity", "angular"});
    CHECK(c.velocity().linear == Vector3d::Zero());
    expect_error(c.set_material({-1, 0}), {"set_material", "friction"});
    CHECK(c.material().friction == 0.3);
    CHECK(c.material().restitution == 0.2);

    // mesh files
    const std::string dir = temp_dir();
    expect_error(Collider::mesh_file(dir + "/missing.obj"), {dir + "/missing.obj"});
    { std::ofstream(dir + "/empty.obj") << "# nothing\n"; }
    expect_error(Collider::mesh_file(dir + "/empty.obj"), {dir + "/empty.obj", "no triangles"});
    { std::ofstream(dir + "/bad.obj") << "v 0 0 0\nv 1 0 0\nf 1 2 3\n"; }
    expect_error(Collider::mesh_file(dir + "/bad.obj"), {dir + "/bad.obj", "out of range"});
    expect_error(Collider::mesh_file(""), {"mesh collider", "empty"});
    // topology: a flipped triangle, an edge shared three times, a zero-area triangle, NaN
    hm::SurfaceMesh flipped = box_surface(Vector3d::Ones(), 1);
    std::swap(flipped.triangles[3][1], flipped.triangles[3][2]);
    flipped.source = "flipped.obj";
    expect_error(hm::TriangleMeshSdf::build(flipped), {"flipped.obj", "triangle", "inconsistent orientation"});
    hm::SurfaceMesh fan;
    fan.source = "fan.obj";
    fan.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
    fan.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
    expect_error(hm::TriangleMeshSdf::build(fan), {"fan.obj", "edge (0, 1)", "more than two"});
    hm::SurfaceMesh flat;
    flat.source = "flat.obj";
    flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
    flat.triangles = {{0, 1, 2}};
    expect_error(Collider::mesh(flat), {"flat.obj", "triangle 0", "degenerate"});
    flat.vertices[2] = Vector3d(0, kNaN, 0);
    expect_error(Collider::mesh(flat), {"flat.obj", "vertex 2", "finite"});
    hm::SurfaceMesh none;
    expect_error(Collider::mesh(none), {"no triangles"});
    fs::remove_all(dir);

    // an open mesh (a ground sheet) is fine and signed by the side its triangles face
    hm::SurfaceMesh ground;
    ground.vertices = {{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}};
    ground.triangles = {{0, 2, 1}, {0, 3, 2}};  // counter-clockwise seen from +y
    const Collider gc = ok(Collider::mesh(ground));
    CHECK(!gc.mesh_sdf()->closed());
    CHECK(gc.signed_distance(Vector3d(0.2, 0.3, 0.1)) == doctest::Approx(0.3));
    CHECK(gc.signed_distance(Vector3d(0.2, -0.3, 0.1)) == doctest::Approx(-0.3));
    // a NaN query point gives NaN, not a contact
    CHECK(std::isnan(gc.query(nan3).phi));
    CHECK(!gc.sweep(nan3, o, 1.0).contact);
}

// ---- scene JSON -------------------------------------------------------------------------

namespace {

const char* const kHead = R"({"mesh": "bar.node",
  "materials": {"rubber": {"E": 1e6, "nu": 0.45, "rho": 1100}},
  "regions": [{"name": "bar", "kind": "deformable", "material": "rubber"}])";

hm::Result<hm::SceneDesc> scene(const std::string& tail) {
    return hm::parse_scene(std::string(kHead) + tail + "}", "/base/dir", "scene.json");
}

hm::SceneDesc scene_ok(const std::string& tail) {
    auto r = scene(tail);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    return std::move(r.value());
}

}  // namespace

TEST_CASE("colliders: scene JSON, one test per collider type") {
    SUBCASE("plane") {
        const auto s = scene_ok(R"(, "colliders": [{"type": "plane", "point": [0, -1, 0], "normal": [0, 2, 0],
                                   "friction": 0.8, "restitution": 0.3}])");
        REQUIRE(s.colliders.size() == 1);
        const auto& c = s.colliders[0];
        CHECK(c.type == hm::ColliderDesc::Type::Plane);
        CHECK(c.point == Vector3d(0, -1, 0));
        CHECK(c.normal == Vector3d(0, 1, 0));
        CHECK(c.friction == 0.8);
        CHECK(c.restitution == 0.3);
        CHECK(c.where == "scene.json: colliders[0]");
        const Collider built = ok(hm::make_collider(c));
        CHECK(built.type() == hm::ColliderType::Plane);
        CHECK(built.signed_distance(Vector3d(5, 1, 2)) == doctest::Approx(2));
        CHECK(built.material().friction == 0.8);
    }
    SUBCASE("sphere, with the default friction and restitution") {
        const auto s = scene_ok(R"(, "colliders": [{"type": "sphere", "center": [1, 2, 3], "radius": 0.5}])");
        REQUIRE(s.colliders.size() == 1);
        CHECK(s.colliders[0].type == hm::ColliderDesc::Type::Sphere);
        CHECK(s.colliders[0].center == Vector3d(1, 2, 3));
        CHECK(s.colliders[0].radius == 0.5);
        CHECK(s.colliders[0].friction == 0.5);
        CHECK(s.colliders[0].restitution == 0.0);
        CHECK(ok(hm::make_collider(s.colliders[0])).signed_distance(Vector3d(1, 2, 4)) == doctest::Approx(0.5));
    }
    SUBCASE("box") {
        const auto s = scene_ok(
            R"(, "colliders": [{"type": "box", "center": [0, 1, 0], "half_extents": [1, 0.5, 2], "rotation": [0, 1.5707963267948966, 0]}])");
        REQUIRE(s.colliders.size() == 1);
        CHECK(s.colliders[0].type == hm::ColliderDesc::Type::Box);
        CHECK(s.colliders[0].half_extents == Vector3d(1, 0.5, 2));
        CHECK(s.colliders[0].rotation == Vector3d(0, 1.5707963267948966, 0));
        const Collider b = ok(hm::make_collider(s.colliders[0]));
        // turned 90 degrees about y: the long axis (2) now lies along x
        CHECK(b.signed_distance(Vector3d(3, 1, 0)) == doctest::Approx(1));
        CHECK(b.signed_distance(Vector3d(0, 1, 2)) == doctest::Approx(1));
    }
    SUBCASE("capsule") {
        const auto s =
            scene_ok(R"(, "colliders": [{"type": "capsule", "a": [0, 0, 0], "b": [0, 2, 0], "radius": 0.25, "friction": 0}])");
        REQUIRE(s.colliders.size() == 1);
        CHECK(s.colliders[0].type == hm::ColliderDesc::Type::Capsule);
        CHECK(s.colliders[0].b == Vector3d(0, 2, 0));
        CHECK(s.colliders[0].friction == 0);
        CHECK(ok(hm::make_collider(s.colliders[0])).signed_distance(Vector3d(1, 1, 0)) == doctest::Approx(0.75));
    }
    SUBCASE("mesh: path relative to the scene file; a missing file fails in make_collider") {
        const auto s = scene_ok(R"(, "colliders": [{"type": "mesh", "path": "ground.obj", "restitution": 1}])");
        REQUIRE(s.colliders.size() == 1);
        CHECK(s.colliders[0].type == hm::ColliderDesc::Type::Mesh);
        CHECK(s.colliders[0].path == "/base/dir/ground.obj");
        CHECK(s.colliders[0].restitution == 1);
        expect_error(hm::make_collider(s.colliders[0]), {"scene.json: colliders[0]", "/base/dir/ground.obj"});
        // a real file next to a scene file
        const std::string dir = temp_dir();
        write_obj(dir + "/ground.obj", box_surface(Vector3d(1, 1, 1), 1));
        {
            std::ofstream(dir + "/s.json") << kHead << R"(, "colliders": [{"type": "mesh", "path": "ground.obj"}]})";
        }
        const auto loaded = hm::load_scene(dir + "/s.json");
        REQUIRE_MESSAGE(loaded.is_ok(), loaded.message());
        const Collider m = ok(hm::make_collider(loaded->colliders[0]));
        CHECK(m.signed_distance(Vector3d(0, 3, 0)) == doctest::Approx(2));
        fs::remove_all(dir);
    }
    SUBCASE("several colliders keep their order") {
        const auto s = scene_ok(R"(, "colliders": [{"type": "sphere", "center": [0, 0, 0], "radius": 1},
            {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]}])");
        REQUIRE(s.colliders.size() == 2);
        CHECK(s.colliders[1].type == hm::ColliderDesc::Type::Plane);
        CHECK(s.colliders[1].where == "scene.json: colliders[1]");
    }
    CHECK(scene_ok("").colliders.empty());
}

TEST_CASE("colliders: scene JSON instances and contact_samples") {
    const auto s = scene_ok(R"(, "instances": [{"position": [0, 1, 0], "velocity": [1, 0, 0]},
        {"position": [2, 1, 0], "rotation": [0, 0, 0.5], "angular_velocity": [0, 3, 0]}])");
    REQUIRE(s.instances.size() == 2);
    REQUIRE(s.instances[0].position.has_value());
    CHECK(*s.instances[0].position == Vector3d(0, 1, 0));
    CHECK(s.instances[0].velocity == Vector3d(1, 0, 0));
    CHECK(*s.instances[1].position == Vector3d(2, 1, 0));
    CHECK(s.instances[1].rotation == Vector3d(0, 0, 0.5));
    CHECK(s.instances[1].angular_velocity == Vector3d(0, 3, 0));
    REQUIRE(s.initial.position.has_value());
    CHECK(*s.initial.position == Vector3d(0, 1, 0));  // initial = instances[0]
    CHECK(s.initial.velocity == Vector3d(1, 0, 0));
    CHECK(scene_ok("").instances.empty());

    CHECK(scene_ok("").simulation.contact_samples == hm::ContactSamples::TetBoundary);
    CHECK(scene_ok(R"(, "simulation": {"contact_samples": "tet_boundary"})").simulation.contact_samples ==
          hm::ContactSamples::TetBoundary);
    CHECK(scene_ok(R"(, "surface": "bar.obj", "simulation": {"contact_samples": "render_surface"})")
              .simulation.contact_samples == hm::ContactSamples::RenderSurface);
}

TEST_CASE("colliders: scene JSON errors carry the JSON path") {
    expect_error(scene(R"(, "colliders": [{"type": "cone"}])"), {"scene.json: colliders[0].type", "'cone'", "\"plane\""});
    expect_error(scene(R"(, "colliders": [{"center": [0, 0, 0]}])"), {"colliders[0]", "missing required key 'type'"});
    expect_error(scene(R"(, "colliders": [{"type": "sphere", "center": [0, 0, 0], "radious": 1}])"),
                 {"colliders[0]", "unknown key 'radious'", "did you mean 'radius'"});
    expect_error(scene(R"(, "colliders": [{"type": "sphere", "center": [0, 0, 0]}])"),
                 {"colliders[0]", "missing required key 'radius'"});
    expect_error(scene(R"(, "colliders": [{"type": "sphere", "center": [0, 0, 0], "radius": 1},
                                          {"type": "sphere", "center": [0, 0, 0], "radius": -2}])"),
                 {"colliders[1].radius", ">= 0", "-2"});
    expect_error(scene(R"(, "colliders": [{"type": "sphere", "center": [0, 0], "radius": 1}])"),
                 {"colliders[0].center", "[x, y, z]"});
    expect_error(scene(R"(, "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 0]}])"),
                 {"colliders[0].normal", "must not be zero"});
    expect_error(scene(R"(, "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": -1}])"),
                 {"colliders[0].friction", ">= 0"});
    expect_error(scene(R"(, "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "restitution": 2}])"),
                 {"colliders[0].restitution", "[0, 1]"});
    expect_error(scene(R"(, "colliders": [{"type": "box", "center": [0, 0, 0], "half_extents": [1, 0, 1]}])"),
                 {"colliders[0].half_extents", "> 0"});
    expect_error(scene(R"(, "colliders": [{"type": "box", "center": [0, 0, 0], "half_extents": [1, 1, 1], "radius": 1}])"),
                 {"colliders[0]", "unknown key 'radius'"});
    expect_error(scene(R"(, "colliders": [{"type": "capsule", "a": [0, 0, 0], "b": [0, 1e999, 0], "radius": 1}])"),
                 {"scene.json"});
    expect_error(scene(R"(, "colliders": [{"type": "mesh", "path": ""}])"), {"colliders[0].path", "must not be empty"});
    expect_error(scene(R"(, "colliders": {"type": "mesh"})"), {"colliders", "expected an array"});
    expect_error(scene(R"(, "instances": [])"), {"instances", "at least 1"});
    expect_error(scene(R"(, "instances": [{"position": [0, 0, 0], "spin": 1}])"), {"instances[0]", "unknown key 'spin'"});
    expect_error(scene(R"(, "initial": {}, "instances": [{}])"), {"instances", "either 'initial' or 'instances'"});
    expect_error(scene(R"(, "simulation": {"contact_samples": "vertices"})"),
                 {"simulation.contact_samples", "\"tet_boundary\" or \"render_surface\""});
    expect_error(scene(R"(, "simulation": {"contact_samples": "render_surface"})"),
                 {"simulation.contact_samples", "needs a \"surface\""});
    expect_error(scene(R"(, "colliders": [{"type": "sphere", "center": [0, 0, 0], "radius": 1}], "colider": 1)"),
                 {"unknown key 'colider'", "did you mean 'colliders'"});
}
