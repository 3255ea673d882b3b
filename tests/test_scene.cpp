// Tests for the scene file parser (src/scene/scene_json.cpp, docs/SCENE.md).
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/world.hpp"
#include "test_util.hpp"

using hm::SceneDesc;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const char* const kFullScene = R"({
  "mesh": "meshes/bar.msh",
  "surface": "/abs/bar.obj",
  "surface_weld": false,
  "materials": {"rubber": {"E": 2e6, "nu": 0.45, "rho": 1100}, "bone": {"rho": 2000}},
  "mass": "lumped",
  "regions": [
    {"name": "flesh", "kind": "deformable", "material": "rubber", "modes": 50, "select": "rest"},
    {"name": "jaw", "kind": "rigid", "material": "bone", "select": {"attribute": 2}},
    {"name": "tip", "kind": "deformable", "material": "rubber", "modes": "all",
     "select": {"box": [[0.4, -1, -1], [0.5, 1, 1]]}}
  ],
  "anchors": [{"box": [[-0.51, -0.11, -0.11], [-0.49, 0.11, 0.11]]}],
  "interface": {"max_constrained_nodes": 2},
  "simulation": {"dt": 0.005, "integrator": "newmark", "damping": {"alpha": 0.1, "beta": 0.002},
                 "gravity": [0, 0, -9.8], "warping": false},
  "actions": [
    {"type": "force", "box": [[0.45, -0.11, -0.11], [0.51, 0.11, 0.11]], "force": [0, -2, 0.5],
     "start": 0.25, "end": 1.5},
    {"type": "drag", "near": [0.5, 0, 0], "keys": [[0, 0.5, 0, 0], [1, 0.5, 0.2, 0]], "soft": true,
     "stiffness": 1000},
    {"type": "orient", "region": "jaw", "keys": [[0, 0, 0, 0], [2, 1.5, 0, 0]]}
  ],
  "initial": {"position": [1, 2, 3], "rotation": [0.1, 0.2, 0.3], "velocity": [1, 3, 0],
              "angular_velocity": [0, 2, 1]}
})";

const char* const kMinimalScene = R"({
  "mesh": "bar.node",
  "materials": {"rubber": {"E": 1e6, "nu": 0.45, "rho": 1100}},
  "regions": [{"name": "bar", "kind": "deformable", "material": "rubber"}]
})";

hm::Result<SceneDesc> parse(const std::string& text) {
    return hm::parse_scene(text, "/base/dir", "scene.json");
}

json full() { return json::parse(kFullScene); }

/// `j` with the value at JSON pointer `ptr` replaced.
json with(json j, const std::string& ptr, json value) {
    j[json::json_pointer(ptr)] = std::move(value);
    return j;
}

/// `j` without the value at JSON pointer `ptr`.
json without(json j, const std::string& ptr) {
    const json::json_pointer p(ptr);
    json& parent = j.at(p.parent_pointer());
    if (parent.is_array())
        parent.erase(static_cast<size_t>(std::stoul(p.back())));
    else
        parent.erase(p.back());
    return j;
}

bool one_line(const std::string& s) {
    return s.find('\n') == std::string::npos && s.find('\r') == std::string::npos;
}

/// Parses `text`, expects an error that starts with the source name, is one line
/// and contains every one of `parts`.
void expect_text_error(const std::string& text, const std::vector<std::string>& parts) {
    const auto r = parse(text);
    REQUIRE_MESSAGE(!r.is_ok(), "parsed but expected an error with: " << parts.front());
    const std::string& m = r.message();
    CHECK_MESSAGE(m.rfind("scene.json", 0) == 0, m);
    CHECK_MESSAGE(one_line(m), m);
    for (const auto& p : parts)
        CHECK_MESSAGE(m.find(p) != std::string::npos, "message '" << m << "' lacks '" << p << "'");
}
void expect_error(const json& j, const std::vector<std::string>& parts) {
    expect_text_error(j.dump(), parts);
}

bool finite3(const Eigen::Vector3d& v) { return v.allFinite(); }
bool valid_box(const hm::Box& b) {
    return finite3(b.lo) && finite3(b.hi) && (b.lo.array() <= b.hi.array()).all();
}

/// What any successfully parsed scene must satisfy.
void check_invariants(const SceneDesc& s) {
    CHECK(!s.mesh.empty());
    REQUIRE(!s.regions.empty());
    for (const auto& [name, m] : s.materials) {
        CHECK(!name.empty());
        CHECK((std::isfinite(m.E) && m.E > 0));
        CHECK((m.nu >= 0 && m.nu < 0.5));
        CHECK((std::isfinite(m.rho) && m.rho > 0));
    }
    std::set<std::string> names;
    for (const auto& r : s.regions) {
        CHECK(!r.name.empty());
        CHECK(names.insert(r.name).second);
        CHECK(s.materials.count(r.material) == 1);
        CHECK(r.modes > 0);
        if (r.select.type == hm::RegionSelect::Type::Box) CHECK(valid_box(r.select.box));
    }
    for (const auto& b : s.anchors) CHECK(valid_box(b));
    CHECK((s.max_constrained_nodes == -1 || s.max_constrained_nodes > 0));
    CHECK((std::isfinite(s.simulation.dt) && s.simulation.dt > 0));
    CHECK((s.simulation.alpha >= 0 && s.simulation.beta >= 0));
    CHECK(finite3(s.simulation.gravity));
    for (const auto& a : s.actions) {
        CHECK(a.end >= a.start);
        if (a.type == hm::ActionDesc::Type::Force) CHECK(valid_box(a.box));
        if (a.type != hm::ActionDesc::Type::Force) CHECK(!a.keys.empty());
        for (size_t i = 0; i < a.keys.size(); ++i) {
            for (const double x : a.keys[i]) CHECK(std::isfinite(x));
            if (i > 0) CHECK(a.keys[i][0] >= a.keys[i - 1][0]);
        }
        if (a.type == hm::ActionDesc::Type::Orient)
            CHECK(std::any_of(s.regions.begin(), s.regions.end(),
                              [&](const auto& r) { return r.name == a.region; }));
    }
    CHECK(finite3(s.initial.velocity));
    CHECK(finite3(s.initial.angular_velocity));
}

std::string temp_dir() {
    return hmtest::unique_temp_dir("hm_test_scene_").string();
}

}  // namespace

