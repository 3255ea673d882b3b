// Element-level FEM checks and modal warping maths.
#include <doctest/doctest.h>

#include <Eigen/Dense>

#include "hybridmodal/fem.hpp"
#include "hybridmodal/warping.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {
std::array<Eigen::Vector3d, 4> random_tet(std::mt19937_64& g) {
    std::uniform_real_distribution<double> u(-1, 1);
    for (;;) {
        std::array<Eigen::Vector3d, 4> x;
        for (auto& p : x) p = {u(g), u(g), u(g)};
        const double V = fem::tet_volume(x);
        if (std::abs(V) < 0.02) continue;
        if (V < 0) std::swap(x[1], x[2]);
        return x;
    }
}
}  // namespace

TEST_CASE("tet stiffness is symmetric PSD with a 6-dimensional null space") {
    auto g = hmtest::rng();
    for (int trial = 0; trial < 20; ++trial) {
        const auto x = random_tet(g);
        const auto K = fem::tet_stiffness(x, 1e6, 0.3);
        CHECK((K - K.transpose()).norm() <= 1e-12 * K.norm());
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> es(K);
        const auto ev = es.eigenvalues();
        const double top = ev.maxCoeff();
        int zeros = 0;
        for (int i = 0; i < 12; ++i) {
            CHECK(ev[i] >= -1e-10 * top);
            if (std::abs(ev[i]) < 1e-10 * top) ++zeros;
        }
        CHECK(zeros == 6);
        // the null space holds translations and infinitesimal rotations
        Eigen::Matrix<double, 12, 1> u;
        const Eigen::Vector3d w(0.3, -0.2, 0.5), t(1, 2, 3);
        for (int a = 0; a < 4; ++a) u.segment<3>(3 * a) = t + w.cross(x[a]);
        CHECK((K * u).norm() <= 1e-10 * top * u.norm());
    }
}

TEST_CASE("affine displacement gives the analytic strain energy") {
    auto g = hmtest::rng();
    std::uniform_real_distribution<double> u(-1e-3, 1e-3);
    for (int trial = 0; trial < 20; ++trial) {
        const auto x = random_tet(g);
        const double E = 2e9, nu = 0.27;
        Eigen::Matrix3d A;
        for (int i = 0; i < 9; ++i) A.data()[i] = u(g);
        Eigen::Matrix<double, 12, 1> d;
        for (int a = 0; a < 4; ++a) d.segment<3>(3 * a) = A * x[a];
        const auto K = fem::tet_stiffness(x, E, nu);
        const double fem_energy = 0.5 * d.dot(K * d);
        const auto [lambda, mu] = fem::lame(E, nu);
        const Eigen::Matrix3d eps = 0.5 * (A + A.transpose());
        const double V = fem::tet_volume(x);
        const double exact = V * (mu * (eps.array() * eps.array()).sum() + 0.5 * lambda * eps.trace() * eps.trace());
        CHECK(fem_energy == doctest::Approx(exact).epsilon(1e-10));
    }
}

TEST_CASE("assembled mass totals rho * V (consistent and lumped)") {
    const auto mesh = hmtest::box_mesh(3, 2, 2, 0.6, 0.2, 0.3);
    const double rho = 1234.5, V = 0.6 * 0.2 * 0.3;
    for (bool lumped : {false, true}) {
        const std::vector<double> E(mesh.tets.size(), 1e6), nu(mesh.tets.size(), 0.3), r(mesh.tets.size(), rho);
        const auto A = fem::assemble(mesh.nodes, mesh.tets, E, nu, r, lumped);
        const Eigen::VectorXd ones = Eigen::VectorXd::Ones(A.Ms.rows());
        CHECK(ones.dot(A.Ms * ones) == doctest::Approx(rho * V).epsilon(1e-12));
        CHECK(A.lumped.sum() == doctest::Approx(rho * V).epsilon(1e-12));
        // M = Ms (x) I3: a unit translation along y has mass rho V
        Eigen::VectorXd ty = Eigen::VectorXd::Zero(3 * mesh.nodes.size());
        for (size_t i = 0; i < mesh.nodes.size(); ++i) ty[3 * i + 1] = 1;
        CHECK(ty.dot(A.M * ty) == doctest::Approx(rho * V).epsilon(1e-12));
    }
}

TEST_CASE("rotation operator returns w for a rigid rotation field") {
    const auto mesh = hmtest::box_mesh(3, 2, 2, 1.0, 0.4, 0.3);
    const auto C = fem::rotation_operator(mesh.nodes, mesh.tets);
    const Eigen::Vector3d w(1e-3, -2e-3, 0.5e-3);
    Eigen::VectorXd u(3 * mesh.nodes.size());
    for (size_t i = 0; i < mesh.nodes.size(); ++i) u.segment<3>(3 * i) = w.cross(mesh.nodes[i]) + Eigen::Vector3d(1, 2, 3);
    const Eigen::VectorXd r = C * u;
    for (size_t i = 0; i < mesh.nodes.size(); ++i) CHECK((r.segment<3>(3 * i) - w).norm() < 1e-12 * w.norm());
}

TEST_CASE("warping: series and closed branches agree at the switch, R is a rotation, W[w] = R - I") {
    const double ts = warp::series_switch<double>();
    for (double t : {ts * (1 - 1e-12), ts, ts * (1 + 1e-12)}) {
        // evaluate both branches explicitly at (nearly) the same point
        const double a_closed = 2 * std::pow(std::sin(t / 2), 2) / (t * t), b_closed = (t - std::sin(t)) / (t * t * t);
        CHECK(warp::coef_a(t) == doctest::Approx(a_closed).epsilon(1e-14));
        CHECK(warp::coef_b(t) == doctest::Approx(b_closed).epsilon(1e-14));
        CHECK(warp::coef_c(t) == doctest::Approx(std::sin(t) / t).epsilon(1e-14));
    }
    const double below = std::nextafter(ts, 0.0);
    CHECK(std::abs(warp::coef_b(below) - warp::coef_b(ts)) < 1e-14);
    CHECK(std::abs(warp::coef_a(below) - warp::coef_a(ts)) < 1e-15);
    CHECK(warp::coef_a(0.0) == 0.5);
    CHECK(warp::coef_b(0.0) == doctest::Approx(1.0 / 6.0));
    auto g = hmtest::rng();
    std::normal_distribution<double> n(0, 1);
    for (double angle : {1e-9, 1e-4, 0.3, 0.49999, 0.50001, 1.0, M_PI - 1e-6, M_PI, 4.0, 2 * M_PI + 0.3, 20.0}) {
        Eigen::Vector3d axis(n(g), n(g), n(g));
        axis.normalize();
        const Eigen::Vector3d w = angle * axis;
        const Eigen::Matrix3d R = warp::R<double>(w);
        CHECK((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-14);
        CHECK(R.determinant() == doctest::Approx(1.0).epsilon(1e-14));
        const Eigen::Matrix3d ref = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
        CHECK((R - ref).norm() < 1e-13);
        const Eigen::Matrix3d lhs = warp::W<double>(w) * warp::skew<double>(w);
        CHECK((lhs - (R - Eigen::Matrix3d::Identity())).norm() < 1e-13 * std::max(1.0, angle));
        const Eigen::Vector3d f(n(g), n(g), n(g));
        CHECK((warp::apply_RT<double>(w, f) - R.transpose() * f).norm() < 1e-13);
        CHECK((warp::apply_W<double>(w, f) - warp::W<double>(w) * f).norm() < 1e-13 * std::max(1.0, angle * angle));
    }
}
