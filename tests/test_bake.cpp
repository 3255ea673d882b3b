// Bake-level checks: eigenpairs against an independent dense solve, rigid modes,
// mass orthonormality, Psi, hybrid regions, interfaces, embedding, bad scenes.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <filesystem>
#include <fstream>

#include "hybridmodal/fem.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {
// Dense generalised eigenvalues of one region (free DOFs), independent of the bake.
Eigen::VectorXd dense_eigenvalues(const TetMesh& mesh, const Material& mat, const std::vector<uint8_t>& anchored,
                                  bool lumped) {
    const std::vector<double> E(mesh.tets.size(), mat.E), nu(mesh.tets.size(), mat.nu), rho(mesh.tets.size(), mat.rho);
    const auto A = fem::assemble(mesh.nodes, mesh.tets, E, nu, rho, lumped);
    std::vector<int> free;
    for (size_t i = 0; i < mesh.nodes.size(); ++i)
        if (anchored.empty() || !anchored[i])
            for (int c = 0; c < 3; ++c) free.push_back(static_cast<int>(3 * i + c));
    const Eigen::MatrixXd K(A.K), M(A.M);
    Eigen::MatrixXd Kf(free.size(), free.size()), Mf(free.size(), free.size());
    for (size_t i = 0; i < free.size(); ++i)
        for (size_t j = 0; j < free.size(); ++j) Kf(i, j) = K(free[i], free[j]), Mf(i, j) = M(free[i], free[j]);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(Kf, Mf);
    return ges.eigenvalues();
}

Eigen::MatrixXd region_mass(const Model& m, int r, bool lumped) {
    const auto& R = m.regions[r];
    std::vector<Eigen::Vector3d> X;
    for (int g : R.nodes) X.push_back(m.rest_positions[g]);
    std::vector<std::array<int32_t, 4>> lt;
    for (int e : R.tets) {
        std::array<int32_t, 4> t{};
        for (int a = 0; a < 4; ++a) t[a] = m.local_index(r, m.tets[e][a]);
        lt.push_back(t);
    }
    const std::vector<double> E(lt.size(), 1.0), nu(lt.size(), 0.3), rho(lt.size(), R.material.rho);
    return Eigen::MatrixXd(fem::assemble(X, lt, E, nu, rho, lumped).M);
}
}  // namespace

TEST_CASE("free-floating body: eigenvalues match a dense solve, six exact rigid modes, Phi^T M Phi = I") {
    const auto mesh = hmtest::box_mesh(5, 2, 2, 1.0, 0.2, 0.2);  // 54 nodes, 162 DOFs: Spectra path
    for (bool lumped : {false, true}) {
        auto scene = hmtest::one_region_scene(1e6, 0.4, 1100, 24);
        scene.lumped_mass = lumped;
        auto model = bake(mesh, nullptr, scene);
        REQUIRE_MESSAGE(model.is_ok(), model.message());
        const auto& R = model->regions[0];
        CHECK(R.rigid_modes == 6);
        const Eigen::VectorXd dense = dense_eigenvalues(mesh, scene.materials["m"], {}, lumped);
        // the dense solve itself has six ~0 eigenvalues below 1e-8 lambda_7
        for (int i = 0; i < 6; ++i) CHECK(std::abs(dense[i]) < 1e-8 * dense[6]);
        for (int i = 0; i < 6; ++i) CHECK(std::abs(R.eigenvalues[i]) < 1e-8 * R.eigenvalues[6]);
        for (int i = 6; i < 24; ++i) {
            CHECK(R.eigenvalues[i] > 0);
            CHECK(std::abs(R.eigenvalues[i] - dense[i]) <= 1e-8 * dense[i]);
        }
        const Eigen::MatrixXd M = region_mass(*model, 0, lumped);
        const Eigen::MatrixXd G = R.phi.transpose() * M * R.phi;
        CHECK((G - Eigen::MatrixXd::Identity(24, 24)).cwiseAbs().maxCoeff() < 1e-10);
    }
}

