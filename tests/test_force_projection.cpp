// The consistent warped force projection (backend.hpp ForceProjection): it is the gradient of
// the work a constant force field does on the warped positions (checked against central
// differences of the double reconstruction), and with it a soft anchored bar sagging under its
// own weight never holds more energy than gravity put in.
// The paper's rotated projection fails both checks (shown, so that each check can fail).
#include <doctest/doctest.h>

#include <random>

#include "backend/cpu/modal_pass.hpp"
#include "hybridmodal/hybridmodal.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {

// q with node rotations up to `wmax` rad (past the series switch at 0.5 rad).
Eigen::VectorXd random_q(const Model& m, std::mt19937_64& g, double wmax) {
    std::normal_distribution<double> n(0, 1);
    Eigen::VectorXd q(m.total_modes);
    for (int i = 0; i < q.size(); ++i) q[i] = n(g);
    double w = 0;
    for (const auto& R : m.regions)
        if (R.modes()) w = std::max(w, (R.psi * q.segment(R.offset, R.modes())).cwiseAbs().maxCoeff());
    return q * (wmax / std::max(w, 1e-12));
}

// Work of the uniform field on the deformable copies' warped displacements: sum_i f_i . u_i(q).
double field_work(const Model& m, const Eigen::VectorXd& q, const Eigen::Vector3d& accel) {
    std::vector<double> cp;
    reconstruct_copies(m, q.data(), true, cp);
    double W = 0;
    for (int c = 0; c < m.total_copies; ++c) {
        const auto& R = m.regions[m.copy_region[c]];
        if (R.kind != RegionKind::Deformable) continue;
        const int l = m.copy_local[c];
        const Eigen::Vector3d x(cp[3 * c], cp[3 * c + 1], cp[3 * c + 2]);
        W += R.node_mass[l] * accel.dot(x - m.rest_positions[R.nodes[l]]);
    }
    return W;
}

Eigen::VectorXd pass_projection(const Model& m, const Eigen::VectorXd& q, const ForceField& F) {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(m.total_modes);
    cpu::PassBody pb;
    pb.q = q.data();
    pb.field = &F;
    pb.projection = f.data();
    cpu::modal_pass(m, &pb, 1, 1, nullptr);
    return f;
}

// Anchored bar 1 x 0.2 x 0.2 m (the stability atlas's), one soft region of 20 modes.
ModelPtr soft_bar(double E) {
    auto s = hmtest::one_region_scene(E, 0.45, 1000, 20);
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    return hmtest::share(bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2), nullptr, s));
}

struct EnergyRun {
    double worst_excess = 0;  ///< max_t (E(t) - W_in(t)) [J]
    double w_max = 0;         ///< max_t |W_in(t)| [J]
    double e_max = 0;         ///< max_t E(t) [J]
};

// Steps the bar from rest under gravity and compares kinetic + elastic energy with the work
// gravity has done on the nodes (lumped masses, world positions).
EnergyRun run_energy(const ModelPtr& m, ForceProjection fp) {
    WorldDesc wd;
    World w(wd);
    BodyDesc bd;
    bd.force_projection = fp;
    const BodyId b = w.create_body(m, bd).value();
    std::vector<double> mass(m->rest_positions.size(), 0.0);
    for (size_t i = 0; i < mass.size(); ++i)
        for (const auto& [r, l] : m->node_copies[i]) mass[i] += m->regions[r].node_mass[l];
    EnergyRun out;
    std::vector<Eigen::Vector3d> x;
    for (int s = 0; s < 200; ++s) {
        REQUIRE(w.step(0.01).is_ok());
        REQUIRE(w.node_positions(b, x).is_ok());
        double work = 0;
        for (size_t i = 0; i < x.size(); ++i) work += mass[i] * wd.gravity.dot(x[i] - m->rest_positions[i]);
        const auto st = w.stats(b);
        REQUIRE(st.is_ok());
        const double e = st->kinetic_energy + st->elastic_energy;
        REQUIRE(std::isfinite(e));
        out.worst_excess = std::max(out.worst_excess, e - work);
        out.w_max = std::max(out.w_max, std::abs(work));
        out.e_max = std::max(out.e_max, e);
    }
    return out;
}

}  // namespace

TEST_CASE("consistent force projection: the pass equals the gradient of the field's work on the warped shape") {
    auto g = hmtest::rng("force_projection_gradient");
    std::normal_distribution<double> n(0, 1);
    const auto bar = hmtest::share(bake(hmtest::box_mesh(10, 2, 2, 1.0, 0.2, 0.2), nullptr, hmtest::hybrid_bar_scene(30, 3)));
    for (const auto& mp : {hmtest::soft_box_with_core(), bar}) {
        const Model& m = *mp;
        for (double wmax : {0.3, 1.5}) {
            CAPTURE(wmax);
            const Eigen::VectorXd q = random_q(m, g, wmax);
            ForceField F;
            F.accel = Eigen::Vector3d(n(g), n(g), n(g)) * 5;
            const Eigen::VectorXd got = pass_projection(m, q, F);
            ForceField Fr = F;
            Fr.projection = ForceProjection::Rotated;
            const Eigen::VectorXd rotated = pass_projection(m, q, Fr);
            // central differences of the double reconstruction, deformable coordinates only
            Eigen::VectorXd fd = Eigen::VectorXd::Zero(m.total_modes), got_d = fd, rot_d = fd;
            for (const auto& R : m.regions) {
                if (R.kind != RegionKind::Deformable) continue;
                for (int j = R.offset; j < R.offset + R.modes(); ++j) {
                    const double h = 1e-6 * std::max(1.0, std::abs(q[j]));
                    Eigen::VectorXd qp = q, qm = q;
                    qp[j] += h, qm[j] -= h;
                    fd[j] = (field_work(m, qp, F.accel) - field_work(m, qm, F.accel)) / (2 * h);
                    got_d[j] = got[j], rot_d[j] = rotated[j];
                }
            }
            MESSAGE("wmax " << wmax << ": |consistent - gradient| / |gradient| = " << (got_d - fd).norm() / fd.norm()
                            << ", rotated (the paper's) " << (rot_d - fd).norm() / fd.norm());
            REQUIRE(fd.norm() > 0);
            CHECK((got_d - fd).norm() <= 2e-5 * fd.norm());  // float pass, double differences
            CHECK((rot_d - fd).norm() > 1e-2 * fd.norm());   // the rotated projection is not a gradient
        }
    }
}

