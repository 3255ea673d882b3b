// Modal derivatives in the bake (RegionDesc::modal_derivatives, issue 13; src/bake/modal_derivatives.cpp):
// (a) each derivative solves its defining equation K D_ij = d^2 f / dq_i dq_j, the right-hand side
// checked against central second differences of the reference's co-rotational force
// (CorotationalFem::elastic_force); (b) the baked basis is M-orthonormal with a diagonal rest
// stiffness, spans the derivatives, keeps the vibration modes' eigenvalues, the rigid modes and
// the anchors; (c) a model with derivatives runs in the linear and warped tiers; (d) the scene
// keys "simulation.deformation" and "regions[].modal_derivatives".
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "bake/modal_derivatives.hpp"
#include "hybridmodal/fem.hpp"
#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

namespace {

constexpr double kE = 1e5, kNu = 0.35, kRho = 1000;

Eigen::VectorXd flat(const std::vector<Eigen::Vector3d>& p) {
    Eigen::VectorXd x(3 * static_cast<Eigen::Index>(p.size()));
    for (size_t i = 0; i < p.size(); ++i) x.segment<3>(3 * static_cast<Eigen::Index>(i)) = p[i];
    return x;
}

// A bar [0, L] x [0, W] x [0, W] of one deformable region; clamped at x = 0 when `anchored`.
hm::SceneDesc bar_scene(int modes, int md, bool anchored) {
    auto s = hmtest::one_region_scene(kE, kNu, kRho, modes);
    s.regions[0].modal_derivatives = md;
    if (anchored) s.anchors.push_back({{-1e-6, -1, -1}, {1e-6, 1, 1}});
    return s;
}

hm::Model bake_ok(const hm::TetMesh& mesh, const hm::SceneDesc& s) {
    auto m = hm::bake(mesh, nullptr, s);
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    // one region holding every node: local node i is input node i (the checks below rely on it)
    REQUIRE(m->regions[0].local_nodes() == static_cast<int>(mesh.nodes.size()));
    for (int i = 0; i < m->regions[0].local_nodes(); ++i) REQUIRE(m->regions[0].nodes[i] == i);
    return std::move(m.value());
}

hm::fem::Assembly assembly(const hm::TetMesh& mesh) {
    const size_t nt = mesh.tets.size();
    return hm::fem::assemble(mesh.nodes, mesh.tets, std::vector<double>(nt, kE), std::vector<double>(nt, kNu),
                             std::vector<double>(nt, kRho), false);
}

hm::reference::CorotationalFem reference_of(const hm::TetMesh& mesh) {
    hm::reference::CorotationalFem::Desc d;
    d.E.assign(mesh.tets.size(), kE);
    d.nu.assign(mesh.tets.size(), kNu);
    d.rho.assign(mesh.tets.size(), kRho);
    auto r = hm::reference::CorotationalFem::create(mesh, d);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    return std::move(r.value());
}

// Central second difference of the reference's co-rotational force along a and b [N per unit
// coordinate^2]: steps that move the largest node by `step` (default 1e-3) of the bar's length L.
Eigen::VectorXd fd_second_derivative(const hm::reference::CorotationalFem& ref, const Eigen::VectorXd& X,
                                     const Eigen::VectorXd& a, const Eigen::VectorXd& b, double L,
                                     double step = 1e-3) {
    auto node_max = [](const Eigen::VectorXd& v) {
        double m = 0;
        for (Eigen::Index i = 0; i < v.size() / 3; ++i) m = std::max(m, v.segment<3>(3 * i).norm());
        return m;
    };
    const double ea = step * L / node_max(a), eb = step * L / node_max(b);
    const Eigen::VectorXd da = ea * a, db = eb * b;
    return (ref.elastic_force(X + da + db) - ref.elastic_force(X + da - db) - ref.elastic_force(X - da + db) +
            ref.elastic_force(X - da - db)) /
           (4 * ea * eb);
}

double rel(const Eigen::VectorXd& a, const Eigen::VectorXd& b) { return (a - b).norm() / b.norm(); }

// Index of the pair (i, j), i <= j, in the derivative order (0,0), (0,1), ..., (1,1), ...
int pair_index(int i, int j, int m) { return i * m - i * (i - 1) / 2 + (j - i); }

const std::vector<std::pair<int, int>> kPairs{{0, 0}, {0, 1}, {1, 3}, {2, 4}, {3, 3}, {1, 4}};

}  // namespace

