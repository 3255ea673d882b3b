// Automatic settings (hybridmodal/auto_settings.hpp, library hybridmodal::reference): the chosen setting, re-run
// from scratch, meets the error budget it was given, on a scene no other test
// tuned (a squat 0.6 x 0.15 x 0.1 m box of a stiffer, lighter material than the
// bar scenes, E 3 MPa, nu 0.35, rho 800, gravity plus a short sideways push on its
// free end; the end moves ~3 cm, so the mode count, not warping, sets the error).
#include <doctest/doctest.h>

#include <map>

#include <nlohmann/json.hpp>

#include "hybridmodal/auto_settings.hpp"
#include "test_util.hpp"

using namespace hm;
using namespace hm::eval;

namespace {

SceneCase squat_box() {
    TetMesh mesh = hmtest::box_mesh(10, 3, 2, 0.6, 0.15, 0.1);
    SceneDesc s = hmtest::one_region_scene(3e6, 0.35, 800, 20);
    s.anchors.push_back({Eigen::Vector3d(-1e-6, -1, -1), Eigen::Vector3d(1e-6, 1, 1)});
    s.simulation.dt = 1.0 / 60.0;
    s.simulation.alpha = 0.2;
    ActionDesc push;
    push.type = ActionDesc::Type::Force;
    push.box = {Eigen::Vector3d(0.6 - 1e-6, -1, -1), Eigen::Vector3d(1, 1, 1)};
    push.force = Eigen::Vector3d(0, -0.2, 0.6);  // per node (12 nodes on the end face)
    push.start = 0.0;
    push.end = 0.3;
    s.actions.push_back(push);
    return SceneCase::from_memory(s, mesh, "squat_box");
}

// Bakes and runs the chosen knobs from scratch and compares with a fresh reference.
double rerun_error(const SceneCase& c, const Knobs& k, int frames) {
    auto base = bake_case(c, Knobs{}, nullptr);
    REQUIRE_MESSAGE(base.is_ok(), base.message());
    auto model = bake_case(c, k, base->get());
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    RunOptions o;
    o.frames = frames;
    auto run = run_reduced(c, *model, k, o);
    REQUIRE_MESSAGE(run.is_ok(), run.message());
    REQUIRE(run->finite);
    ReferenceOptions ro;
    ro.frames = frames;
    auto ref = run_reference(c, (*model)->tet_region, ro);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    REQUIRE(ref->finite);
    auto cmp = compare(**model, *run, *ref, tip_node(**model));
    REQUIRE_MESSAGE(cmp.is_ok(), cmp.message());
    return cmp->rms_mean;
}

}  // namespace

TEST_CASE("auto settings: the chosen mode count, re-run from scratch, meets the error budget; one fewer does not") {
    const SceneCase c = squat_box();
    const int frames = 60;
    AutoOptions o;
    o.frames = frames;
    o.timing_reps = 1;
    // Budgets inside the measured range: RMS 3.4e-4 (2-3 modes), 1.4e-4 (5), 5.0e-5 (8), floor 4.8e-5 (20+).
    for (double budget : {2e-4, 6e-5}) {
        AutoBudget b;
        b.error = budget;
        auto ch = choose_settings(c, b, o);
        REQUIRE_MESSAGE(ch.is_ok(), ch.message());
        const std::string path = ch->path == EmbeddingPath::Direct ? "direct" : "through_nodes";
        MESSAGE("budget " << budget << ": " << ch->modes << " modes, path " << path << ", measured RMS "
                          << ch->rms << ", " << ch->ms << " ms/frame, " << ch->wasted_modes
                          << " modes above the time step's resolution");
        REQUIRE(ch->budget_met);
        CHECK(ch->rms <= budget);
        const double again = rerun_error(c, ch->knobs, frames);
        CHECK(again <= budget);
        CHECK(again == doctest::Approx(ch->rms).epsilon(1e-9));  // deterministic
        if (ch->modes > 1) {
            Knobs fewer = ch->knobs;
            fewer.modes = ch->modes - 1;
            CHECK(rerun_error(c, fewer, frames) > budget);  // the smallest that meets it
        }
    }
}

