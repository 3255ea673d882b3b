// The nonlinear tier (BodyDesc::nonlinear, docs/ACCURACY.md "Nonlinear tier"): exact
// co-rotational elastic forces of the tets at x = X + Phi q, one linearly implicit step with
// the tangent. Checked against the full-space co-rotational reference (CorotationalFem): with
// every mode the two are the same dynamics in two bases and must agree to rounding; the
// reduced force and tangent against the reference's force and finite differences.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>

#include "hybridmodal/reference.hpp"
#include "hybridmodal/warping.hpp"
#include "runtime/cubature.hpp"
#include "runtime/nonlinear_force.hpp"
#include "test_util.hpp"

namespace {

constexpr double kE = 2e4, kNu = 0.3, kRho = 1000;

// A soft bar [0, L] x [0, W] x [0, W], clamped at x = 0, lumped mass; every mode when all.
hm::ModelPtr soft_bar(int modes, bool all, const hm::TetMesh& mesh) {
    auto s = hmtest::one_region_scene(kE, kNu, kRho, modes, all);
    s.lumped_mass = true;
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    return hmtest::share(hm::bake(mesh, nullptr, s));
}

hm::reference::CorotationalFem reference_of(const hm::TetMesh& mesh, double alpha) {
    hm::reference::CorotationalFem::Desc d;
    d.E.assign(mesh.tets.size(), kE);
    d.nu.assign(mesh.tets.size(), kNu);
    d.rho.assign(mesh.tets.size(), kRho);
    d.anchored.assign(mesh.nodes.size(), 0);
    for (size_t i = 0; i < mesh.nodes.size(); ++i) d.anchored[i] = mesh.nodes[i].x() < 1e-9 ? 1 : 0;
    d.lumped = true;
    d.alpha = alpha;
    auto r = hm::reference::CorotationalFem::create(mesh, d);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    return std::move(r.value());
}

// The reduced state's node displacements u = Phi q (3n, input node order; one region).
Eigen::VectorXd displacements(const hm::Model& m, const Eigen::VectorXd& q) {
    Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * static_cast<int>(m.rest_positions.size()));
    const auto& R = m.regions[0];
    for (int l = 0; l < R.local_nodes(); ++l) u.segment<3>(3 * R.nodes[l]) = R.phi.middleRows(3 * l, 3) * q;
    return u;
}

}  // namespace

TEST_CASE("nonlinear tier: the reduced force is the projected reference force; the tangent its derivative") {
    const auto mesh = hmtest::box_mesh(4, 1, 1, 0.8, 0.2, 0.2);
    const auto model = soft_bar(12, false, mesh);
    const auto& R = model->regions[0];
    const int k = R.modes();
    auto ref = reference_of(mesh, 0);
    auto rng = hmtest::rng("nonlinear force");
    std::normal_distribution<double> nd(0, 1);
    Eigen::VectorXd X(3 * mesh.nodes.size());
    for (size_t i = 0; i < mesh.nodes.size(); ++i) X.segment<3>(3 * i) = mesh.nodes[i];
    for (int trial = 0; trial < 4; ++trial) {
        // Large states: node displacements of up to ~a third of the bar.
        Eigen::VectorXd q(k);
        for (int j = 0; j < k; ++j) q[j] = nd(rng);
        q *= 0.25 * model->bbox_diagonal / displacements(*model, q).cwiseAbs().maxCoeff();
        Eigen::VectorXd f(k);
        Eigen::MatrixXd K;
        hm::rt::corotational_region(*model, R, q, f, &K);
        // The reference's full-space force at x = X + Phi q, projected: Phi^T f_el.
        const Eigen::VectorXd fe = ref.elastic_force(X + displacements(*model, q));
        Eigen::VectorXd fp = Eigen::VectorXd::Zero(k);
        for (int l = 0; l < R.local_nodes(); ++l) fp += R.phi.middleRows(3 * l, 3).transpose() * fe.segment<3>(3 * R.nodes[l]);
        CAPTURE(trial);
        CHECK((f - fp).norm() <= 1e-10 * fp.norm());
        // The tangent: symmetric, and the force's derivative up to the terms of dR/dx the
        // reference leaves out too (so only checked at rest, where they vanish, below).
        CHECK((K - K.transpose()).norm() <= 1e-12 * K.norm());
    }
    // At rest the tangent is the modal stiffness: diag(eigenvalues).
    Eigen::VectorXd f(k);
    Eigen::MatrixXd K;
    hm::rt::corotational_region(*model, R, Eigen::VectorXd::Zero(k), f, &K);
    CHECK(f.norm() <= 1e-12);
    Eigen::MatrixXd lam = R.eigenvalues.asDiagonal();
    MESSAGE("rest tangent vs diag(eigenvalues): " << (K - lam).norm() / lam.norm());
    CHECK((K - lam).norm() <= 1e-8 * lam.norm());
    // Small q: the force is -K q to first order.
    Eigen::VectorXd dq(k);
    for (int j = 0; j < k; ++j) dq[j] = nd(rng);
    dq *= 1e-6 * model->bbox_diagonal / displacements(*model, dq).cwiseAbs().maxCoeff();
    hm::rt::corotational_region(*model, R, dq, f, nullptr);
    CHECK((f + lam * dq).norm() <= 1e-4 * (lam * dq).norm());
}