TEST_CASE("modal derivatives: the force's second derivative is the co-rotational one; K D_ij equals it (anchored bar)") {
    const double L = 0.6;
    const auto mesh = hmtest::box_mesh(6, 2, 2, L, 0.1, 0.1);
    const int m = 5;
    const auto model = bake_ok(mesh, bar_scene(m, 0, true));
    const auto& R = model.regions[0];
    REQUIRE(R.rigid_modes == 0);
    REQUIRE(R.modes() == m);
    const auto A = assembly(mesh);
    const auto ref = reference_of(mesh);
    const Eigen::VectorXd X = flat(mesh.nodes);
    const Eigen::MatrixXd none(X.size(), 0);
    auto D = hm::baking::modal_derivatives(A.K, A.M, none, mesh.nodes, mesh.tets, kE, kNu, R.anchored, R.phi,
                                           R.eigenvalues[0]);
    REQUIRE_MESSAGE(D.is_ok(), D.message());
    REQUIRE(D->cols() == m * (m + 1) / 2);
    for (const auto& pr : kPairs) {
        const int i = pr.first, j = pr.second;
        CAPTURE(i);
        CAPTURE(j);
        const Eigen::VectorXd h =
            hm::baking::corotational_force_second_derivative(mesh.nodes, mesh.tets, kE, kNu, R.phi.col(i), R.phi.col(j));
        const Eigen::VectorXd hji =
            hm::baking::corotational_force_second_derivative(mesh.nodes, mesh.tets, kE, kNu, R.phi.col(j), R.phi.col(i));
        const Eigen::VectorXd fd = fd_second_derivative(ref, X, R.phi.col(i), R.phi.col(j), L, 2.5e-4);
        // Measured 2.5e-7..1.8e-6 at this step and 16 times that at a 4 times larger one: the
        // differences' O(eps^2) truncation, converging on the analytic form. A wrong sign gives 2,
        // one ordering of the bilinear form without the other 0.5 for i == j.
        const double coarse = rel(h, fd_second_derivative(ref, X, R.phi.col(i), R.phi.col(j), L, 1e-3));
        MESSAGE("(" << i << ", " << j << "): analytic vs finite differences " << rel(h, fd) << " (4 x the step: "
                    << coarse << ")");
        CHECK(rel(h, fd) < 1e-5);
        CHECK(coarse > 8 * rel(h, fd));
        CHECK(rel(hji, h) < 1e-13);  // symmetric in (a, b)
        const Eigen::VectorXd d = D->col(pair_index(i, j, m));
        // K D_ij = d^2 f / dq_i dq_j on the free DOFs; zero on the anchored ones.
        Eigen::VectorXd res = A.K * d - fd;
        double anchored_d = 0;
        for (int n = 0; n < R.local_nodes(); ++n)
            if (R.anchored[n]) {
                res.segment<3>(3 * n).setZero();
                anchored_d = std::max(anchored_d, d.segment<3>(3 * n).cwiseAbs().maxCoeff());
            }
        CHECK(res.norm() < 1e-4 * fd.norm());
        CHECK(anchored_d == 0.0);
    }
}

