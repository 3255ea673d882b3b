// `hybridmodal autobake SCENE.json (--error-budget E | --frame-budget-ms T) -o MODEL.hmodel`:
// measures the scene against the full-space reference, picks the settings
// (auto_settings.hpp) and bakes the model with them. Prints a JSON report
// (also to --report): the choice, what was measured, which modes the time
// step cannot resolve, and the runtime settings a model file does not hold
// (render path). Exit status 3 (commands.hpp) when the budget was not met:
// the model and the report are written all the same.
#include <fstream>
#include <iostream>

#include "evaluation/auto_settings_json.hpp"
#include "hybridmodal/auto_settings.hpp"
#include "cli/commands.hpp"
#include "cli/trade_commands.hpp"

namespace hm::cli {
using namespace hm::eval;  // the evaluation harness (library hybridmodal::reference)
namespace {

struct AutoArgs {
    std::string scene, output, report;
    double error_budget = -1, frame_budget = -1;
    int frames = 100, reps = 3;
    bool quiet = false;
};

int run_autobake(const AutoArgs& a) {
    if ((a.error_budget > 0) == (a.frame_budget > 0)) {
        std::cerr << "hybridmodal autobake: give exactly one of --error-budget E (> 0) or --frame-budget-ms T (> 0)\n";
        return kExitUsage;
    }
    if (a.frames < 1 || a.reps < 1) {
        std::cerr << "hybridmodal autobake: --frames and --reps must be >= 1\n";
        return kExitUsage;
    }
    auto cs = SceneCase::load(a.scene);
    if (!cs) {
        std::cerr << "hybridmodal autobake: " << cs.message() << "\n";
        return 1;
    }
    AutoOptions o;
    o.frames = a.frames;
    o.timing_reps = a.reps;
    if (!a.quiet) o.log = [](const std::string& s) { std::cerr << "[autobake] " << s << "\n"; };
    AutoBudget b;
    b.error = a.error_budget;
    b.frame_ms = a.frame_budget;
    auto ch = choose_settings(*cs, b, o);
    if (!ch) {
        std::cerr << "hybridmodal autobake: " << ch.message() << "\n";
        return 1;
    }
    if (auto st = save_model(*ch->model, a.output); !st) {
        std::cerr << "hybridmodal autobake: " << st.message() << "\n";
        return 1;
    }
    nlohmann::json j = to_json(*ch);
    j["scene"] = a.scene;
    j["model"] = a.output;
    j["frames"] = a.frames;
    const std::string text = j.dump(2);
    std::cout << text << "\n";
    if (!a.report.empty()) {
        std::ofstream f(a.report);
        if (!f) {
            std::cerr << "hybridmodal autobake: cannot write " << a.report << "\n";
            return 1;
        }
        f << text << "\n";
    }
    if (!ch->budget_met) {
        std::cerr << "hybridmodal autobake: warning: the budget was not met (see notes); " << a.output
                  << " holds the closest setting\n";
        return kExitGoalMissed;
    }
    return kExitOk;
}

}  // namespace

void add_autobake(CLI::App& app, int& rc) {
    auto a = std::make_shared<AutoArgs>();
    auto* c = app.add_subcommand("autobake", "bake a scene with settings chosen to meet an error or frame-time budget");
    c->add_option("scene", a->scene, "SCENE.json")->required();
    auto* e = c->add_option("--error-budget", a->error_budget, "RMS node error vs the co-rotational reference (fraction of the bbox diagonal)");
    auto* t = c->add_option("--frame-budget-ms", a->frame_budget, "median frame time (step + reconstruction) [ms]");
    e->excludes(t);
    c->add_option("-o,--output", a->output, "MODEL.hmodel")->required();
    c->add_option("--frames", a->frames, "frames of the scene to measure (default 100)");
    c->add_option("--reps", a->reps, "timing repetitions (default 3)");
    c->add_option("--report", a->report, "also write the JSON report here");
    c->add_flag("--quiet", a->quiet, "no progress on stderr");
    c->callback([a, &rc] { rc = run_autobake(*a); });
}

}  // namespace hm::cli
