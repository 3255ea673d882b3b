// Determinism (issue 14, 5.): the same scene on the same machine gives bit-identical
// trajectories, run to run and whatever runs the world's parallel work: 1 or 2 world
// threads, or an engine's parallel_for that splits the work its own way.
//
// The scene holds what a game puts in one world: an anchored hybrid bar (rubber with a
// rigid block at its end) under gravity, its tip dragged by a hard position constraint
// along a moving target and pushed by a node force; a free hybrid box (soft with a rigid
// core) falling onto a ground plane (contact, friction); two more instances of the same
// box model, one resting on the plane and one falling onto it (body-body contact). After
// every step the reduced state (q, v) and the floating frame of every body are recorded;
// at the end the tet-node positions and the render vertices (positions and normals,
// through the CPU backend), per body and as one batch of the three boxes. Everything is compared byte for byte (memcmp), and a failure
// names the first differing value: which quantity, body, step and index.
//
// A second scene is one large anchored bar alone, so that the splits inside one body run on
// the threads: its basis pass (node chunks) and its 12,100-vertex render mesh (vertices and
// triangles), compared the same way.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "test_util.hpp"

namespace {

/// One named stream of doubles or floats, recorded in order.
struct Record {
    std::string what;  ///< "step 12 body 1 q"
    std::vector<double> d;
    std::vector<float> f;
};

struct Trajectory {
    std::vector<Record> records;
    int contacts = 0;          ///< contact points over the run (the scene must exercise contact)
    int body_contacts = 0;     ///< of the bodies that can only touch another body first
    double constraint_residual = 0;
};

hm::ModelPtr bar_model() {
    static const hm::ModelPtr m = [] {
        const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
        return hmtest::share(hm::bake(mesh, nullptr, hmtest::hybrid_bar_scene(12, -1, 0.75, true)));
    }();
    return m;
}

hm::ModelPtr box_model() {
    static const hm::ModelPtr m = hmtest::soft_box_with_core();
    return m;
}

/// The input node nearest to `p` (rest positions).
int nearest_node(const hm::Model& m, const Eigen::Vector3d& p) {
    int best = 0;
    for (int i = 1; i < static_cast<int>(m.rest_positions.size()); ++i)
        if ((m.rest_positions[i] - p).squaredNorm() < (m.rest_positions[best] - p).squaredNorm()) best = i;
    return best;
}

void add_doubles(Trajectory& t, std::string what, const double* p, std::size_t n) {
    t.records.push_back({std::move(what), std::vector<double>(p, p + n), {}});
}

/// Runs the scene for `steps` steps from scratch in a world made with `desc`.
Trajectory run_scene(const hm::WorldDesc& desc, int steps) {
    Trajectory t;
    hm::World world(desc);
    auto ground = hm::Collider::plane(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), {0.6, 0.0});
    REQUIRE_MESSAGE(ground.is_ok(), ground.message());
    REQUIRE(world.add_collider(*ground).is_ok());

