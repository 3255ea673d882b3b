// Contact scenes through the tool (issue 11): `hybridmodal simulate` builds the scene's
// colliders and one body per instance, and --out records every body ("bodies").
//
// The scene: two soft boxes (bar1, 1.0 x 0.2 x 0.2 m, rubber E 1e6 Pa, rho 1000 kg/m^3)
// over a ground plane y = 0 (friction 0.8), the first lying 5 cm above it, the second
// crosswise (turned 90 degrees about y) 0.25 m above the first, both from rest. The second
// falls onto the first, which rests on the plane. After 1.5 s (150 frames of 10 ms, damped)
// both must be at rest: the second on top of the first, no node of either below the plane
// by more than 1 % of the body size (the solver's slop and margin are far smaller).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "test_util.hpp"
#include "tool_runner.hpp"

namespace {
using hmtest::run_tool;
using hmtest::tmp_path;

constexpr double kBodySize = 1.0;  // bar1's longest side [m]

std::string write_scene(const std::string& name, const std::string& colliders, const std::string& extra = "") {
    const std::string dir = tmp_path("hm_contact_scenes");
    std::filesystem::create_directories(dir);
    const std::string path = dir + "/" + name;
    std::ofstream f(path);
    f << R"({"mesh": ")" << HM_MESH_DATA << R"(/bar1.node",
  "materials": {"rubber": {"E": 1e6, "nu": 0.4, "rho": 1000}},
  "regions": [{"name": "block", "kind": "deformable", "material": "rubber", "modes": 10, "select": "rest"}],
  "simulation": {"dt": 0.01, "gravity": [0, -9.81, 0], "damping": {"alpha": 2.0, "beta": 0.002}},
  "instances": [{"position": [0, 0.15, 0]}, {"position": [0, 0.6, 0], "rotation": [0, 1.5707963, 0]}],
  "colliders": )" << colliders
      << extra << "}\n";
    return path;
}

double min_y(const nlohmann::json& positions) {
    double lo = 1e300;
    for (const auto& p : positions) lo = std::min(lo, p[1].get<double>());
    return lo;
}

double max_displacement(const nlohmann::json& a, const nlohmann::json& b) {
    REQUIRE(a.size() == b.size());
    double d = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        const double dx = a[i][0].get<double>() - b[i][0].get<double>();
        const double dy = a[i][1].get<double>() - b[i][1].get<double>();
        const double dz = a[i][2].get<double>() - b[i][2].get<double>();
        d = std::max(d, std::sqrt(dx * dx + dy * dy + dz * dz));
    }
    return d;
}

}  // namespace

