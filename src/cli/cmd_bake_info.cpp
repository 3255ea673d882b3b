// `hybridmodal bake` and `hybridmodal info`.
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "evaluation/auto_settings_json.hpp"
#include "hybridmodal/auto_settings.hpp"
#include "cli/commands.hpp"
#include "cli/depfile.hpp"
#include "hybridmodal/bake.hpp"

namespace hm::cli {
using namespace hm::eval;  // the evaluation harness (library hybridmodal::reference)
namespace {

struct BakeArgs {
    std::string input, output;
    std::string depfile;  ///< --depfile: Make-style list of the files the bake read (cli/depfile.hpp)
    double E = 1e6, nu = 0.45, rho = 1000;
    int modes = 20;
    std::vector<double> anchor_boxes;
    bool lumped = false, quiet = false;
    int max_constrained = -1;
    double error_budget = -1, frame_budget_ms = -1;
    int frames = 100, reps = 3;  ///< with a budget: frames measured, timing repetitions (as autobake)
};

// --error-budget / --frame-budget-ms: measure against the full-space reference and
// pick the modes, render path and interface cap (hybridmodal/auto_settings.hpp).
int run_budget_bake(const BakeArgs& a) {
    auto c = SceneCase::load(a.input);
    if (!c) {
        std::cerr << "hybridmodal bake: " << c.message() << "\n";
        return 1;
    }
    AutoOptions opt;
    opt.frames = a.frames;
    opt.timing_reps = a.reps;
    if (!a.quiet) opt.log = [](const std::string& s) { std::cerr << "[bake budget] " << s << "\n"; };
    auto ch = choose_settings(*c, AutoBudget{a.error_budget, a.frame_budget_ms}, opt);
    if (!ch) {
        std::cerr << "hybridmodal bake: " << ch.message() << "\n";
        return 1;
    }
    if (auto st = save_model(*ch->model, a.output); !st) {
        std::cerr << "hybridmodal bake: " << st.message() << "\n";
        return 1;
    }
    if (!a.depfile.empty()) {
        if (auto st = write_depfile(a.depfile, a.output, scene_input_files(c->scene)); !st) {
            std::cerr << "hybridmodal bake: " << st.message() << "\n";
            return 1;
        }
    }
    std::cout << to_json(*ch).dump(2) << "\n";
    if (!ch->budget_met) {
        std::cerr << "hybridmodal bake: warning: the budget was not met (see notes); " << a.output
                  << " holds the closest setting\n";
        return kExitGoalMissed;
    }
    return kExitOk;
}

int run_bake(const BakeArgs& a) {
    const std::string ext = std::filesystem::path(a.input).extension().string();
    if (a.error_budget > 0 || a.frame_budget_ms > 0) {
        if (ext != ".json") {
            std::cerr << "hybridmodal bake: --error-budget / --frame-budget-ms need a scene file (.json)\n";
            return kExitUsage;
        }
        if (a.error_budget > 0 && a.frame_budget_ms > 0) {
            std::cerr << "hybridmodal bake: give either --error-budget or --frame-budget-ms, not both\n";
            return kExitUsage;
        }
        if (a.frames < 1 || a.reps < 1) {
            std::cerr << "hybridmodal bake: --frames and --reps must be >= 1\n";
            return kExitUsage;
        }
        return run_budget_bake(a);
    }
    SceneDesc scene;
    if (ext == ".json") {
        auto s = load_scene(a.input);
        if (!s) {
            std::cerr << "hybridmodal bake: " << s.message() << "\n";
            return 1;
        }
        scene = std::move(s.value());
        if (a.lumped) scene.lumped_mass = true;
    } else {
        // A bare mesh: all tets one deformable region.
        if (!(a.E > 0) || !(a.nu >= 0 && a.nu < 0.5) || !(a.rho > 0) || a.modes <= 0) {
            std::cerr << "hybridmodal bake: need --E > 0, 0 <= --nu < 0.5, --rho > 0, --modes > 0\n";
            return 1;
        }
        if (a.anchor_boxes.size() % 6 != 0) {
            std::cerr << "hybridmodal bake: --anchor-box takes 6 numbers x0 y0 z0 x1 y1 z1\n";
            return 1;
        }
        scene.mesh = a.input;
        scene.materials["material"] = Material{a.E, a.nu, a.rho};
        RegionDesc r;
        r.name = "body";
        r.material = "material";
        r.modes = a.modes;
        scene.regions.push_back(r);
        for (size_t i = 0; i < a.anchor_boxes.size(); i += 6) {
            Box b;
            b.lo = {a.anchor_boxes[i], a.anchor_boxes[i + 1], a.anchor_boxes[i + 2]};
            b.hi = {a.anchor_boxes[i + 3], a.anchor_boxes[i + 4], a.anchor_boxes[i + 5]};
            scene.anchors.push_back(b);
        }
        scene.lumped_mass = a.lumped;
    }
    if (a.max_constrained >= 0) scene.max_constrained_nodes = a.max_constrained;
    BakeOptions opt;
    if (!a.quiet)
        opt.progress = [](const std::string& stage, double f) {
            std::cerr << "[bake " << std::setw(3) << static_cast<int>(std::lround(100 * f)) << "%] " << stage << "\n";
        };
    auto model = bake_scene(scene, opt);
    if (!model) {
        std::cerr << "hybridmodal bake: " << model.message() << "\n";
        return 1;
    }
    for (const auto& w : model->info.warnings) std::cerr << "hybridmodal bake: warning: " << w << "\n";
    if (auto st = save_model(*model, a.output); !st) {
        std::cerr << "hybridmodal bake: " << st.message() << "\n";
        return 1;
    }
    if (!a.depfile.empty()) {
        if (auto st = write_depfile(a.depfile, a.output, scene_input_files(scene)); !st) {
            std::cerr << "hybridmodal bake: " << st.message() << "\n";
            return 1;
        }
    }
    std::cout << "baked " << a.output << ": " << model->rest_positions.size() << " nodes, " << model->tets.size()
              << " tets, " << model->regions.size() << " regions, " << model->total_modes << " modes, "
              << model->free_dofs() << " free DOFs after boundary constraints, " << std::fixed << std::setprecision(3)
              << model->info.total_seconds << " s\n";
    return 0;
}

nlohmann::json info_json(const Model& m) {
    nlohmann::json j;
    j["nodes"] = m.rest_positions.size();
    j["tets"] = m.tets.size();
    j["total_modes"] = m.total_modes;
    j["free_dofs"] = m.free_dofs();
    j["bbox_diagonal"] = m.bbox_diagonal;
    j["render_vertices"] = m.render.rest.size();
    j["render_triangles"] = m.render.triangles.size();
    for (const auto& R : m.regions) {
        nlohmann::json r;
        r["name"] = R.name;
        r["kind"] = R.kind == RegionKind::Rigid ? "rigid" : "deformable";
        r["material"] = R.material_name;
        r["nodes"] = R.local_nodes();
        r["tets"] = R.tets.size();
        r["modes"] = R.modes();
        r["rigid_modes"] = R.rigid_modes;
        r["mass"] = R.mass;
        int anch = 0;
        for (auto a : R.anchored) anch += a;
        r["anchored_nodes"] = anch;
        std::vector<double> ev(R.eigenvalues.data(), R.eigenvalues.data() + R.eigenvalues.size()), hz;
        for (double l : ev) hz.push_back(std::sqrt(std::max(0.0, l)) / (2 * M_PI));
        r["eigenvalues"] = ev;
        r["frequencies_hz"] = hz;
        j["regions"].push_back(r);
    }
    j["interfaces"] = nlohmann::json::array();
    for (const auto& I : m.interfaces) {
        nlohmann::json f;
        f["regions"] = {m.regions[I.region_a].name, m.regions[I.region_b].name};
        f["nodes"] = I.nodes;
        std::vector<int> c;
        for (int k : I.constrained) c.push_back(I.nodes[k]);
        f["constrained"] = c;
        j["interfaces"].push_back(f);
    }
    j["boundary_rank"] = m.boundary_rank;
    j["bake_seconds"] = m.info.total_seconds;
    for (const auto& [k, v] : m.info.stage_seconds) j["bake_stage_seconds"][k] = v;
    j["options"] = {{"mass", m.info.lumped_mass ? "lumped" : "consistent"},
                    {"max_constrained_nodes", m.info.max_constrained_nodes},
                    {"mesh", m.info.mesh_source},
                    {"surface", m.info.surface_source}};
    j["warnings"] = m.info.warnings;
    return j;
}

int run_info(const std::string& path, bool json) {
    auto m = load_model(path);
    if (!m) {
        std::cerr << "hybridmodal info: " << m.message() << "\n";
        return 1;
    }
    const auto j = info_json(*m);
    if (json) {
        std::cout << j.dump(2) << "\n";
        return 0;
    }
    std::cout << path << ": " << j["nodes"] << " nodes, " << j["tets"] << " tets, " << j["total_modes"] << " modes, "
              << j["free_dofs"] << " free DOFs, baked in " << m->info.total_seconds << " s\n";
    for (const auto& [k, v] : m->info.stage_seconds) std::cout << "  bake stage " << k << ": " << v << " s\n";
    for (const auto& r : j["regions"]) {
        std::cout << "region " << r["name"].get<std::string>() << " (" << r["kind"].get<std::string>() << ", "
                  << r["material"].get<std::string>() << "): " << r["nodes"] << " nodes, " << r["tets"] << " tets, "
                  << r["modes"] << " modes (" << r["rigid_modes"] << " rigid)\n";
        const auto& ev = r["eigenvalues"];
        const auto& hz = r["frequencies_hz"];
        for (size_t i = 0; i < ev.size(); ++i)
            std::cout << "  mode " << std::setw(3) << i << ": lambda " << std::setw(14) << ev[i].get<double>()
                      << " rad^2/s^2   f " << std::setw(10) << hz[i].get<double>() << " Hz\n";
    }
    for (const auto& f : j["interfaces"])
        std::cout << "interface " << f["regions"][0].get<std::string>() << " / " << f["regions"][1].get<std::string>()
                  << ": " << f["nodes"].size() << " nodes, constrained " << f["constrained"].dump() << "\n";
    std::cout << "boundary constraint rank " << j["boundary_rank"] << "\n";
    for (const auto& w : m->info.warnings) std::cout << "warning: " << w << "\n";
    return 0;
}

}  // namespace

void add_bake(CLI::App& app, int& rc) {
    auto a = std::make_shared<BakeArgs>();
    auto* c = app.add_subcommand("bake", "bake a scene (.json) or a bare tet mesh (.node/.msh) into a model file");
    c->add_option("input", a->input, "SCENE.json, or MESH.node / MESH.msh")->required();
    c->add_option("-o,--output", a->output, "output MODEL.hmodel")->required();
    c->add_option("--E", a->E, "Young's modulus [Pa] (bare mesh)");
    c->add_option("--nu", a->nu, "Poisson ratio (bare mesh)");
    c->add_option("--rho", a->rho, "density [kg/m^3] (bare mesh)");
    c->add_option("--modes", a->modes, "modes to keep (bare mesh)");
    c->add_option("--anchor-box", a->anchor_boxes, "x0 y0 z0 x1 y1 z1: fix the nodes inside (repeatable)")->expected(6)->take_all();
    c->add_option("--max-constrained-nodes", a->max_constrained, "constrained nodes per interface (override)");
    c->add_flag("--lumped", a->lumped, "lumped mass matrix");
    c->add_option("--error-budget", a->error_budget,
                  "pick the fewest modes whose RMS error vs the full-space reference is below this fraction of the bbox diagonal");
    c->add_option("--frame-budget-ms", a->frame_budget_ms, "pick the most accurate setting whose frame time fits [ms]");
    c->add_option("--frames", a->frames, "with a budget: frames of the scene to measure (default 100)");
    c->add_option("--reps", a->reps, "with a budget: timing repetitions (default 3)");
    c->add_flag("-q,--quiet", a->quiet, "no progress output");
    c->add_option("--depfile", a->depfile,
                  "write a Make-style depfile: OUTPUT: the scene and every mesh/surface/collider file it reads");
    c->callback([a, &rc] { rc = run_bake(*a); });
}

void add_info(CLI::App& app, int& rc) {
    auto path = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    auto* c = app.add_subcommand("info", "print a model's counts, modes, interfaces and bake timings");
    c->add_option("model", *path, "MODEL.hmodel")->required();
    c->add_flag("--json", *json, "print JSON");
    c->callback([path, json, &rc] { rc = run_info(*path, *json); });
}

}  // namespace hm::cli