    std::vector<hm::BodyId> bodies;
    // 0: the anchored hybrid bar, 1.5 m up and away from the boxes, Rayleigh damped.
    hm::BodyDesc bar;
    bar.transform.translation() = Eigen::Vector3d(-2.0, 1.5, 0);
    bar.alpha = 0.5;
    bar.beta = 1e-3;
    auto b0 = world.create_body(bar_model(), bar);
    REQUIRE_MESSAGE(b0.is_ok(), b0.message());
    bodies.push_back(*b0);
    // 1: a free box falling onto the plane (bottom 4 cm above it), turned a little so it lands on an edge.
    hm::BodyDesc fall;
    fall.transform.linear() = Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 0, 1).normalized()).toRotationMatrix();
    fall.transform.translation() = Eigen::Vector3d(0, 0.06, 0);
    fall.alpha = 1.0;
    fall.angular_velocity = Eigen::Vector3d(0.3, 0, -0.4);
    // 2 and 3: instances of the same model, one on the plane, one falling onto it from 2 cm.
    hm::BodyDesc below;
    below.transform.translation() = Eigen::Vector3d(1.0, 0.0, 0);
    below.alpha = 1.0;
    hm::BodyDesc above;
    above.transform.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY()).toRotationMatrix();
    above.transform.translation() = Eigen::Vector3d(1.05, 0.22, -0.05);
    above.alpha = 1.0;
    for (const hm::BodyDesc& d : {fall, below, above}) {
        auto b = world.create_body(box_model(), d);
        REQUIRE_MESSAGE(b.is_ok(), b.message());
        bodies.push_back(*b);
    }

    // The bar's manipulation: the rigid block's end node follows a target that moves up and sideways.
    const hm::Model& bm = *bar_model();
    const int tip = nearest_node(bm, Eigen::Vector3d(1.0, 0.1, 0.1));
    const int mid = nearest_node(bm, Eigen::Vector3d(0.5, 0.2, 0.1));
    const Eigen::Vector3d tip0 = bar.transform * bm.rest_positions[tip];
    auto drag = world.add_position_constraint(bodies[0], tip, tip0);
    REQUIRE_MESSAGE(drag.is_ok(), drag.message());

    const double dt = 0.01;
    for (int s = 0; s < steps; ++s) {
        const double time = s * dt;
        REQUIRE(world.set_constraint_target(*drag, tip0 + Eigen::Vector3d(0, 0.08 * time, 0.05 * time * time)).is_ok());
        REQUIRE(world.add_node_force(bodies[0], mid, Eigen::Vector3d(0, 0, 3.0 * std::sin(7.0 * time))).is_ok());
        const auto st = world.step(dt);
        REQUIRE_MESSAGE(st.is_ok(), st.message());
        for (std::size_t b = 0; b < bodies.size(); ++b) {
            Eigen::VectorXd q, v;
            REQUIRE(world.get_state(bodies[b], q, v).is_ok());
            const std::string at = "step " + std::to_string(s + 1) + " body " + std::to_string(b) + " ";
            add_doubles(t, at + "q", q.data(), static_cast<std::size_t>(q.size()));
            add_doubles(t, at + "v", v.data(), static_cast<std::size_t>(v.size()));
            auto fr = world.frame(bodies[b]);
            REQUIRE(fr.is_ok());
            const double frame[13] = {fr->position.x(),    fr->position.y(),         fr->position.z(),
                                      fr->orientation.w(), fr->orientation.x(),      fr->orientation.y(),
                                      fr->orientation.z(), fr->velocity.x(),         fr->velocity.y(),
                                      fr->velocity.z(),    fr->angular_velocity.x(), fr->angular_velocity.y(),
                                      fr->angular_velocity.z()};
            add_doubles(t, at + "frame", frame, 13);
            auto stats = world.stats(bodies[b]);
            REQUIRE(stats.is_ok());
            t.contacts += stats->contacts;
            if (b == 3) t.body_contacts += stats->contacts;
            if (b == 0) t.constraint_residual = std::max(t.constraint_residual, stats->constraint_residual);
        }
    }
    for (std::size_t b = 0; b < bodies.size(); ++b) {
        std::vector<Eigen::Vector3d> x;
        REQUIRE(world.node_positions(bodies[b], x).is_ok());
        add_doubles(t, "end body " + std::to_string(b) + " node positions", x.empty() ? nullptr : x[0].data(), 3 * x.size());
        hm::HostVertices hv;
        const auto rs = world.render_vertices(bodies[b], hv);
        REQUIRE_MESSAGE(rs.is_ok(), rs.message());
        REQUIRE(!hv.positions.empty());
        t.records.push_back({"end body " + std::to_string(b) + " render positions", {}, hv.positions});
        t.records.push_back({"end body " + std::to_string(b) + " render normals", {}, hv.normals});
    }
    // The three boxes in one batch (one model): the batch path through the backend.
    for (const auto target : {hm::ReconstructTarget::Render, hm::ReconstructTarget::TetNodes}) {
        hm::HostVertices hv;
        std::vector<hm::BodyId> order;
        const auto rs = world.reconstruct_model_batch(box_model(), target, &hv, &order);
        REQUIRE_MESSAGE(rs.is_ok(), rs.message());
        REQUIRE(order.size() == 3);
        const std::string name = target == hm::ReconstructTarget::Render ? "render" : "tet nodes";
        t.records.push_back({"end batch " + name + " positions", {}, hv.positions});
        t.records.push_back({"end batch " + name + " normals", {}, hv.normals});
    }
    return t;
}