TEST_CASE("simulate: two boxes (instances) over a plane come to rest stacked, above the plane") {
    const std::string scene =
        write_scene("stack.json", R"([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.8}])");
    const std::string out = tmp_path("hm_contact_stack_traj.json");
    std::filesystem::remove(out);
    const auto r = run_tool("simulate " + scene + " --frames 150 --every 1 --out " + out);
    REQUIRE_MESSAGE(r.status == 0, r.out);
    // The per-run summary reports contact: every body, instance order.
    const auto summary = nlohmann::json::parse(r.out.substr(r.out.find('{')));
    REQUIRE(summary.contains("bodies"));
    REQUIRE(summary["bodies"].size() == 2);
    CHECK(summary["contacts"].get<int>() > 0);  // body 0 lies on the plane
    CHECK(summary["bodies"][1]["contacts"].get<int>() > 0);  // body 1 lies on body 0

    std::ifstream f(out);
    REQUIRE(f);
    const auto traj = nlohmann::json::parse(f);
    const auto& frames = traj["frames"];
    REQUIRE(frames.size() == 150);
    for (const auto& fr : frames) {
        REQUIRE(fr.contains("bodies"));
        REQUIRE(fr["bodies"].size() == 2);
        CHECK(fr["positions"] == fr["bodies"][0]["positions"]);  // body 0 as before
        for (int b = 0; b < 2; ++b) {
            const double lo = min_y(fr["bodies"][b]["positions"]);
            INFO("frame " << fr["frame"] << " body " << b << " lowest node y " << lo);
            CHECK(lo >= -0.01 * kBodySize);
        }
    }
    const auto& last = frames[frames.size() - 1]["bodies"];
    const auto& prev = frames[frames.size() - 2]["bodies"];
    // At rest: under 0.1 mm of motion of any node in the last frame (10 ms, i.e. < 1 cm/s).
    const double d1 = max_displacement(last[1]["positions"], prev[1]["positions"]);
    const double d0 = max_displacement(last[0]["positions"], prev[0]["positions"]);
    INFO("last-frame displacement: body 0 " << d0 << " m, body 1 " << d1 << " m");
    CHECK(d1 < 1e-4 * kBodySize);
    CHECK(d0 < 1e-4 * kBodySize);
    // Stacked: the second box rests on the first (its lowest node near the first's top,
    // y = 0.2 m), not on the plane beside it.
    const double lo1 = min_y(last[1]["positions"]);
    INFO("body 1 lowest node y " << lo1);
    CHECK(lo1 > 0.15);
    CHECK(lo1 < 0.25);
    const double y0 = last[0]["frame"]["position"][1].get<double>();
    const double y1 = last[1]["frame"]["position"][1].get<double>();
    CHECK(y1 - y0 == doctest::Approx(0.2).epsilon(0.1));  // two half-thicknesses of 0.1 m
}

TEST_CASE("simulate: a bad collider is an error naming its JSON path") {
    // Zero plane normal: the scene parser's message names colliders[0].normal.
    const std::string zero =
        write_scene("zero_normal.json", R"([{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 0]}])");
    const auto a = run_tool("simulate " + zero + " --frames 2");
    CHECK(a.status == 1);
    CHECK_MESSAGE(a.out.find("zero_normal.json: colliders[0].normal") != std::string::npos, a.out);
    CHECK_MESSAGE(a.out.find("must not be zero") != std::string::npos, a.out);
    // A mesh collider whose file is missing: found when the tool builds the collider
    // (make_collider), named by the scene, its JSON path and the file.
    const std::string missing = write_scene(
        "missing_mesh.json",
        R"([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]}, {"type": "mesh", "path": "no_such_ground.obj"}])");
    const auto b = run_tool("simulate " + missing + " --frames 2");
    CHECK(b.status == 1);
    CHECK_MESSAGE(b.out.find("missing_mesh.json: colliders[1]") != std::string::npos, b.out);
    CHECK_MESSAGE(b.out.find("no_such_ground.obj") != std::string::npos, b.out);
}