TEST_CASE("modal derivatives: a free body's derivatives solve K D = (I - M R R^T) h and are M-orthogonal to its rigid modes") {
    const double L = 0.6;
    const auto mesh = hmtest::box_mesh(6, 2, 2, L, 0.1, 0.1);
    const int m = 5;
    const auto model = bake_ok(mesh, bar_scene(6 + m, 0, false));
    const auto& R = model.regions[0];
    REQUIRE(R.rigid_modes == 6);
    const Eigen::MatrixXd rigid = R.phi.leftCols(6), vib = R.phi.rightCols(m);
    const auto A = assembly(mesh);
    const auto ref = reference_of(mesh);
    const Eigen::VectorXd X = flat(mesh.nodes);
    auto D = hm::baking::modal_derivatives(A.K, A.M, rigid, mesh.nodes, mesh.tets, kE, kNu, R.anchored, vib,
                                           R.eigenvalues[6]);
    REQUIRE_MESSAGE(D.is_ok(), D.message());
    const double rigid_part = (rigid.transpose() * (A.M * *D)).cwiseAbs().maxCoeff();
    double dnorm = 0;
    for (Eigen::Index c = 0; c < D->cols(); ++c) dnorm = std::max(dnorm, std::sqrt(D->col(c).dot(A.M * D->col(c))));
    CHECK(rigid_part < 1e-10 * dnorm);
    for (const auto& pr : kPairs) {
        const int i = pr.first, j = pr.second;
        CAPTURE(i);
        CAPTURE(j);
        const Eigen::VectorXd h =
            hm::baking::corotational_force_second_derivative(mesh.nodes, mesh.tets, kE, kNu, vib.col(i), vib.col(j));
        CHECK(rel(h, fd_second_derivative(ref, X, vib.col(i), vib.col(j), L, 2.5e-4)) < 3e-5);
        const Eigen::VectorXd g = h - A.M * (rigid * (rigid.transpose() * h));
        // Tight: the shifted solve alone (K + 1e-4 lambda_1 M) leaves 2e-7..1.4e-5 (measured with the
        // refinement taken out); the refinement brings it to round-off (3e-16..5e-15).
        const double r = rel(A.K * D->col(pair_index(i, j, m)), g);
        MESSAGE("(" << i << ", " << j << "): |K D - (I - M R R^T) h| / |.| = " << r);
        CHECK(r < 1e-8);
    }
}