std::string hex(double x) {
    char b[64];
    std::snprintf(b, sizeof b, "%a", x);
    return b;
}

/// "" when a and b are byte-identical; else the first differing value, named.
template <class T>
std::string first_difference(const std::string& what, const std::vector<T>& a, const std::vector<T>& b) {
    if (a.size() != b.size())
        return what + ": " + std::to_string(a.size()) + " vs " + std::to_string(b.size()) + " values";
    if (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0) return "";
    for (std::size_t i = 0; i < a.size(); ++i) {
        if (std::memcmp(&a[i], &b[i], sizeof(T)) != 0) {
            std::ostringstream s;
            s.precision(17);
            s << what << ": first difference at index " << i << ": " << a[i] << " (" << hex(a[i]) << ") vs " << b[i]
              << " (" << hex(b[i]) << "), diff " << (double(a[i]) - double(b[i]));
            return s.str();
        }
    }
    return "";
}

/// The first record where two runs differ (records in run order: the earliest step first), or "".
std::string compare(const Trajectory& a, const Trajectory& b) {
    if (a.records.size() != b.records.size()) return "record counts differ";
    for (std::size_t r = 0; r < a.records.size(); ++r) {
        if (a.records[r].what != b.records[r].what) return "record names differ at " + a.records[r].what;
        if (auto d = first_difference(a.records[r].what, a.records[r].d, b.records[r].d); !d.empty()) return d;
        if (auto d = first_difference(a.records[r].what, a.records[r].f, b.records[r].f); !d.empty()) return d;
    }
    return "";
}

/// An engine task system: one task per index, taken from the end by 3 threads.
void reversed_tasks(int count, const std::function<void(int, int)>& fn) {
    std::atomic<int> next{count - 1};
    std::vector<std::thread> pool;
    for (int k = 0; k < 3; ++k)
        pool.emplace_back([&] {
            for (int i = next.fetch_sub(1); i >= 0; i = next.fetch_sub(1)) fn(i, i + 1);
        });
    for (auto& th : pool) th.join();
}

/// An engine that runs the work inline in two uneven chunks, the second first.
void two_chunks_backwards(int count, const std::function<void(int, int)>& fn) {
    const int split = (count + 2) / 3;
    fn(split, count);
    fn(0, split);
}

constexpr int kSteps = 40;

/// One anchored bar large enough that every split inside a single body runs on the threads:
/// the step's basis pass (nodes x modes above the pass's threshold, so its node chunks are split
/// over the workers) and the reconstruction of a render mesh of 110 x 110 = 12,100 vertices (from
/// 12,000 on, the CPU backend splits one body's vertices and triangles over its threads).
hm::ModelPtr big_model() {
    static const hm::ModelPtr m = [] {
        const auto mesh = hmtest::box_mesh(18, 7, 7, 1.0, 0.3, 0.3);
        auto scene = hmtest::one_region_scene(1e5, 0.4, 1000, 40);
        scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
        hm::SurfaceMesh sheet;  // a sheet through the middle of the bar, embedded in its tets
        constexpr int N = 110;
        for (int i = 0; i < N; ++i)
            for (int k = 0; k < N; ++k) sheet.vertices.emplace_back(0.005 + 0.99 * i / (N - 1), 0.15, 0.005 + 0.29 * k / (N - 1));
        for (int i = 0; i + 1 < N; ++i)
            for (int k = 0; k + 1 < N; ++k) {
                const int a = i * N + k;
                sheet.triangles.push_back({a, a + 1, a + N});
                sheet.triangles.push_back({a + 1, a + N + 1, a + N});
            }
        return hmtest::share(hm::bake(mesh, &sheet, scene));
    }();
    return m;
}