TEST_CASE("scene: a full scene round-trips every field") {
    const auto r = parse(kFullScene);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    const SceneDesc& s = *r;
    CHECK(s.path.empty());
    CHECK(s.mesh == "/base/dir/meshes/bar.msh");
    CHECK(s.surface == "/abs/bar.obj");
    CHECK_FALSE(s.surface_weld);
    REQUIRE(s.materials.size() == 2);
    CHECK(s.materials.at("rubber").E == 2e6);
    CHECK(s.materials.at("rubber").nu == 0.45);
    CHECK(s.materials.at("rubber").rho == 1100);
    CHECK(s.materials.at("bone").rho == 2000);
    CHECK(s.lumped_mass);

    REQUIRE(s.regions.size() == 3);
    CHECK(s.regions[0].name == "flesh");
    CHECK(s.regions[0].kind == hm::RegionKind::Deformable);
    CHECK(s.regions[0].material == "rubber");
    CHECK(s.regions[0].modes == 50);
    CHECK(!s.regions[0].all_modes);
    CHECK(s.regions[0].select.type == hm::RegionSelect::Type::Rest);
    CHECK(s.regions[1].name == "jaw");
    CHECK(s.regions[1].kind == hm::RegionKind::Rigid);
    CHECK(s.regions[1].material == "bone");
    CHECK(s.regions[1].select.type == hm::RegionSelect::Type::Attribute);
    CHECK(s.regions[1].select.attribute == 2);
    CHECK(s.regions[2].all_modes);
    CHECK(s.regions[2].select.type == hm::RegionSelect::Type::Box);
    CHECK(s.regions[2].select.box.lo == Eigen::Vector3d(0.4, -1, -1));
    CHECK(s.regions[2].select.box.hi == Eigen::Vector3d(0.5, 1, 1));

    REQUIRE(s.anchors.size() == 1);
    CHECK(s.anchors[0].lo == Eigen::Vector3d(-0.51, -0.11, -0.11));
    CHECK(s.anchors[0].hi == Eigen::Vector3d(-0.49, 0.11, 0.11));
    CHECK(s.max_constrained_nodes == 2);

    CHECK(s.simulation.dt == 0.005);
    CHECK(s.simulation.integrator == hm::Integrator::Newmark);
    CHECK(s.simulation.alpha == 0.1);
    CHECK(s.simulation.beta == 0.002);
    CHECK(s.simulation.gravity == Eigen::Vector3d(0, 0, -9.8));
    CHECK(!s.simulation.warping);

    REQUIRE(s.actions.size() == 3);
    const auto& f = s.actions[0];
    CHECK(f.type == hm::ActionDesc::Type::Force);
    CHECK(f.box.lo == Eigen::Vector3d(0.45, -0.11, -0.11));
    CHECK(f.box.hi == Eigen::Vector3d(0.51, 0.11, 0.11));
    CHECK(f.force == Eigen::Vector3d(0, -2, 0.5));
    CHECK(f.start == 0.25);
    CHECK(f.end == 1.5);
    const auto& d = s.actions[1];
    CHECK(d.type == hm::ActionDesc::Type::Drag);
    CHECK(d.near == Eigen::Vector3d(0.5, 0, 0));
    REQUIRE(d.keys.size() == 2);
    CHECK(d.keys[1] == std::array<double, 4>{1, 0.5, 0.2, 0});
    CHECK(d.soft);
    CHECK(d.stiffness == 1000);
    const auto& o = s.actions[2];
    CHECK(o.type == hm::ActionDesc::Type::Orient);
    CHECK(o.region == "jaw");
    REQUIRE(o.keys.size() == 2);
    CHECK(o.keys[1] == std::array<double, 4>{2, 1.5, 0, 0});

    REQUIRE(s.initial.position.has_value());
    CHECK(*s.initial.position == Eigen::Vector3d(1, 2, 3));
    CHECK(s.initial.rotation == Eigen::Vector3d(0.1, 0.2, 0.3));
    CHECK(s.initial.velocity == Eigen::Vector3d(1, 3, 0));
    CHECK(s.initial.angular_velocity == Eigen::Vector3d(0, 2, 1));
    check_invariants(s);
}

TEST_CASE("scene: defaults") {
    const auto r = parse(kMinimalScene);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    const SceneDesc& s = *r;
    CHECK(s.mesh == "/base/dir/bar.node");
    CHECK(s.surface.empty());
    CHECK(s.surface_weld);  // default: weld
    CHECK(!s.lumped_mass);
    REQUIRE(s.regions.size() == 1);
    CHECK(s.regions[0].modes == 20);
    CHECK(!s.regions[0].all_modes);
    CHECK(s.regions[0].select.type == hm::RegionSelect::Type::Rest);
    CHECK(s.anchors.empty());
    CHECK(s.max_constrained_nodes == -1);
    CHECK(s.simulation.dt == 0.01);
    CHECK(s.simulation.integrator == hm::Integrator::BackwardEuler);
    CHECK(s.simulation.alpha == 0);
    CHECK(s.simulation.beta == 0);
    CHECK(s.simulation.gravity == Eigen::Vector3d(0, -9.81, 0));
    CHECK(s.simulation.warping);
    CHECK(s.actions.empty());
    CHECK(!s.initial.position.has_value());
    CHECK(s.initial.velocity == Eigen::Vector3d::Zero());
    CHECK(s.initial.angular_velocity == Eigen::Vector3d::Zero());

    // Explicit defaults and the small forms.
    json j = json::parse(kMinimalScene);
    j["mass"] = "consistent";
    j["regions"][0]["modes"] = 7.0;  // an integral float is an integer
    j["materials"]["bone"] = {{"rho", 2000}};
    j["regions"].push_back({{"name", "jaw"}, {"kind", "rigid"}, {"material", "bone"}});
    j["actions"] = json::array({{{"type", "force"}, {"box", {{0, 0, 0}, {0, 0, 0}}}, {"force", {1, 2, 3}}},
                                {{"type", "drag"}, {"near", {0, 0, 0}}, {"keys", {{0, 1, 2, 3}}}}});
    j["anchors"] = json::array();
    j["simulation"] = json::object();
    j["interface"] = json::object();
    j["initial"] = json::object();
    const auto r2 = parse(j.dump());
    REQUIRE_MESSAGE(r2.is_ok(), r2.message());
    CHECK(!r2->lumped_mass);
    CHECK(r2->regions[0].modes == 7);
    CHECK(r2->regions[1].kind == hm::RegionKind::Rigid);
    CHECK(r2->regions[1].select.type == hm::RegionSelect::Type::Rest);
    const auto& f = r2->actions[0];
    CHECK(f.start == 0);
    CHECK(f.end >= 1e300);
    const auto& d = r2->actions[1];
    CHECK(!d.soft);
    CHECK(d.stiffness == 0);
    CHECK(r2->max_constrained_nodes == -1);
    check_invariants(*r2);
}