TEST_CASE("auto settings: an unreachable error budget is reported, not faked") {
    const SceneCase c = squat_box();
    AutoOptions o;
    o.frames = 30;
    o.timing_reps = 1;
    o.tune_path = false;
    AutoBudget b;
    b.error = 1e-9;
    auto ch = choose_settings(c, b, o);
    REQUIRE(ch.is_ok());
    CHECK_FALSE(ch->budget_met);
    CHECK_FALSE(ch->notes.empty());
    CHECK(ch->rms > 1e-9);
}

TEST_CASE("auto settings: a generous frame budget is met, an impossible one says so") {
    const SceneCase c = squat_box();
    AutoOptions o;
    o.frames = 20;
    o.timing_reps = 1;
    o.sweep = {5, 20};
    o.tune_path = false;
    AutoBudget b;
    b.frame_ms = 1e4;
    auto ch = choose_settings(c, b, o);
    REQUIRE(ch.is_ok());
    CHECK(ch->budget_met);
    CHECK(ch->ms <= 1e4);
    b.frame_ms = 1e-9;
    auto none = choose_settings(c, b, o);
    REQUIRE(none.is_ok());
    CHECK_FALSE(none->budget_met);
}

TEST_CASE("auto settings: modes with omega dt > 2 are counted as unresolved by the time step") {
    const SceneCase c = squat_box();
    auto m = bake_case(c, Knobs{}, nullptr);
    REQUIRE(m.is_ok());
    const auto& R = (*m)->regions[0];
    for (double dt : {1e-4, 1.0 / 60.0, 0.5}) {
        const auto res = mode_resolution(**m, dt);
        REQUIRE(res.size() == 1);
        int expect = 0;
        for (int i = 0; i < R.modes(); ++i) expect += std::sqrt(std::max(0.0, R.eigenvalues[i])) * dt <= 2.0;
        CHECK(res[0].resolved == expect);
        CHECK(res[0].modes == R.modes());
    }
    CHECK(mode_resolution(**m, 1e-6)[0].resolved == R.modes());  // tiny step: all resolved
    CHECK(mode_resolution(**m, 10.0)[0].resolved == 0);          // huge step: none
}

// ---- the subcommands of this work, end to end (bench, tradeoff, autobake, atlas) ----------
#include <fstream>

#include "tool_runner.hpp"

namespace {
using hmtest::run_tool;
using hmtest::tmp_path;
bool is_png(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    char m[8] = {};
    f.read(m, 8);
    return f && m[0] == '\x89' && m[1] == 'P' && m[2] == 'N' && m[3] == 'G';
}
}  // namespace

