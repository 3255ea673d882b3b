// Attachment modes (interface.attachment_modes): a deformable region next to rigid
// parts gets the static shapes of following each rigid part. Checked against an
// independent dense static solve of the region, and in a driven "knee" between
// two rigid bones that the vibration modes alone cannot bend locally.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <map>
#include <set>

#include "hybridmodal/fem.hpp"
#include "test_util.hpp"

namespace {

// A bar [0,1.2] x [0,0.1] x [0,0.1] anchored at x = 0 with two rigid "bones" that
// span the cross-section: bone1 x in [0.3,0.5], bone2 x in [0.7,0.9]; flesh elsewhere.
hm::SceneDesc knee_scene(int modes, bool attach) {
    hm::SceneDesc s;
    s.materials["flesh"] = hm::Material{1e5, 0.4, 1000};
    s.materials["bone"] = hm::Material{0, 0, 1500};
    auto bone = [](const char* name, double x0, double x1) {
        hm::RegionDesc r;
        r.name = name;
        r.kind = hm::RegionKind::Rigid;
        r.material = "bone";
        r.select.type = hm::RegionSelect::Type::Box;
        r.select.box = hm::Box{Eigen::Vector3d(x0, -1, -1), Eigen::Vector3d(x1, 1, 1)};
        return r;
    };
    s.regions.push_back(bone("bone1", 0.3, 0.5));
    s.regions.push_back(bone("bone2", 0.7, 0.9));
    hm::RegionDesc f;
    f.name = "flesh";
    f.material = "flesh";
    f.modes = modes;
    s.regions.push_back(f);
    s.anchors.push_back(hm::Box{Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1e-9, 1, 1)});
    s.attachment_modes = attach;
    return s;
}

hm::Model bake_knee(int modes, bool attach) {
    const auto mesh = hmtest::box_mesh(24, 2, 2, 1.2, 0.1, 0.1);
    auto m = hm::bake(mesh, nullptr, knee_scene(modes, attach));
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    return std::move(m.value());
}

const hm::RegionModel& region(const hm::Model& m, const std::string& name) {
    for (const auto& r : m.regions)
        if (r.name == name) return r;
    throw std::runtime_error("no region " + name);
}

}  // namespace

TEST_CASE("attachment modes: basis stays M-orthonormal and K-diagonal; adds 6 per rigid neighbour") {
    const auto on = bake_knee(30, true);
    const auto off = bake_knee(30, false);
    const auto& F = region(on, "flesh");
    CHECK(F.modes() == region(off, "flesh").modes() + 12);  // two rigid neighbours
    // Independent check of the Ritz basis against a fresh assembly of the flesh region.
    std::map<int32_t, int32_t> g2l;
    for (size_t i = 0; i < F.nodes.size(); ++i) g2l[F.nodes[i]] = static_cast<int32_t>(i);
    std::vector<Eigen::Vector3d> X;
    for (int32_t g : F.nodes) X.push_back(on.rest_positions[g]);
    std::vector<std::array<int32_t, 4>> lt;
    for (int32_t e : F.tets) lt.push_back({g2l[on.tets[e][0]], g2l[on.tets[e][1]], g2l[on.tets[e][2]], g2l[on.tets[e][3]]});
    const std::vector<double> E(lt.size(), 1e5), nu(lt.size(), 0.4), rho(lt.size(), 1000);
    const auto A = hm::fem::assemble(X, lt, E, nu, rho, false);
    const Eigen::MatrixXd PtMP = F.phi.transpose() * (A.M * F.phi);
    const Eigen::MatrixXd PtKP = F.phi.transpose() * (A.K * F.phi);
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(F.modes(), F.modes());
    CHECK((PtMP - I).cwiseAbs().maxCoeff() < 1e-9);
    const double kscale = F.eigenvalues.cwiseAbs().maxCoeff();
    CHECK((PtKP - Eigen::MatrixXd(F.eigenvalues.asDiagonal())).cwiseAbs().maxCoeff() < 1e-9 * kscale);
    for (int j = 1; j < F.modes(); ++j) CHECK(F.eigenvalues[j] >= F.eigenvalues[j - 1]);
    CHECK(F.eigenvalues.tail(F.modes() - F.rigid_modes).minCoeff() > 0);
    for (int j = 0; j < F.rigid_modes; ++j) CHECK(F.eigenvalues[j] == 0.0);
}