TEST_CASE("nonlinear tier, rotation-aware kinematics: the force is the reference force through dx/dq of the warped positions") {
    // x(q) = X + W(Psi q) Phi q (the warped tier's kinematics). The reduced force must be
    // sum_i (dx_i/dq)^T f_ref,i with f_ref the full-space reference's force at x(q) and dx/dq
    // by central differences of the kinematics: the force is then -dE/dq, conservative.
    const auto mesh = hmtest::box_mesh(4, 1, 1, 0.8, 0.2, 0.2);
    const auto model = soft_bar(12, false, mesh);
    const auto& R = model->regions[0];
    const int k = R.modes();
    auto ref = reference_of(mesh, 0);
    auto rng = hmtest::rng("nonlinear warped force");
    std::normal_distribution<double> nd(0, 1);
    const int n = static_cast<int>(mesh.nodes.size());
    auto positions = [&](const Eigen::VectorXd& q) {
        Eigen::VectorXd x(3 * n);
        for (int i = 0; i < n; ++i) x.segment<3>(3 * i) = mesh.nodes[i];
        for (int l = 0; l < R.local_nodes(); ++l) {
            const Eigen::Vector3d uL = R.phi.middleRows(3 * l, 3) * q, w = R.psi.middleRows(3 * l, 3) * q;
            x.segment<3>(3 * R.nodes[l]) += hm::warp::apply_W<double>(w, uL);
        }
        return x;
    };
    double worst_rot = 0;
    for (int trial = 0; trial < 4; ++trial) {
        Eigen::VectorXd q(k);
        for (int j = 0; j < k; ++j) q[j] = nd(rng);
        q *= 0.25 * model->bbox_diagonal / displacements(*model, q).cwiseAbs().maxCoeff();
        for (int l = 0; l < R.local_nodes(); ++l) worst_rot = std::max(worst_rot, (R.psi.middleRows(3 * l, 3) * q).norm());
        Eigen::VectorXd f(k), f_lin(k);
        Eigen::MatrixXd K;
        const double E = hm::rt::corotational_region(*model, R, q, f, &K, nullptr, true);
        hm::rt::corotational_region(*model, R, q, f_lin, nullptr, nullptr, false);
        const Eigen::VectorXd fe = ref.elastic_force(positions(q));
        Eigen::VectorXd fp(k);
        const double eps = 1e-6;
        for (int j = 0; j < k; ++j) {
            Eigen::VectorXd qp = q, qm = q;
            qp[j] += eps, qm[j] -= eps;
            fp[j] = ((positions(qp) - positions(qm)) / (2 * eps)).dot(fe);
        }
        CAPTURE(trial);
        CHECK((f - fp).norm() <= 1e-6 * fp.norm());
        CHECK((f - f_lin).norm() > 1e-3 * f.norm());  // the kinematics matter at these rotations
        CHECK(E > 0);
        CHECK((K - K.transpose()).norm() <= 1e-12 * K.norm());
    }
    MESSAGE("rotation-aware force vs the reference through finite-difference dx/dq; largest node rotation " << worst_rot << " rad");
    CHECK(worst_rot > 0.3);
}