TEST_CASE("cli: bench, tradeoff (+ --replot), autobake and atlas run and write what they say") {
    const std::string scene = hmtest::path_in(HM_SCENE_DIR, "bar_cantilever.json");
    {
        const std::string js = tmp_path("hm_bench.json");
        const auto r = run_tool("bench --mesh bar1 --modes 10 --frames 5 --warmup 1 --backend cpu --data " +
                                std::string(HM_MESH_DATA) + " --json " + js);
        REQUIRE_MESSAGE(r.status == 0, r.out);
        CHECK(r.out.find("| bar1 |") != std::string::npos);
        std::ifstream f(js);
        const auto j = nlohmann::json::parse(f);
        REQUIRE(j["rows"].size() == 1);
        CHECK(j["rows"][0]["cpu"]["ok"].get<bool>());
        CHECK(j["rows"][0]["cpu"]["fps"].get<double>() > 0);
        CHECK(j["rows"][0]["cpu_ratio"].get<double>() > 0);
        CHECK(j["rows"][0]["modes"].get<int>() == 10);
    }
    {
        const std::string dir = tmp_path("hm_tradeoff_png"), js = tmp_path("hm_tradeoff.json");
        std::filesystem::remove_all(dir);
        const auto r = run_tool("tradeoff " + scene + " --frames 6 --reps 1 --modes 5 10 --quiet --json " + js +
                                " --png-dir " + dir);
        REQUIRE_MESSAGE(r.status == 0, r.out);
        std::ifstream f(js);
        const auto j = nlohmann::json::parse(f);
        CHECK(j["rows"].size() >= 13);  // baseline, 2 modes, 4 dt, 2 integrators, 2 masses, 2 paths, 2 warping, nonlinear
        bool nonlinear_row = false;
        for (const auto& row : j["rows"]) nonlinear_row = nonlinear_row || (row["knob"] == "deformation" && row["value"] == "nonlinear");
        CHECK(nonlinear_row);
        for (const auto& row : j["rows"]) CHECK(row["ok"].get<bool>());
        for (const char* p : {"_pareto.png", "_pareto_fine.png", "_modes.png"}) {
            const std::string png = dir + "/tradeoff_bar_cantilever" + p;
            CHECK_MESSAGE(is_png(png), png);
            CHECK(std::filesystem::file_size(png) < 100 * 1024);
        }
        std::filesystem::remove_all(dir);
        REQUIRE(run_tool("tradeoff --replot " + js + " --png-dir " + dir).status == 0);
        CHECK(is_png(dir + "/tradeoff_bar_cantilever_modes.png"));
    }
    {
        const std::string model = tmp_path("hm_auto.hmodel"), rep = tmp_path("hm_auto.json");
        const auto r = run_tool("autobake " + scene + " --error-budget 0.02 --frames 10 --reps 1 --quiet -o " + model +
                                " --report " + rep);
        REQUIRE_MESSAGE(r.status == 0, r.out);
        auto m = load_model(model);
        REQUIRE_MESSAGE(m.is_ok(), m.message());
        std::ifstream f(rep);
        const auto j = nlohmann::json::parse(f);
        CHECK(j["budget"]["met"].get<bool>());
        CHECK(j["measured"]["rms_mean"].get<double>() <= 0.02);
        CHECK(m->regions[0].modes() == j["choice"]["modes"].get<int>());
        CHECK(run_tool("autobake " + scene + " --error-budget 0.01 --frame-budget-ms 1 -o " + model).status == 2);
        CHECK(run_tool("autobake " + scene + " -o " + model).status == 2);
    }
    {
        const std::string md = tmp_path("hm_atlas.md");
        const auto r = run_tool("atlas --only base --quiet --md " + md);
        REQUIRE_MESSAGE(r.status == 0, r.out);
        std::ifstream f(md);
        const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        CHECK(text.find("| base |") != std::string::npos);
        CHECK(text.find("| ok |") != std::string::npos);
    }
    {
        // The face bends: every row finite and energy-bounded; the two held at a full turn are
        // refused at a step (max_step_rotation) and say so (docs/STABILITY.md).
        const std::string js = tmp_path("hm_atlas_face.json");
        const auto r = run_tool("atlas --only face-bend --quiet --json " + js);
        REQUIRE_MESSAGE(r.status == 0, r.out);
        std::ifstream f(js);
        const auto j = nlohmann::json::parse(f);
        REQUIRE(j.size() == 18);
        int refused = 0;
        for (const auto& row : j) {
            CAPTURE(row["case"].get<std::string>());
            CHECK(row["finite"].get<bool>());
            CHECK(row["bounded"].get<bool>());
            if (row["step_refused"].get<bool>()) {
                ++refused;
                CHECK(row["case"].get<std::string>().find("2 pi") != std::string::npos);
                CHECK(row["failure"].get<std::string>().find("max_step_rotation") != std::string::npos);
            }
        }
        CHECK(refused == 2);
    }
}