TEST_CASE("scene: required keys") {
    expect_error(without(full(), "/mesh"), {"missing required key 'mesh'"});
    expect_error(without(full(), "/materials"), {"missing required key 'materials'"});
    expect_error(without(full(), "/regions"), {"missing required key 'regions'"});
    expect_error(with(full(), "/regions", json::array()), {"regions: ", "at least 1"});
    expect_error(without(full(), "/regions/1/kind"), {"regions[1]: ", "missing required key 'kind'"});
    expect_error(without(full(), "/regions/1/material"), {"regions[1]: ", "missing required key 'material'"});
    expect_error(without(full(), "/regions/0/name"), {"regions[0]: ", "missing required key 'name'"});
    expect_error(without(full(), "/materials/bone/rho"), {"materials.bone: ", "missing required key 'rho'"});
    expect_error(without(full(), "/anchors/0/box"), {"anchors[0]: ", "missing required key 'box'"});
    expect_error(without(full(), "/actions/0/type"), {"actions[0]: ", "missing required key 'type'"});
    expect_error(without(full(), "/actions/0/box"), {"actions[0]: ", "missing required key 'box'"});
    expect_error(without(full(), "/actions/0/force"), {"actions[0]: ", "missing required key 'force'"});
    expect_error(without(full(), "/actions/1/near"), {"actions[1]: ", "missing required key 'near'"});
    expect_error(without(full(), "/actions/1/keys"), {"actions[1]: ", "missing required key 'keys'"});
    expect_error(without(full(), "/actions/2/region"), {"actions[2]: ", "missing required key 'region'"});
    expect_error(without(full(), "/actions/2/keys"), {"actions[2]: ", "missing required key 'keys'"});
}

TEST_CASE("scene: unknown keys name their JSON path") {
    expect_error(with(full(), "/regions/1/colour", "red"), {"scene.json: regions[1]: unknown key 'colour'"});
    expect_error(with(full(), "/colour", 1), {"scene.json: unknown key 'colour'"});
    expect_error(with(full(), "/materials/rubber/G", 1), {"materials.rubber: unknown key 'G'"});
    expect_error(with(full(), "/regions/2/select/sphere", 1), {"regions[2].select: unknown key 'sphere'"});
    expect_error(with(full(), "/anchors/0/sphere", 1), {"anchors[0]: unknown key 'sphere'"});
    expect_error(with(full(), "/interface/cap", 1), {"interface: unknown key 'cap'"});
    expect_error(with(full(), "/simulation/substeps", 1), {"simulation: unknown key 'substeps'"});
    expect_error(with(full(), "/simulation/damping/gamma", 1), {"simulation.damping: unknown key 'gamma'"});
    expect_error(with(full(), "/initial/spin", 1), {"initial: unknown key 'spin'"});
    // Keys of one action type are unknown in another.
    expect_error(with(full(), "/actions/0/near", json::array({0, 0, 0})),
                 {"actions[0]: unknown key 'near'", "force action"});
    expect_error(with(full(), "/actions/2/soft", true), {"actions[2]: unknown key 'soft'"});
    // A close misspelling gets a suggestion.
    json j = full();
    j["regions"][0]["materail"] = j["regions"][0]["material"];
    j["regions"][0].erase("material");
    expect_error(j, {"regions[0]: unknown key 'materail'", "did you mean 'material'"});
    // Control characters in a key stay escaped (one-line message).
    expect_error(with(full(), "/a\nb", 1), {"unknown key 'a\\x0ab'"});
}

TEST_CASE("scene: wrong types name their JSON path") {
    expect_text_error(R"([1, 2])", {"scene.json: expected an object", "got array"});
    expect_error(with(full(), "/mesh", 3), {"mesh: expected a string, got number"});
    expect_error(with(full(), "/mesh", ""), {"mesh: must not be empty"});
    expect_error(with(full(), "/surface", json::array()), {"surface: expected a string"});
    expect_error(with(full(), "/materials", json::array()), {"materials: expected an object"});
    expect_error(with(full(), "/materials", json::object()),
                 {"materials: must define at least one material"});
    expect_error(with(full(), "/materials/rubber", 5), {"materials.rubber: expected an object"});
    expect_error(with(full(), "/materials/rubber/E", "1e6"),
                 {"materials.rubber.E: expected a number, got string"});
    expect_error(with(full(), "/materials/rubber/nu", true),
                 {"materials.rubber.nu: expected a number, got boolean"});
    expect_error(with(full(), "/regions", json::object()), {"regions: expected an array"});
    expect_error(with(full(), "/regions/0", "flesh"), {"regions[0]: expected an object"});
    expect_error(with(full(), "/regions/0/name", 1), {"regions[0].name: expected a string"});
    expect_error(with(full(), "/regions/0/kind", "soft"),
                 {"regions[0].kind: expected \"deformable\" or \"rigid\", got 'soft'"});
    expect_error(with(full(), "/regions/0/material", nullptr),
                 {"regions[0].material: expected a string, got null"});
    expect_error(with(full(), "/regions/1/select/attribute", "2"),
                 {"regions[1].select.attribute: expected an integer"});
    expect_error(with(full(), "/regions/1/select/attribute", 2.5),
                 {"regions[1].select.attribute: expected an integer, got 2.5"});
    expect_error(with(full(), "/regions/0/select", 3), {"regions[0].select: expected \"rest\""});
    expect_error(with(full(), "/regions/0/select", "all"),
                 {"regions[0].select: expected \"rest\"", "got 'all'"});
    expect_error(with(full(), "/mass", "heavy"),
                 {"mass: expected \"consistent\" or \"lumped\", got 'heavy'"});
    expect_error(with(full(), "/anchors", json::object()), {"anchors: expected an array"});
    expect_error(with(full(), "/interface", 2), {"interface: expected an object"});
    expect_error(with(full(), "/interface/max_constrained_nodes", "2"),
                 {"interface.max_constrained_nodes: expected an integer"});
    expect_error(with(full(), "/simulation", json::array()), {"simulation: expected an object"});
    expect_error(with(full(), "/simulation/dt", "0.01"), {"simulation.dt: expected a number"});
    expect_error(with(full(), "/simulation/integrator", "rk4"),
                 {"simulation.integrator: expected \"backward_euler\" or \"newmark\""});
    expect_error(with(full(), "/simulation/damping", 0.1), {"simulation.damping: expected an object"});
    expect_error(with(full(), "/simulation/gravity", json::array({0, -9.81})),
                 {"simulation.gravity: expected [x, y, z], got an array of 2"});
    expect_error(with(full(), "/simulation/gravity/1", "down"), {"simulation.gravity[1]: expected a number"});
    expect_error(with(full(), "/surface_weld", 0), {"surface_weld: expected true or false, got number"});
    expect_error(with(full(), "/simulation/warping", "yes"),
                 {"simulation.warping: expected true or false, got string"});
    expect_error(with(full(), "/actions", json::object()), {"actions: expected an array"});
    expect_error(with(full(), "/actions/0", 1), {"actions[0]: expected an object"});
    expect_error(with(full(), "/actions/0/type", "push"),
                 {"actions[0].type: expected \"force\" or \"drag\" or \"orient\", got 'push'"});
    expect_error(with(full(), "/actions/0/type", 1), {"actions[0].type: expected a string"});
    expect_error(with(full(), "/actions/0/start", "0"), {"actions[0].start: expected a number"});
    expect_error(with(full(), "/actions/1/soft", 1), {"actions[1].soft: expected true or false"});
    expect_error(with(full(), "/actions/2/region", 1), {"actions[2].region: expected a string"});
    expect_error(with(full(), "/initial", json::array()), {"initial: expected an object"});
    expect_error(with(full(), "/initial/velocity", json::array({1, 2, 3, 4})),
                 {"initial.velocity: expected [x, y, z], got an array of 4"});
    expect_error(with(full(), "/initial/position", nullptr),
                 {"initial.position: expected [x, y, z], got null"});
}

