// Free bodies: the floating frame (issue 7).
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <optional>

#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {
ModelPtr share(Result<Model> m) {
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    return std::make_shared<const Model>(std::move(m.value()));
}

// deformable, rigid-only and hybrid variants of a free 0.8 x 0.3 x 0.2 block
SceneDesc free_scene(int variant) {
    auto s = hmtest::one_region_scene(2e5, 0.4, 1000, 16);
    s.materials["bone"] = Material{1e9, 0.3, 2500};
    if (variant == 1) {
        s.regions[0].kind = RegionKind::Rigid;
        s.regions[0].material = "bone";
    } else if (variant == 2) {
        RegionDesc core;
        core.name = "core";
        core.kind = RegionKind::Rigid;
        core.material = "bone";
        core.select.type = RegionSelect::Type::Box;
        core.select.box = {{0.25, -1, -1}, {0.55, 1, 1}};
        s.regions.insert(s.regions.begin(), core);
    }
    return s;
}

Eigen::Vector3d com(const Model& m, const std::vector<Eigen::Vector3d>& x) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    double M = 0;
    for (const auto& R : m.regions)
        for (int i = 0; i < R.local_nodes(); ++i) c += R.node_mass[i] * x[R.nodes[i]], M += R.node_mass[i];
    return c / M;
}

// The full-space co-rotational reference of `scene` at rest shape, moving rigidly with velocity
// v0 and spin w0 about its lumped centre of mass.
std::optional<reference::CorotationalFem> spinning_reference(const TetMesh& mesh, const SceneDesc& scene, const Model& model,
                                                             const Eigen::Vector3d& v0, const Eigen::Vector3d& w0) {
    auto desc = reference::CorotationalFem::from_scene(mesh, scene, model.tet_region);
    REQUIRE_MESSAGE(desc.is_ok(), desc.message());
    auto ref = reference::CorotationalFem::create(mesh, *desc);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    const int n = static_cast<int>(mesh.nodes.size());
    const Eigen::VectorXd& mass = ref->lumped_mass();
    Eigen::Vector3d c0 = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) c0 += mass[i] * mesh.nodes[i];
    c0 /= mass.sum();
    Eigen::VectorXd x(3 * n), v(3 * n);
    for (int i = 0; i < n; ++i) {
        x.segment<3>(3 * i) = mesh.nodes[i];
        v.segment<3>(3 * i) = v0 + w0.cross(mesh.nodes[i] - c0);
    }
    ref->set_state(x, v);
    return std::move(*ref);
}
}  // namespace

TEST_CASE("free fall from any orientation: the centre of mass accelerates at g, the shape does not change") {
    const auto mesh = hmtest::box_mesh(4, 2, 2, 0.8, 0.3, 0.2);
    auto g = hmtest::rng();
    std::normal_distribution<double> n(0, 1);
    const Eigen::Vector3d gravity(0, -9.81, 0);
    for (int variant : {0, 1, 2}) {
        const auto model = share(bake(mesh, nullptr, free_scene(variant)));
        REQUIRE(model->floating);
        for (double deg : {0.0, 45.0, 90.0, 180.0, 270.0}) {
            for (int axis_trial = 0; axis_trial < 3; ++axis_trial) {
                Eigen::Vector3d axis = axis_trial == 0 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d(n(g), n(g), n(g)).normalized();
                WorldDesc wd;
                wd.gravity = gravity;
                World world(wd);
                BodyDesc bd;
                bd.transform.linear() = Eigen::AngleAxisd(deg * M_PI / 180, axis).toRotationMatrix();
                bd.transform.translation() = Eigen::Vector3d(1, 2, 3);
                auto body = world.create_body(model, bd);
                REQUIRE(body.is_ok());
                const double h = 0.01;
                std::vector<Eigen::Vector3d> x, x0;
                REQUIRE(world.node_positions(*body, x0).is_ok());
                std::vector<Eigen::Vector3d> c;
                c.push_back(com(*model, x0));
                double max_elastic = 0, worst_acc = 0, worst_shape = 0;
                for (int step = 0; step < 100; ++step) {
                    REQUIRE(world.step(h).is_ok());
                    REQUIRE(world.node_positions(*body, x).is_ok());
                    c.push_back(com(*model, x));
                    max_elastic = std::max(max_elastic, world.stats(*body)->elastic_energy);
                    // shape: pairwise distance to node 0 unchanged
                    for (size_t i = 1; i < x.size(); i += 7)
                        worst_shape = std::max(worst_shape, std::abs((x[i] - x[0]).norm() - (x0[i] - x0[0]).norm()));
                }
                for (size_t k = 1; k + 1 < c.size(); ++k) {
                    const Eigen::Vector3d acc = (c[k + 1] - 2 * c[k] + c[k - 1]) / (h * h);
                    worst_acc = std::max(worst_acc, (acc - gravity).norm() / gravity.norm());
                }
                CHECK(worst_acc < 1e-9);
                CHECK(max_elastic < 1e-20);
                CHECK(worst_shape < 1e-12);
                auto f = world.frame(*body);
                CHECK(f->floating);
                CHECK((f->velocity - 100 * h * gravity).norm() < 1e-10);
            }
        }
    }
}