TEST_CASE("anchored cantilever: eigenvalues match a dense solve; 'all' keeps every mode") {
    const auto mesh = hmtest::box_mesh(6, 2, 2, 1.2, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(5e5, 0.3, 1000, 15);
    Box b;
    b.lo = {-0.01, -1, -1};
    b.hi = {0.01, 1, 1};
    scene.anchors.push_back(b);
    std::vector<uint8_t> anch(mesh.nodes.size());
    for (size_t i = 0; i < mesh.nodes.size(); ++i) anch[i] = b.contains(mesh.nodes[i]);
    auto model = bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    const auto dense = dense_eigenvalues(mesh, scene.materials["m"], anch, false);
    const auto& R = model->regions[0];
    CHECK(R.rigid_modes == 0);
    for (int i = 0; i < 15; ++i) CHECK(std::abs(R.eigenvalues[i] - dense[i]) <= 1e-8 * dense[i]);
    int anchored = 0;
    for (size_t i = 0; i < R.nodes.size(); ++i)
        if (R.anchored[i]) {
            ++anchored;
            CHECK(R.phi.middleRows(3 * i, 3).norm() == 0.0);
        }
    CHECK(anchored == 9);  // the x = 0 face of 6 x 2 x 2 cells: not vacuous

    scene.regions[0].all_modes = true;
    auto all = bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(all.is_ok(), all.message());
    CHECK(all->regions[0].modes() == dense.size());
    CHECK((all->regions[0].eigenvalues - dense).cwiseAbs().maxCoeff() <= 1e-8 * dense.maxCoeff());
}

TEST_CASE("Psi maps an exact small rigid rotation to w at every node") {
    const auto mesh = hmtest::box_mesh(4, 2, 2, 0.8, 0.2, 0.3);
    auto model = bake(mesh, nullptr, hmtest::one_region_scene(1e6, 0.3, 1000, 12));
    REQUIRE(model.is_ok());
    const auto& R = model->regions[0];
    const Eigen::MatrixXd M = region_mass(*model, 0, false);
    auto g = hmtest::rng();
    std::normal_distribution<double> n(0, 1e-3);
    const Eigen::Vector3d w(n(g), n(g), n(g)), t(n(g), n(g), n(g));
    Eigen::VectorXd u(R.phi.rows());
    for (int i = 0; i < R.local_nodes(); ++i) u.segment<3>(3 * i) = t + w.cross(model->rest_positions[R.nodes[i]]);
    const Eigen::VectorXd q = R.phi.transpose() * (M * u);  // modal coordinates of u
    CHECK((R.phi * q - u).norm() < 1e-12 * u.norm());        // u lies in the span (rigid modes)
    const Eigen::VectorXd wq = R.psi * q;
    for (int i = 0; i < R.local_nodes(); ++i) CHECK((wq.segment<3>(3 * i) - w).norm() < 1e-12 * w.norm());
}

TEST_CASE("hybrid bake: rigid region basis, interface detection and the constrained-node cap") {
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    auto scene = hmtest::one_region_scene(1e6, 0.45, 1100, 30);
    scene.materials["bone"] = Material{1e9, 0.3, 2000};
    RegionDesc rig;
    rig.name = "handle";
    rig.kind = RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = RegionSelect::Type::Box;
    rig.select.box.lo = {0.75, -1, -1};
    rig.select.box.hi = {2, 1, 1};
    scene.regions.insert(scene.regions.begin(), rig);
    scene.regions[1].select.type = RegionSelect::Type::Rest;
    for (int cap : {0, 1, 3, 100}) {
        scene.max_constrained_nodes = cap;
        auto model = bake(mesh, nullptr, scene);
        REQUIRE_MESSAGE(model.is_ok(), model.message());
        REQUIRE(model->regions.size() == 2);
        const auto& H = model->regions[0];
        CHECK(H.kind == RegionKind::Rigid);
        CHECK(H.modes() == 6);
        CHECK(H.eigenvalues.norm() == 0.0);
        const Eigen::MatrixXd M = region_mass(*model, 0, false);
        CHECK((H.phi.transpose() * M * H.phi - Eigen::MatrixXd::Identity(6, 6)).cwiseAbs().maxCoeff() < 1e-10);
        // Psi of a rigid region: the same rotation at every node
        for (int i = 1; i < H.local_nodes(); ++i) CHECK((H.psi.middleRows(3 * i, 3) - H.psi.topRows(3)).norm() == 0.0);
        REQUIRE(model->interfaces.size() == 1);
        const auto& I = model->interfaces[0];
        CHECK(I.nodes.size() == 9);  // the x = 0.75 plane of a 2x2 cross-section
        CHECK(static_cast<int>(I.constrained.size()) == std::min<int>(cap, 9));
        CHECK(model->floating);
        CHECK(model->boundary_rank - 6 <= 6 * static_cast<int>(I.constrained.size()));
        if (cap == 100) CHECK(model->boundary_rank - 6 < 6 * 9);  // redundant rows removed (rank-revealing)
    }
}

TEST_CASE("render-surface embedding reproduces the rest positions") {
    const auto mesh = hmtest::box_mesh(4, 2, 2, 1.0, 0.5, 0.5);
    SurfaceMesh s;
    auto g = hmtest::rng();
    std::uniform_real_distribution<double> u(-0.1, 1.1);
    for (int i = 0; i < 200; ++i) s.vertices.emplace_back(u(g), 0.5 * u(g), 0.5 * u(g));
    for (int i = 0; i + 2 < 200; i += 3) s.triangles.push_back({i, i + 1, i + 2});
    auto model = bake(mesh, &s, hmtest::one_region_scene(1e6, 0.3, 1000, 10));
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    const auto& emb = model->render.embedding;
    for (size_t v = 0; v < s.vertices.size(); ++v) {
        Eigen::Vector3d x = Eigen::Vector3d::Zero();
        double wsum = 0;
        for (int j = 0; j < 4; ++j) {
            x += emb[v].weight[j] * model->rest_positions[model->regions[0].nodes[model->copy_local[emb[v].copy[j]]]];
            wsum += emb[v].weight[j];
        }
        CHECK((x - s.vertices[v]).norm() < 1e-12);
        CHECK(wsum == doctest::Approx(1.0));
        const bool inside = (s.vertices[v].array() >= 0).all() && (s.vertices[v].array() <= Eigen::Array3d(1, .5, .5)).all();
        if (inside) CHECK(emb[v].distance == 0.0);
        else CHECK(emb[v].distance > 0.0);
    }
}

TEST_CASE("bake rejects bad scenes with messages that say where") {
    const auto mesh = hmtest::box_mesh(2, 1, 1, 1.0, 0.5, 0.5);
    SUBCASE("more modes than DOFs") {
        auto r = bake(mesh, nullptr, hmtest::one_region_scene(1e6, 0.3, 1000, 1000));
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("free DOFs") != std::string::npos);
        CHECK(r.message().find("'body'") != std::string::npos);
    }
    SUBCASE("tet in no region") {
        auto sc = hmtest::one_region_scene(1e6, 0.3, 1000, 6);
        sc.regions[0].select.type = RegionSelect::Type::Box;
        sc.regions[0].select.box.hi = {0.5, 1, 1};
        auto r = bake(mesh, nullptr, sc);
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("in no region") != std::string::npos);
    }
    SUBCASE("tet selected twice") {
        auto sc = hmtest::one_region_scene(1e6, 0.3, 1000, 6);
        sc.regions[0].select.type = RegionSelect::Type::Box;
        sc.regions[0].select.box = {{-1, -1, -1}, {2, 2, 2}};
        sc.regions.push_back(sc.regions[0]);
        sc.regions[1].name = "again";
        auto r = bake(mesh, nullptr, sc);
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("both region") != std::string::npos);
    }
    SUBCASE("unknown material") {
        auto sc = hmtest::one_region_scene(1e6, 0.3, 1000, 6);
        sc.regions[0].material = "steel";
        auto r = bake(mesh, nullptr, sc);
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("unknown material 'steel'") != std::string::npos);
    }
    SUBCASE("fewer modes than rigid modes") {
        auto r = bake(mesh, nullptr, hmtest::one_region_scene(1e6, 0.3, 1000, 3));
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("rigid-body modes") != std::string::npos);
    }
}