TEST_CASE("scene: boxes") {
    expect_error(with(full(), "/anchors/0/box", json::array({{0, 0, 0}})),
                 {"anchors[0].box: expected a box", "got an array of 1"});
    expect_error(with(full(), "/anchors/0/box", json::array({{0, 0}, {1, 1}})),
                 {"anchors[0].box[0]: expected [x, y, z], got an array of 2"});
    expect_error(with(full(), "/anchors/0/box", json::array({{0, 0, "a"}, {1, 1, 1}})),
                 {"anchors[0].box[0][2]: expected a number"});
    expect_error(with(full(), "/anchors/0/box", "everything"), {"anchors[0].box: expected a box"});
    expect_error(with(full(), "/anchors/0/box", json::array({{0, 2, 0}, {1, 1, 1}})),
                 {"anchors[0].box: box lo > hi in y (2 > 1)"});
    expect_error(with(full(), "/regions/2/select/box", json::array({{1, 0, 0}, {0, 1, 1}})),
                 {"regions[2].select.box: box lo > hi in x"});
    expect_error(with(full(), "/actions/0/box/1", json::array({0.51, 0.11})),
                 {"actions[0].box[1]: expected [x, y, z]"});
    // A flat box (lo == hi on an axis) is allowed.
    CHECK(parse(with(full(), "/anchors/0/box", json::array({{0, 0, 0}, {0, 1, 1}})).dump()).is_ok());
}

TEST_CASE("scene: materials") {
    expect_error(with(full(), "/materials/rubber/E", 0), {"materials.rubber.E: must be > 0, got 0"});
    expect_error(with(full(), "/materials/rubber/E", -5), {"materials.rubber.E: must be > 0, got -5"});
    expect_error(with(full(), "/materials/rubber/nu", 0.5),
                 {"materials.rubber.nu: must be in [0, 0.5), got 0.5"});
    expect_error(with(full(), "/materials/rubber/nu", -0.1),
                 {"materials.rubber.nu: must be in [0, 0.5), got -0.1"});
    expect_error(with(full(), "/materials/rubber/rho", 0), {"materials.rubber.rho: must be > 0"});
    expect_error(with(full(), "/materials/bone/rho", -1), {"materials.bone.rho: must be > 0"});
    expect_error(with(full(), "/materials/", json::object({{"rho", 1}})),
                 {"materials: material name must not be empty"});
    CHECK(parse(with(full(), "/materials/rubber/nu", 0).dump()).is_ok());
    // A region referencing an unknown material.
    expect_error(with(full(), "/regions/1/material", "steel"),
                 {"regions[1].material: unknown material 'steel'"});
    // A deformable region needs E and nu; a rigid one does not.
    expect_error(with(full(), "/regions/0/material", "bone"),
                 {"regions[0].material: ", "'bone' needs E and nu"});
    expect_error(without(full(), "/materials/rubber/nu"),
                 {"regions[0].material: ", "'rubber' needs E and nu"});
    json j = full();
    j["materials"]["bone"]["E"] = 1e9;
    expect_error(with(j, "/regions/0/material", "bone"), {"regions[0].material: ", "needs E and nu"});
    j["materials"]["bone"]["nu"] = 0.3;
    CHECK(parse(with(j, "/regions/0/material", "bone").dump()).is_ok());
    CHECK(parse(with(full(), "/regions/1/material", "rubber").dump()).is_ok());
}

TEST_CASE("scene: regions") {
    expect_error(with(full(), "/regions/1/name", "flesh"),
                 {"regions[1].name: duplicate region name 'flesh' (also regions[0])"});
    expect_error(with(full(), "/regions/2/name", "jaw"), {"regions[2].name: duplicate region name 'jaw'"});
    expect_error(with(full(), "/regions/0/name", ""), {"regions[0].name: must not be empty"});
    expect_error(with(full(), "/regions/0/modes", 0), {"regions[0].modes: must be in [1, "});
    expect_error(with(full(), "/regions/0/modes", -3), {"regions[0].modes: must be in [1, "});
    expect_error(with(full(), "/regions/0/modes", 2.5), {"regions[0].modes: expected an integer, got 2.5"});
    expect_error(with(full(), "/regions/0/modes", 1e12), {"regions[0].modes: must be in [1, "});
    expect_error(with(full(), "/regions/0/modes", 99999999999ULL), {"regions[0].modes: must be in [1, "});
    expect_error(with(full(), "/regions/0/modes", "many"),
                 {"regions[0].modes: expected a positive integer or \"all\", got 'many'"});
    expect_error(with(full(), "/regions/0/modes", true),
                 {"regions[0].modes: expected a positive integer or \"all\""});
    expect_error(with(full(), "/regions/1/modes", 10), {"regions[1].modes: a rigid region has no modes"});
    expect_error(with(full(), "/regions/1/modes", "all"), {"regions[1].modes: a rigid region has no modes"});
    expect_error(with(full(), "/regions/1/select", json::object()),
                 {"regions[1].select: expected 'attribute' or 'box'"});
    json both = full();
    both["regions"][1]["select"]["box"] = {{0, 0, 0}, {1, 1, 1}};
    expect_error(both, {"regions[1].select: give either 'attribute' or 'box', not both"});
    // Attributes may be any integer (TetGen attributes, Gmsh physical tags).
    const auto r = parse(with(full(), "/regions/1/select/attribute", -7).dump());
    REQUIRE(r.is_ok());
    CHECK(r->regions[1].select.attribute == -7);
    // "rest" may appear anywhere, even more than once: the baker resolves it.
    CHECK(parse(with(full(), "/regions/2/select", "rest").dump()).is_ok());
}

