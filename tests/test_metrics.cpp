// Accuracy metrics on cases with known answers.
#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"
#include "test_util.hpp"

using namespace hm;

TEST_CASE("metrics: bbox diagonal, trajectory and node errors") {
    const std::vector<Eigen::Vector3d> cube{{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {1, 2, 2}};
    CHECK(metrics::bbox_diagonal(cube) == doctest::Approx(3.0));
    CHECK(metrics::bbox_diagonal({}) == 0.0);

    const double d = 0.01, diag = 2.0;
    const metrics::Frame zero(4, Eigen::Vector3d::Zero());
    metrics::Frame f0 = zero, f1 = zero;
    for (auto& p : f0) p = Eigen::Vector3d(d, 0, 0);  // every node off by d
    f1[2] = Eigen::Vector3d(0, 0, 2 * d);             // one node off by 2d
    const metrics::Trajectory a{f0, f1}, ref{zero, zero};
    auto e = metrics::trajectory_error(a, ref, diag);
    REQUIRE(e.is_ok());
    REQUIRE(e->rms.size() == 2);
    CHECK(e->rms[0] == doctest::Approx(d / diag));
    CHECK(e->max[0] == doctest::Approx(d / diag));
    CHECK(e->rms[1] == doctest::Approx(std::sqrt(4 * d * d / 4) / diag));
    CHECK(e->max[1] == doctest::Approx(2 * d / diag));
    CHECK(e->max_rms == doctest::Approx(d / diag));
    CHECK(e->mean_rms == doctest::Approx(d / diag));
    CHECK(e->max_max == doctest::Approx(2 * d / diag));
    CHECK(e->mean_max == doctest::Approx(1.5 * d / diag));

    auto tip = metrics::node_error(a, ref, 2, diag);
    REQUIRE(tip.is_ok());
    CHECK(tip->per_frame[0] == doctest::Approx(d / diag));
    CHECK(tip->per_frame[1] == doctest::Approx(2 * d / diag));
    CHECK(tip->max == doctest::Approx(2 * d / diag));
    CHECK(tip->mean == doctest::Approx(1.5 * d / diag));

    // identical trajectories: exactly zero
    auto same = metrics::trajectory_error(a, a, diag);
    CHECK(same->max_max == 0.0);

    // mismatches are errors, not crashes
    CHECK_FALSE(metrics::trajectory_error(a, {zero}, diag).is_ok());
    CHECK_FALSE(metrics::trajectory_error(a, {zero, metrics::Frame(3)}, diag).is_ok());
    CHECK_FALSE(metrics::trajectory_error(a, ref, 0.0).is_ok());
    CHECK_FALSE(metrics::trajectory_error({metrics::Frame{}}, {metrics::Frame{}}, 1.0).is_ok());
    CHECK_FALSE(metrics::node_error(a, ref, 4, diag).is_ok());
    CHECK_FALSE(metrics::node_error(a, ref, -1, diag).is_ok());
}

TEST_CASE("metrics: mesh volume and volume change") {
    const auto mesh = hmtest::box_mesh(2, 3, 2, 1.0, 2.0, 3.0);
    CHECK(metrics::mesh_volume(mesh.nodes, mesh.tets) == doctest::Approx(6.0));
    auto x = mesh.nodes;
    for (auto& p : x) p.x() *= 1.1;
    CHECK(metrics::volume_change(mesh.nodes, x, mesh.tets) == doctest::Approx(0.1));
    const Eigen::Matrix3d Q =
        Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    for (size_t i = 0; i < x.size(); ++i) x[i] = Q * mesh.nodes[i] + Eigen::Vector3d(5, -1, 2);
    CHECK(std::abs(metrics::volume_change(mesh.nodes, x, mesh.tets)) < 1e-12);
    for (auto& p : x) p *= -1;  // point reflection: every tet inverted
    CHECK(metrics::volume_change(mesh.nodes, x, mesh.tets) == doctest::Approx(-2.0));
}

namespace {
// A chain of N unit masses, node 0 anchored, springs k_c (c = x, y, z) between
// neighbours and per component: a fixed-free chain, one per component.
void chain(int N, double m, const Eigen::Vector3d& k, Eigen::SparseMatrix<double>& K,
           Eigen::SparseMatrix<double>& M, std::vector<uint8_t>& anchored) {
    const int n = N + 1;
    std::vector<Eigen::Triplet<double>> kt, mt;
    for (int i = 0; i + 1 < n; ++i)
        for (int c = 0; c < 3; ++c) {
            const int a = 3 * i + c, b = 3 * (i + 1) + c;
            kt.emplace_back(a, a, k[c]);
            kt.emplace_back(b, b, k[c]);
            kt.emplace_back(a, b, -k[c]);
            kt.emplace_back(b, a, -k[c]);
        }
    for (int d = 0; d < 3 * n; ++d) mt.emplace_back(d, d, m);
    K.resize(3 * n, 3 * n);
    M.resize(3 * n, 3 * n);
    K.setFromTriplets(kt.begin(), kt.end());
    M.setFromTriplets(mt.begin(), mt.end());
    anchored.assign(n, 0);
    anchored[0] = 1;
}
// Exact: omega_j^2 = 4 k/m sin^2((2j - 1) pi / (2 (2N + 1))), j = 1..N, per component; lowest `count` merged.
std::vector<double> chain_hz(int N, double m, const Eigen::Vector3d& k, int count) {
    std::vector<double> f;
    for (int c = 0; c < 3; ++c)
        for (int j = 1; j <= N; ++j) {
            const double s = std::sin((2 * j - 1) * M_PI / (2.0 * (2 * N + 1)));
            f.push_back(std::sqrt(4 * k[c] / m * s * s) / (2 * M_PI));
        }
    std::sort(f.begin(), f.end());
    f.resize(count);
    return f;
}
}  // namespace

TEST_CASE("metrics: reference frequencies (dense and sparse) against exact spring chains") {
    {  // one free node on a spring to an anchored one: sqrt(k/m) / 2 pi, three times
        Eigen::SparseMatrix<double> K, M;
        std::vector<uint8_t> anchored;
        chain(1, 2.0, Eigen::Vector3d(8, 8, 8), K, M, anchored);
        auto f = metrics::reference_frequencies(K, M, anchored, 3);
        REQUIRE_MESSAGE(f.is_ok(), f.message());
        for (int i = 0; i < 3; ++i) CHECK((*f)[i] == doctest::Approx(2.0 / (2 * M_PI)));
        // free (no anchors): three zero modes, then sqrt(2 k / m)
        auto ff = metrics::reference_frequencies(K, M, {}, 6);
        REQUIRE(ff.is_ok());
        for (int i = 0; i < 3; ++i) CHECK(std::abs((*ff)[i]) < 1e-6);
        for (int i = 3; i < 6; ++i) CHECK((*ff)[i] == doctest::Approx(std::sqrt(8.0) / (2 * M_PI)));
    }
    const Eigen::Vector3d k(1e4, 2.3e4, 3.7e4);
    for (int N : {20, 600}) {  // 60 free DOFs: dense; 1800: Spectra shift-invert
        CAPTURE(N);
        Eigen::SparseMatrix<double> K, M;
        std::vector<uint8_t> anchored;
        chain(N, 0.5, k, K, M, anchored);
        auto f = metrics::reference_frequencies(K, M, anchored, 8);
        REQUIRE_MESSAGE(f.is_ok(), f.message());
        const auto exact = chain_hz(N, 0.5, k, 8);
        for (int i = 0; i < 8; ++i) CHECK((*f)[i] == doctest::Approx(exact[i]).epsilon(1e-9));
    }
    Eigen::SparseMatrix<double> K, M;
    std::vector<uint8_t> anchored;
    chain(3, 1.0, k, K, M, anchored);
    CHECK_FALSE(metrics::reference_frequencies(K, M, anchored, 0).is_ok());
    CHECK_FALSE(metrics::reference_frequencies(K, M, anchored, 10).is_ok());
    CHECK_FALSE(metrics::reference_frequencies(K, M, {1, 0}, 2).is_ok());
}

TEST_CASE("metrics: the model's frequencies match the full-space solve (all-deformable anchored bar)") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(2e6, 0.3, 1000, 12);
    scene.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    auto model = bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    auto desc = reference::CorotationalFem::from_scene(mesh, scene, model->tet_region);
    REQUIRE(desc.is_ok());
    const reference::CorotationalFem fem(mesh, *desc);
    auto ref = metrics::reference_frequencies(fem.rest_stiffness(), fem.mass_matrix(), fem.anchored(), 12);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    const Eigen::VectorXd mf = metrics::model_frequencies(model->regions[0]);
    REQUIRE(mf.size() == 12);
    const Eigen::VectorXd err = metrics::relative_errors(mf, *ref);
    MESSAGE("bar f1 " << (*ref)[0] << " Hz, max relative error of the 12 model frequencies "
                      << err.maxCoeff());
    CHECK(err.maxCoeff() < 1e-8);
    CHECK((*ref)[0] > 0);

    const Eigen::VectorXd a = Eigen::Vector3d(0, 2, 3.3), b = Eigen::Vector3d(0, 2.2, 3);
    const auto r = metrics::relative_errors(a, b);
    CHECK(r[0] == 0.0);
    CHECK(r[1] == doctest::Approx(0.2 / 2.2));
    CHECK(r[2] == doctest::Approx(0.1));
}