TEST_CASE("two disconnected pieces: a warning and six rigid modes each") {
    auto a = hmtest::box_mesh(2, 1, 1, 1.0, 0.5, 0.5);
    const auto b = hmtest::box_mesh(2, 1, 1, 1.0, 0.5, 0.5);
    const int off = static_cast<int>(a.nodes.size());
    for (auto p : b.nodes) a.nodes.push_back(p + Eigen::Vector3d(0, 0, 2));
    for (auto t : b.tets) a.tets.push_back({t[0] + off, t[1] + off, t[2] + off, t[3] + off});
    a.tet_attribute.assign(a.tets.size(), 0);
    auto model = bake(a, nullptr, hmtest::one_region_scene(1e6, 0.3, 1000, 16));
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    CHECK(model->regions[0].rigid_modes == 12);
    for (int i = 12; i < 16; ++i) CHECK(model->regions[0].eigenvalues[i] > 0);
    bool warned = false;
    for (const auto& w : model->info.warnings) warned |= w.find("disconnected") != std::string::npos;
    CHECK(warned);
}

TEST_CASE("shipped bar1 bakes from TetGen files") {
    auto mesh = read_tet_mesh(hmtest::path_in(HM_MESH_DATA, "bar1.node"));
    REQUIRE_MESSAGE(mesh.is_ok(), mesh.message());
    auto model = bake(*mesh, nullptr, hmtest::one_region_scene(1e6, 0.45, 1100, 20));
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    CHECK(model->rest_positions.size() == 152);
    CHECK(model->render.triangles.size() == 292);
    CHECK(model->regions[0].eigenvalues[6] > 0);
}