TEST_CASE("modal derivatives: the baked basis is M-orthonormal, K-diagonal, spans the derivatives, keeps modes and anchors") {
    const double L = 0.6;
    const auto mesh = hmtest::box_mesh(6, 2, 2, L, 0.1, 0.1);
    const auto A = assembly(mesh);
    for (const bool anchored : {true, false}) {
        CAPTURE(anchored);
        const int rigid = anchored ? 0 : 6;
        const int k = rigid + 8, md = 4;
        const auto base = bake_ok(mesh, bar_scene(k, 0, anchored));
        const auto with = bake_ok(mesh, bar_scene(k, md, anchored));
        const auto& B = base.regions[0];
        const auto& R = with.regions[0];
        // how many of the 10 were dropped as dependent (a warning says so)
        int dropped = 0;
        for (const auto& w : with.info.warnings)
            if (w.find("modal derivatives dropped") != std::string::npos) dropped = std::stoi(w.substr(w.find(": ") + 2));
        MESSAGE("basis " << R.modes() << " = " << k << " + " << md * (md + 1) / 2 << " derivatives - " << dropped
                         << " dropped");
        CHECK(R.modes() == k + md * (md + 1) / 2 - dropped);
        CHECK(R.modes() > k);
        CHECK(R.rigid_modes == rigid);
        const int kt = R.modes();
        // Dense checks against a fresh assembly.
        const Eigen::MatrixXd PtMP = R.phi.transpose() * (A.M * R.phi);
        const Eigen::MatrixXd PtKP = R.phi.transpose() * (A.K * R.phi);
        const double kscale = R.eigenvalues.cwiseAbs().maxCoeff();
        CHECK((PtMP - Eigen::MatrixXd::Identity(kt, kt)).cwiseAbs().maxCoeff() < 1e-10);
        CHECK((PtKP - Eigen::MatrixXd(R.eigenvalues.asDiagonal())).cwiseAbs().maxCoeff() < 1e-10 * kscale);
        for (int j = 1; j < kt; ++j) CHECK(R.eigenvalues[j] >= R.eigenvalues[j - 1]);
        for (int j = rigid; j < kt; ++j) CHECK(R.eigenvalues[j] > 0);
        // The vibration modes' eigenvalues are the lowest ones still (Ritz values of a span that holds them).
        for (int j = rigid; j < k; ++j) CHECK(R.eigenvalues[j] == doctest::Approx(B.eigenvalues[j]).epsilon(1e-9));
        // Anchored nodes: exactly zero rows.
        double anchored_rows = 0;
        int nanch = 0;
        for (int n = 0; n < R.local_nodes(); ++n)
            if (R.anchored[n]) {
                ++nanch;
                anchored_rows = std::max(anchored_rows, R.phi.middleRows(3 * n, 3).cwiseAbs().maxCoeff());
            }
        CHECK(nanch == (anchored ? 9 : 0));
        CHECK(anchored_rows == 0.0);
        // Rigid modes (free body) exactly as without derivatives, with their exact rotations.
        if (rigid) {
            CHECK((R.phi.leftCols(rigid) == B.phi.leftCols(rigid)));
            CHECK((R.psi.leftCols(rigid) == B.psi.leftCols(rigid)));
        }
        // Psi of the elastic columns: the bake's rotation operator on the final basis.
        const Eigen::SparseMatrix<double> C = hm::fem::rotation_operator(mesh.nodes, mesh.tets);
        const Eigen::MatrixXd psi = C * R.phi.rightCols(kt - rigid);
        CHECK((R.psi.rightCols(kt - rigid) - psi).cwiseAbs().maxCoeff() < 1e-12 * psi.cwiseAbs().maxCoeff());
        // The span holds every derivative of the first md vibration modes (dropped ones included).
        auto D = hm::baking::modal_derivatives(A.K, A.M, B.phi.leftCols(rigid), mesh.nodes, mesh.tets, kE, kNu, B.anchored,
                                               B.phi.middleCols(rigid, md), B.eigenvalues[rigid]);
        REQUIRE(D.is_ok());
        for (Eigen::Index c = 0; c < D->cols(); ++c) {
            const Eigen::VectorXd d = D->col(c);
            const Eigen::VectorXd res = d - R.phi * (R.phi.transpose() * (A.M * d));
            CHECK(std::sqrt(res.dot(A.M * res)) < 1e-6 * std::sqrt(d.dot(A.M * d)));
        }
        // ...which the base basis does not (the check above can fail).
        double worst = 0;
        for (Eigen::Index c = 0; c < D->cols(); ++c) {
            const Eigen::VectorXd d = D->col(c);
            const Eigen::VectorXd res = d - B.phi * (B.phi.transpose() * (A.M * d));
            worst = std::max(worst, std::sqrt(res.dot(A.M * res)) / std::sqrt(d.dot(A.M * d)));
        }
        CHECK(worst > 0.1);
        // The bake records the stage's time only when some region has derivatives.
        auto has_stage = [](const hm::Model& mm) {
            return std::any_of(mm.info.stage_seconds.begin(), mm.info.stage_seconds.end(),
                               [](const auto& p) { return p.first == "modal_derivatives"; });
        };
        CHECK(has_stage(with));
        CHECK(!has_stage(base));
    }
}