TEST_CASE("cli: a budget that is not met exits 3 from bake and from autobake, with the model written; usage errors exit 2") {
    // Exit status (src/cli/commands.hpp, README): 0 done, 1 error, 2 usage, 3 ran but the budget was not met.
    const std::string scene = hmtest::path_in(HM_SCENE_DIR, "bar_cantilever.json");
    const std::string quick = " --frames 5 --reps 1 --quiet -o ";
    {  // unreachable error budget: the closest setting is baked and reported, exit 3
        const std::string model = tmp_path("hm_missed_auto.hmodel"), rep = tmp_path("hm_missed_auto.json");
        std::filesystem::remove(model);
        std::filesystem::remove(rep);
        const auto r = run_tool("autobake " + scene + " --error-budget 1e-12" + quick + model + " --report " + rep);
        CHECK_MESSAGE(r.status == 3, r.out);
        CHECK(r.out.find("autobake: warning: the budget was not met") != std::string::npos);
        CHECK(load_model(model).is_ok());
        std::ifstream f(rep);
        REQUIRE(f);
        const auto j = nlohmann::json::parse(f);
        CHECK_FALSE(j["budget"]["met"].get<bool>());
    }
    {
        const std::string model = tmp_path("hm_missed_bake.hmodel");
        std::filesystem::remove(model);
        const auto r = run_tool("bake " + scene + " --error-budget 1e-12" + quick + model);
        CHECK_MESSAGE(r.status == 3, r.out);
        CHECK(r.out.find("bake: warning: the budget was not met") != std::string::npos);
        CHECK(load_model(model).is_ok());
        // an impossible frame budget: the same rule
        const auto t = run_tool("bake " + scene + " --frame-budget-ms 1e-9" + quick + model);
        CHECK_MESSAGE(t.status == 3, t.out);
        const auto a = run_tool("autobake " + scene + " --frame-budget-ms 1e-9" + quick + model);
        CHECK_MESSAGE(a.status == 3, a.out);
        // a budget that is met: 0 (autobake's met case: the test above)
        const auto ok = run_tool("bake " + scene + " --error-budget 0.5" + quick + model);
        CHECK_MESSAGE(ok.status == 0, ok.out);
        CHECK(ok.out.find("not met") == std::string::npos);
    }
    {  // usage errors: 2 from both
        const std::string model = tmp_path("hm_usage.hmodel");
        const std::string node = hmtest::path_in(HM_MESH_DATA, "bar1.node");
        CHECK(run_tool("bake " + scene + " --error-budget 0.01 --frame-budget-ms 1 -o " + model).status == 2);
        CHECK(run_tool("bake " + node + " --error-budget 0.01 -o " + model).status == 2);
        CHECK(run_tool("bake " + scene + " --error-budget 0.01 --frames 0 -o " + model).status == 2);
        CHECK(run_tool("autobake " + scene + " --error-budget 0.01 --reps 0 -o " + model).status == 2);
        CHECK(run_tool("autobake " + scene + " --error-budget 0.01 --frame-budget-ms 1 -o " + model).status == 2);
        // an error is 1: a scene that does not exist
        CHECK(run_tool("autobake /nonexistent/s.json --error-budget 0.01 -o " + model).status == 1);
        CHECK(run_tool("bake /nonexistent/s.json --error-budget 0.01 -o " + model).status == 1);
    }
}