TEST_CASE("tradeoff: a one-body and a two-body contact scene are compared with the contact reference") {
    // One soft box (bar1) dropped 5 cm onto the plane: the reference has the plane too, so the
    // errors are finite and small (the two solvers agree on where the box rests: under 5 % of
    // the diagonal). The two-box scene runs too: both bodies in both solvers.
    const std::string one = write_scene("one_box.json", R"([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.8}])");
    {  // the helper writes two instances; keep the first only
        std::ifstream in(one);
        std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        const std::string two = R"("instances": [{"position": [0, 0.15, 0]}, {"position": [0, 0.6, 0], "rotation": [0, 1.5707963, 0]}],)";
        const auto at = text.find(two);
        REQUIRE(at != std::string::npos);
        text.replace(at, two.size(), R"("instances": [{"position": [0, 0.15, 0]}],)");
        std::ofstream(one) << text;
    }
    const std::string json = tmp_path("hm_contact_scenes/one_box_tradeoff.json");
    const auto r = run_tool("tradeoff " + one + " --frames 40 --reps 1 --modes 10 --quiet --json " + json);
    REQUIRE_MESSAGE(r.status == 0, r.out);
    std::ifstream f(json);
    REQUIRE(f.good());
    const auto j = nlohmann::json::parse(f);
    int rows = 0;
    REQUIRE(j.contains("rows"));
    for (const auto& row : j["rows"]) {
        if (!row.value("ok", false) || row.value("knob", std::string()) != "modes") continue;
        REQUIRE(row["rms_mean"].is_number());  // a NaN would be written as null
        const double rms = row["rms_mean"].get<double>();
        ++rows;
        CHECK(rms > 0);
        CHECK(rms < 0.05);
    }
    CHECK(rows > 0);

    // Two instances: both bodies in both solvers (the reference with body-body contact), the error
    // over all nodes of both. 5 frames of free fall: the two runs agree closely.
    const std::string two = write_scene("two_boxes.json", R"([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]}])");
    const std::string json2 = tmp_path("hm_contact_scenes/two_boxes_tradeoff.json");
    const auto t = run_tool("tradeoff " + two + " --frames 5 --reps 1 --modes 10 --quiet --json " + json2);
    REQUIRE_MESSAGE(t.status == 0, t.out);
    std::ifstream f2(json2);
    REQUIRE(f2.good());
    const auto j2 = nlohmann::json::parse(f2);
    int rows2 = 0;
    for (const auto& row : j2["rows"]) {
        if (!row.value("ok", false) || row.value("knob", std::string()) != "modes") continue;
        REQUIRE(row["rms_mean"].is_number());
        ++rows2;
        CHECK(row["rms_mean"].get<double>() < 0.01);
    }
    CHECK(rows2 > 0);
}

TEST_CASE("simulate: the shipped bunny_ground throw lands spinning, rolls, and comes to rest asleep on the ground") {
    // scenes/bunny_ground.json: the bunny with a rigid core thrown up and sideways, spinning at
    // ~7 rad/s, onto a plane (mu 0.6, e 0.2); damping alpha 0.5. Measured 2026-12-25: still
    // rolling at 6 s (|v| 4 cm/s), still at 8 s (asleep: sleeping zeroes its velocities).
    const std::string scene = hmtest::path_in(HM_SCENE_DIR, "bunny_ground.json");
    const std::string out = tmp_path("hm_bunny_ground_traj.json");
    std::filesystem::remove(out);
    const auto r = run_tool("simulate " + scene + " --frames 1000 --every 50 --out " + out);
    REQUIRE_MESSAGE(r.status == 0, r.out);
    const auto summary = nlohmann::json::parse(r.out.substr(r.out.find('{')));
    const auto& b = summary["bodies"][0];
    MESSAGE("bunny_ground after 10 s: kinetic energy " << b["kinetic_energy"] << " J, contacts " << b["contacts"]
                                                       << ", lowest y " << b["lowest_y"] << " m");
    CHECK(b["kinetic_energy"].get<double>() == 0.0);  // asleep
    for (int a = 0; a < 3; ++a) CHECK(b["velocity"][a].get<double>() == 0.0);
    CHECK(b["contacts"].get<int>() >= 3);  // resting on at least three points
    CHECK(b["lowest_y"].get<double>() > -0.002);
    std::ifstream f(out);
    REQUIRE(f);
    const auto traj = nlohmann::json::parse(f);
    const auto& frames = traj["frames"];
    REQUIRE(frames.size() >= 20);
    // It moved: thrown, it travelled and turned before it came to rest.
    double travelled = 0;
    for (size_t i = 1; i < frames.size(); ++i) travelled += max_displacement(frames[i]["positions"], frames[i - 1]["positions"]);
    MESSAGE("largest node path over the run (sum of per-0.5 s maxima): " << travelled << " m");
    CHECK(travelled > 0.5);
    for (const auto& fr : frames) CHECK(min_y(fr["positions"]) > -0.01 * 1.57);  // never through the ground (diagonal 1.57 m)
}