TEST_CASE("modal derivatives: dependent vectors are dropped and counted; with attachment modes next to a rigid part the basis stays M-orthonormal and K-diagonal") {
    const auto mesh = hmtest::box_mesh(6, 2, 2, 0.6, 0.1, 0.1);
    const auto A = assembly(mesh);
    SUBCASE("a repeated derivative and a vector already in the span are dropped") {
        const auto model = bake_ok(mesh, bar_scene(6, 0, true));
        const auto& R = model.regions[0];
        const Eigen::MatrixXd none(R.phi.rows(), 0);
        auto D = hm::baking::modal_derivatives(A.K, A.M, none, mesh.nodes, mesh.tets, kE, kNu, R.anchored,
                                               R.phi.leftCols(2), R.eigenvalues[0]);
        REQUIRE(D.is_ok());
        Eigen::MatrixXd D2(D->rows(), 5);
        D2 << *D, D->col(1), R.phi.col(3) + 1e-9 * D->col(0);  // a copy; a mode plus a trace of (0,0)
        int dropped = -1;
        auto en = hm::baking::append_and_rediagonalise(A.K, A.M, none, R.phi, D2, &dropped);
        REQUIRE_MESSAGE(en.is_ok(), en.message());
        CHECK(dropped == 2);
        CHECK(en->phi.cols() == 6 + 3);
        const Eigen::MatrixXd PtMP = en->phi.transpose() * (A.M * en->phi);
        CHECK((PtMP - Eigen::MatrixXd::Identity(9, 9)).cwiseAbs().maxCoeff() < 1e-10);
    }
    SUBCASE("hybrid bar: flesh with attachment modes and derivatives") {
        const auto hmesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.1, 0.1);
        auto s = hmtest::hybrid_bar_scene(10, -1);
        s.regions[0].modal_derivatives = 3;
        auto m = hm::bake(hmesh, nullptr, s);
        REQUIRE_MESSAGE(m.is_ok(), m.message());
        auto s0 = s;
        s0.regions[0].modal_derivatives = 0;
        auto m0 = hm::bake(hmesh, nullptr, s0);
        REQUIRE(m0.is_ok());
        const auto& F = m->regions[0];
        CHECK(F.modes() == m0->regions[0].modes() + 6);  // 10 modes + 6 attachment + 6 derivatives
        std::vector<Eigen::Vector3d> X;
        for (int32_t g : F.nodes) X.push_back(m->rest_positions[g]);
        std::vector<std::array<int32_t, 4>> lt;
        for (int32_t e : F.tets) {
            std::array<int32_t, 4> t{};
            for (int a = 0; a < 4; ++a)
                t[a] = static_cast<int32_t>(std::lower_bound(F.nodes.begin(), F.nodes.end(), m->tets[e][a]) - F.nodes.begin());
            lt.push_back(t);
        }
        const auto FA = hm::fem::assemble(X, lt, std::vector<double>(lt.size(), 1e5), std::vector<double>(lt.size(), 0.4),
                                          std::vector<double>(lt.size(), 1000), false);
        const int kt = F.modes();
        const Eigen::MatrixXd PtMP = F.phi.transpose() * (FA.M * F.phi);
        const Eigen::MatrixXd PtKP = F.phi.transpose() * (FA.K * F.phi);
        CHECK((PtMP - Eigen::MatrixXd::Identity(kt, kt)).cwiseAbs().maxCoeff() < 1e-10);
        CHECK((PtKP - Eigen::MatrixXd(F.eigenvalues.asDiagonal())).cwiseAbs().maxCoeff() <
              1e-10 * F.eigenvalues.cwiseAbs().maxCoeff());
        for (int j = 1; j < kt; ++j) CHECK(F.eigenvalues[j] >= F.eigenvalues[j - 1]);
        // the Ritz values of the bigger span are at most those of the smaller one
        for (int j = 0; j < m0->regions[0].modes(); ++j)
            CHECK(F.eigenvalues[j] <= m0->regions[0].eigenvalues[j] * (1 + 1e-9));
    }
}