TEST_CASE("reference: an orient action on a rigid region is driven rigidly with free translation; exact beats warped") {
    // A bar 1 x 0.2 x 0.2 m clamped at x = 0, soft flesh (E 1e5), rigid block for x > 0.75,
    // the block turned by pi/2 about the bar axis over 1 s (orientation only), under gravity.
    TetMesh mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    SceneDesc s = hmtest::hybrid_bar_scene(20, -1, 0.75, true);
    s.simulation.dt = 0.01;
    s.simulation.alpha = 1.0;
    ActionDesc turn;
    turn.type = ActionDesc::Type::Orient;
    turn.region = "block";
    turn.keys = {{{0, 0, 0, 0}}, {{1, 1.5707963267948966, 0, 0}}};
    s.actions.push_back(turn);
    const SceneCase c = SceneCase::from_memory(s, mesh, "turned_bar");
    auto base = bake_case(c, Knobs{}, nullptr);
    REQUIRE_MESSAGE(base.is_ok(), base.message());
    const Model& m = **base;
    ReferenceOptions ro;
    ro.frames = 120;
    auto ref = run_reference(c, m.tet_region, ro);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    REQUIRE(ref->finite);
    CHECK(ref->orients_driven == 1);
    CHECK(ref->orients_skipped == 0);
    // The block's nodes at the end: a rigid motion of their rest positions by the target rotation.
    std::vector<int> nodes;
    for (size_t t = 0; t < mesh.tets.size(); ++t)
        if (s.regions[static_cast<size_t>(m.tet_region[t])].name == "block")
            for (int v : mesh.tets[t]) nodes.push_back(v);
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    REQUIRE(nodes.size() > 4);
    const auto& x = ref->nodes.back();
    Eigen::Vector3d c0 = Eigen::Vector3d::Zero(), c1 = Eigen::Vector3d::Zero();
    for (int v : nodes) c0 += mesh.nodes[static_cast<size_t>(v)], c1 += x[static_cast<size_t>(v)];
    c0 /= double(nodes.size()), c1 /= double(nodes.size());
    const Eigen::Matrix3d R = Eigen::AngleAxisd(1.5707963267948966, Eigen::Vector3d::UnitX()).toRotationMatrix();
    double worst = 0;
    for (int v : nodes) worst = std::max(worst, (x[static_cast<size_t>(v)] - c1 - R * (mesh.nodes[static_cast<size_t>(v)] - c0)).norm());
    MESSAGE("reference block: off the target rigid motion by " << worst << " m; its centre moved " << (c1 - c0).transpose() << " m");
    CHECK(worst < 1e-9);
    CHECK(c1.y() < c0.y() - 1e-3);  // free translation: it sags under gravity
    // The reduced model with exact rigid kinematics is nearer this reference than the paper's form.
    double err[2] = {0, 0};
    for (int i = 0; i < 2; ++i) {
        Knobs k;
        k.rigid_kinematics = i == 0 ? RigidKinematics::Exact : RigidKinematics::Warped;
        RunOptions o;
        o.frames = ro.frames;
        o.timing_reps = 1;
        auto run = run_reduced(c, *base, k, o);
        REQUIRE_MESSAGE(run.is_ok(), run.message());
        REQUIRE(run->finite);
        auto cmp = compare(m, *run, *ref, tip_node(m));
        REQUIRE_MESSAGE(cmp.is_ok(), cmp.message());
        err[i] = cmp->rms_mean;
    }
    MESSAGE("rms error against the driven reference: exact " << err[0] << ", warped " << err[1] << " of the diagonal");
    CHECK(err[0] < err[1]);
}