TEST_CASE("scene: interface, simulation, initial") {
    expect_error(with(full(), "/interface/max_constrained_nodes", 0),
                 {"interface.max_constrained_nodes: must be in [1, "});
    expect_error(with(full(), "/interface/max_constrained_nodes", 1.5),
                 {"interface.max_constrained_nodes: expected an integer"});
    expect_error(with(full(), "/simulation/dt", 0), {"simulation.dt: must be > 0, got 0"});
    expect_error(with(full(), "/simulation/dt", -0.01), {"simulation.dt: must be > 0, got -0.01"});
    expect_error(with(full(), "/simulation/damping/alpha", -1), {"simulation.damping.alpha: must be >= 0"});
    expect_error(with(full(), "/simulation/damping/beta", -1e-3), {"simulation.damping.beta: must be >= 0"});
    const auto r = parse(with(full(), "/simulation/integrator", "backward_euler").dump());
    REQUIRE(r.is_ok());
    CHECK(r->simulation.integrator == hm::Integrator::BackwardEuler);
}

TEST_CASE("scene: actions") {
    expect_error(with(full(), "/actions/0/end", 0.1), {"actions[0].end: must be >= start (0.1 < 0.25)"});
    CHECK(parse(with(full(), "/actions/0/end", 0.25).dump()).is_ok());
    expect_error(with(without(full(), "/actions/0/end"), "/actions/0/start", 1e301),
                 {"actions[0].start: must be <= end"});
    expect_error(with(full(), "/actions/1/keys", json::array()),
                 {"actions[1].keys: must have at least 1 element"});
    expect_error(with(full(), "/actions/1/keys", 5), {"actions[1].keys: expected an array of keys"});
    expect_error(with(full(), "/actions/1/keys/1", json::array({1, 0.5, 0.2})),
                 {"actions[1].keys[1]: expected a key [t, x, y, z], got an array of 3"});
    expect_error(with(full(), "/actions/2/keys/1", json::array({2, 1.5, 0})),
                 {"actions[2].keys[1]: expected a key [t, rx, ry, rz]"});
    expect_error(with(full(), "/actions/1/keys/1/0", -1),
                 {"actions[1].keys[1]: key times must be non-decreasing (-1 after 0)"});
    expect_error(with(full(), "/actions/1/keys/1/2", "up"), {"actions[1].keys[1][2]: expected a number"});
    expect_error(with(full(), "/actions/1/stiffness", -5), {"actions[1].stiffness: must be >= 0"});
    expect_error(with(full(), "/actions/2/region", "skull"), {"actions[2].region: unknown region 'skull'"});
    // Equal key times are allowed (a step).
    CHECK(parse(with(full(), "/actions/1/keys/1/0", 0).dump()).is_ok());
    // The orient region is looked up among the scene's regions.
    json j = full();
    j["regions"][1]["name"] = "mandible";
    expect_error(j, {"actions[2].region: unknown region 'jaw'"});
}

TEST_CASE("scene: non-finite and huge numbers") {
    // 1e999 overflows a double: rejected with a position, never turned into inf.
    const std::string text = R"({"mesh": "a", "materials": {"m": {"E": 1e999, "nu": 0.3, "rho": 1}},
  "regions": [{"name": "r", "kind": "deformable", "material": "m"}]})";
    expect_text_error(text, {"scene.json:1:", "JSON syntax error", "1e999"});
    expect_text_error(std::string(R"({"mesh": "a", "x": NaN})"), {"scene.json:1:20: JSON syntax error"});
    expect_text_error(std::string(R"({"mesh": "a", "x": Infinity})"), {"JSON syntax error"});
    expect_text_error(std::string(R"({"mesh": "a", "x": -1e400})"), {"JSON syntax error"});
    // The largest doubles parse and are finite.
    CHECK(parse(with(full(), "/actions/0/end", 1.7e308).dump()).is_ok());
    CHECK(parse(with(full(), "/materials/rubber/E", 1.7976931348623157e308).dump()).is_ok());
    // Huge integers are fine as numbers, out of range as integers.
    expect_text_error(R"({"mesh": "a", "materials": {"m": {"E": 1, "nu": 0.3, "rho": 1}},
  "regions": [{"name": "r", "kind": "deformable", "material": "m", "modes": 123456789012345678901234567890}]})",
                      {"regions[0].modes: must be in [1, "});
    expect_error(with(full(), "/regions/1/select/attribute", -99999999999LL),
                 {"regions[1].select.attribute: must be in ["});
}

TEST_CASE("scene: JSON syntax errors give line and column") {
    expect_text_error(std::string("{\n  \"mesh\": \"a\",\n  \"x\" 1\n}"),
                      {"scene.json:3:7: JSON syntax error: ", "expected ':'"});
    expect_text_error(std::string(""), {"scene.json:1:1: JSON syntax error: ", "unexpected end of input"});
    expect_text_error(std::string("{\"mesh\": \"a\"}\n}"), {"scene.json:2:1: JSON syntax error"});
    expect_text_error(std::string("{\"mesh\": \"a\",}"), {"scene.json:1:14: JSON syntax error"});
    expect_text_error(std::string("{\"mesh\": \"a\" // comment\n}"), {"scene.json:1:14: JSON syntax error"});
    expect_text_error(std::string("{\"mesh\": \"a\nb\"}"),
                      {"scene.json:1:", "JSON syntax error", "control character"});
    expect_text_error(std::string("{\"mesh\": \"\xff\"}"), {"scene.json:1:", "JSON syntax error"});
    expect_text_error(std::string("{\"mesh\": \"a\0\"}", 14), {"scene.json:1:", "JSON syntax error"});
    // The positions agree with nlohmann's own line/column.
    for (const std::string bad : {"{\n\n  [1, 2,\n 3 x]}", "{\"a\": tru}", "[\n1,\n\n2 3]", "{\"a\":\n\n"}) {
        const auto r = parse(bad);
        REQUIRE(!r.is_ok());
        try {
            const json parsed = json::parse(bad);
            (void)parsed;
            FAIL("nlohmann accepted " << bad);
        } catch (const json::parse_error& e) {
            const std::string w = e.what();
            const auto at = w.find("line ");
            REQUIRE(at != std::string::npos);
            int line = 0, col = 0;
            REQUIRE(std::sscanf(w.c_str() + at, "line %d, column %d", &line, &col) == 2);
            CHECK_MESSAGE(r.message().rfind(
                              "scene.json:" + std::to_string(line) + ":" + std::to_string(col) + ":", 0) == 0,
                          r.message() << " vs " << w);
        }
    }
    // A UTF-8 byte-order mark is skipped.
    CHECK(parse("\xEF\xBB\xBF" + std::string(kMinimalScene)).is_ok());
}