TEST_CASE("modal derivatives: defaults (9 with the nonlinear deformation, capped by the free DOFs) and refusals") {
    const auto mesh = hmtest::box_mesh(6, 2, 2, 0.6, 0.1, 0.1);  // 63 nodes, 9 anchored: 162 free DOFs
    SUBCASE("default: none unless the scene's deformation is nonlinear, then 9 (45 vectors)") {
        const auto plain = bake_ok(mesh, bar_scene(20, -1, true));
        CHECK(plain.regions[0].modes() == 20);
        auto s = bar_scene(20, -1, true);
        s.simulation.nonlinear = true;
        s.simulation.warping = false;
        const auto nl = bake_ok(mesh, s);
        int dropped = 0;
        for (const auto& w : nl.info.warnings)
            if (w.find("modal derivatives dropped") != std::string::npos) dropped = std::stoi(w.substr(w.find(": ") + 2));
        MESSAGE("nonlinear default: " << nl.regions[0].modes() << " columns (" << dropped << " dropped)");
        CHECK(nl.regions[0].modes() == 20 + 45 - dropped);
        // an explicit 0 wins over the nonlinear default
        s.regions[0].modal_derivatives = 0;
        CHECK(bake_ok(mesh, s).regions[0].modes() == 20);
    }
    SUBCASE("the default is capped so the basis fits the free DOFs") {
        const auto tiny = hmtest::box_mesh(2, 1, 1, 0.2, 0.1, 0.1);  // 12 nodes, 4 anchored: 24 free DOFs
        auto s = bar_scene(10, -1, true);
        s.simulation.nonlinear = true;
        const auto m = bake_ok(tiny, s);
        // 10 + m (m + 1) / 2 <= 24: m = 4 (10 vectors), not 9
        CHECK(m.regions[0].modes() > 10);
        CHECK(m.regions[0].modes() <= 20);
        CHECK(m.free_dofs() <= 24);
    }
    SUBCASE("more than the kept vibration modes, more vectors than free DOFs, or below -1: refused with the region") {
        auto s = bar_scene(6, 7, true);
        auto r = hm::bake(mesh, nullptr, s);
        REQUIRE(!r.is_ok());
        CHECK_MESSAGE(r.message().find("region 'body'") != std::string::npos, r.message());
        CHECK_MESSAGE(r.message().find("modal_derivatives 7") != std::string::npos, r.message());
        s = bar_scene(20, 17, true);  // 20 + 153 > 162
        r = hm::bake(mesh, nullptr, s);
        REQUIRE(!r.is_ok());
        CHECK_MESSAGE(r.message().find("free DOFs") != std::string::npos, r.message());
        s = bar_scene(6, -2, true);
        r = hm::bake(mesh, nullptr, s);
        REQUIRE(!r.is_ok());
        CHECK_MESSAGE(r.message().find("modal_derivatives must be >= 0") != std::string::npos, r.message());
    }
    SUBCASE("\"modes\": \"all\" has nothing to add") {
        const auto small = hmtest::box_mesh(2, 1, 1, 0.2, 0.1, 0.1);
        auto s = bar_scene(1, 3, true);
        s.regions[0].all_modes = true;
        CHECK(bake_ok(small, s).regions[0].modes() == 24);
    }
}

