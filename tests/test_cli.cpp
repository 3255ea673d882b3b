// The hybridmodal tool, end to end: bake, info --json, simulate, error exits.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "test_util.hpp"
#include "tool_runner.hpp"

namespace {
using hmtest::run_tool;
using hmtest::tmp_path;

constexpr double kPi = 3.14159265358979323846;

// scenes/bar_cantilever.json at one recorded frame: the anchored nodes are exactly at rest
// and the free end has sagged as Euler-Bernoulli beam theory says, for the model's own
// bending stiffness.
//
// The scene: a 1.0 x 0.2 x 0.2 m rubber bar (E 1e6 Pa, rho 1100 kg/m^3) along x, clamped
// at x = -0.5, from rest at t = 0 under gravity (q = rho g A = 431.6 N/m) and 1 N down on
// each of the 19 nodes with x >= 0.45 (P = 19 N), undamped, backward Euler, dt 0.01 s.
// Euler-Bernoulli (docs/BEAM.md) gives a static tip deflection q L^4 / (8 EI) + P L^3 / (3 EI)
// = 0.405 + 0.048 m and f1 = (1.8751^2 / 2 pi) sqrt(EI / (rho A L^4)) = 0.974 Hz. bar1 is a
// coarse mesh (one tet across the section), and linear tets lock in bending (docs/BEAM.md:
// too stiff): its first y-bending mode is 1.40 Hz, an effective EI 2.07x the beam's. So
// the expected sag uses EI_eff = rho A L^4 omega_y^2 / 1.8751^4, with omega_y the model's
// y-bending frequency, and the first beam mode only: it carries 101.3% of the static tip
// deflection under a uniform load and 97.1% under an end load (tip of phi_1 = 2, its integral
// 0.7830, its square's 1). A step load on that one mode, integrated with backward Euler at
// the scene's dt, gives x(t) (x_static (1 - cos omega t), numerically damped) by the
// recurrence below. The band (+-25%) covers what this leaves out: higher modes (a few % of
// the static deflection, oscillating), the end load's nodes spread over x in [0.45, 0.5], and
// modal warping at a sag of ~35% of the length (the end moves on an arc). Measured at
// t = 0.3 s: sag 0.352 m against 0.393 m predicted (-10%); 0.452 m is the static
// Euler-Bernoulli deflection with the beam's own EI, 0.221 m with EI_eff.
void check_cantilever_sag(const std::string& model_path, const nlohmann::json& frame) {
    auto m = hm::load_model(model_path);
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    REQUIRE(m->regions.size() == 1);
    const auto& R = m->regions[0];
    const auto& P = frame["positions"];
    REQUIRE(P.size() == m->rest_positions.size());
    auto pos = [&](size_t i) { return Eigen::Vector3d(P[i][0].get<double>(), P[i][1].get<double>(), P[i][2].get<double>()); };
    // Anchored nodes: exactly at rest (their rows of Phi are zero; warping keeps 0 at 0).
    int anchored = 0;
    double worst_anchor = 0;
    for (int i = 0; i < R.local_nodes(); ++i)
        if (R.anchored[i]) {
            ++anchored;
            worst_anchor = std::max(worst_anchor, (pos(R.nodes[i]) - m->rest_positions[R.nodes[i]]).norm());
        }
    CHECK(anchored == 17);  // the x = -0.5 end face of bar1
    CHECK(worst_anchor <= 1e-12);
    // The model's y-bending frequency: the lowest mode with > 2% effective mass in y.
    const double mtot = R.node_mass.sum();
    double omega_y = 0;
    for (int j = R.rigid_modes; j < R.modes() && omega_y == 0; ++j) {
        double py = 0;
        for (int i = 0; i < R.local_nodes(); ++i) py += R.node_mass[i] * R.phi(3 * i + 1, j);
        if (py * py / mtot > 0.02) omega_y = std::sqrt(R.eigenvalues[j]);
    }
    REQUIRE(omega_y > 0);
    const double E = 1e6, rho = 1100, g = 9.81, L = 1.0, a = 0.2, A = a * a, I = a * a * a * a / 12;
    const double q = rho * g * A, Pend = 19 * 1.0, beta = 1.8751040687;
    const double f_eb = beta * beta / (2 * kPi) * std::sqrt(E * I / (rho * A * L * L * L * L));
    const double EI_eff = rho * A * std::pow(L, 4) * omega_y * omega_y / std::pow(beta, 4);
    const double static_eb = q * std::pow(L, 4) / (8 * E * I) + Pend * std::pow(L, 3) / (3 * E * I);
    const double static1 = 1.01339 * q * std::pow(L, 4) / (8 * EI_eff) + 0.97069 * Pend * std::pow(L, 3) / (3 * EI_eff);
    // Backward Euler on x'' = omega^2 (x_s - x) from rest, to the frame's time.
    const double dt = 0.01, t = frame["t"].get<double>();
    const int steps = static_cast<int>(std::lround(t / dt));
    double x = 0, v = 0;
    for (int n = 0; n < steps; ++n) {
        // (x1 - x) / dt = v1, (v1 - v) / dt = omega^2 (x_s - x1)
        const double w2 = omega_y * omega_y;
        const double x1 = (x + dt * v + dt * dt * w2 * static1) / (1 + dt * dt * w2);
        v = (x1 - x) / dt;
        x = x1;
    }
    // Measured sag: the mean downward displacement of the end-face nodes (x = 0.5).
    double sag = 0;
    int tip = 0;
    for (size_t i = 0; i < m->rest_positions.size(); ++i)
        if (m->rest_positions[i].x() > 0.5 - 1e-9) {
            sag -= pos(i).y() - m->rest_positions[i].y();
            ++tip;
        }
    REQUIRE(tip > 0);
    sag /= tip;
    MESSAGE("bar_cantilever at t = " << t << " s: end sag " << sag << " m; one-mode beam prediction " << x
                                     << " m (model f_y " << omega_y / (2 * kPi) << " Hz vs Euler-Bernoulli " << f_eb
                                     << " Hz, EI_eff " << EI_eff << " vs " << E * I << "; static " << static1
                                     << " m, Euler-Bernoulli static with the beam's EI " << static_eb << " m)");
    // The model's own stiffness is that of linear tets: above Euler-Bernoulli (measured 1.44x;
    // 20x2x2 cells give +21%, docs/BEAM.md, and this mesh is coarser), not wildly so.
    CHECK(omega_y / (2 * kPi) > 1.0 * f_eb);
    CHECK(omega_y / (2 * kPi) < 1.6 * f_eb);
    CHECK(sag > 0.75 * x);
    CHECK(sag < 1.25 * x);
}
}  // namespace

