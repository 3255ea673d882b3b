// baking::embed_points against a brute-force reference (every tet, exact point-tet distance)
// on random points inside, on, near and far outside several meshes (lengths in m).
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "bake/bake_internal.hpp"
#include "test_util.hpp"

namespace {

using Vec3 = Eigen::Vector3d;
using Tets = std::vector<std::array<int32_t, 4>>;

// Distance [m] from p to the segment ab.
double segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
    const Vec3 ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (a + t * ab - p).norm();
}

// Distance [m] from p to the solid triangle abc: the plane's foot point when it lies in the
// triangle, else the nearest edge (written independently of the library's Ericson version).
double triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 n = (b - a).cross(c - a);
    const Vec3 q = p - n * ((p - a).dot(n) / n.squaredNorm());
    const bool in = n.dot((b - a).cross(q - a)) >= 0 && n.dot((c - b).cross(q - b)) >= 0 &&
                    n.dot((a - c).cross(q - c)) >= 0;
    if (in) return (p - q).norm();
    return std::min({segment_distance(p, a, b), segment_distance(p, b, c), segment_distance(p, c, a)});
}

std::array<double, 4> bary_ref(const std::array<Vec3, 4>& x, const Vec3& p) {
    Eigen::Matrix3d D;
    D << x[1] - x[0], x[2] - x[0], x[3] - x[0];
    const Vec3 l = D.fullPivLu().solve(p - x[0]);
    return {1 - l.sum(), l[0], l[1], l[2]};
}

struct Reference {
    const std::vector<Vec3>& nodes;
    const Tets& tets;
    std::array<Vec3, 4> x(size_t e) const { return {nodes[tets[e][0]], nodes[tets[e][1]], nodes[tets[e][2]], nodes[tets[e][3]]}; }

    // Exact distance from p to tet e: 0 inside, else to its nearest face.
    double tet_distance(size_t e, const Vec3& p) const {
        const auto X = x(e);
        const auto l = bary_ref(X, p);
        if (*std::min_element(l.begin(), l.end()) >= 0) return 0.0;
        return std::min({triangle_distance(p, X[1], X[2], X[3]), triangle_distance(p, X[0], X[2], X[3]),
                         triangle_distance(p, X[0], X[1], X[3]), triangle_distance(p, X[0], X[1], X[2])});
    }
    // min over all tets (a tet's bounding box bounds its distance from below: exact pruning).
    double distance(const Vec3& p) const {
        double best = std::numeric_limits<double>::infinity();
        for (size_t e = 0; e < tets.size(); ++e) {
            const auto X = x(e);
            Vec3 lo = X[0], hi = X[0];
            for (const Vec3& v : X) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
            if ((lo - p).cwiseMax(p - hi).cwiseMax(0.0).norm() >= best) continue;
            best = std::min(best, tet_distance(e, p));
        }
        return best;
    }
};

