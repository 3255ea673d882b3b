// Exact rigid kinematics of rigid regions (BodyDesc::rigid_kinematics, docs/RUNTIME.md).
// Checked against: finite differences of the pose map, the analytic period of a large-
// amplitude compound pendulum, and the full-space co-rotational reference of a clamped
// soft bar whose heavy rigid tip is turned by pi about the bar's axis while it sags (the
// paper's warped rigid translation makes that tip orbit its rest position).
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <chrono>
#include <cstdio>

#include "hybridmodal/reference.hpp"
#include "hybridmodal/warping.hpp"
#include "runtime/rigid_kinematics.hpp"
#include "test_util.hpp"

namespace {

using hm::RigidKinematics;

// Bar [0,1] x [0,0.1] x [0,0.1] clamped at x = 0, soft flesh, heavy rigid tip x >= 0.8.
hm::SceneDesc tip_bar_scene(int modes, double E) {
    auto s = hmtest::one_region_scene(E, 0.35, 1000, modes);
    s.materials["tip"] = hm::Material{0, 0, 5000};
    const hm::Box tip{{0.8 - 1e-9, -1, -1}, {9, 1, 1}};
    s.regions.push_back(hmtest::rigid_region("tip", "tip", &tip));
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    return s;
}

int region_index(const hm::Model& m, const char* name) {
    for (size_t r = 0; r < m.regions.size(); ++r)
        if (m.regions[r].name == name) return static_cast<int>(r);
    return -1;
}

double smoothstep(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3 - 2 * t);
}
double smoothstep_rate(double t) { return t <= 0 || t >= 1 ? 0.0 : 6 * t * (1 - t); }

// Mean of the given nodes.
Eigen::Vector3d mean_of(const std::vector<Eigen::Vector3d>& x, const std::vector<int32_t>& nodes) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i : nodes) c += x[i];
    return c / static_cast<double>(nodes.size());
}

// The region's nodes that belong to it alone (node_positions averages the copies of interface nodes).
std::vector<int32_t> own_nodes(const hm::Model& m, int region) {
    std::vector<int32_t> out;
    for (int i : m.regions[region].nodes)
        if (m.node_copies[i].size() == 1) out.push_back(i);
    return out;
}

// Max relative change of pairwise distances among the given nodes.
double rigid_distortion(const std::vector<Eigen::Vector3d>& x, const std::vector<Eigen::Vector3d>& X,
                        const std::vector<int32_t>& nodes) {
    double worst = 0;
    for (size_t a = 0; a < nodes.size(); ++a)
        for (size_t b = a + 1; b < nodes.size(); ++b) {
            const double d0 = (X[nodes[a]] - X[nodes[b]]).norm(), d1 = (x[nodes[a]] - x[nodes[b]]).norm();
            worst = std::max(worst, std::abs(d1 - d0) / d0);
        }
    return worst;
}

}  // namespace