TEST_CASE("torque-free spin about the intermediate axis conserves angular momentum; energy stays bounded") {
    const auto mesh = hmtest::box_mesh(5, 3, 2, 1.0, 0.6, 0.3);  // I1 < I2 < I3: asymmetric
    for (int variant : {1, 0}) {
        auto scene = free_scene(variant);
        scene.materials["m"].E = 5e7;  // stiff enough that the spin barely deforms it
        const auto model = share(bake(mesh, nullptr, scene));
        WorldDesc wd;
        wd.gravity.setZero();
        World world(wd);
        BodyDesc bd;
        bd.alpha = variant == 0 ? 1.0 : 0.0;
        // spin mostly about the intermediate principal axis with a small perturbation: it tumbles
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(model->frame_inertia);
        bd.angular_velocity = 3.0 * es.eigenvectors().col(1) + 0.01 * es.eigenvectors().col(0);
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        const Eigen::Vector3d L0 = world.frame(*body)->angular_momentum;
        const double E0 = world.stats(*body)->kinetic_energy;
        double worstL = 0, maxE = 0, minE = 1e300;
        bool flipped = false;
        for (int step = 0; step < 10000; ++step) {
            REQUIRE(world.step(1e-3).is_ok());
            if (step % 10 == 0) {
                auto f = world.frame(*body);
                worstL = std::max(worstL, (f->angular_momentum - L0).norm() / L0.norm());
                const double E = world.stats(*body)->kinetic_energy;
                maxE = std::max(maxE, E), minE = std::min(minE, E);
                const Eigen::Vector3d axis = f->orientation * es.eigenvectors().col(1);
                if (axis.dot(L0) < 0) flipped = true;
            }
        }
        MESSAGE("variant " << variant << ": |dL|/|L| " << worstL << ", kinetic energy range [" << minE / E0 << ", "
                           << maxE / E0 << "] of the initial, intermediate axis flipped: " << flipped);
        CHECK(worstL < 1e-6);
        CHECK(maxE < 1.01 * E0);
        CHECK(minE > 0.9 * E0);
        if (variant == 1) CHECK(flipped);  // the intermediate-axis (Dzhanibekov) instability shows up
    }
}