/// The big bar under gravity, rendered before every other step (that step then reuses the
/// render pass's projection; the others make their own pass): q, v and the render vertices.
Trajectory run_big(const hm::WorldDesc& desc, int steps) {
    Trajectory t;
    hm::World world(desc);
    auto body = world.create_body(big_model());
    REQUIRE_MESSAGE(body.is_ok(), body.message());
    hm::HostVertices hv;
    for (int s = 0; s < steps; ++s) {
        const std::string at = "step " + std::to_string(s + 1) + " ";
        const bool render = s % 2 == 0;
        if (render) {
            const auto rs = world.render_vertices(*body, hv);
            REQUIRE_MESSAGE(rs.is_ok(), rs.message());
            t.records.push_back({at + "render positions", {}, hv.positions});
            t.records.push_back({at + "render normals", {}, hv.normals});
        }
        REQUIRE(world.step(1.0 / 60).is_ok());
        CHECK(world.stats(*body)->projection_reused == render);
        Eigen::VectorXd q, v;
        REQUIRE(world.get_state(*body, q, v).is_ok());
        add_doubles(t, at + "q", q.data(), static_cast<std::size_t>(q.size()));
        add_doubles(t, at + "v", v.data(), static_cast<std::size_t>(v.size()));
    }
    const auto rs = world.render_vertices(*body, hv);
    REQUIRE_MESSAGE(rs.is_ok(), rs.message());
    t.records.push_back({"end render positions", {}, hv.positions});
    t.records.push_back({"end render normals", {}, hv.normals});
    return t;
}

}  // namespace

TEST_CASE("determinism: a scene stepped twice from scratch, with 1 or 2 world threads or an engine's parallel_for, "
          "is bit-identical (q, v, frames, nodes, render vertices)") {
    hm::WorldDesc two;
    two.threads = 2;
    const Trajectory ref = run_scene(two, kSteps);
    // The scene does what it claims: contact with the plane and between the instances, a held drag.
    MESSAGE("contact points over the run: " << ref.contacts << " (body 3 on body 2: " << ref.body_contacts
                                            << "), worst drag residual " << ref.constraint_residual << " m");
    CHECK(ref.contacts > 0);
    CHECK(ref.body_contacts > 0);
    CHECK(ref.constraint_residual < 1e-4);

    // No SUBCASE: doctest would re-run the reference for each.
    {
        const std::string d = compare(ref, run_scene(two, kSteps));
        CHECK_MESSAGE(d.empty(), "2 threads, run 1 vs run 2: " << d);
    }
    {
        hm::WorldDesc one;
        one.threads = 1;
        const std::string d = compare(ref, run_scene(one, kSteps));
        CHECK_MESSAGE(d.empty(), "2 threads vs 1 thread: " << d);
    }
    {
        hm::WorldDesc eng;
        eng.parallel_for = reversed_tasks;
        const std::string d = compare(ref, run_scene(eng, kSteps));
        CHECK_MESSAGE(d.empty(), "2 threads vs an engine parallel_for (one task per index, reversed, 3 threads): " << d);
    }
    {
        hm::WorldDesc eng;
        eng.parallel_for = two_chunks_backwards;
        const std::string d = compare(ref, run_scene(eng, kSteps));
        CHECK_MESSAGE(d.empty(), "2 threads vs an engine parallel_for (inline, two uneven chunks, second first): " << d);
    }
}

TEST_CASE("determinism: one large body, its basis pass and its render mesh split over the threads, is bit-identical "
          "with 1 or 2 world threads or an engine's parallel_for") {
    const hm::Model& m = *big_model();
    // both splits inside one body really happen (modal_pass.cpp, cpu_backend.cpp thresholds)
    REQUIRE(static_cast<double>(m.regions[0].local_nodes()) * m.regions[0].basis_stride * 9 >= 2e5);
    REQUIRE(m.render.embedding.size() >= 12000);
    constexpr int steps = 6;
    hm::WorldDesc two;
    two.threads = 2;
    const Trajectory ref = run_big(two, steps);
    {
        hm::WorldDesc one;
        one.threads = 1;
        const std::string d = compare(ref, run_big(one, steps));
        CHECK_MESSAGE(d.empty(), "large body, 2 threads vs 1 thread: " << d);
    }
    {
        hm::WorldDesc eng;
        eng.parallel_for = reversed_tasks;
        const std::string d = compare(ref, run_big(eng, steps));
        CHECK_MESSAGE(d.empty(), "large body, 2 threads vs an engine parallel_for (reversed, 3 threads): " << d);
    }
    // and it moved: the bar bends under gravity
    const auto& last_q = ref.records[ref.records.size() - 4].d;
    CHECK(Eigen::Map<const Eigen::VectorXd>(last_q.data(), static_cast<Eigen::Index>(last_q.size())).norm() > 1e-4);
}