// Points to embed: inside the bounding box, on and near the boundary (both sides), far
// outside, and on nodes, edges and faces of tets (shared ones included).
std::vector<Vec3> sample_points(const hm::TetMesh& mesh, std::mt19937_64& g, int n) {
    Vec3 lo = mesh.nodes[0], hi = lo;
    for (const Vec3& p : mesh.nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const double diag = (hi - lo).norm();
    std::uniform_real_distribution<double> u(0, 1);
    auto in_box = [&](double grow) {
        const Vec3 t(u(g), u(g), u(g));
        return Vec3(lo.array() - grow * diag + t.array() * (hi - lo).array() + 2 * grow * diag * t.array());
    };
    const auto faces = hm::boundary_faces(mesh);
    std::vector<Vec3> pts;
    for (int i = 0; i < n; ++i) {
        pts.push_back(in_box(0.02));  // inside the box, mostly inside the mesh
        pts.push_back(in_box(1.0));   // far outside, mostly
        const auto& f = faces[size_t(g() % faces.size())];
        double a = u(g), b = u(g);
        if (a + b > 1) a = 1 - a, b = 1 - b;
        const Vec3 &A = mesh.nodes[f[0]], &B = mesh.nodes[f[1]], &C = mesh.nodes[f[2]];
        const Vec3 on = A + a * (B - A) + b * (C - A);
        const Vec3 normal = (B - A).cross(C - A).normalized();
        pts.push_back(on);
        pts.push_back(on + normal * (0.05 * diag * (2 * u(g) - 1)));  // near, either side
        pts.push_back(on + normal * (1e-9 * diag * (2 * u(g) - 1)));  // very near
        const auto& t = mesh.tets[size_t(g() % mesh.tets.size())];
        pts.push_back(mesh.nodes[t[g() % 4]]);
        pts.push_back(0.5 * (mesh.nodes[t[0]] + mesh.nodes[t[1]]));
        pts.push_back((mesh.nodes[t[0]] + mesh.nodes[t[1]] + mesh.nodes[t[2]]) / 3);
    }
    return pts;
}

// How many points two wrong answers would get wrong: the first tet of the node nearest to p,
// and the best tet around that node.
struct Fooled {
    int first_tet = 0, best_tet = 0;
};

// Checks embed_points on `pts` against the reference.
Fooled check_mesh(const hm::TetMesh& mesh, const std::vector<Vec3>& pts) {
    const auto emb = hm::baking::embed_points(mesh.nodes, mesh.tets, pts);
    REQUIRE(emb.size() == pts.size());
    const Reference ref{mesh.nodes, mesh.tets};
    Vec3 lo = mesh.nodes[0], hi = lo;
    for (const Vec3& p : mesh.nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const double diag = (hi - lo).norm();
    std::vector<std::vector<int32_t>> tets_of(mesh.nodes.size());
    for (size_t e = 0; e < mesh.tets.size(); ++e)
        for (int32_t v : mesh.tets[e]) tets_of[size_t(v)].push_back(static_cast<int32_t>(e));
    Fooled fooled;
    int inside = 0, outside = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
        const Vec3& p = pts[i];
        const double dref = ref.distance(p);
        const double tol = 1e-12 * dref + 1e-15 * diag;  // relative, plus rounding at 0
        const auto& e = emb[i];
        INFO("point " << i << " at (" << p.transpose() << "), reference distance " << dref);
        REQUIRE(e.tet >= 0);
        REQUIRE(e.tet < static_cast<int32_t>(mesh.tets.size()));
        CHECK(std::abs(e.distance - dref) <= tol);
        CHECK(std::abs(ref.tet_distance(size_t(e.tet), p) - dref) <= tol);  // the reported tet is a nearest one
        // The weights reproduce p in the tet (extrapolating outside) and sum to 1.
        const auto X = ref.x(size_t(e.tet));
        Vec3 q = Vec3::Zero();
        for (int j = 0; j < 4; ++j) q += e.bary[size_t(j)] * X[size_t(j)];
        CHECK((q - p).norm() <= 1e-12 * diag);
        CHECK(std::abs(e.bary[0] + e.bary[1] + e.bary[2] + e.bary[3] - 1) <= 1e-12);
        if (dref == 0) {  // inside (or on) the mesh: a containing tet, valid weights
            ++inside;
            CHECK(*std::min_element(e.bary.begin(), e.bary.end()) >= -1e-12);
        } else {
            ++outside;
        }
        // The wrong answers of a nearest-node lookup.
        size_t node = 0;
        double dn = std::numeric_limits<double>::infinity();
        for (size_t v = 0; v < mesh.nodes.size(); ++v)
            if (!tets_of[v].empty() && (mesh.nodes[v] - p).squaredNorm() < dn) dn = (mesh.nodes[v] - p).squaredNorm(), node = v;
        double dbest = std::numeric_limits<double>::infinity();
        for (int32_t t : tets_of[node]) dbest = std::min(dbest, ref.tet_distance(size_t(t), p));
        fooled.first_tet += std::abs(ref.tet_distance(size_t(tets_of[node][0]), p) - dref) > tol;
        fooled.best_tet += std::abs(dbest - dref) > tol;
    }
    MESSAGE(mesh.source << ": " << inside << " points inside or on, " << outside
                        << " outside; nearest node's first / best tet wrong on " << fooled.first_tet << " / "
                        << fooled.best_tet);
    CHECK(inside > 0);
    CHECK(outside > 0);
    return fooled;
}

}  // namespace