// (c) The linear and warped tiers use the enriched model unchanged (M = I, K diagonal): a
// clamped rubber bar sagging under gravity, 100 steps of 0.01 s, against the co-rotational
// reference; 8 modes, 8 modes + 10 derivatives, and 18 modes (the same count without them).
TEST_CASE("modal derivatives: an enriched model runs in the linear, warped and nonlinear tiers; sag error vs the reference") {
    const double L = 1.0;
    const auto mesh = hmtest::box_mesh(10, 2, 2, L, 0.1, 0.1);
    auto scene = bar_scene(8, 0, true);
    scene.materials["m"].E = 5e6;  // [Pa]: the tip sags about a fifth of the length
    scene.simulation.alpha = 1.0;
    const double dt = 0.01;
    const int steps = 100;
    const Eigen::Vector3d g(0, -9.81, 0);
    // Reference.
    std::vector<int32_t> tet_region(mesh.tets.size(), 0);
    auto desc = hm::reference::CorotationalFem::from_scene(mesh, scene, tet_region);
    REQUIRE_MESSAGE(desc.is_ok(), desc.message());
    hm::reference::CorotationalFem ref(mesh, *desc);
    REQUIRE(ref.status().is_ok());
    const int n = static_cast<int>(mesh.nodes.size());
    Eigen::VectorXd f(3 * n);
    for (int i = 0; i < n; ++i) f.segment<3>(3 * i) = ref.lumped_mass()[i] * g;
    hm::metrics::Trajectory rtraj;
    for (int s = 0; s < steps; ++s) {
        REQUIRE(ref.step(dt, f).is_ok());
        rtraj.push_back(ref.node_positions());
    }
    int tip = -1;  // a top corner of the free end
    for (int i = 0; i < n; ++i)
        if (mesh.nodes[i].x() > L - 1e-9 && (tip < 0 || mesh.nodes[i].y() > mesh.nodes[tip].y())) tip = i;
    REQUIRE(tip >= 0);
    double sag = 0;
    for (const auto& fr : rtraj) sag = std::max(sag, mesh.nodes[tip].y() - fr[tip].y());
    const double diag = hm::metrics::bbox_diagonal(mesh.nodes);
    auto run = [&](int modes, int md, bool warping, bool nonlinear = false) {
        auto s = scene;
        s.regions[0].modes = modes;
        s.regions[0].modal_derivatives = md;
        const auto model = hmtest::share(hm::bake(mesh, nullptr, s));
        hm::WorldDesc wd;
        wd.gravity = g;
        wd.threads = 1;
        hm::World world(wd);
        hm::BodyDesc bd;
        bd.alpha = scene.simulation.alpha;
        bd.warping = warping;
        bd.nonlinear = nonlinear;
        bd.cubature_tolerance = 0;  // every tet: the basis is measured, not a cubature
        auto body = world.create_body(model, bd);
        REQUIRE_MESSAGE(body.is_ok(), body.message());
        hm::metrics::Trajectory traj;
        std::vector<Eigen::Vector3d> x;
        bool finite = true;
        for (int st = 0; st < steps; ++st) {
            REQUIRE(world.step(dt).is_ok());
            REQUIRE(world.node_positions(*body, x).is_ok());
            for (const auto& p : x) finite = finite && p.allFinite();
            traj.push_back(x);
        }
        CHECK(finite);
        auto e = hm::metrics::trajectory_error(traj, rtraj, diag);
        REQUIRE(e.is_ok());
        return std::pair<double, int>(e->mean_rms, model->regions[0].modes());
    };
    const auto w8 = run(8, 0, true), w8d = run(8, 4, true), w18 = run(18, 0, true);
    const auto l8 = run(8, 0, false), l8d = run(8, 4, false), l18 = run(18, 0, false);
    const auto n8 = run(8, 0, false, true), n8d = run(8, 4, false, true), n18 = run(18, 0, false, true),
               n8d8 = run(8, 8, false, true);
    MESSAGE("bar " << L << " m, reference tip sag " << sag << " m (" << 100 * sag / L
                   << " % of the length); mean RMS node error, % of the diagonal:");
    MESSAGE("  warped: 8 modes " << 100 * w8.first << ", 8 + derivatives (" << w8d.second << ") " << 100 * w8d.first
                                 << ", 18 modes " << 100 * w18.first);
    MESSAGE("  linear: 8 modes " << 100 * l8.first << ", 8 + derivatives (" << l8d.second << ") " << 100 * l8d.first
                                 << ", 18 modes " << 100 * l18.first);
    MESSAGE("  nonlinear: 8 modes " << 100 * n8.first << ", 8 + derivatives (" << n8d.second << ") " << 100 * n8d.first
                                    << ", 18 modes " << 100 * n18.first << "; 8 + 8 derivatives (" << n8d8.second
                                    << ") " << 100 * n8d8.first);
    CHECK(sag > 0.05 * L);
    CHECK(w8d.second > 8);
    // Measured (E 5 MPa, sag 17 % of the length): warped 0.09640 % -> 0.09640 % (+3e-5 relative),
    // linear 0.34136 % -> 0.34135 %: the derivatives neither help nor hurt these tiers (their error
    // is the kinematics'); they are there for the nonlinear tier.
    CHECK(w8d.first <= 1.001 * w8.first);
    CHECK(l8d.first <= 1.001 * l8.first);
    // The nonlinear tier (every tet) is what they are for: plain modes lock (measured at 89de248:
    // 8 modes 2.86 %, 18 modes 2.82 %), 8 modes + 10 derivatives 0.0037 %, 8 + 36 0.00029 %.
    CHECK(n8d.first < 0.1 * n8.first);
    CHECK(n8d.first < 0.1 * n18.first);
}