TEST_CASE("attachment modes: the basis holds the exact static shape of a bone moving (dense solve)") {
    // Reference: the flesh in static equilibrium when bone2's shared nodes and the flesh tets
    // touching them follow a rotation about a random axis through a random point (plus a random
    // translation) and bone1's (likewise) and the anchor stay put, solved densely here. With attachment modes it lies in span(Phi); without, it does not.
    auto gen = hmtest::rng();
    std::uniform_real_distribution<double> U(-1, 1);
    const Eigen::Vector3d axis = Eigen::Vector3d(U(gen), U(gen), U(gen)).normalized();
    const Eigen::Vector3d pivot(0.8 + 0.05 * U(gen), 0.05 + 0.05 * U(gen), 0.05 * U(gen));
    const Eigen::Vector3d trans(U(gen), U(gen), U(gen));
    MESSAGE("axis " << axis.transpose() << " pivot " << pivot.transpose());
    double res_on = 0, res_off = 0;
    for (bool attach : {true, false}) {
        const auto m = bake_knee(30, attach);
        const auto& F = region(m, "flesh");
        std::set<int32_t> b1, b2;
        for (size_t e = 0; e < m.tets.size(); ++e)
            for (int a = 0; a < 4; ++a) {
                if (m.regions[m.tet_region[e]].name == "bone1") b1.insert(m.tets[e][a]);
                if (m.regions[m.tet_region[e]].name == "bone2") b2.insert(m.tets[e][a]);
            }
        const int n = F.local_nodes();
        std::map<int32_t, int32_t> g2l;
        for (int i = 0; i < n; ++i) g2l[F.nodes[i]] = i;
        std::vector<Eigen::Vector3d> X;
        for (int32_t g : F.nodes) X.push_back(m.rest_positions[g]);
        std::vector<std::array<int32_t, 4>> lt;
        for (int32_t e : F.tets) lt.push_back({g2l[m.tets[e][0]], g2l[m.tets[e][1]], g2l[m.tets[e][2]], g2l[m.tets[e][3]]});
        const std::vector<double> E(lt.size(), 1e5), nu(lt.size(), 0.4), rho(lt.size(), 1000);
        const auto A = hm::fem::assemble(X, lt, E, nu, rho, false);
        const Eigen::MatrixXd K = Eigen::MatrixXd(A.K);
        // The sleeves: nodes of flesh tets that touch a bone's shared nodes move with the bone.
        std::set<int32_t> s1, s2;
        for (int32_t e : F.tets) {
            bool t1 = false, t2 = false;
            for (int a = 0; a < 4; ++a) t1 |= b1.count(m.tets[e][a]) > 0, t2 |= b2.count(m.tets[e][a]) > 0;
            for (int a = 0; a < 4; ++a) {
                if (t1) s1.insert(m.tets[e][a]);
                if (t2) s2.insert(m.tets[e][a]);
            }
        }
        for (int32_t g : s2) REQUIRE(s1.count(g) == 0);  // the bones are 4 cells apart
        Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * n);
        std::vector<int> interior;
        for (int i = 0; i < n; ++i) {
            const int32_t g = F.nodes[i];
            if (F.anchored[i] || s1.count(g)) continue;
            if (s2.count(g)) {
                u.segment<3>(3 * i) = 1e-3 * (trans + axis.cross(X[i] - pivot));
                continue;
            }
            for (int c = 0; c < 3; ++c) interior.push_back(3 * i + c);
        }
        const int ni = static_cast<int>(interior.size());
        Eigen::MatrixXd Kii(ni, ni);
        Eigen::VectorXd rhs = -(K * u);
        Eigen::VectorXd ri(ni);
        for (int a = 0; a < ni; ++a) {
            ri[a] = rhs[interior[a]];
            for (int b = 0; b < ni; ++b) Kii(a, b) = K(interior[a], interior[b]);
        }
        const Eigen::VectorXd ui = Kii.ldlt().solve(ri);
        for (int a = 0; a < ni; ++a) u[interior[a]] = ui[a];
        // M-orthogonal projection onto span(Phi) (Phi is M-orthonormal).
        const Eigen::VectorXd proj = F.phi * (F.phi.transpose() * (A.M * u));
        const Eigen::VectorXd d = u - proj;
        const double rel = std::sqrt(d.dot(A.M * d) / u.dot(A.M * u));
        (attach ? res_on : res_off) = rel;
    }
    MESSAGE("M-norm residual of the exact static shape: with attachment modes " << res_on << ", without " << res_off);
    CHECK(res_on < 1e-8);
    CHECK(res_off > 1e-2);
}