TEST_CASE("a drag pulls a free body along; pinning nodes holds it; letting go releases it") {
    const auto mesh = hmtest::box_mesh(4, 2, 2, 0.8, 0.3, 0.2);
    const auto model = share(bake(mesh, nullptr, free_scene(2)));
    World world;
    auto body = world.create_body(model);
    const int node = static_cast<int>(mesh.nodes.size()) - 1;
    const Eigen::Vector3d start = mesh.nodes[node];
    auto c = world.add_position_constraint(*body, node, start);
    REQUIRE(c.is_ok());
    for (int step = 1; step <= 200; ++step) {
        REQUIRE(world.set_constraint_target(*c, start + Eigen::Vector3d(step * 0.005, 0, 0)).is_ok());
        REQUIRE(world.step(0.01).is_ok());
    }
    std::vector<Eigen::Vector3d> x;
    REQUIRE(world.node_positions(*body, x).is_ok());
    const double miss = (x[node] - (start + Eigen::Vector3d(1.0, 0, 0))).norm();
    MESSAGE("free-body drag: node " << miss << " m off the target, reported residual "
                                    << world.stats(*body)->constraint_residual);
    // The hard row is met to BodyDesc::constraint_tolerance of the diagonal (docs/RUNTIME.md),
    // and reported (measured ~1e-16 m: this drag turns the body little).
    CHECK(miss <= BodyDesc{}.constraint_tolerance * model->bbox_diagonal);
    CHECK(std::abs(world.stats(*body)->constraint_residual - miss) <= 1e-12);
    const Eigen::Vector3d c1 = world.frame(*body)->position;
    CHECK(c1.x() > 0.5 + model->frame_com.x());  // the whole body came along (despite gravity it hangs from the node)
    REQUIRE(world.remove_constraint(*c).is_ok());
    // pick it up by one end, then let go: it falls
    auto pins = world.pin_nodes(*body, {{-0.01, -1, -1}, {0.01, 1, 1}});
    REQUIRE(pins.is_ok());
    for (int step = 0; step < 100; ++step) REQUIRE(world.step(0.01).is_ok());
    const Eigen::Vector3d held = world.frame(*body)->position;
    for (int step = 0; step < 10; ++step) REQUIRE(world.step(0.01).is_ok());
    // Free fall over these 0.1 s would be 0.049 m: the pins must hold it far better.
    const double held_moved = (world.frame(*body)->position - held).norm();
    MESSAGE("pinned: the frame moved " << held_moved << " m in 0.1 s");
    CHECK(held_moved < 1e-6);  // measured ~1e-11 m
    for (auto id : *pins) REQUIRE(world.remove_constraint(id).is_ok());
    const double y0 = world.frame(*body)->position.y();
    for (int step = 0; step < 50; ++step) REQUIRE(world.step(0.01).is_ok());
    CHECK(world.frame(*body)->position.y() < y0 - 0.5 * 9.81 * 0.25 * 0.8);
}

namespace {
// Best-fit rotation (Kabsch) taking rest points to current points.
Eigen::Matrix3d fit_rotation(const std::vector<Eigen::Vector3d>& X, const std::vector<Eigen::Vector3d>& x) {
    Eigen::Vector3d cX = Eigen::Vector3d::Zero(), cx = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < X.size(); ++i) cX += X[i], cx += x[i];
    cX /= static_cast<double>(X.size());
    cx /= static_cast<double>(x.size());
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < X.size(); ++i) H += (x[i] - cx) * (X[i] - cX).transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
    return svd.matrixU() * D * svd.matrixV().transpose();
}
}  // namespace

TEST_CASE("a thrown, spinning hybrid body follows the full-space co-rotational reference") {
    const auto mesh = hmtest::box_mesh(4, 3, 3, 0.4, 0.3, 0.3);
    auto scene = hmtest::one_region_scene(1e6, 0.4, 1000, 30);
    scene.lumped_mass = true;
    scene.materials["bone"] = Material{1e9, 0.3, 1000};
    RegionDesc core;
    core.name = "core";
    core.kind = RegionKind::Rigid;
    core.material = "bone";
    core.select.type = RegionSelect::Type::Box;
    core.select.box = {{0.1, 0.1, 0.1}, {0.3, 0.2, 0.2}};
    scene.regions.insert(scene.regions.begin(), core);
    const auto model = share(bake(mesh, nullptr, scene));
    REQUIRE(model->floating);
    const Eigen::Vector3d v0(1, 3, 0), w0(0, 2, 1), g(0, -9.81, 0);
    const double h = 0.005;
    World world;  // default gravity (0, -9.81, 0)
    BodyDesc bd;
    bd.linear_velocity = v0;
    bd.angular_velocity = w0;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    auto ref = spinning_reference(mesh, scene, *model, v0, w0);
    const int n = static_cast<int>(mesh.nodes.size());
    const Eigen::VectorXd& mass = ref->lumped_mass();
    std::vector<int> core_nodes = model->regions[0].nodes;
    std::vector<Eigen::Vector3d> Xc;
    for (int i : core_nodes) Xc.push_back(mesh.nodes[i]);
    double worst_com = 0, worst_angle = 0;
    std::vector<Eigen::Vector3d> ours;
    for (int step = 1; step <= 400; ++step) {
        Eigen::VectorXd f(3 * n);
        for (int i = 0; i < n; ++i) f.segment<3>(3 * i) = mass[i] * g;
        REQUIRE(ref->step(h, f).is_ok());
        REQUIRE(world.step(h).is_ok());
        REQUIRE(world.node_positions(*body, ours).is_ok());
        const auto theirs = ref->node_positions();
        Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
        for (int i = 0; i < n; ++i) ca += mass[i] * ours[i], cb += mass[i] * theirs[i];
        worst_com = std::max(worst_com, (ca - cb).norm() / mass.sum());
        std::vector<Eigen::Vector3d> pa, pb;
        for (int i : core_nodes) pa.push_back(ours[i]), pb.push_back(theirs[i]);
        const Eigen::AngleAxisd d(fit_rotation(Xc, pa).transpose() * fit_rotation(Xc, pb));
        worst_angle = std::max(worst_angle, std::abs(d.angle()) * 180 / M_PI);
    }
    MESSAGE("thrown hybrid over 2 s: com deviation " << 100 * worst_com / model->bbox_diagonal
                                                     << "% of the body size, orientation " << worst_angle << " deg");
    CHECK(worst_com < 0.01 * model->bbox_diagonal);
    CHECK(worst_angle < 2.0);
}