TEST_CASE("scene: \"deformation\" and \"modal_derivatives\" parse; bad values and disagreement with \"warping\" are refused with the path") {
    auto scene = [](const std::string& sim, const std::string& region_extra) {
        return std::string(R"({"mesh": "bar.node", "materials": {"rubber": {"E": 1e6, "nu": 0.45, "rho": 1100},
                               "bone": {"rho": 2000}},
                               "regions": [{"name": "bar", "kind": "deformable", "material": "rubber")") +
               region_extra + R"(}, {"name": "b", "kind": "rigid", "material": "bone", "select": {"attribute": 3}}],
                               "simulation": {)" +
               sim + "}}";
    };
    auto parse = [](const std::string& text) { return hm::parse_scene(text, "/base", "scene.json"); };
    struct Tier {
        const char* json;
        bool warping, nonlinear;
    };
    for (const Tier& t : {Tier{R"("deformation": "linear")", false, false}, Tier{R"("deformation": "warped")", true, false},
                          Tier{R"("deformation": "nonlinear")", false, true}, Tier{R"("warping": false)", false, false},
                          Tier{R"("warping": true)", true, false}, Tier{"", true, false},
                          Tier{R"("deformation": "nonlinear", "warping": false)", false, true},
                          Tier{R"("deformation": "nonlinear", "warping": true)", true, true},
                          Tier{R"("deformation": "linear", "warping": false)", false, false},
                          Tier{R"("deformation": "warped", "warping": true)", true, false}}) {
        CAPTURE(t.json);
        const auto r = parse(scene(t.json, ""));
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        CHECK(r->simulation.warping == t.warping);
        CHECK(r->simulation.nonlinear == t.nonlinear);
        CHECK(r->regions[0].modal_derivatives == -1);
        // the body gets both
        hm::Model m;
        const hm::BodyDesc bd = hm::body_desc(r->simulation, r->initial, m);
        CHECK(bd.warping == t.warping);
        CHECK(bd.nonlinear == t.nonlinear);
    }
    auto expect_error = [&](const std::string& text, const std::vector<std::string>& parts) {
        const auto r = parse(text);
        REQUIRE_MESSAGE(!r.is_ok(), "parsed but expected an error with " << parts.front());
        for (const auto& p : parts) CHECK_MESSAGE(r.message().find(p) != std::string::npos, r.message() << " lacks " << p);
        CHECK(r.message().find('\n') == std::string::npos);
    };
    expect_error(scene(R"("deformation": "linear", "warping": true)", ""),
                 {"scene.json: simulation.warping: disagrees with simulation.deformation", "'linear'"});
    expect_error(scene(R"("warping": false, "deformation": "warped")", ""), {"simulation.warping: disagrees", "'warped'"});
    expect_error(scene(R"("deformation": "plastic")", ""),
                 {"simulation.deformation: expected \"linear\" or \"warped\" or \"nonlinear\", got 'plastic'"});
    expect_error(scene(R"("deformation": true)", ""), {"simulation.deformation"});

    auto md = parse(scene("", R"(, "modal_derivatives": 9)"));
    REQUIRE_MESSAGE(md.is_ok(), md.message());
    CHECK(md->regions[0].modal_derivatives == 9);
    CHECK(md->regions[1].modal_derivatives == -1);
    md = parse(scene("", R"(, "modal_derivatives": 0)"));
    REQUIRE(md.is_ok());
    CHECK(md->regions[0].modal_derivatives == 0);
    md = parse(scene("", R"(, "modal_derivatives": 4.0)"));
    REQUIRE(md.is_ok());
    CHECK(md->regions[0].modal_derivatives == 4);
    expect_error(scene("", R"(, "modal_derivatives": -1)"), {"regions[0].modal_derivatives: must be in [0, "});
    expect_error(scene("", R"(, "modal_derivatives": 2.5)"), {"regions[0].modal_derivatives: expected an integer"});
    expect_error(scene("", R"(, "modal_derivatives": "9")"), {"regions[0].modal_derivatives", "integer"});
    expect_error(scene("", R"(, "modal_derivatives": 1e12)"), {"regions[0].modal_derivatives: must be in"});
    // a rigid region has none
    const std::string rigid_md = R"({"mesh": "bar.node", "materials": {"bone": {"rho": 2000}},
        "regions": [{"name": "b", "kind": "rigid", "material": "bone", "modal_derivatives": 3}]})";
    expect_error(rigid_md, {"regions[0].modal_derivatives: a rigid region has no modal derivatives"});
}