TEST_CASE("bake_scene: an STL render surface is welded, unless the scene says \"surface_weld\": false") {
    // A box inside bar1 (x in [-0.5, 0.5], y and z in [-0.1, 0.1]) as an ASCII STL: 12 triangles, 8 corners.
    const std::filesystem::path dir = hmtest::unique_temp_dir("hm_bake_weld_");
    const double c[8][3] = {{-0.4, -0.08, -0.08}, {0.4, -0.08, -0.08}, {-0.4, 0.08, -0.08}, {0.4, 0.08, -0.08},
                            {-0.4, -0.08, 0.08},  {0.4, -0.08, 0.08},  {-0.4, 0.08, 0.08},  {0.4, 0.08, 0.08}};
    const int f[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                          {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
    {
        std::ofstream stl(dir / "box.stl");
        stl << "solid box\n";
        for (const auto& t : f) {
            stl << "facet normal 0 0 0\nouter loop\n";
            for (int k = 0; k < 3; ++k) stl << "vertex " << c[t[k]][0] << " " << c[t[k]][1] << " " << c[t[k]][2] << "\n";
            stl << "endloop\nendfacet\n";
        }
        stl << "endsolid box\n";
    }
    auto render_vertices = [&](const std::string& weld_key) {
        const auto path = (dir / "s.json").string();
        std::ofstream(path) << "{\"mesh\": \"" << hmtest::path_in(HM_MESH_DATA, "bar1.node")
                            << "\", \"surface\": \"box.stl\"" << weld_key
                            << ", \"materials\": {\"m\": {\"E\": 1e6, \"nu\": 0.4, \"rho\": 1000}},"
                               " \"regions\": [{\"name\": \"bar\", \"kind\": \"deformable\", \"material\": \"m\", \"modes\": 8}]}";
        auto scene = load_scene(path);
        REQUIRE_MESSAGE(scene.is_ok(), scene.message());
        auto model = bake_scene(*scene);
        REQUIRE_MESSAGE(model.is_ok(), model.message());
        CHECK(model->render.triangles.size() == 12);
        return model->render.rest.size();
    };
    const auto by_default = render_vertices(""), welded = render_vertices(", \"surface_weld\": true"),
               kept = render_vertices(", \"surface_weld\": false");
    CHECK(by_default == 8);
    CHECK(welded == 8);
    CHECK(kept == 36);  // 3 per triangle, as the file lists them
    std::filesystem::remove_all(dir);
}