TEST_CASE("scene: duplicate JSON keys and deep nesting are errors") {
    expect_text_error(
        std::string(R"({"mesh": "a", "materials": {"m": {"E": 1, "E": 2, "nu": 0.3, "rho": 1}}})"),
        {"scene.json: materials.m: duplicate key 'E'"});
    expect_text_error(std::string(R"({"mesh": "a", "mesh": "b"})"), {"scene.json: duplicate key 'mesh'"});
    expect_text_error(std::string(R"({"regions": [{"a": 1}, {"name": "x", "name": "y"}]})"),
                      {"scene.json: regions[1]: duplicate key 'name'"});
    const std::string deep = "{\"actions\": " + std::string(100000, '[') + std::string(100000, ']') + "}";
    expect_text_error(deep, {"scene.json: actions", "nesting deeper than"});
    const std::string deep_obj = [] {
        std::string s;
        for (int i = 0; i < 10000; ++i) s += "{\"a\":";
        s += "1";
        for (int i = 0; i < 10000; ++i) s += "}";
        return s;
    }();
    expect_text_error(deep_obj, {"scene.json: a.a.a.a", "nesting deeper than"});
}

TEST_CASE("scene: relative paths resolve against the scene's folder") {
    json j = json::parse(kMinimalScene);
    auto resolved = [&](const std::string& mesh, const std::string& base) {
        j["mesh"] = mesh;
        j["surface"] = mesh;
        const auto r = hm::parse_scene(j.dump(), base, "scene.json");
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        CHECK(r->surface == r->mesh);
        return r->mesh;
    };
    CHECK(resolved("bar.node", "/scenes") == "/scenes/bar.node");
    CHECK(resolved("../data/bar.node", "/work/scenes") == "/work/data/bar.node");
    CHECK(resolved("./meshes/./bar.msh", "/work/scenes/") == "/work/scenes/meshes/bar.msh");
    CHECK(resolved("/abs/bar.node", "/work/scenes") == "/abs/bar.node");
    CHECK(resolved("bar.node", "") == "bar.node");
    CHECK(resolved("meshes/bar.node", "rel/dir") == "rel/dir/meshes/bar.node");
}

TEST_CASE("scene: load_scene reads files and resolves paths against them") {
    const std::string dir = temp_dir();
    const std::string sub = dir + "/sub";
    fs::create_directories(sub);
    const std::string file = sub + "/s.json";
    {
        json j = json::parse(kMinimalScene);
        j["mesh"] = "../meshes/bar.node";
        j["surface"] = "bar.obj";
        std::ofstream(file) << j.dump(2);
    }
    const auto r = hm::load_scene(file);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    CHECK(r->path == file);
    CHECK(r->mesh == (fs::path(dir) / "meshes/bar.node").lexically_normal().string());
    CHECK(r->surface == sub + "/bar.obj");

    // Errors start with the file path.
    const std::string bad = sub + "/bad.json";
    std::ofstream(bad) << "{\n  \"mesh\": \"a\",\n  \"regions\": [}\n";
    const auto rb = hm::load_scene(bad);
    REQUIRE(!rb.is_ok());
    CHECK_MESSAGE(rb.message().rfind(bad + ":3:15: JSON syntax error", 0) == 0, rb.message());
    const std::string sem = sub + "/sem.json";
    std::ofstream(sem) << R"({"mesh": "a", "materials": {}, "regions": []})";
    const auto rs = hm::load_scene(sem);
    REQUIRE(!rs.is_ok());
    CHECK_MESSAGE(rs.message() == sem + ": materials: must define at least one material", rs.message());

    const auto missing = hm::load_scene(sub + "/nope.json");
    REQUIRE(!missing.is_ok());
    CHECK(missing.message() == sub + "/nope.json: cannot open scene file: no such file");
    const auto isdir = hm::load_scene(sub);
    REQUIRE(!isdir.is_ok());
    CHECK(isdir.message() == sub + ": cannot open scene file: it is a directory");
    const auto empty = hm::load_scene("");
    REQUIRE(!empty.is_ok());
    CHECK(!empty.message().empty());
    CHECK(one_line(missing.message()));
    fs::remove_all(dir);
}

