// Full-space co-rotational reference solver: polar rotations, zero force under
// rigid motions of any angle, agreement with LinearFem for small deformations,
// volume kept under a large rotation where LinearFem inflates, scene helper.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"
#include "reference/polar.hpp"
#include "test_util.hpp"

using namespace hm;
using reference::CorotationalFem;
using reference::LinearFem;

namespace {

CorotationalFem::Desc uniform_desc(const TetMesh& mesh, double E, double nu, double rho) {
    CorotationalFem::Desc d;
    d.E.assign(mesh.tets.size(), E);
    d.nu.assign(mesh.tets.size(), nu);
    d.rho.assign(mesh.tets.size(), rho);
    return d;
}

Eigen::Vector3d random_axis(std::mt19937_64& g) {
    std::normal_distribution<double> n(0, 1);
    Eigen::Vector3d a(n(g), n(g), n(g));
    return a.normalized();
}

// x = Q X + t for every node.
Eigen::VectorXd rigidly_moved(const TetMesh& mesh, const Eigen::Matrix3d& Q, const Eigen::Vector3d& t) {
    Eigen::VectorXd x(3 * mesh.nodes.size());
    for (size_t i = 0; i < mesh.nodes.size(); ++i) x.segment<3>(3 * i) = Q * mesh.nodes[i] + t;
    return x;
}

std::vector<Eigen::Vector3d> points(const Eigen::VectorXd& x) {
    std::vector<Eigen::Vector3d> p(x.size() / 3);
    for (size_t i = 0; i < p.size(); ++i) p[i] = x.segment<3>(3 * i);
    return p;
}

}  // namespace