TEST_CASE("nonlinear tier: with every mode it is the full-space co-rotational reference, step for step") {
    // A soft clamped bar flopping down under gravity (its tip swings 0.91 m down from a 0.8 m
    // bar, far beyond small deflection): with the whole basis, the reduced linearly implicit step is
    // the reference's in other coordinates, so the node paths agree to rounding. The linear tier
    // on the same basis does not. Positions from the reduced state in double (X + Phi q): the
    // runtime's own reconstruction is in float.
    const auto mesh = hmtest::box_mesh(4, 1, 1, 0.8, 0.2, 0.2);
    const auto model = soft_bar(0, true, mesh);
    const double alpha = 2.0, h = 0.01, diag = model->bbox_diagonal;
    const Eigen::Vector3d g(0, -9.81, 0);
    int free_dofs = 0;
    for (size_t i = 0; i < mesh.nodes.size(); ++i) free_dofs += mesh.nodes[i].x() < 1e-9 ? 0 : 3;
    REQUIRE(model->total_modes == free_dofs);
    // Two worlds: in one, the two bodies would touch (body-body contact) once they part.
    hm::World world(hm::WorldDesc{g, nullptr, 1, {}}), world_lin(hm::WorldDesc{g, nullptr, 1, {}});
    hm::BodyDesc nl, lin;
    nl.warping = false, nl.nonlinear = true, nl.alpha = alpha;
    nl.cubature_tolerance = 0;  // every tet
    lin.warping = false, lin.alpha = alpha;
    auto bn = world.create_body(model, nl);
    auto bl = world_lin.create_body(model, lin);
    REQUIRE_MESSAGE(bn.is_ok(), bn.message());
    REQUIRE(bl.is_ok());
    auto ref = reference_of(mesh, alpha);
    const int n = static_cast<int>(mesh.nodes.size());
    Eigen::VectorXd fg(3 * n), X(3 * n);
    for (int i = 0; i < n; ++i) fg.segment<3>(3 * i) = ref.lumped_mass()[i] * g, X.segment<3>(3 * i) = mesh.nodes[i];
    int tip = 0;
    for (int i = 0; i < n; ++i)
        if (mesh.nodes[i].x() > mesh.nodes[tip].x() - 1e-12 && mesh.nodes[i].y() < mesh.nodes[tip].y() + 1e-12) tip = i;
    double worst_nl = 0, worst_lin = 0, drop = 0;
    Eigen::VectorXd q, v;
    for (int s = 0; s < 200; ++s) {
        REQUIRE(world.step(h).is_ok());
        REQUIRE(world_lin.step(h).is_ok());
        REQUIRE(ref.step(h, fg).is_ok());
        REQUIRE(world.get_state(*bn, q, v).is_ok());
        const Eigen::VectorXd xn = X + displacements(*model, q);
        REQUIRE(world_lin.get_state(*bl, q, v).is_ok());
        const Eigen::VectorXd xl = X + displacements(*model, q);
        const Eigen::VectorXd& xr = ref.positions();
        for (int i = 0; i < n; ++i) {
            worst_nl = std::max(worst_nl, (xn.segment<3>(3 * i) - xr.segment<3>(3 * i)).norm() / diag);
            worst_lin = std::max(worst_lin, (xl.segment<3>(3 * i) - xr.segment<3>(3 * i)).norm() / diag);
        }
        drop = std::max(drop, mesh.nodes[tip].y() - xr[3 * tip + 1]);
    }
    MESSAGE("every mode (" << model->total_modes << "): worst node off the reference over 2 s, nonlinear " << worst_nl
            << ", linear " << worst_lin << " of the diagonal; the reference tip dropped " << drop << " m of 0.8");
    CHECK(drop > 0.2);            // far from small deflection
    CHECK(worst_lin > 0.02);      // where linear dynamics are wrong
    CHECK(worst_nl < 1e-9);       // the same dynamics
    auto st = world.stats(*bn);
    REQUIRE(st.is_ok());
    CHECK(std::isfinite(st->elastic_energy));
    CHECK(st->elastic_energy > 0);
}

TEST_CASE("nonlinear tier: rigid regions need the rotation-aware kinematics, and set_warping cannot change them") {
    const auto mesh = hmtest::box_mesh(4, 1, 1, 0.8, 0.2, 0.2);
    const auto model = soft_bar(8, false, mesh);
    hm::World world(hm::WorldDesc{Eigen::Vector3d(0, -9.81, 0), nullptr, 1, {}});
    hm::BodyDesc d;
    d.nonlinear = true;
    const auto hybrid = hmtest::share(hm::bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2), nullptr, hmtest::hybrid_bar_scene(8, -1)));
    d.warping = false;
    auto bh = world.create_body(hybrid, d);
    REQUIRE_FALSE(bh.is_ok());
    CHECK(bh.message().find("rigid") != std::string::npos);
    auto ok = world.create_body(model, d);
    REQUIRE(ok.is_ok());
    auto st = world.set_warping(*ok, true);
    CHECK_FALSE(st.is_ok());
    d.warping = true;
    auto bw = world.create_body(hybrid, d);
    REQUIRE(bw.is_ok());
    CHECK_FALSE(world.set_warping(*bw, false).is_ok());
    CHECK(world.set_warping(*bw, true).is_ok());
    REQUIRE(world.step(0.01).is_ok());
}