TEST_CASE("evaluation: an orient action the reference cannot apply is left out alone; the ones it drives stay in") {
    // Scene A: the clamped hybrid bar with its rigid block turned by pi/2 (the reference drives
    // it). Scene B: A plus an orient action on the deformable flesh (the reference cannot apply
    // it). B's error is measured on a reduced run without the flesh action only, so it is A's
    // problem in both solvers and must give A's error; a run that dropped every orient action
    // would compare an unturned block with a turned one.
    TetMesh mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    SceneDesc a = hmtest::hybrid_bar_scene(20, -1, 0.75, true);
    a.simulation.dt = 0.01;
    a.simulation.alpha = 1.0;
    ActionDesc turn;
    turn.type = ActionDesc::Type::Orient;
    turn.region = "block";
    turn.keys = {{{0, 0, 0, 0}}, {{1, 1.5707963267948966, 0, 0}}};
    a.actions.push_back(turn);
    SceneDesc b = a;
    ActionDesc hold = turn;
    hold.region = "body";
    hold.keys = {{{0, 0, 0, 0}}, {{0.5, 0, 0.3, 0}}};
    b.actions.push_back(hold);
    const SceneCase ca = SceneCase::from_memory(a, mesh, "turned_bar");
    const SceneCase cb = SceneCase::from_memory(b, mesh, "turned_bar_and_flesh");
    Evaluator ea(ca, 120, 1), eb(cb, 120, 1);
    REQUIRE(ea.init().is_ok());
    REQUIRE(eb.init().is_ok());
    const Measured ma = ea.measure(Knobs{}, false), mb = eb.measure(Knobs{}, false);
    REQUIRE_MESSAGE(ma.ok, ma.error);
    REQUIRE_MESSAGE(mb.ok, mb.error);
    auto rb = eb.reference(1.0);
    REQUIRE(rb.is_ok());
    CHECK((*rb)->orients_driven == 1);
    REQUIRE((*rb)->orients_skipped_actions.size() == 1);
    CHECK((*rb)->orients_skipped_actions[0] == 1);
    CHECK(mb.run.orient_actions == 2);  // the scene as given runs both
    // What dropping every orient action would measure: the unturned block against the turned one.
    RunOptions none;
    none.frames = 120;
    none.skip_orient = true;
    auto unturned = run_reduced(cb, mb.model, Knobs{}, none);
    REQUIRE(unturned.is_ok());
    auto wrong = compare(*mb.model, *unturned, **rb, tip_node(*mb.model));
    REQUIRE(wrong.is_ok());
    MESSAGE("rms vs reference: block turned " << ma.cmp.rms_mean << ", block turned + flesh orient " << mb.cmp.rms_mean
            << ", every orient action dropped " << wrong->rms_mean);
    CHECK(mb.cmp.rms_mean == doctest::Approx(ma.cmp.rms_mean).epsilon(1e-9));
    CHECK(wrong->rms_mean > 1.5 * ma.cmp.rms_mean);
}

TEST_CASE("auto settings: the tier is a knob; an error budget warping cannot reach is met in the nonlinear tier") {
    // A soft clamped bar sagging far under gravity and pushed sideways: the warped tier's error
    // floors at a few percent whatever the mode count (docs/ACCURACY.md), the nonlinear tier's
    // falls below one.
    TetMesh mesh = hmtest::box_mesh(12, 2, 2, 1.2, 0.2, 0.2);
    SceneDesc s = hmtest::one_region_scene(3e5, 0.35, 1000, 20);
    s.lumped_mass = true;
    s.anchors.push_back({{-0.01, -1, -1}, {0.01, 1, 1}});
    s.simulation.dt = 0.01;
    s.simulation.alpha = 2.0;
    ActionDesc push;
    push.type = ActionDesc::Type::Force;
    push.box = {{1.19, -1, -1}, {1.21, 1, 1}};
    push.force = Eigen::Vector3d(0, 0, 1.0);
    push.start = 0.6;
    s.actions.push_back(push);
    const SceneCase c = SceneCase::from_memory(s, mesh, "soft_bar");
    AutoOptions o;
    o.frames = 100;
    o.timing_reps = 1;
    o.sweep = {5, 10, 20, 40};
    o.tune_path = false;
    AutoBudget b;
    b.error = 0.01;
    auto ch = choose_settings(c, b, o);
    REQUIRE_MESSAGE(ch.is_ok(), ch.message());
    for (const auto& n : ch->notes) MESSAGE(n);
    double warped_best = 1e300;
    for (const auto& p : ch->points)
        if (p.deformation == "warped" && p.ok) warped_best = std::min(warped_best, p.rms);
    MESSAGE("warped best " << warped_best << "; chosen " << ch->deformation << " at " << ch->modes << " modes: RMS " << ch->rms);
    CHECK(warped_best > b.error);  // the scene's tier cannot
    CHECK(ch->deformation == "nonlinear");
    CHECK(ch->budget_met);
    CHECK(ch->rms <= b.error);
    REQUIRE(ch->knobs.nonlinear.has_value());
    CHECK(*ch->knobs.nonlinear);
    // Re-measured from scratch with the chosen knobs: it still meets the budget.
    Evaluator ev(c, 100, 1);
    REQUIRE(ev.init().is_ok());
    const Measured again = ev.measure(ch->knobs, false);
    REQUIRE_MESSAGE(again.ok, again.error);
    CHECK(again.cmp.rms_mean <= b.error);
    // Without the knob the same search misses.
    o.consider_nonlinear = false;
    auto off = choose_settings(c, b, o);
    REQUIRE(off.is_ok());
    CHECK_FALSE(off->budget_met);
    CHECK(off->deformation == "warped");
}