TEST_CASE("scene: the shipped scenes load") {
    const std::string dir = HM_SCENE_DIR;
    const fs::path meshes = (fs::path(dir) / "../data/meshes").lexically_normal();
    SUBCASE("bar_cantilever") {
        const auto r = hm::load_scene(dir + "/bar_cantilever.json");
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        check_invariants(*r);
        CHECK(r->mesh == (meshes / "bar1.node").string());
        CHECK(fs::exists(r->mesh));
        REQUIRE(r->regions.size() == 1);
        CHECK(r->regions[0].kind == hm::RegionKind::Deformable);
        CHECK(r->regions[0].modes == 20);
        const auto& m = r->materials.at(r->regions[0].material);
        CHECK(m.E == 1e6);
        CHECK(m.nu == 0.45);
        CHECK(m.rho == 1100);
        REQUIRE(r->anchors.size() == 1);
        CHECK(r->anchors[0].contains(Eigen::Vector3d(-0.5, 0.1, -0.1)));
        CHECK(!r->anchors[0].contains(Eigen::Vector3d(-0.45, 0, 0)));
        CHECK(r->simulation.dt == 0.01);
        CHECK(r->simulation.gravity.y() < 0);
        REQUIRE(r->actions.size() == 1);
        CHECK(r->actions[0].type == hm::ActionDesc::Type::Force);
        CHECK(r->actions[0].box.contains(Eigen::Vector3d(0.5, 0.1, 0.1)));
        CHECK(r->actions[0].force.y() < 0);
        CHECK(r->actions[0].end - r->actions[0].start == doctest::Approx(0.5));
    }
    SUBCASE("bar_hybrid") {
        const auto r = hm::load_scene(dir + "/bar_hybrid.json");
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        check_invariants(*r);
        CHECK(r->mesh == (meshes / "bar2.node").string());
        CHECK(fs::exists(r->mesh));
        REQUIRE(r->regions.size() == 2);
        const auto& handle = r->regions[0];
        CHECK(handle.name == "handle");
        CHECK(handle.kind == hm::RegionKind::Rigid);
        CHECK(handle.select.type == hm::RegionSelect::Type::Box);
        CHECK(handle.select.box.lo.x() == 0.3);
        CHECK(handle.select.box.hi.x() == 0.51);
        CHECK(r->regions[1].kind == hm::RegionKind::Deformable);
        CHECK(r->regions[1].modes == 50);
        CHECK(r->regions[1].select.type == hm::RegionSelect::Type::Rest);
        CHECK(r->max_constrained_nodes == 4);
        REQUIRE(r->anchors.size() == 1);
        REQUIRE(r->actions.size() == 2);
        const auto& drag = r->actions[0];
        CHECK(drag.type == hm::ActionDesc::Type::Drag);
        CHECK(drag.near == Eigen::Vector3d(0.5, 0, 0));
        CHECK(hm::eval_keys(drag.keys, 1.0).y() == doctest::Approx(0.2));
        CHECK(hm::eval_keys(drag.keys, 2.0).y() == doctest::Approx(0.0));
        const auto& orient = r->actions[1];
        CHECK(orient.type == hm::ActionDesc::Type::Orient);
        CHECK(orient.region == "handle");
        CHECK(hm::eval_keys(orient.keys, 2.0).isApprox(Eigen::Vector3d(1.5, 0, 0)));
        CHECK(hm::eval_keys(orient.keys, 1.0).x() == doctest::Approx(0.75));
    }
    SUBCASE("spot_free") {
        const auto r = hm::load_scene(dir + "/spot_free.json");
        REQUIRE_MESSAGE(r.is_ok(), r.message());
        check_invariants(*r);
        CHECK(r->mesh == (meshes / "spot.node").string());
        CHECK(r->surface == (meshes / "spot_hires.obj").string());
        CHECK(fs::exists(r->mesh));
        CHECK(fs::exists(r->surface));
        CHECK(r->anchors.empty());
        REQUIRE(r->regions.size() == 2);
        CHECK(r->regions[0].kind == hm::RegionKind::Rigid);
        CHECK(r->regions[0].select.box.lo == Eigen::Vector3d(-0.1, -0.1, -0.1));
        CHECK(r->regions[0].select.box.hi == Eigen::Vector3d(0.1, 0.1, 0.1));
        CHECK(r->regions[1].kind == hm::RegionKind::Deformable);
        CHECK(r->regions[1].modes == 30);
        const auto& m = r->materials.at(r->regions[1].material);
        CHECK(m.E == 5e5);
        CHECK(m.nu == 0.4);
        CHECK(m.rho == 1000);
        CHECK(r->simulation.gravity.y() < 0);
        CHECK(r->initial.velocity == Eigen::Vector3d(1, 3, 0));
        CHECK(r->initial.angular_velocity == Eigen::Vector3d(0, 2, 1));
    }
}

// hm::body_desc is the one scene -> BodyDesc fill (simulate, render, view, the evaluation
// harness): every per-body simulation key, each at a value other than its default, reaches
// the BodyDesc (a field dropped from the fill fails here), and the initial state places it.
TEST_CASE("scene: body_desc carries every simulation setting and the initial state") {
    const char* const text = R"({
      "mesh": "bar.node",
      "surface": "bar.obj",
      "materials": {"rubber": {"E": 1e6, "nu": 0.45, "rho": 1100}},
      "regions": [{"name": "bar", "kind": "deformable", "material": "rubber"}],
      "simulation": {"dt": 0.004, "integrator": "newmark", "damping": {"alpha": 0.7, "beta": 0.003},
                     "gravity": [0, 0, -3], "warping": false, "rigid_kinematics": "warped",
                     "force_projection": "rotated", "contact_samples": "render_surface"},
      "initial": {"position": [1, 2, 3], "rotation": [0, 0, 1.5707963267948966], "velocity": [1, -2, 0.5],
                  "angular_velocity": [0.25, 0, -4]}
    })";
    const auto r = parse(text);
    REQUIRE(r.is_ok());
    const hm::SimulationDesc& sim = r->simulation;
    // The scene sets every simulation key away from its default (else this test proves less).
    const hm::SimulationDesc def;
    CHECK(sim.dt != def.dt);
    CHECK(sim.gravity != def.gravity);
    const hm::BodyDesc bdef;
    CHECK(sim.integrator != bdef.integrator);
    CHECK(sim.alpha != bdef.alpha);
    CHECK(sim.beta != bdef.beta);
    CHECK(sim.warping != bdef.warping);
    CHECK(sim.rigid_kinematics != bdef.rigid_kinematics);
    CHECK(sim.force_projection != bdef.force_projection);
    CHECK(sim.contact_samples != bdef.contact_samples);

    hm::Model m;
    m.frame_com = Eigen::Vector3d(0.5, 0, 0);
    const hm::BodyDesc bd = hm::body_desc(sim, r->initial, m);
    CHECK(bd.integrator == hm::Integrator::Newmark);
    CHECK(bd.alpha == 0.7);
    CHECK(bd.beta == 0.003);
    CHECK(!bd.warping);
    CHECK(bd.rigid_kinematics == hm::RigidKinematics::Warped);
    CHECK(bd.force_projection == hm::ForceProjection::Rotated);
    CHECK(bd.contact_samples == hm::ContactSamples::RenderSurface);
    CHECK(bd.linear_velocity == Eigen::Vector3d(1, -2, 0.5));
    CHECK(bd.angular_velocity == Eigen::Vector3d(0.25, 0, -4));
    // Turned by pi/2 about z about the centre of mass, which lands on "position".
    CHECK((bd.transform * m.frame_com - Eigen::Vector3d(1, 2, 3)).norm() < 1e-12);
    CHECK((bd.transform.linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm() < 1e-12);
    // What BodyDesc has that the scene does not set keeps its default.
    CHECK(bd.gravity == bdef.gravity);
    CHECK(bd.collide == bdef.collide);
    CHECK(bd.allow_sleep == bdef.allow_sleep);
    CHECK(bd.max_constraint_iterations == bdef.max_constraint_iterations);
    CHECK(bd.constraint_tolerance == bdef.constraint_tolerance);

    // No initial state: the body where the model is, at rest.
    const hm::BodyDesc rest = hm::body_desc(sim, hm::InitialState{}, m);
    CHECK(rest.transform.matrix().isApprox(Eigen::Isometry3d::Identity().matrix()));
    CHECK(rest.linear_velocity.isZero());
    CHECK(rest.angular_velocity.isZero());
}