// The frame turns with the inertia of the deformed shape (Model::frame_inertia_at). Its first
// order in q must be that of the exact inertia of the nodes at X + Phi q about the rest com.
TEST_CASE("the frame inertia of a deformed free body is the first-order inertia of its nodes") {
    const auto mesh = hmtest::box_mesh(4, 3, 2, 0.8, 0.3, 0.2);
    for (int variant : {0, 2}) {
        const auto model = share(bake(mesh, nullptr, free_scene(variant)));
        const Model& m = *model;
        REQUIRE(m.frame_inertia_modes.cols() == m.total_modes);
        auto gen = hmtest::rng("frame inertia");
        std::normal_distribution<double> N01;
        Eigen::VectorXd dir(m.total_modes);
        for (int j = 0; j < m.total_modes; ++j) dir[j] = N01(gen);
        dir *= 0.05 * std::sqrt(m.frame_mass) * m.bbox_diagonal / dir.norm();  // q of ~5 % strain scale
        auto exact = [&](double eps) {
            Eigen::Matrix3d I = Eigen::Matrix3d::Zero();
            for (const auto& R : m.regions)
                for (int i = 0; i < R.local_nodes(); ++i) {
                    Eigen::Vector3d r = m.rest_positions[R.nodes[i]] - m.frame_com;
                    if (R.modes() > 0) r += R.phi.middleRows(3 * i, 3) * (eps * dir.segment(R.offset, R.modes()));
                    I += R.node_mass[i] * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
                }
            return I;
        };
        const Eigen::Matrix3d I0 = exact(0);
        CHECK((I0 - m.frame_inertia).norm() <= 1e-12 * I0.norm());
        double err_prev = 0, change = 0;
        for (double eps : {0.2, 0.1, 0.05}) {
            const Eigen::Matrix3d Ie = exact(eps), Il = m.frame_inertia_at(eps * dir);
            const double err = (Ie - Il).norm();
            change = (Ie - I0).norm();
            MESSAGE("variant " << variant << ", eps " << eps << ": |I(q) - I_exact| / |I_exact - I0| = " << err / change);
            CHECK(err < 0.2 * change);  // first order right: the miss is second order, small
            if (err_prev > 0) CHECK(err < 0.3 * err_prev);  // and quadratic in eps (1/4 per halving)
            err_prev = err;
        }
        CHECK(change > 1e-4 * I0.norm());  // the deformation changes the inertia measurably
    }
}