TEST_CASE("auto settings: a model with a rigid region is measured in the nonlinear tier with the rotation-aware kinematics") {
    // The hybrid bar (soft flesh, rigid block for x > 0.75) sagging under gravity. The search
    // used to skip the nonlinear tier for rigid models (with linear kinematics create_body
    // refuses them); with the rotation-aware kinematics it runs, and meets a budget warping
    // floors above.
    TetMesh mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    SceneDesc s = hmtest::hybrid_bar_scene(20, -1, 0.75, true);
    s.simulation.dt = 0.01;
    s.simulation.alpha = 1.0;
    const SceneCase c = SceneCase::from_memory(s, mesh, "hybrid_bar");
    AutoOptions o;
    o.frames = 80;
    o.timing_reps = 1;
    o.sweep = {5, 10, 20};
    o.tune_path = false;
    o.tune_cap = false;
    AutoBudget b;
    b.error = 0.025;
    auto ch = choose_settings(c, b, o);
    REQUIRE_MESSAGE(ch.is_ok(), ch.message());
    for (const auto& n : ch->notes) MESSAGE(n);
    int nonlinear_failed = 0;
    double warped_best = 1e300;
    std::map<int, double> warped_boundary;
    for (const auto& p : ch->points) {
        MESSAGE(p.what << " " << p.deformation << " " << p.modes << " modes: ok " << p.ok << ", RMS " << p.rms << ", boundary "
                       << p.boundary << ", " << p.ms << " ms");
        if (p.deformation == "nonlinear" && !p.ok) ++nonlinear_failed;
        if (p.deformation == "warped" && p.ok) warped_best = std::min(warped_best, p.rms), warped_boundary[p.modes] = p.boundary;
    }
    CHECK(nonlinear_failed == 0);
    CHECK(warped_best > b.error);  // the scene's tier cannot
    CHECK(ch->deformation == "nonlinear");
    CHECK(ch->rotation_aware);
    CHECK(ch->budget_met);
    CHECK(ch->rms <= b.error);
    // The interface holds no worse than in the warped tier at any swept mode count.
    REQUIRE(warped_boundary.size() == 3);
    for (const auto& [k, dev] : warped_boundary) CHECK(ch->boundary <= dev);
    // The choice's JSON says how to ask for it.
    const auto j = nlohmann::json::parse(to_json_text(*ch));
    CHECK(j["choice"]["deformation"] == "nonlinear");
    CHECK(j["choice"]["warping"] == true);
    // Re-measured from scratch with the chosen knobs: the rotation-aware kinematics, and it
    // still meets the budget.
    REQUIRE(ch->knobs.nonlinear.has_value());
    const SceneDesc applied = apply_knobs(c.scene, ch->knobs, nullptr);
    CHECK(applied.simulation.nonlinear);
    CHECK(applied.simulation.warping);
    Evaluator ev(c, 80, 1);
    REQUIRE(ev.init().is_ok());
    const Measured again = ev.measure(ch->knobs, false);
    REQUIRE_MESSAGE(again.ok, again.error);
    CHECK(again.cmp.rms_mean <= b.error);
}
