// The hybridmodal tool, end to end: bake, info --json, simulate, error exits.
#include <doctest/doctest.h>

#include <array>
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
    // the anchored end stays put, the tip sags under gravity
    CHECK(tj["frames"][2]["positions"][0][1].get<double>() < 0.2);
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
    auto s = run_tool("simulate " + std::string(HM_SCENE_DIR) + "/bar_hybrid.json --frames 20 --integrator newmark");
    REQUIRE_MESSAGE(s.status == 0, s.out);
    const auto sj = nlohmann::json::parse(s.out.substr(s.out.find('{')));
    CHECK(sj["integrator"] == "newmark");
    CHECK(sj["max_rigid_distortion"].get<double>() < 1e-6);
    CHECK(sj["max_boundary_deviation"].get<double>() < 0.05);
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