TEST_CASE("embed_points matches a brute-force nearest tet: box meshes") {
    auto g = hmtest::rng("embed_points box");
    INFO("seed " << hmtest::test_seed());
    auto box = hmtest::box_mesh(5, 3, 2, 1.0, 0.6, 0.4);
    box.source = "box 5x3x2";
    CHECK(check_mesh(box, sample_points(box, g, 60)).first_tet > 0);  // the points tell a wrong answer
    // A notched box (an L shape: tets with centroid x > 0.5, y > 0.3 removed): non-convex,
    // and its boundary includes faces that were interior in the full box.
    auto notched = hmtest::box_mesh(6, 4, 2, 1.0, 0.6, 0.4);
    Tets kept;
    for (const auto& t : notched.tets) {
        const Vec3 c = (notched.nodes[t[0]] + notched.nodes[t[1]] + notched.nodes[t[2]] + notched.nodes[t[3]]) / 4;
        if (!(c.x() > 0.5 && c.y() > 0.3)) kept.push_back(t);
    }
    notched.tets = kept;
    notched.source = "notched box";
    CHECK(check_mesh(notched, sample_points(notched, g, 60)).first_tet > 0);
}

TEST_CASE("embed_points matches a brute-force nearest tet: shipped bunny and its hires surface") {
    auto g = hmtest::rng("embed_points bunny");
    INFO("seed " << hmtest::test_seed());
    auto mesh = hm::read_tet_mesh(hmtest::path_in(HM_MESH_DATA, "bunny.node"));
    REQUIRE_MESSAGE(mesh.is_ok(), mesh.message());
    const Fooled f = check_mesh(*mesh, sample_points(*mesh, g, 40));
    CHECK(f.first_tet > 0);
    CHECK(f.best_tet > 0);
    // Every 8th vertex of the render surface it is made for (most lie just outside).
    auto surf = hm::read_surface(hmtest::path_in(HM_MESH_DATA, "bunny_hires.obj"));
    REQUIRE_MESSAGE(surf.is_ok(), surf.message());
    std::vector<Vec3> pts;
    for (size_t v = 0; v < surf->vertices.size(); v += 8) pts.push_back(surf->vertices[v]);
    check_mesh(*mesh, pts);
}

TEST_CASE("embed_points: degenerate input") {
    const auto box = hmtest::box_mesh(2, 1, 1, 1.0, 0.5, 0.5);
    // A single tet; points on its nodes and far away.
    const Tets one{box.tets[0]};
    const std::vector<Vec3> pts{box.nodes[box.tets[0][2]], Vec3(10, -3, 2)};
    const auto emb = hm::baking::embed_points(box.nodes, one, pts);
    REQUIRE(emb.size() == 2);
    CHECK(emb[0].tet == 0);
    CHECK(emb[0].distance == 0.0);
    CHECK(emb[1].tet == 0);
    CHECK(emb[1].distance > 0.0);
    // No tets: nothing to find (all points get the default entry).
    CHECK(hm::baking::embed_points(box.nodes, {}, pts).size() == 2);
    // A tet listed twice: no face is used once, but the union still has its boundary.
    const Tets twice{box.tets[0], box.tets[0]};
    const Reference ref{box.nodes, one};
    const auto emb2 = hm::baking::embed_points(box.nodes, twice, pts);
    CHECK(std::abs(emb2[1].distance - ref.distance(pts[1])) <= 1e-12 * ref.distance(pts[1]));
    // Every tet of a mesh listed twice: its boundary faces are used twice (from one side).
    auto g = hmtest::rng("embed_points doubled");
    const auto big = hmtest::box_mesh(3, 2, 2, 1.0, 0.5, 0.5);
    const auto big_pts = sample_points(big, g, 20);
    auto doubled = big;
    doubled.tets.insert(doubled.tets.end(), big.tets.begin(), big.tets.end());
    doubled.source = "box with every tet twice";
    check_mesh(doubled, big_pts);
}