TEST_CASE("cli: bake a scene, info --json has the documented keys") {
    const std::string model = tmp_path("hm_cli_cantilever.hmodel");
    auto b = run_tool("bake " + std::string(HM_SCENE_DIR) + "/bar_cantilever.json -o " + model + " -q");
    REQUIRE_MESSAGE(b.status == 0, b.out);
    auto i = run_tool("info " + model + " --json");
    REQUIRE_MESSAGE(i.status == 0, i.out);
    const auto j = nlohmann::json::parse(i.out);
    REQUIRE(j["regions"].size() == 1);
    for (const char* k : {"name", "kind", "nodes", "tets", "eigenvalues"}) CHECK(j["regions"][0].contains(k));
    CHECK(j["regions"][0]["eigenvalues"].size() == 20);
    CHECK(j.contains("interfaces"));
    CHECK(j.contains("bake_seconds"));
    CHECK(j["nodes"] == 152);
    auto s = run_tool("simulate " + std::string(HM_SCENE_DIR) + "/bar_cantilever.json --model " + model +
                  " --frames 30 --out " + tmp_path("hm_traj.json") + " --every 10");
    REQUIRE_MESSAGE(s.status == 0, s.out);
    const auto sj = nlohmann::json::parse(s.out.substr(s.out.find('{')));
    CHECK(sj["frames"] == 30);
    for (const char* k : {"step_ms", "max_boundary_deviation", "max_rigid_distortion", "final_energy"}) CHECK(sj.contains(k));
    std::ifstream f(tmp_path("hm_traj.json"));
    const auto tj = nlohmann::json::parse(f);
    CHECK(tj["nodes"] == 152);
    CHECK(tj["frames"].size() == 3);
    CHECK(tj["frames"][2]["positions"].size() == 152);
    CHECK(tj["frames"][2]["frame"] == 30);  // the frame number (not overwritten by the body's frame)
    CHECK(tj["frames"][2]["t"].get<double>() == doctest::Approx(0.3));
    CHECK(tj["frames"][2]["body_frame"].contains("position"));
    check_cantilever_sag(model, tj["frames"][2]);
}