TEST_CASE("polar rotation: proper rotation (det +1) for general, reflected and degenerate F") {
    auto g = hmtest::rng();
    std::uniform_real_distribution<double> u(-1, 1);
    for (int trial = 0; trial < 200; ++trial) {
        const Eigen::Matrix3d Q = Eigen::AngleAxisd(3.0 * u(g) + 0.1, random_axis(g)).toRotationMatrix();
        Eigen::Matrix3d B;
        for (int i = 0; i < 9; ++i) B(i) = 0.3 * u(g);
        const Eigen::Matrix3d S =
            Eigen::Matrix3d::Identity() + 0.5 * (B + B.transpose()) * 0.5;  // SPD stretch
        const Eigen::Matrix3d R = reference::polar_rotation(Q * S);
        CHECK((R - Q).norm() < 1e-10);  // F = Q S, S SPD: the polar rotation is Q
        // a reflection (inverted element) still gives a proper rotation
        const Eigen::Matrix3d Fr = Q * S * Eigen::Vector3d(1, 1, -1).asDiagonal();
        const Eigen::Matrix3d Rr = reference::polar_rotation(Fr);
        CHECK(Rr.determinant() == doctest::Approx(1.0).epsilon(1e-12));
        CHECK((Rr.transpose() * Rr - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    }
    // flattened (rank 2) and zero F
    Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
    F(2, 2) = 0;
    const Eigen::Matrix3d R = reference::polar_rotation(F);
    CHECK(R.determinant() == doctest::Approx(1.0));
    CHECK((R - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    CHECK(reference::polar_rotation(Eigen::Matrix3d::Zero()).determinant() == doctest::Approx(1.0));
}

TEST_CASE(
    "co-rotational: zero elastic force under rigid motions of 10, 90, 180 and 350 degrees, and a step keeps "
    "the body rigid") {
    const auto mesh = hmtest::box_mesh(4, 2, 2, 0.8, 0.2, 0.3);
    const CorotationalFem fem0(mesh, uniform_desc(mesh, 1e5, 0.4, 1000));
    REQUIRE(fem0.status().is_ok());
    auto g = hmtest::rng();
    std::normal_distribution<double> n(0, 1);
    Eigen::VectorXd X(3 * mesh.nodes.size());
    for (size_t i = 0; i < mesh.nodes.size(); ++i) X.segment<3>(3 * i) = mesh.nodes[i];
    for (double deg : {10.0, 90.0, 180.0, 350.0}) {
        CAPTURE(deg);
        const Eigen::Matrix3d Q = Eigen::AngleAxisd(deg * M_PI / 180, random_axis(g)).toRotationMatrix();
        const Eigen::Vector3d t(n(g), n(g), n(g));
        const Eigen::VectorXd x = rigidly_moved(mesh, Q, t);
        // the force a linear model would produce for this displacement: the scale for "zero"
        const double linear = (fem0.rest_stiffness() * (x - X)).norm();
        REQUIRE(linear > 0);
        const Eigen::VectorXd f = fem0.elastic_force(x);
        CHECK(f.norm() <= 1e-9 * linear);
        for (const auto& R : fem0.rotations(x)) CHECK((R - Q).norm() < 1e-10);

        // A few steps from that state at rest, no external force, no anchors: stays where it is.
        CorotationalFem fem(mesh, uniform_desc(mesh, 1e5, 0.4, 1000));
        fem.set_state(x, Eigen::VectorXd::Zero(x.size()));
        const Eigen::VectorXd zero = Eigen::VectorXd::Zero(x.size());
        for (int s = 0; s < 5; ++s) REQUIRE(fem.step(0.01, zero).is_ok());
        CHECK((fem.positions() - x).norm() <= 1e-9 * x.norm());
        CHECK(fem.velocity().norm() < 1e-9);
    }
}

TEST_CASE("co-rotational agrees with LinearFem for small deformations") {
    const auto mesh = hmtest::box_mesh(6, 2, 2, 1.0, 0.2, 0.2);
    for (bool lumped : {false, true}) {
        CAPTURE(lumped);
        auto cd = uniform_desc(mesh, 1e6, 0.35, 1000);
        cd.lumped = lumped;
        cd.alpha = 0.4;
        cd.beta = 1e-3;
        for (const auto& p : mesh.nodes) cd.anchored.push_back(p.x() < 1e-9);
        LinearFem::Desc ld;
        ld.E = cd.E;
        ld.nu = cd.nu;
        ld.rho = cd.rho;
        ld.anchored = cd.anchored;
        ld.lumped = lumped;
        ld.alpha = cd.alpha;
        ld.beta = cd.beta;
        CorotationalFem co(mesh, cd);
        LinearFem lin(mesh, ld);
        REQUIRE(co.status().is_ok());
        const int n = static_cast<int>(mesh.nodes.size());
        Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * n);
        const int tip = n - 1;
        f.segment<3>(3 * tip) = Eigen::Vector3d(1e-3, -2e-3, 1e-3);  // tiny: ~1e-6 of the length
        double worst = 0, scale = 0;
        for (int s = 0; s < 150; ++s) {
            REQUIRE(co.step(0.005, s < 80 ? f : Eigen::VectorXd::Zero(3 * n)).is_ok());
            lin.step(0.005, s < 80 ? f : Eigen::VectorXd::Zero(3 * n));
            const Eigen::VectorXd uc = co.positions() - co.rest_positions();
            worst = std::max(worst, (uc - lin.displacement()).cwiseAbs().maxCoeff());
            scale = std::max(scale, lin.displacement().cwiseAbs().maxCoeff());
        }
        MESSAGE("co-rotational vs linear, displacement ~" << scale << " m: max difference " << worst / scale
                                                         << " of it");
        CHECK(scale > 1e-8);
        // The two differ by O(u / L) of u (rotations of ~u / L): measured 3.0e-6 at u ~ 4e-6 m.
        CHECK(worst <= 1e-5 * scale);
        // anchored nodes stayed put
        for (int i = 0; i < n; ++i)
            if (cd.anchored[i]) CHECK((co.positions().segment<3>(3 * i) - mesh.nodes[i]).norm() == 0.0);
    }
}

TEST_CASE("large rotation: LinearFem inflates, the co-rotational solver keeps the volume") {
    // A free bar spun up about z by a short force couple, then left to rotate ~130 degrees.
    const auto mesh = hmtest::box_mesh(6, 1, 1, 0.6, 0.1, 0.1);
    const double E = 1e6, nu = 0.3, rho = 1000, h = 0.01;
    auto cd = uniform_desc(mesh, E, nu, rho);
    cd.lumped = true;
    LinearFem::Desc ld;
    ld.E = cd.E;
    ld.nu = cd.nu;
    ld.rho = cd.rho;
    ld.lumped = true;
    CorotationalFem co(mesh, cd);
    LinearFem lin(mesh, ld);
    REQUIRE(co.status().is_ok());
    const int n = static_cast<int>(mesh.nodes.size());
    const Eigen::Vector3d c(0.3, 0.05, 0.05);
    const double omega = 4.0;  // target spin [rad/s]
    // One step of f_i = m_i (omega x r_i) / h gives v_i ~ omega x r_i (a rigid spin).
    Eigen::VectorXd kick(3 * n);
    for (int i = 0; i < n; ++i)
        kick.segment<3>(3 * i) =
            co.lumped_mass()[i] * Eigen::Vector3d(0, 0, omega).cross(mesh.nodes[i] - c) / h;
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(3 * n);
    const int steps = 57;  // ~ 0.57 s * 4 rad/s = 2.3 rad
    for (int s = 0; s < steps; ++s) {
        REQUIRE(co.step(h, s == 0 ? kick : zero).is_ok());
        lin.step(h, s == 0 ? kick : zero);
    }
    std::vector<Eigen::Vector3d> xl(n);
    for (int i = 0; i < n; ++i) xl[i] = mesh.nodes[i] + lin.displacement().segment<3>(3 * i);
    const auto xc = points(co.positions());
    const double dv_lin = metrics::volume_change(mesh.nodes, xl, mesh.tets);
    const double dv_co = metrics::volume_change(mesh.nodes, xc, mesh.tets);
    // how far it turned: angle of the bar's long edge
    const Eigen::Vector3d e = xc[6] - xc[0];
    const double angle = std::atan2(e.y(), e.x());
    MESSAGE("spun free bar, turned " << angle * 180 / M_PI << " deg: volume change LinearFem " << 100 * dv_lin
                                     << "%, co-rotational " << 100 * dv_co << "%");
    CHECK(std::abs(angle) > 90 * M_PI / 180);
    CHECK(dv_lin > 0.5);            // linear elasticity cannot rotate: it stretches (x = X + t w x X)
    CHECK(std::abs(dv_co) < 0.01);  // the co-rotational body rotates and keeps its volume
}

TEST_CASE(
    "co-rotational from_scene: materials per region, rigid regions stiff (factor 1e4, nu 0.3), anchors") {
    const auto mesh = hmtest::box_mesh(6, 1, 1, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(2e5, 0.45, 1100, 10);
    scene.materials["bone"] = Material{7e9, 0.2, 1500};
    RegionDesc rig;
    rig.name = "block";
    rig.kind = RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = RegionSelect::Type::Box;
    rig.select.box = {{0.5, -1, -1}, {9, 1, 1}};
    scene.regions.push_back(rig);
    scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    scene.simulation.alpha = 0.7;
    scene.lumped_mass = true;
    auto model = bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    auto desc = CorotationalFem::from_scene(mesh, scene, model->tet_region);
    REQUIRE_MESSAGE(desc.is_ok(), desc.message());
    CHECK(desc->rigid_factor == 1e4);
    CHECK(desc->alpha == 0.7);
    CHECK(desc->lumped);
    int rigid = 0;
    for (size_t e = 0; e < mesh.tets.size(); ++e) {
        if (model->tet_region[e] == 1) {
            ++rigid;
            CHECK(desc->rigid[e] == 1);
            CHECK(desc->E[e] == doctest::Approx(2e9));  // 1e4 x the deformable E, not the bone's E
            CHECK(desc->nu[e] == 0.3);
            CHECK(desc->rho[e] == 1500);
        } else {
            CHECK(desc->rigid[e] == 0);
            CHECK(desc->E[e] == 2e5);
            CHECK(desc->nu[e] == 0.45);
            CHECK(desc->rho[e] == 1100);
        }
    }
    CHECK(rigid > 0);
    int anchored = 0;
    for (size_t i = 0; i < mesh.nodes.size(); ++i) {
        CHECK(desc->anchored[i] == (mesh.nodes[i].x() < 0.01 ? 1 : 0));
        anchored += desc->anchored[i];
    }
    CHECK(anchored == 4);
    CorotationalFem fem(mesh, *desc);
    REQUIRE(fem.status().is_ok());
    CHECK(fem.rigid_E() == doctest::Approx(2e9));
    // a different factor in the desc is honoured by the solver
    auto d2 = *desc;
    d2.rigid_factor = 100;
    CHECK(CorotationalFem(mesh, d2).rigid_E() == doctest::Approx(2e7));

    // Under gravity the stiff block barely deforms while the soft part bends.
    const int n = static_cast<int>(mesh.nodes.size());
    Eigen::VectorXd f(3 * n);
    for (int i = 0; i < n; ++i) f.segment<3>(3 * i) = fem.lumped_mass()[i] * Eigen::Vector3d(0, -9.81, 0);
    for (int s = 0; s < 50; ++s) REQUIRE(fem.step(0.01, f).is_ok());
    const auto x = fem.node_positions();
    double soft = 0, stiff = 0;
    for (size_t e = 0; e < mesh.tets.size(); ++e) {
        const auto& t = mesh.tets[e];
        for (int a = 0; a < 4; ++a)
            for (int b = a + 1; b < 4; ++b) {
                const double d0 = (mesh.nodes[t[a]] - mesh.nodes[t[b]]).norm();
                const double s = std::abs((x[t[a]] - x[t[b]]).norm() - d0) / d0;
                double& worst = model->tet_region[e] == 1 ? stiff : soft;
                worst = std::max(worst, s);
            }
    }
    MESSAGE("max edge strain: soft " << soft << ", rigid (stiff) " << stiff);
    CHECK(soft > 1e-3);
    CHECK(stiff < 1e-3 * soft);
}

TEST_CASE("co-rotational: bad input is reported, never thrown") {
    const auto mesh = hmtest::box_mesh(2, 1, 1, 1.0, 0.5, 0.5);
    auto d = uniform_desc(mesh, 1e5, 0.3, 1000);
    d.E.pop_back();
    CHECK_FALSE(CorotationalFem(mesh, d).status().is_ok());
    CHECK_FALSE(CorotationalFem::create(mesh, d).is_ok());
    d = uniform_desc(mesh, 1e5, 0.3, 1000);
    d.nu[0] = 0.5;
    CHECK_FALSE(CorotationalFem(mesh, d).status().is_ok());
    d = uniform_desc(mesh, 1e5, 0.3, 1000);
    d.anchored = {1, 0};
    CHECK_FALSE(CorotationalFem(mesh, d).status().is_ok());
    d = uniform_desc(mesh, 1e5, 0.3, 1000);
    CorotationalFem ok(mesh, d);
    REQUIRE(ok.status().is_ok());
    CHECK_FALSE(ok.step(0.01, Eigen::VectorXd::Zero(5)).is_ok());
    CHECK_FALSE(ok.step(-1, Eigen::VectorXd::Zero(3 * mesh.nodes.size())).is_ok());
    CHECK_FALSE(ok.step(std::nan(""), Eigen::VectorXd::Zero(3 * mesh.nodes.size())).is_ok());
    CorotationalFem broken(mesh, uniform_desc(mesh, -1, 0.3, 1000));
    CHECK_FALSE(broken.step(0.01, Eigen::VectorXd::Zero(3 * mesh.nodes.size())).is_ok());
    auto scene = hmtest::one_region_scene(1e5, 0.3, 1000, 4);
    CHECK_FALSE(CorotationalFem::from_scene(mesh, scene, {0}).is_ok());
    CHECK_FALSE(CorotationalFem::from_scene(mesh, scene, std::vector<int32_t>(mesh.tets.size(), 3)).is_ok());
}