TEST_CASE("consistent force projection: a soft bar under its own weight gains no energy") {
    // E 1e4 Pa: the bar collapses under its own weight (the stability atlas's 'E 1e4' row, where
    // the rotated projection reaches 2.15x the work of gravity); E 1e2: it folds up.
    for (double E : {1e4, 1e2}) {
        CAPTURE(E);
        const auto m = soft_bar(E);
        const EnergyRun c = run_energy(m, ForceProjection::Consistent);
        const EnergyRun r = run_energy(m, ForceProjection::Rotated);
        MESSAGE("E " << E << ": consistent E_max/W_max " << c.e_max / c.w_max << ", worst E - W_in "
                     << c.worst_excess << " J; rotated E_max/W_max " << r.e_max / r.w_max << ", worst E - W_in "
                     << r.worst_excess << " J");
        REQUIRE(c.w_max > 0);
        // kinetic + elastic never exceeds the work done (rounding and the step's explicit force: 1%)
        CHECK(c.worst_excess <= 0.01 * c.w_max);
        CHECK(r.worst_excess > 0.1 * r.w_max);  // the paper's form gains energy here
    }
}

// Point loads modal warping cannot carry (world.cpp check_point_loads): refused with a reason,
// the state and the step's other forces untouched; the same load with warping off, and a large
// load warping does carry, are accepted.
TEST_CASE("a point force far past what modal warping carries is refused; the step's other forces stay") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.1, 0.1);
    auto scene = hmtest::one_region_scene(1e5, 0.4, 1000, 20);
    scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    const auto model = hmtest::share(hm::bake(mesh, nullptr, scene));
    int tip = 0;
    for (int i = 0; i < static_cast<int>(mesh.nodes.size()); ++i)
        if (mesh.nodes[i].x() > mesh.nodes[tip].x()) tip = i;
    // The linear static rotation per newton at the tip sets the scale of "far past".
    const auto& R = model->regions[0];
    const int l = model->local_index(0, tip);
    REQUIRE(l >= 0);
    const Eigen::VectorXd g = R.phi.middleRows<3>(3 * l).transpose() * Eigen::Vector3d(0, -1, 0);
    const double per_newton = (R.psi.middleRows<3>(3 * l) * g.cwiseQuotient(R.eigenvalues)).norm();
    REQUIRE(per_newton > 0);
    const double carried = 2 * M_PI / per_newton, absurd = 100 * M_PI / per_newton;  // 2 pi and 100 pi of linear rotation
    auto run = [&](bool warping, double extra, bool& refused, bool nonlinear = false) {
        hm::WorldDesc wd;
        wd.gravity.setZero();
        hm::World world(wd);
        hm::BodyDesc bd;
        bd.warping = warping && !nonlinear;
        bd.nonlinear = nonlinear;
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        std::vector<Eigen::Vector3d> x;
        for (int s = 0; s < 20; ++s) {
            REQUIRE(world.add_node_force(*body, tip, Eigen::Vector3d(0, -1, 0)).is_ok());
            const auto st = world.add_node_force(*body, tip, Eigen::Vector3d(0, -extra, 0));
            refused = !st;
            if (refused) {
                CHECK(st.message().find("add_node_force") != std::string::npos);
                CHECK(st.message().find("refused") != std::string::npos);
            }
            REQUIRE(world.step(1e-3).is_ok());
        }
        REQUIRE(world.node_positions(*body, x).is_ok());
        return x;
    };
    bool refused = false, none = false;
    const auto only_small = run(true, 0.0, none);
    CHECK_FALSE(none);
    const auto with_absurd = run(true, absurd, refused);
    CHECK(refused);
    REQUIRE(with_absurd.size() == only_small.size());
    double diff = 0;
    for (size_t i = 0; i < with_absurd.size(); ++i) diff = std::max(diff, (with_absurd[i] - only_small[i]).norm());
    CHECK(diff == 0.0);  // the refused force changed nothing, the 1 N force stayed
    run(true, carried, refused);
    CHECK_FALSE(refused);  // a load of 2 pi linear rotation is carried
    run(false, absurd, refused);
    CHECK_FALSE(refused);  // without warping nothing folds: accepted
    // The nonlinear tier: its linearly implicit co-rotational step gains energy under such a load
    // (the atlas's 1 MN row, 11.7x the work put in): refused the same way; 2 pi is carried.
    const auto nl_small = run(false, 0.0, none, true);
    CHECK_FALSE(none);
    const auto nl_absurd = run(false, absurd, refused, true);
    CHECK(refused);
    diff = 0;
    for (size_t i = 0; i < nl_absurd.size(); ++i) diff = std::max(diff, (nl_absurd[i] - nl_small[i]).norm());
    CHECK(diff == 0.0);
    run(false, carried, refused, true);
    CHECK_FALSE(refused);
}