TEST_CASE("metrics: boundary deviation of a hybrid model") {
    const auto mesh = hmtest::box_mesh(6, 2, 2, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(1e5, 0.4, 1000, 20);
    scene.materials["bone"] = Material{1e9, 0.3, 1500};
    RegionDesc rig;
    rig.name = "block";
    rig.kind = RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = RegionSelect::Type::Box;
    rig.select.box = {{0.5, -1, -1}, {9, 1, 1}};
    scene.regions.push_back(rig);
    scene.max_constrained_nodes = 2;
    auto model = bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    REQUIRE(model->interfaces.size() == 1);
    const auto& I = model->interfaces[0];
    REQUIRE(I.nodes.size() == 9);
    REQUIRE(I.constrained.size() == 2);
    std::vector<double> cp;
    const Eigen::VectorXd q0 = Eigen::VectorXd::Zero(model->total_modes);
    reconstruct_copies(*model, q0.data(), true, cp);
    auto b = metrics::boundary_deviation(*model, cp);
    REQUIRE(b.is_ok());
    CHECK(b->nodes == 9);
    CHECK(b->max == 0.0);
    // Move the region-b copy of one unconstrained interface node by delta.
    int k = 0;
    while (std::find(I.constrained.begin(), I.constrained.end(), k) != I.constrained.end()) ++k;
    const double delta = 0.003;
    const int copy = model->regions[I.region_b].copy_offset + I.local_b[k];
    cp[3 * copy + 1] += delta;
    b = metrics::boundary_deviation(*model, cp);
    REQUIRE(b.is_ok());
    const double rel = delta / model->bbox_diagonal;
    CHECK(b->max == doctest::Approx(rel));
    CHECK(b->max_unconstrained == doctest::Approx(rel));
    CHECK(b->max_constrained == 0.0);
    CHECK(b->rms == doctest::Approx(rel / 3.0));  // sqrt(rel^2 / 9)
    // and a constrained one
    const int c = I.constrained[0];
    cp[3 * (model->regions[I.region_a].copy_offset + I.local_a[c])] += 2 * delta;
    b = metrics::boundary_deviation(*model, cp);
    CHECK(b->max_constrained == doctest::Approx(2 * rel));
    CHECK(b->max == doctest::Approx(2 * rel));
    cp.pop_back();
    CHECK_FALSE(metrics::boundary_deviation(*model, cp).is_ok());
}