TEST_CASE("attachment modes: a driven knee bends locally instead of exciting the whole body") {
    // bone2 rotated 0.05 rad about z relative to bone1 (held at 0) by orientation constraints,
    // no gravity, damped to rest. The relative rotation needs ~0.05 * 0.2 m of flesh motion at
    // the knee (x in [0.5, 0.7]); the far end swings with bone2 about the knee (~0.05 * 0.6 m at
    // x = 1.2). Reference: the same drive with every flesh mode ("all": the full-space answer of
    // the same boundary model); the error is the rest state's largest node distance to it.
    struct Run {
        std::vector<Eigen::Vector3d> x;
        double maxd = 0, residual = 0;
    };
    auto run = [](const hm::SceneDesc& scene) {
        const auto mesh = hmtest::box_mesh(24, 2, 2, 1.2, 0.1, 0.1);
        auto baked = hm::bake(mesh, nullptr, scene);
        REQUIRE_MESSAGE(baked.is_ok(), baked.message());
        auto model = std::make_shared<const hm::Model>(std::move(baked.value()));
        hm::World w;
        hm::BodyDesc d;
        d.gravity = false;
        d.alpha = 5.0;
        auto body = w.create_body(model, d);
        REQUIRE(body.is_ok());
        REQUIRE(w.add_region_orientation_constraint(*body, 0, Eigen::Vector3d::Zero()).is_ok());
        REQUIRE(w.add_region_orientation_constraint(*body, 1, Eigen::Vector3d(0, 0, 0.05)).is_ok());
        for (int s = 0; s < 300; ++s) REQUIRE(w.step(0.01).is_ok());
        Run r;
        REQUIRE(w.node_positions(*body, r.x).is_ok());
        for (size_t i = 0; i < r.x.size(); ++i) r.maxd = std::max(r.maxd, (r.x[i] - model->rest_positions[i]).norm());
        const auto st = w.stats(*body);
        REQUIRE(st.is_ok());
        r.residual = st->constraint_residual;
        return r;
    };
    // 20 flesh modes: 12 of them are the rigid modes of the two flesh pieces between and beyond
    // the bones, so the vibration modes alone have 8 elastic shapes. (At 40 modes they bend the
    // knee about as well: 1.62 vs 1.73 mm from the full answer.) One constrained node per
    // interface piece in all three (the default for these modes and four pieces:
    // round(0.55 k / (6 p)) = 1), so that only the flesh basis differs.
    auto scene = [](int modes, bool attach, bool all) {
        auto s = knee_scene(modes, attach);
        s.regions.back().all_modes = all;
        s.max_constrained_nodes = 1;
        return s;
    };
    const Run ref = run(scene(0, false, true)), on = run(scene(20, true, false)), off = run(scene(20, false, false));
    auto error = [&](const Run& r) {
        double e = 0;
        for (size_t i = 0; i < r.x.size(); ++i) e = std::max(e, (r.x[i] - ref.x[i]).norm());
        return e;
    };
    const double e_on = error(on), e_off = error(off);
    MESSAGE("knee, max node displacement: full " << ref.maxd << " m, 20 modes with attachment modes " << on.maxd
                                                << ", without " << off.maxd << "; max distance to the full answer: with "
                                                << e_on << " m, without " << e_off << " m; residuals " << on.residual
                                                << ", " << off.residual);
    CHECK(ref.maxd < 0.05 * 0.7);  // the end swings about the knee (0.6 m lever plus the knee's bend), no more
    CHECK(on.residual < 1e-6);
    CHECK(on.maxd < 0.05 * 0.7);
    // Measured: 1.93 mm with attachment modes, 12.1 mm without (6.3x), and without them the
    // drive is not met (residual 0.035 rad): the vibration modes cannot bend the knee locally.
    CHECK(e_on < 3e-3);
    CHECK(e_off > 4 * e_on);
}

TEST_CASE("attachment modes: on by default, 6 per rigid neighbour; the scene key is checked") {
    const auto mesh = hmtest::box_mesh(24, 2, 2, 1.2, 0.1, 0.1);
    const auto two = knee_scene(30, true);
    auto one = two;
    one.regions.erase(one.regions.begin() + 1);  // bone2 becomes flesh ("rest")
    auto off = two, one_off = one;
    off.attachment_modes = one_off.attachment_modes = false;
    CHECK(hm::SceneDesc{}.attachment_modes);
    auto flesh_modes = [&](const hm::SceneDesc& s) {
        auto m = hm::bake(mesh, nullptr, s);
        REQUIRE_MESSAGE(m.is_ok(), m.message());
        return region(*m, "flesh").modes();
    };
    CHECK(flesh_modes(two) == flesh_modes(off) + 12);
    CHECK(flesh_modes(one) == flesh_modes(one_off) + 6);

    const char* base = R"({"mesh": "m.node", "materials": {"m": {"E": 1e5, "nu": 0.3, "rho": 1000}},
        "regions": [{"name": "a", "kind": "deformable", "material": "m"}], "interface": {"attachment_modes": %s}})";
    auto parse = [&](const char* v) {
        char buf[512];
        std::snprintf(buf, sizeof buf, base, v);
        return hm::parse_scene(buf, ".", "s.json");
    };
    REQUIRE(parse("true").is_ok());
    CHECK(parse("true")->attachment_modes);
    CHECK(!parse("false")->attachment_modes);
    const auto bad = parse("\"sometimes\"");
    REQUIRE(!bad.is_ok());
    CHECK(bad.message().find("interface.attachment_modes") != std::string::npos);
    CHECK(!parse("3").is_ok());
}