TEST_CASE("cli: bake a bare mesh with anchor boxes; hybrid scene simulate reports boundary figures") {
    const std::string model = tmp_path("hm_cli_bare.hmodel");
    auto b = run_tool("bake " + std::string(HM_MESH_DATA) + "/bar1.node --E 1e6 --nu 0.3 --rho 1000 --modes 12 "
                  "--anchor-box -0.51 -1 -1 -0.49 1 1 --anchor-box 0.49 -1 -1 0.51 1 1 -q -o " + model);
    REQUIRE_MESSAGE(b.status == 0, b.out);
    auto i = run_tool("info " + model + " --json");
    const auto j = nlohmann::json::parse(i.out);
    CHECK(j["regions"][0]["rigid_modes"] == 0);
    CHECK(j["regions"][0]["anchored_nodes"] == 17 + 18);
    auto s = run_tool("simulate " + std::string(HM_SCENE_DIR) + "/bar_hybrid.json --frames 20 --integrator newmark --frame-stats every");
    REQUIRE_MESSAGE(s.status == 0, s.out);
    const auto sj = nlohmann::json::parse(s.out.substr(s.out.find('{')));
    CHECK(sj["integrator"] == "newmark");
    CHECK(sj["frame_stats"] == "every");
    CHECK(sj["max_rigid_distortion"].get<double>() < 1e-6);
    CHECK(sj["max_boundary_deviation"].get<double>() < 0.05);
    // The default takes the figures at the recorded frames and the last only: the same run
    // (bit for bit: statistics do not touch the state), maxima over fewer frames.
    auto r = run_tool("simulate " + std::string(HM_SCENE_DIR) + "/bar_hybrid.json --frames 20 --integrator newmark");
    REQUIRE_MESSAGE(r.status == 0, r.out);
    const auto rj = nlohmann::json::parse(r.out.substr(r.out.find('{')));
    CHECK(rj["frame_stats"] == "recorded");
    CHECK(rj["final_energy"]["total"].get<double>() == sj["final_energy"]["total"].get<double>());
    CHECK(rj["max_boundary_deviation"].get<double>() <= sj["max_boundary_deviation"].get<double>());
    CHECK(rj["max_modal_rotation"].get<double>() <= sj["max_modal_rotation"].get<double>());
    CHECK(rj["max_modal_rotation"].get<double>() > 0);
    CHECK(rj.contains("loop_ms_per_frame"));
    CHECK(rj.contains("loop_overhead"));
    CHECK(run_tool("simulate " + std::string(HM_SCENE_DIR) + "/bar_hybrid.json --frames 2 --frame-stats sometimes").status == 2);
}

TEST_CASE("cli: errors exit non-zero with a message, never a signal") {
    auto a = run_tool("bake /nonexistent/x.node --modes 5 -o " + tmp_path("x.hmodel"));
    CHECK(a.status == 1);
    CHECK(a.out.find("/nonexistent/x.node") != std::string::npos);
    auto b = run_tool("info /nonexistent/m.hmodel");
    CHECK(b.status == 1);
    CHECK(b.out.find("cannot open") != std::string::npos);
    const std::string junk = tmp_path("hm_junk.hmodel");
    std::ofstream(junk) << "junk";
    auto c = run_tool("info " + junk);
    CHECK(c.status == 1);
    CHECK(c.out.find("not a hybridmodal model file") != std::string::npos);
    auto d = run_tool("bake " + std::string(HM_MESH_DATA) + "/bar1.node --modes 100000 -q -o " + tmp_path("y.hmodel"));
    CHECK(d.status == 1);
    CHECK(d.out.find("free DOFs") != std::string::npos);
    auto e = run_tool("frobnicate");
    CHECK(e.status == 2);
    // a model that does not match the scene
    const std::string bare = tmp_path("hm_cli_bare2.hmodel");
    REQUIRE(run_tool("bake " + std::string(HM_MESH_DATA) + "/bar1.node --modes 8 -q -o " + bare).status == 0);
    auto f = run_tool("simulate " + std::string(HM_SCENE_DIR) + "/bar_hybrid.json --model " + bare + " --frames 2");
    CHECK(f.status == 1);
    CHECK(f.out.find("does not match") != std::string::npos);
}

TEST_CASE("TetGen and Gmsh (v2, v4) versions of one mesh bake to identical models") {
    hm::SceneDesc scene = hmtest::one_region_scene(1e6, 0.3, 1000, 10);
    scene.materials["bone"] = hm::Material{1e9, 0.3, 2000};
    hm::RegionDesc rig;
    rig.name = "rigid";
    rig.kind = hm::RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = hm::RegionSelect::Type::Attribute;
    rig.select.attribute = 2;
    scene.regions.insert(scene.regions.begin(), rig);
    std::vector<std::vector<uint8_t>> bytes;
    for (const char* f : {"cube.node", "cube_v2.msh", "cube_v4.msh"}) {
        auto mesh = hm::read_tet_mesh(std::string(HM_TEST_DATA) + "/mesh_io/" + f);
        REQUIRE_MESSAGE(mesh.is_ok(), mesh.message());
        auto m = hm::bake(*mesh, nullptr, scene);
        REQUIRE_MESSAGE(m.is_ok(), m.message());
        CHECK(m->regions[0].tets.size() > 0);
        m->info.mesh_source.clear();
        m->info.stage_seconds.clear();
        m->info.total_seconds = 0;
        m->info.warnings.clear();
        bytes.push_back(hm::serialize_model(*m));
    }
    CHECK(bytes[0] == bytes[1]);
    CHECK(bytes[0] == bytes[2]);
}