TEST_CASE("rigid kinematics: the pose map's Jacobian matches finite differences at large angles") {
    const auto mesh = hmtest::box_mesh(10, 2, 2, 1.0, 0.1, 0.1);
    const auto model = hmtest::share(hm::bake(mesh, nullptr, tip_bar_scene(12, 1e6)));
    auto maps = hm::rt::build_rigid_maps(*model);
    REQUIRE_MESSAGE(maps.is_ok(), maps.message());
    REQUIRE(maps->size() == 1);
    const auto& g = maps->front();
    REQUIRE(g.k == 6);
    CHECK(g.tied);
    // The basis is M-orthonormal: L^T diag(m I, J) L = I, so 1/2 |v|^2 is the rigid kinetic energy.
    Eigen::Matrix<double, 6, 6> M6 = Eigen::Matrix<double, 6, 6>::Zero();
    M6.topLeftCorner<3, 3>() = g.mass * Eigen::Matrix3d::Identity();
    M6.bottomRightCorner<3, 3>() = g.J;
    CHECK((g.L.transpose() * M6 * g.L - Eigen::MatrixXd::Identity(6, 6)).norm() < 1e-10);
    auto rng = hmtest::rng("rigid jacobian");
    std::uniform_real_distribution<double> u(-1, 1);
    for (double angle : {0.0, 0.3, 1.5, 3.0, 4.5, 5.9, 7.0}) {
        // A pose with that rotation angle about a random axis and a random displacement.
        Eigen::Vector3d axis(u(rng), u(rng), u(rng));
        axis.normalize();
        Eigen::Matrix<double, 6, 1> tt;
        tt.head<3>() = 0.3 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        tt.tail<3>() = angle * axis;
        const Eigen::VectorXd q = g.Lp * tt;
        const hm::rt::RigidPose p = hm::rt::pose_of(g, q.data());
        // advance by zero is the identity (the continuous rotation vector is kept).
        Eigen::VectorXd q1(6), zero = Eigen::VectorXd::Zero(6);
        hm::rt::advance(g, q.data(), zero.data(), q1.data());
        CHECK((q1 - q).norm() < 1e-9 * (1 + q.norm()));
        const Eigen::MatrixXd N = hm::rt::jacobian(g, q.data());
        const double eps = 1e-6;
        Eigen::MatrixXd Nfd(6, 6);
        for (int j = 0; j < 6; ++j) {
            Eigen::VectorXd dp = Eigen::VectorXd::Zero(6), qp(6), qm(6);
            dp[j] = eps;
            hm::rt::advance(g, q.data(), dp.data(), qp.data());
            dp[j] = -eps;
            hm::rt::advance(g, q.data(), dp.data(), qm.data());
            Nfd.col(j) = (qp - qm) / (2 * eps);
        }
        INFO("angle " << angle);
        CHECK((N - Nfd).norm() < 1e-6 * (1 + N.norm()));
        // A finite twist moves every node rigidly: x = c0 + d + R (X - c0) reconstructed by warping.
        Eigen::VectorXd delta(6);
        for (int j = 0; j < 6; ++j) delta[j] = 2 * u(rng);
        hm::rt::advance(g, q.data(), delta.data(), q1.data());
        const hm::rt::RigidPose p1 = hm::rt::pose_of(g, q1.data());
        const Eigen::Matrix<double, 6, 1> xi = g.L * delta;
        const Eigen::Matrix3d R_expect = p.R * hm::warp::R<double>(Eigen::Vector3d(xi.tail<3>()));
        CHECK((p1.R - R_expect).norm() < 1e-9);
        CHECK((p1.R.transpose() * p1.R - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    }
}

TEST_CASE("rigid kinematics: a hinged rigid bar swings with the analytic large-amplitude period") {
    // Rigid-only model hinged about the z axis through (0, 0, z): a compound pendulum released
    // from rest ~96 degrees from hanging. Period T = 4 sqrt(I_p / (m g d)) K(sin(theta0 / 2)).
    const auto mesh = hmtest::box_mesh(10, 1, 2, 1.0, 0.1, 0.1);
    hm::SceneDesc s;
    s.materials["steel"] = hm::Material{0, 0, 7800};
    s.regions.push_back(hmtest::rigid_region("bar", "steel"));
    s.anchors.push_back({{-0.01, -0.01, -1}, {0.01, 0.01, 1}});
    s.lumped_mass = true;
    const auto model = hmtest::share(hm::bake(mesh, nullptr, s));
    REQUIRE(model->regions[0].modes() == 1);
    const auto& R = model->regions[0];
    const Eigen::Vector3d pivot(0, 0, 0.05);
    const Eigen::Vector3d d = R.center_of_mass - pivot;
    const double dperp = std::hypot(d.x(), d.y());
    const double Ip = R.inertia(2, 2) + R.mass * dperp * dperp;
    const double g = 9.81, theta0 = std::atan2(d.x(), -d.y());
    const double k = std::sin(theta0 / 2);
    double a = 1, b = std::sqrt(1 - k * k);  // K(k) = pi / (2 AGM(1, sqrt(1 - k^2)))
    for (int i = 0; i < 30; ++i) std::tie(a, b) = std::make_pair((a + b) / 2, std::sqrt(a * b));
    const double period = 4 * std::sqrt(Ip / (R.mass * g * dperp)) * M_PI / (2 * a);
    for (auto kin : {RigidKinematics::Exact, RigidKinematics::Warped}) {
        hm::World world;
        hm::BodyDesc bd;
        bd.integrator = hm::Integrator::Newmark;
        bd.rigid_kinematics = kin;
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        const double h = 1e-3;
        // The com passes below the pivot (x = 0) twice per period: interpolated crossing times.
        std::vector<Eigen::Vector3d> x;
        double t = 0, prev_x = R.center_of_mass.x() - pivot.x();
        std::vector<double> turns;
        double max_distortion = 0;
        for (int step = 0; step < 6000 && turns.size() < 3; ++step) {
            REQUIRE(world.step(h).is_ok());
            t += h;
            REQUIRE(world.node_positions(*body, x).is_ok());
            const double cx = mean_of(x, R.nodes).x() - pivot.x();
            if (prev_x * cx < 0) turns.push_back(t - h * cx / (cx - prev_x));
            prev_x = cx;
            if (step % 50 == 0) max_distortion = std::max(max_distortion, rigid_distortion(x, model->rest_positions, R.nodes));
        }
        REQUIRE(turns.size() >= 3);
        const double measured = turns[2] - turns[0];
        MESSAGE(std::string(kin == RigidKinematics::Exact ? "exact" : "warped") << ": period " << measured << " s, analytic " << period
                                                                    << " s (amplitude " << theta0 * 180 / M_PI << " deg)");
        // A hinge is a rotation about a fixed axis: both forms are exact here (the warped
        // translation of a part that only turns about a fixed point is (R - I)(X - p)).
        CHECK(std::abs(measured - period) < 0.005 * period);
        CHECK(max_distortion < 1e-12);
    }
}

namespace {

struct TipRun {
    std::vector<Eigen::Vector3d> tip;  // tip mean position every 0.1 s
    std::vector<std::vector<Eigen::Vector3d>> nodes;  // every node, every 0.1 s
    double max_distortion = 0, max_boundary_residual = 0, max_boundary_deviation = 0;
    double step_ms = 0;
};

constexpr double kDt = 0.01, kTurnTime = 1.0;
constexpr int kSteps = 200, kEvery = 10;

TipRun run_reduced(const hm::ModelPtr& model, RigidKinematics kin, double alpha, double kTurn, bool nonlinear = false) {
    hm::World world;
    hm::BodyDesc bd;
    bd.rigid_kinematics = kin;
    bd.alpha = alpha;
    bd.nonlinear = nonlinear;  // with warping on: the rotation-aware nonlinear tier
    auto body = world.create_body(model, bd);
    REQUIRE_MESSAGE(body.is_ok(), body.message());
    const int tip = region_index(*model, "tip");
    auto c = world.add_region_orientation_constraint(*body, tip, Eigen::Vector3d::Zero());
    REQUIRE(c.is_ok());
    TipRun out;
    std::vector<Eigen::Vector3d> x;
    const auto& nodes = model->regions[tip].nodes;
    const auto t0 = std::chrono::steady_clock::now();
    for (int s = 1; s <= kSteps; ++s) {
        const double t1 = s * kDt;
        REQUIRE(world.set_constraint_target(*c, Eigen::Vector3d(kTurn * smoothstep(t1 / kTurnTime), 0, 0)).is_ok());
        REQUIRE(world.step(kDt).is_ok());
        auto st = world.stats(*body);
        REQUIRE(st.is_ok());
        out.max_boundary_residual = std::max(out.max_boundary_residual, st->boundary_residual);
        out.max_boundary_deviation = std::max(out.max_boundary_deviation, st->boundary_deviation);
        if (s % kEvery == 0) {
            REQUIRE(world.node_positions(*body, x).is_ok());
            out.tip.push_back(mean_of(x, nodes));
            out.nodes.push_back(x);
            out.max_distortion = std::max(out.max_distortion, rigid_distortion(x, model->rest_positions, own_nodes(*model, tip)));
        }
    }
    out.step_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / kSteps;
    return out;
}



struct TipCase {
    std::vector<Eigen::Vector3d> ref, exact, warped;
    std::vector<std::vector<Eigen::Vector3d>> ref_nodes;
    TipRun ex, wa, nl;  // nl: the nonlinear tier (rotation-aware kinematics), when asked
    Eigen::Vector3d rest;
    double diag = 0;
};

// The case run three ways with the tip turned by `kTurn` [rad] over the first second.
// nonlinear: also the nonlinear tier on the same case, the flesh baked with the derivatives of
// its first `derivatives` modes.
TipCase run_tip_case(double kTurn, bool nonlinear = false, int derivatives = 9) {
    // The case of the issue: soft clamped bar, heavy rigid tip, gravity, the tip turned by pi
    // about the bar's axis (x) over 1 s by an orientation-only constraint (free to translate).
    const double E = std::getenv("HM_RK_E") ? std::atof(std::getenv("HM_RK_E")) : 1e6, alpha = 2.0;
    const auto mesh = hmtest::box_mesh(20, 2, 2, 1.0, 0.1, 0.1);
    auto scene = tip_bar_scene(30, E);
    scene.simulation.alpha = alpha;
    const auto model = hmtest::share(hm::bake(mesh, nullptr, scene));
    const int tip = region_index(*model, "tip");
    const auto& tip_nodes = model->regions[tip].nodes;

    // Reference: co-rotational full space; after every step the tip's nodes are put on the
    // rigid motion with the prescribed rotation and their own mean translation and velocity.
    auto desc = hm::reference::CorotationalFem::from_scene(mesh, scene, model->tet_region);
    REQUIRE_MESSAGE(desc.is_ok(), desc.message());
    auto ref = hm::reference::CorotationalFem::create(mesh, *desc);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    const int n = static_cast<int>(mesh.nodes.size());
    const Eigen::VectorXd& mass = ref->lumped_mass();
    double mt = 0;
    Eigen::Vector3d c0 = Eigen::Vector3d::Zero();
    for (int i : tip_nodes) mt += mass[i], c0 += mass[i] * mesh.nodes[i];
    c0 /= mt;
    std::vector<Eigen::Vector3d> ref_tip;
    std::vector<std::vector<Eigen::Vector3d>> ref_nodes;
    const Eigen::Vector3d g(0, -9.81, 0);
    for (int s = 1; s <= kSteps; ++s) {
        Eigen::VectorXd f(3 * n);
        for (int i = 0; i < n; ++i) f.segment<3>(3 * i) = mass[i] * g;
        REQUIRE(ref->step(kDt, f).is_ok());
        const double t1 = s * kDt;
        Eigen::VectorXd x = ref->positions(), v = ref->velocity();
        Eigen::Vector3d c = Eigen::Vector3d::Zero(), V = Eigen::Vector3d::Zero();
        for (int i : tip_nodes) c += mass[i] * x.segment<3>(3 * i), V += mass[i] * v.segment<3>(3 * i);
        c /= mt, V /= mt;
        const Eigen::Matrix3d Rt = Eigen::AngleAxisd(kTurn * smoothstep(t1 / kTurnTime), Eigen::Vector3d::UnitX()).toRotationMatrix();
        const Eigen::Vector3d w = Eigen::Vector3d(kTurn * smoothstep_rate(t1 / kTurnTime) / kTurnTime, 0, 0);
        for (int i : tip_nodes) {
            x.segment<3>(3 * i) = c + Rt * (mesh.nodes[i] - c0);
            v.segment<3>(3 * i) = V + w.cross(x.segment<3>(3 * i) - c);
        }
        ref->set_state(x, v);
        if (s % kEvery == 0) ref_tip.push_back(mean_of(ref->node_positions(), tip_nodes)), ref_nodes.push_back(ref->node_positions());
    }
    TipCase out;
    out.ex = run_reduced(model, RigidKinematics::Exact, alpha, kTurn);
    out.wa = run_reduced(model, RigidKinematics::Warped, alpha, kTurn);
    if (nonlinear) {
        auto sn = scene;
        sn.regions[0].modal_derivatives = derivatives;
        sn.simulation.nonlinear = true;
        const auto model_nl = hmtest::share(hm::bake(mesh, nullptr, sn));
        out.nl = run_reduced(model_nl, RigidKinematics::Exact, alpha, kTurn, true);
    }
    out.ref = ref_tip, out.exact = out.ex.tip, out.warped = out.wa.tip;
    out.ref_nodes = ref_nodes;
    out.rest = mean_of(model->rest_positions, tip_nodes);
    out.diag = model->bbox_diagonal;
    return out;
}

// Whole-body error: rms over every node and every sample, / diag.
double body_rms(const std::vector<std::vector<Eigen::Vector3d>>& a, const std::vector<std::vector<Eigen::Vector3d>>& r, double diag) {
    double s = 0;
    size_t n = 0;
    for (size_t f = 0; f < a.size(); ++f)
        for (size_t i = 0; i < a[f].size(); ++i) s += (a[f][i] - r[f][i]).squaredNorm(), ++n;
    return std::sqrt(s / static_cast<double>(n)) / diag;
}

double rms_error(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& r, double diag) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += (a[i] - r[i]).squaredNorm();
    return std::sqrt(s / static_cast<double>(a.size())) / diag;
}

}  // namespace

TEST_CASE("rigid kinematics: a sagging bar's rigid tip turned by pi hangs where the full-space reference puts it") {
    const TipCase tc = run_tip_case(M_PI);
    const TipRun& exact = tc.ex;
    const TipRun& warped = tc.wa;
    const std::vector<Eigen::Vector3d>& ref_tip = tc.ref;
    const Eigen::Vector3d rest = tc.rest;
    const double diag = tc.diag;
    double ref_max_sag = 0, ref_max_side = 0, side_exact = 0, side_warped = 0, rms_exact = 0, rms_warped = 0;
    double exact_rise = -1e9, warped_rise = -1e9;
    bool sagged = false;
    for (size_t i = 0; i < ref_tip.size(); ++i) {
        ref_max_sag = std::max(ref_max_sag, rest.y() - ref_tip[i].y());
        ref_max_side = std::max(ref_max_side, std::abs(ref_tip[i].z() - rest.z()));
        side_exact = std::max(side_exact, std::abs(exact.tip[i].z() - ref_tip[i].z()));
        side_warped = std::max(side_warped, std::abs(warped.tip[i].z() - ref_tip[i].z()));
        rms_exact = std::max(rms_exact, (exact.tip[i] - ref_tip[i]).norm());
        rms_warped = std::max(rms_warped, (warped.tip[i] - ref_tip[i]).norm());
        sagged = sagged || rest.y() - exact.tip[i].y() > 0.05;
        if (sagged) exact_rise = std::max(exact_rise, exact.tip[i].y() - rest.y());
        if (i > 0) warped_rise = std::max(warped_rise, warped.tip[i].y() - rest.y());
        std::printf("t %.1f  ref (%.3f %.3f %.3f)  exact (%.3f %.3f %.3f)  warped (%.3f %.3f %.3f)\n", (i + 1) * kEvery * kDt,
                    ref_tip[i].x(), ref_tip[i].y(), ref_tip[i].z(), exact.tip[i].x(), exact.tip[i].y(), exact.tip[i].z(),
                    warped.tip[i].x(), warped.tip[i].y(), warped.tip[i].z());
    }
    MESSAGE("tip turned by pi while sagging (diag " << diag << " m): reference sag " << ref_max_sag << " m, sideways "
            << ref_max_side << " m; worst sideways offset from the reference: exact " << side_exact << " m ("
            << 100 * side_exact / diag << "% of diag), warped " << side_warped << " m (" << 100 * side_warped / diag
            << "%); worst tip error exact " << 100 * rms_exact / diag << "%, warped " << 100 * rms_warped / diag
            << "%; boundary residual exact " << exact.max_boundary_residual << " m, deviation exact "
            << 100 * exact.max_boundary_deviation / diag << "%, warped " << 100 * warped.max_boundary_deviation / diag << "%");
    // The reference hangs below the bar and stays in its plane.
    CHECK(ref_max_sag > 0.25);
    CHECK(ref_max_side < 0.1 * ref_max_sag);
    // Exact: once sagged, never above its rest height; at most half the warped form's offset.
    CHECK(sagged);
    CHECK(exact_rise < 0);
    CHECK(side_exact <= 0.5 * side_warped);
    // The paper's form still shows the orbit: a large sideways swing.
    CHECK(side_warped > 0.25 * ref_max_sag);
    // Both stay rigid; the exact form's interface rows hold to the solver's tolerance.
    CHECK(exact.max_distortion < 1e-12);
    CHECK(warped.max_distortion < 1e-12);
    CHECK(exact.max_boundary_residual < 1e-8 * diag);  // the solver meets the rows to 1e-3 of its tolerance (1e-6)

    // The split: the same case without the turn is what the warped flesh alone gets wrong under
    // this sag; there both forms coincide (the part does not turn: W(0) = I).
    const TipCase still = run_tip_case(0.0);
    double same = 0;
    for (size_t i = 0; i < still.exact.size(); ++i) same = std::max(same, (still.exact[i] - still.warped[i]).norm());
    MESSAGE("tip rms error vs reference (% of diag): turned by pi: exact " << 100 * rms_error(tc.exact, tc.ref, diag)
            << ", warped " << 100 * rms_error(tc.warped, tc.ref, diag) << "; not turned (flesh alone): exact "
            << 100 * rms_error(still.exact, still.ref, diag) << ", warped " << 100 * rms_error(still.warped, still.ref, diag));
    CHECK(same < 1e-9 * diag);
    const double body_exact = body_rms(tc.ex.nodes, tc.ref_nodes, diag), body_warped = body_rms(tc.wa.nodes, tc.ref_nodes, diag);
    const double body_still = body_rms(still.ex.nodes, still.ref_nodes, diag);
    MESSAGE("whole-body rms error vs reference (% of diag): turned by pi: exact " << 100 * body_exact << ", warped "
            << 100 * body_warped << "; not turned (flesh alone) " << 100 * body_still);
    CHECK(body_exact < body_warped);
}

// Per sample (every 0.1 s): rms over every node / diag; the worst sample.
double worst_sample_rms(const std::vector<std::vector<Eigen::Vector3d>>& a, const std::vector<std::vector<Eigen::Vector3d>>& r,
                        double diag, std::vector<double>* each = nullptr) {
    double worst = 0;
    for (size_t f = 0; f < a.size(); ++f) {
        double s = 0;
        for (size_t i = 0; i < a[f].size(); ++i) s += (a[f][i] - r[f][i]).squaredNorm();
        const double e = std::sqrt(s / static_cast<double>(a[f].size())) / diag;
        if (each) each->push_back(e);
        worst = std::max(worst, e);
    }
    return worst;
}

TEST_CASE("nonlinear tier, rotation-aware kinematics: the heavy rigid tip turned by pi stays rigid, tied, and hangs") {
    // The nonlinear tier with warped kinematics (its exact co-rotational forces through dx/dq of
    // X + W(Psi q) Phi q; the flesh baked with the derivatives of 9 modes) on the case above. The
    // rigid tip must stay exactly rigid with the interface rows held, and hang like the
    // reference's: below its rest height once sagged, without the paper's orbit. Its error against
    // the reference at every 0.1 s is reported (docs/ACCURACY.md): the exact energy of the warped
    // positions locks, so this tier does not beat the warped tier's flesh here.
    const TipCase tc = run_tip_case(M_PI, true);
    const double diag = tc.diag;
    std::vector<double> e_nl, e_ex;
    const double worst_nl = worst_sample_rms(tc.nl.nodes, tc.ref_nodes, diag, &e_nl);
    const double worst_ex = worst_sample_rms(tc.ex.nodes, tc.ref_nodes, diag, &e_ex);
    for (size_t i = 0; i < e_nl.size(); ++i)
        std::printf("t %.1f  whole-body rms vs reference: nonlinear %.2f %%, warped (exact rigid) %.2f %%\n", (i + 1) * kEvery * kDt,
                    100 * e_nl[i], 100 * e_ex[i]);
    double rise = -1e9, side_nl = 0, side_paper = 0;
    bool sagged = false;
    for (size_t i = 0; i < tc.ref.size(); ++i) {
        sagged = sagged || tc.rest.y() - tc.nl.tip[i].y() > 0.05;
        if (sagged) rise = std::max(rise, tc.nl.tip[i].y() - tc.rest.y());
        side_nl = std::max(side_nl, std::abs(tc.nl.tip[i].z() - tc.ref[i].z()));
        side_paper = std::max(side_paper, std::abs(tc.wa.tip[i].z() - tc.ref[i].z()));
    }
    MESSAGE("heavy tip turned by pi: worst whole-body rms over the 0.1 s samples: nonlinear " << 100 * worst_nl << " %, warped "
            << 100 * worst_ex << " %; run rms nonlinear " << 100 * body_rms(tc.nl.nodes, tc.ref_nodes, diag) << " %, warped "
            << 100 * body_rms(tc.ex.nodes, tc.ref_nodes, diag) << " %; sideways tip offset " << side_nl << " m (paper's rigid "
            << side_paper << " m); step " << tc.nl.step_ms << " ms vs " << tc.ex.step_ms << " ms; rigid distortion "
            << tc.nl.max_distortion << ", boundary residual " << tc.nl.max_boundary_residual << " m");
    CHECK(tc.nl.max_distortion < 1e-12);
    CHECK(tc.nl.max_boundary_residual < 1e-8 * diag);
    CHECK(sagged);
    CHECK(rise < 0);
    CHECK(side_nl <= 0.5 * side_paper);
    CHECK(std::isfinite(worst_nl));
}

TEST_CASE("rigid kinematics: a rigid part turned past 2 pi stays rigid, and turned back returns the body to rest") {
    // No gravity: the tip of the bar is twisted about the bar axis to 2.5 pi and back to 0.
    const auto mesh = hmtest::box_mesh(10, 2, 2, 1.0, 0.1, 0.1);
    auto scene = tip_bar_scene(20, 1e6);
    const auto model = hmtest::share(hm::bake(mesh, nullptr, scene));
    const int tip = region_index(*model, "tip");
    hm::World world(hm::WorldDesc{Eigen::Vector3d::Zero(), nullptr, 1, {}});
    hm::BodyDesc bd;
    bd.alpha = 5;
    auto body = world.create_body(model, bd);
    REQUIRE(body.is_ok());
    auto c = world.add_region_orientation_constraint(*body, tip, Eigen::Vector3d::Zero());
    REQUIRE(c.is_ok());
    std::vector<Eigen::Vector3d> x;
    double worst = 0;
    const double h = 0.01;
    for (int s = 1; s <= 600; ++s) {
        const double t = s * h;  // 0..2 s up to 2.5 pi, 2..4 s back, 4..6 s rest
        const double a = t < 2 ? smoothstep(t / 2) : t < 4 ? 1 - smoothstep((t - 2) / 2) : 0.0;
        REQUIRE(world.set_constraint_target(*c, Eigen::Vector3d(2.5 * M_PI * a, 0, 0)).is_ok());
        REQUIRE(world.step(h).is_ok());
        REQUIRE(world.node_positions(*body, x).is_ok());
        worst = std::max(worst, rigid_distortion(x, model->rest_positions, own_nodes(*model, tip)));
    }
    double back = 0;
    for (size_t i = 0; i < x.size(); ++i) back = std::max(back, (x[i] - model->rest_positions[i]).norm());
    MESSAGE("turned to 2.5 pi and back: rigid distortion " << worst << ", farthest node from rest after " << back << " m");
    CHECK(worst < 1e-12);
    CHECK(back < 1e-4 * model->bbox_diagonal);
}

TEST_CASE("rigid kinematics: a rigid end driven to exactly 2 pi and held under gravity stays on target, energy bounded") {
    // Rotation vectors are singular at |theta| = 2 pi: a small turn across the axis there makes
    // the principal vector jump by 2 pi. Before the singular band (RigidMap::linear_now) this case
    // jumped at the end of the ramp (residual 2 pi) and its energy grew 10^4-fold in 0.8 s.
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    auto s = hmtest::one_region_scene(1e6, 0.45, 1000, 20);
    s.materials["hard"] = hm::Material{1e6, 0.3, 1000};
    const hm::Box end{{0.875 - 1e-9, -1, -1}, {9, 1, 1}};
    s.regions.push_back(hmtest::rigid_region("tip", "hard", &end));
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    const auto model = hmtest::share(hm::bake(mesh, nullptr, s));
    const int tip = region_index(*model, "tip");
    for (double twist : {2 * M_PI, 4 * M_PI}) {
        hm::World w;
        auto b = w.create_body(model);
        REQUIRE(b.is_ok());
        auto c = w.add_region_orientation_constraint(*b, tip, Eigen::Vector3d::Zero());
        REQUIRE(c.is_ok());
        int node = 0;
        for (size_t i = 0; i < model->rest_positions.size(); ++i)
            if ((model->rest_positions[i] - Eigen::Vector3d(1, 0.1, 0.1)).norm() < (model->rest_positions[node] - Eigen::Vector3d(1, 0.1, 0.1)).norm())
                node = static_cast<int>(i);
        auto pc = w.add_position_constraint(*b, node, model->rest_positions[node]);
        REQUIRE(pc.is_ok());
        const Eigen::Vector3d centroid(0.9375, 0.1, 0.1);
        double e_at_end = 0, e_max = 0, worst_res = 0;
        for (int st = 1; st <= 200; ++st) {
            const double th = twist * std::min(1.0, st * 0.01 / 1.2);
            REQUIRE(w.set_constraint_target(*c, Eigen::Vector3d(th, 0, 0)).is_ok());
            const Eigen::Matrix3d R = Eigen::AngleAxisd(th, Eigen::Vector3d::UnitX()).toRotationMatrix();
            REQUIRE(w.set_constraint_target(*pc, centroid + R * (model->rest_positions[node] - centroid)).is_ok());
            REQUIRE(w.step(0.01).is_ok());
            auto S = w.stats(*b);
            const double e = S->kinetic_energy + S->elastic_energy;
            if (st == 120) e_at_end = e;
            if (st >= 120) e_max = std::max(e_max, e), worst_res = std::max(worst_res, S->constraint_residual);
        }
        MESSAGE("held at " << twist / M_PI << " pi: worst residual " << worst_res << ", energy at the end of the ramp " << e_at_end
                           << " J, largest after " << e_max << " J");
        CHECK(worst_res < 1e-5);
        CHECK(e_max <= 1.01 * e_at_end);
    }
}

TEST_CASE("rigid kinematics: the scene key simulation.rigid_kinematics") {
    const std::string base = R"({"mesh": "m.node", "materials": {"m": {"E": 1e5, "nu": 0.3, "rho": 1000}},
        "regions": [{"name": "b", "kind": "deformable", "material": "m", "modes": 5, "select": "rest"}], "simulation": {)";
    auto exact = hm::parse_scene(base + "}}", ".", "scene.json");
    REQUIRE_MESSAGE(exact.is_ok(), exact.message());
    CHECK(exact->simulation.rigid_kinematics == RigidKinematics::Exact);  // the default
    auto warped = hm::parse_scene(base + R"("rigid_kinematics": "warped"}})", ".", "scene.json");
    REQUIRE_MESSAGE(warped.is_ok(), warped.message());
    CHECK(warped->simulation.rigid_kinematics == RigidKinematics::Warped);
    auto bad = hm::parse_scene(base + R"("rigid_kinematics": "bent"}})", ".", "scene.json");
    REQUIRE(!bad.is_ok());
    CHECK_MESSAGE(bad.message().find("rigid_kinematics") != std::string::npos, bad.message());
    auto typo = hm::parse_scene(base + R"("rigid_kinematic": "exact"}})", ".", "scene.json");
    REQUIRE(!typo.is_ok());
    CHECK_MESSAGE(typo.message().find("rigid_kinematics") != std::string::npos, typo.message());  // did you mean
}