TEST_CASE("nonlinear tier: a cubature of a few tets reproduces the region's forces on fresh poses and its motion") {
    const auto mesh = hmtest::box_mesh(10, 2, 2, 1.0, 0.2, 0.2);
    const auto model = soft_bar(12, false, mesh);
    const auto& R = model->regions[0];
    const int k = R.modes();
    const auto cub = hm::rt::build_cubature(*model, 1e-2);
    REQUIRE(cub.size() == 1);
    const auto& S = cub[0].samples;
    MESSAGE("cubature: " << S.size() << " of " << R.elements.size() << " tets, training error " << cub[0].training_error
            << " over " << cub[0].poses << " poses");
    CHECK(cub[0].training_error <= 1e-2);
    CHECK(!S.empty());
    CHECK(S.size() * 4 < R.elements.size());  // far fewer tets
    for (const auto& [e, w] : S) CHECK(w > 0);
    // Fresh poses (not the training ones): the sampled force against the whole region's.
    auto rng = hmtest::rng("cubature poses");
    std::normal_distribution<double> nd(0, 1);
    double worst = 0;
    for (int trial = 0; trial < 20; ++trial) {
        Eigen::VectorXd q(k);
        for (int j = 0; j < k; ++j) q[j] = nd(rng) / std::sqrt(R.eigenvalues[j]);
        q *= (0.05 + 0.25 * (trial % 5) / 4.0) * model->bbox_diagonal / displacements(*model, q).cwiseAbs().maxCoeff();
        Eigen::VectorXd f_all(k), f_cub(k);
        hm::rt::corotational_region(*model, R, q, f_all, nullptr);
        hm::rt::corotational_region(*model, R, q, f_cub, nullptr, &S);
        worst = std::max(worst, (f_cub - f_all).norm() / f_all.norm());
    }
    MESSAGE("worst relative force error on 20 fresh poses: " << worst);
    CHECK(worst < 0.05);
    // The motion: the bar sagging under gravity, with the cubature and with every tet.
    const Eigen::Vector3d g(0, -9.81, 0);
    hm::World wa(hm::WorldDesc{g, nullptr, 1, {}}), wc(hm::WorldDesc{g, nullptr, 1, {}});
    hm::BodyDesc all, sampled;
    all.warping = sampled.warping = false;
    all.nonlinear = sampled.nonlinear = true;
    all.alpha = sampled.alpha = 2.0;
    all.cubature_tolerance = 0;
    auto ba = wa.create_body(model, all);
    auto bc = wc.create_body(model, sampled);
    REQUIRE(ba.is_ok());
    REQUIRE(bc.is_ok());
    double rms = 0, scale = 0;
    Eigen::VectorXd qa, qc, v;
    for (int s = 0; s < 100; ++s) {
        REQUIRE(wa.step(0.01).is_ok());
        REQUIRE(wc.step(0.01).is_ok());
        REQUIRE(wa.get_state(*ba, qa, v).is_ok());
        REQUIRE(wc.get_state(*bc, qc, v).is_ok());
        const Eigen::VectorXd ua = displacements(*model, qa), uc = displacements(*model, qc);
        rms = std::max(rms, std::sqrt((ua - uc).squaredNorm() / (ua.size() / 3)) / model->bbox_diagonal);
        scale = std::max(scale, ua.cwiseAbs().maxCoeff() / model->bbox_diagonal);
    }
    MESSAGE("cubature vs every tet over 1 s: worst rms node difference " << rms << " of the diagonal (largest displacement "
            << scale << ")");
    CHECK(scale > 0.1);
    CHECK(rms < 0.01);
}

TEST_CASE("nonlinear tier: the scene's \"cubature\" reaches the body; bad values are refused with the path") {
    auto scene = [](const std::string& cub) {
        return std::string(R"({"mesh": "bar.node", "materials": {"m": {"E": 1e6, "nu": 0.45, "rho": 1100}},
                               "regions": [{"name": "bar", "kind": "deformable", "material": "m"}],
                               "simulation": {"deformation": "nonlinear")") + cub + "}}";
    };
    auto parse = [](const std::string& text) { return hm::parse_scene(text, "/base", "scene.json"); };
    const auto def = parse(scene(""));
    REQUIRE_MESSAGE(def.is_ok(), def.message());
    CHECK(def->simulation.cubature_tolerance == doctest::Approx(1e-2));
    for (double c : {0.0, 1e-3, 0.5}) {
        const auto r = parse(scene(", \"cubature\": " + std::to_string(c)));
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        CHECK(r->simulation.cubature_tolerance == doctest::Approx(c));
        hm::Model m;
        const hm::BodyDesc bd = hm::body_desc(r->simulation, hm::InitialState{}, m);
        CHECK(bd.cubature_tolerance == doctest::Approx(c));
        CHECK(bd.nonlinear);
    }
    for (const char* bad : {", \"cubature\": 1", ", \"cubature\": -0.1", ", \"cubature\": \"all\""}) {
        CAPTURE(bad);
        const auto r = parse(scene(bad));
        REQUIRE_FALSE(r.is_ok());
        CHECK(r.message().find("simulation.cubature") != std::string::npos);
    }
}