TEST_CASE("scene: eval_keys interpolates and holds") {
    using Keys = std::vector<std::array<double, 4>>;
    CHECK(hm::eval_keys({}, 1.0) == Eigen::Vector3d::Zero());
    const Keys one{{2, 1, 2, 3}};
    CHECK(hm::eval_keys(one, -5) == Eigen::Vector3d(1, 2, 3));
    CHECK(hm::eval_keys(one, 2) == Eigen::Vector3d(1, 2, 3));
    CHECK(hm::eval_keys(one, 1e9) == Eigen::Vector3d(1, 2, 3));
    const Keys k{{1, 0, 0, 0}, {2, 10, -10, 4}, {4, 10, 0, 0}};
    CHECK(hm::eval_keys(k, 0) == Eigen::Vector3d(0, 0, 0));  // before the first: first value
    CHECK(hm::eval_keys(k, 1) == Eigen::Vector3d(0, 0, 0));
    CHECK(hm::eval_keys(k, 1.5).isApprox(Eigen::Vector3d(5, -5, 2)));
    CHECK(hm::eval_keys(k, 2) == Eigen::Vector3d(10, -10, 4));  // exactly at a key
    CHECK(hm::eval_keys(k, 3).isApprox(Eigen::Vector3d(10, -5, 2)));
    CHECK(hm::eval_keys(k, 4) == Eigen::Vector3d(10, 0, 0));
    CHECK(hm::eval_keys(k, 100) == Eigen::Vector3d(10, 0, 0));  // after the last: held
    // Equal times make a step: before it the earlier value, at and after it the later one.
    const Keys step{{0, 0, 0, 0}, {1, 1, 1, 1}, {1, 5, 5, 5}, {2, 5, 5, 5}};
    CHECK(hm::eval_keys(step, 0.5).isApprox(Eigen::Vector3d(0.5, 0.5, 0.5)));
    CHECK(hm::eval_keys(step, 1) == Eigen::Vector3d(5, 5, 5));
    CHECK(hm::eval_keys(step, 1.5) == Eigen::Vector3d(5, 5, 5));
    // Odd times never give NaN from the keys themselves.
    CHECK(hm::eval_keys(k, std::nan("")).allFinite());
    CHECK(hm::eval_keys(k, -INFINITY) == Eigen::Vector3d(0, 0, 0));
    CHECK(hm::eval_keys(k, INFINITY) == Eigen::Vector3d(10, 0, 0));
    const Keys wide{{-1.7e308, 0, 0, 0}, {1.7e308, 1, 1, 1}};
    CHECK(hm::eval_keys(wide, 0).allFinite());
}

namespace {

/// Every JSON pointer in `j` (not the root).
void collect(const json& j, const json::json_pointer& at, std::vector<json::json_pointer>& out) {
    if (j.is_object())
        for (const auto& it : j.items()) {
            out.push_back(at / it.key());
            collect(it.value(), at / it.key(), out);
        }
    else if (j.is_array())
        for (size_t i = 0; i < j.size(); ++i) {
            out.push_back(at / i);
            collect(j[i], at / i, out);
        }
}

}  // namespace

TEST_CASE("scene: randomized mutations never crash and give one-line messages") {
    auto rng = hmtest::rng("scene mutations");
    const json base = full();
    const std::vector<json> replacements = {nullptr,
                                            true,
                                            false,
                                            "str",
                                            "",
                                            1.5,
                                            -3,
                                            0,
                                            1e308,
                                            -1e308,
                                            json::array(),
                                            json::object(),
                                            json::array({1, 2, 3}),
                                            json::array({json::array({0, 0, 0}), json::array({1, 1, 1})}),
                                            "rest",
                                            "all",
                                            "rigid",
                                            50,
                                            "jaw"};
    auto pick = [&](size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(rng); };
    int ok = 0, failed = 0;
    auto check = [&](const std::string& text) {
        const auto r = hm::parse_scene(text, "/base", "fuzz.json");
        if (r.is_ok()) {
            ++ok;
            check_invariants(*r);
        } else {
            ++failed;
            const std::string& m = r.message();
            CHECK(!m.empty());
            CHECK_MESSAGE(one_line(m), m);
            CHECK_MESSAGE(m.rfind("fuzz.json", 0) == 0, m);
        }
        return r;
    };
    for (int iter = 0; iter < 3000; ++iter) {
        json j = base;
        const int n_mut = 1 + static_cast<int>(pick(3));
        int kind = 0;
        json::json_pointer target;
        for (int m = 0; m < n_mut; ++m) {
            std::vector<json::json_pointer> ptrs;
            collect(j, json::json_pointer(), ptrs);
            if (ptrs.empty()) break;
            target = ptrs[pick(ptrs.size())];
            kind = static_cast<int>(pick(3));
            if (kind == 0) {  // delete a key or an element
                json& parent = j.at(target.parent_pointer());
                if (parent.is_array())
                    parent.erase(static_cast<size_t>(std::stoul(target.back())));
                else
                    parent.erase(target.back());
            } else if (kind == 1) {  // change a value's type or value
                j.at(target) = replacements[pick(replacements.size())];
            } else {  // insert an unknown key into an object
                if (!j.at(target).is_object()) target = target.parent_pointer();
                json& obj = j.at(target);
                if (!obj.is_object()) {
                    kind = -1;
                    continue;
                }
                obj["zz_unknown"] = 1;
            }
        }
        const auto r = check(j.dump());
        // A single unknown key insertion must always be rejected.
        if (n_mut == 1 && kind == 2) {
            CHECK_MESSAGE(!r.is_ok(), j.dump());
            if (target.to_string() != "/materials")
                CHECK_MESSAGE(r.message().find("unknown key 'zz_unknown'") != std::string::npos, r.message());
        }
    }
    // Byte-level damage to the text.
    const std::string text = base.dump(1);
    for (int iter = 0; iter < 3000; ++iter) {
        std::string t = text;
        const int n = 1 + static_cast<int>(pick(4));
        for (int m = 0; m < n && !t.empty(); ++m) {
            const size_t at = pick(t.size());
            switch (pick(4)) {
                case 0:
                    t[at] = static_cast<char>(pick(256));
                    break;
                case 1:
                    t.erase(at, 1 + pick(8));
                    break;
                case 2:
                    t.insert(at, 1, "{}[],:\"0e-.\\ntf"[pick(15)]);
                    break;
                default:
                    t.resize(at);
                    break;
            }
        }
        (void)check(t);  // a mutated text: check() counts and checks it; the scene itself is not used
    }
    MESSAGE("randomized: " << ok << " parsed, " << failed << " rejected");
    CHECK(failed > 0);
    CHECK(ok > 0);
}