// A soft free body spun up from rest shape: the centrifugal field loads the modes, and the work
// it does must come out of the spin (L kept, I(q) grows, 1/2 L.I^-1 L falls). Before the frame
// used I(q), the rest inertia kept the spin's kinetic energy and the total rose (the shipped
// bunny_throw gained 0.33 %).
TEST_CASE("a soft free body spun up holds no more energy than it started with") {
    const auto mesh = hmtest::box_mesh(5, 3, 2, 0.8, 0.3, 0.2);
    for (bool warping : {true, false}) {
        auto scene = free_scene(2);
        scene.materials["m"].E = 2e4;  // soft: the spin stretches it
        const auto model = share(bake(mesh, nullptr, scene));
        WorldDesc wd;
        wd.gravity.setZero();
        World world(wd);
        BodyDesc bd;
        bd.warping = warping;
        bd.angular_velocity = Eigen::Vector3d(1.0, 4.0, 6.0);
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        const Eigen::Vector3d L0 = world.frame(*body)->angular_momentum;
        const double E0 = world.stats(*body)->kinetic_energy;
        double worst_gain = -1e300, max_elastic = 0, worstL = 0;
        for (int step = 0; step < 300; ++step) {
            REQUIRE(world.step(0.01).is_ok());
            const auto st = world.stats(*body);
            const double E = st->kinetic_energy + st->elastic_energy;
            worst_gain = std::max(worst_gain, (E - E0) / E0);
            max_elastic = std::max(max_elastic, st->elastic_energy);
            worstL = std::max(worstL, (world.frame(*body)->angular_momentum - L0).norm() / L0.norm());
        }
        MESSAGE("warping " << warping << ": E0 " << E0 << " J, largest (E - E0)/E0 " << worst_gain << ", largest elastic "
                           << max_elastic << " J, |dL|/|L| " << worstL);
        CHECK(max_elastic > 1e-3 * E0);  // the modes are loaded: the coupling is exercised
        CHECK(worst_gain <= 1e-9);       // and the total never rises
        CHECK(worstL < 1e-9);
    }
}

// The same soft spin against the full-space co-rotational reference (whose inertia is that of
// its nodes wherever they are): the frame's spin slows as the body stretches, as the reference's does.
TEST_CASE("a soft body spun up follows the full-space co-rotational reference") {
    const auto mesh = hmtest::box_mesh(5, 3, 2, 0.8, 0.3, 0.2);
    auto scene = free_scene(0);
    scene.materials["m"].E = 5e4;
    scene.lumped_mass = true;
    scene.regions[0].modes = 40;
    const auto model = share(bake(mesh, nullptr, scene));
    const Eigen::Vector3d w0(1.0, 4.0, 6.0);
    const double h = 0.002;
    WorldDesc wd;
    wd.gravity.setZero();
    World world(wd);
    BodyDesc bd;
    bd.angular_velocity = w0;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    auto ref = spinning_reference(mesh, scene, *model, Eigen::Vector3d::Zero(), w0);
    const int n = static_cast<int>(mesh.nodes.size());
    double worst_angle = 0, worst_rms = 0;
    std::vector<Eigen::Vector3d> ours;
    const Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * n);
    for (int step = 1; step <= 500; ++step) {
        REQUIRE(ref->step(h, f).is_ok());
        REQUIRE(world.step(h).is_ok());
        REQUIRE(world.node_positions(*body, ours).is_ok());
        const auto theirs = ref->node_positions();
        const Eigen::AngleAxisd d(fit_rotation(mesh.nodes, ours).transpose() * fit_rotation(mesh.nodes, theirs));
        worst_angle = std::max(worst_angle, std::abs(d.angle()) * 180 / M_PI);
        double e2 = 0;
        for (int i = 0; i < n; ++i) e2 += (ours[i] - theirs[i]).squaredNorm();
        worst_rms = std::max(worst_rms, std::sqrt(e2 / n) / model->bbox_diagonal);
    }
    MESSAGE("soft spin over 1 s: orientation " << worst_angle << " deg, node rms " << 100 * worst_rms
                                               << " % of the diagonal from the reference");
    // Measured 2026-12-21: 3.8 deg, 2.3 %; with the rest inertia (before) 37 deg, 21 %. What is
    // left is second order: I(q) and the centrifugal field are first order in q (RUNTIME.md).
    CHECK(worst_angle < 6.0);
    CHECK(worst_rms < 0.04);
}
