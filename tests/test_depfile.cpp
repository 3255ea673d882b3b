// `hybridmodal bake --depfile` (src/cli/depfile.*): the files a scene's bake reads, Make
// escaping, and the written rule; the tool end to end on a scene with a space in its path.
// (The build-system side, hybridmodal_bake() rebaking on a touched mesh under Ninja and
// Makefiles: tests/scripts/check_bake_rebuild.sh, run by scripts/test.sh.)
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli/depfile.cpp"  // NOLINT(bugprone-suspicious-include): the tool's depfile writer, as it runs it
#include "test_util.hpp"
#include "tool_runner.hpp"

namespace {
std::string slurp(const std::filesystem::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}
std::string q(const std::filesystem::path& p) { return "'" + p.string() + "'"; }  // paths with spaces, for the shell
}  // namespace

TEST_CASE("depfile: escaping of spaces, '#' and '$'; other characters kept") {
    CHECK(hm::cli::depfile_escape("/a b/c#d$e.node") == "/a\\ b/c\\#d$$e.node");
    CHECK(hm::cli::depfile_escape("/plain/x-y_z.1.obj") == "/plain/x-y_z.1.obj");
    CHECK(hm::cli::depfile_escape("") == "");
}

TEST_CASE("depfile: a scene's inputs are the scene, the TetGen pair, the surface and mesh colliders, once each") {
    hm::SceneDesc s;
    s.path = "/s/scene.json";
    s.mesh = "/s/m/bar.node";
    s.surface = "/s/m/bar.obj";
    hm::ColliderDesc plane;  // no file
    hm::ColliderDesc mesh;
    mesh.type = hm::ColliderDesc::Type::Mesh;
    mesh.path = "/s/m/ground.stl";
    hm::ColliderDesc again = mesh;  // the same file twice: listed once
    s.colliders = {plane, mesh, again};
    const std::vector<std::string> want{"/s/scene.json", "/s/m/bar.node", "/s/m/bar.ele", "/s/m/bar.obj",
                                        "/s/m/ground.stl"};
    CHECK(hm::cli::scene_input_files(s) == want);

    hm::SceneDesc e;  // in memory, an .ele given: its .node partner; a Gmsh mesh has none
    e.mesh = "/s/m/bar.ele";
    CHECK(hm::cli::scene_input_files(e) == std::vector<std::string>{"/s/m/bar.ele", "/s/m/bar.node"});
    e.mesh = "/s/m/bar.msh";
    CHECK(hm::cli::scene_input_files(e) == std::vector<std::string>{"/s/m/bar.msh"});
    e.mesh = "rel/bar.msh";  // relative: made absolute against the working directory
    CHECK(hm::cli::scene_input_files(e) ==
          std::vector<std::string>{(std::filesystem::current_path() / "rel/bar.msh").lexically_normal().string()});
}

TEST_CASE("depfile: write_depfile writes one rule; an unwritable path is an error naming it and leaves nothing") {
    namespace fs = std::filesystem;
    const fs::path dir = hmtest::unique_temp_dir("hm_depfile_");
    const fs::path d = dir / "x.hmodel.d";
    REQUIRE(hm::cli::write_depfile(d.string(), "/o/x y.hmodel", {"/i/a b.json", "/i/m.node"}).is_ok());
    CHECK(slurp(d) == "/o/x\\ y.hmodel: \\\n  /i/a\\ b.json \\\n  /i/m.node\n");
    const fs::path bad = dir / "no such folder" / "x.d";
    const auto st = hm::cli::write_depfile(bad.string(), "/o/x.hmodel", {"/i/a.json"});
    REQUIRE_FALSE(st.is_ok());
    CHECK(st.message().find(bad.string()) != std::string::npos);
    CHECK_FALSE(fs::exists(bad));
    CHECK_FALSE(fs::exists(dir / "no such folder" / "x.d.tmp"));
    fs::remove_all(dir);
}

TEST_CASE("depfile: `hybridmodal bake --depfile` names the scene, the .node/.ele pair and the surface") {
    if (std::string(HM_TOOL_PATH).empty()) return;  // built without the tool
    namespace fs = std::filesystem;
    const fs::path dir = hmtest::unique_temp_dir("hm_depfile_tool_");
    const fs::path sub = dir / "my meshes";
    fs::create_directories(sub);
    for (const char* f : {"bar1.node", "bar1.ele", "bar1.obj"}) fs::copy_file(fs::path(HM_MESH_DATA) / f, sub / f);
    const fs::path scene = dir / "bar scene.json";
    std::ofstream(scene) << R"({"mesh": "my meshes/bar1.node", "surface": "my meshes/bar1.obj",
      "materials": {"m": {"E": 1e6, "nu": 0.45, "rho": 1000}},
      "regions": [{"name": "bar", "kind": "deformable", "material": "m", "modes": 8, "select": "rest"}]})";
    const fs::path model = dir / "bar.hmodel", dep = dir / "bar.hmodel.d";
    const auto r = hmtest::run_tool("bake " + q(scene) + " -o " + q(model) + " --depfile " + q(dep) + " -q");
    REQUIRE_MESSAGE(r.status == 0, r.out);
    const std::string esc = hm::cli::depfile_escape(dir.string());
    CHECK(slurp(dep) == hm::cli::depfile_escape(model.string()) + ": \\\n  " + esc + "/bar\\ scene.json \\\n  " + esc +
                            "/my\\ meshes/bar1.node \\\n  " + esc + "/my\\ meshes/bar1.ele \\\n  " + esc +
                            "/my\\ meshes/bar1.obj\n");
    // A failed bake writes no depfile (the build system reruns it: no output, no rule).
    const fs::path dep2 = dir / "missing.hmodel.d";
    const auto r2 = hmtest::run_tool("bake " + q(dir / "nope.json") + " -o " + q(dir / "m.hmodel") + " --depfile " +
                                     q(dep2) + " -q");
    CHECK(r2.status == 1);
    CHECK_FALSE(fs::exists(dep2));
    fs::remove_all(dir);
}
