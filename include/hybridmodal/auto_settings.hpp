// hybridmodal — automatic choice of the reduced settings of a scene ("model only what a
// scene requires"): given an error budget (RMS node error vs the full-space
// co-rotational reference, as a fraction of the bbox diagonal, mean over the
// run) or a frame budget (ms per frame), pick the mode count, the
// constrained-interface-node cap and the render path, by measurement.
//
//  * Modes above what the time step resolves are reported: a mode with
//    omega dt > 2 (omega = sqrt(lambda)) is damped by backward Euler by
//    1/sqrt(1 + (omega dt)^2) <= 0.45 per step (under 10% after 3 steps) and
//    Newmark maps it to at most 4 steps per period: it cannot be seen at that
//    frame rate. It still carries its static share f / omega^2, which is why the
//    error budget (not the cut alone) decides.
//  * Error budget: the smallest mode count meeting it, by bisection between
//    the bracketing points of a measured sweep (5, 10, 20, 40, 80, 160, clipped).
//  * Frame budget: the largest mode count whose median frame time fits
//    (bisection on the measured times), then the lowest error among those.
//  * Render path: Direct (render vertices only) vs ThroughNodes (tet nodes,
//    then the embedding), the faster one unless it breaks the error budget.
//  * Constrained-node cap (scenes with interfaces): candidates 1, 2, 4, 8 and
//    the default; the one with the lowest max(RMS error, boundary deviation)
//    that keeps >= max(6, k/4) free DOFs and meets the budget.
// Library hybridmodal::reference (an asset pipeline calls choose_settings without the
// tool; `hybridmodal autobake` and `bake --error-budget/--frame-budget-ms` call it too).
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "hybridmodal/evaluation.hpp"

namespace hm::eval {

struct AutoBudget {
    double error = -1;     ///< > 0: RMS node error budget (fraction of the bbox diagonal)
    double frame_ms = -1;  ///< > 0: frame time budget [ms] (step + reconstruction, median)
};

struct AutoOptions {
    int frames = 100;                               ///< frames at the scene's dt
    int timing_reps = 3;
    std::vector<int> sweep{5, 10, 20, 40, 80, 160};  ///< clipped to the free DOFs
    int max_bisection = 8;
    bool tune_cap = true;
    bool tune_path = true;
    /// Also measure the nonlinear tier (exact co-rotational forces, modal derivatives) over the
    /// sweep when the scene's tier is linear or warped (with the rotation-aware kinematics when
    /// the model has a rigid region): an error budget the scene's tier cannot reach may be met
    /// there; under a frame budget it is chosen when it fits with a lower error.
    bool consider_nonlinear = true;
    std::function<void(const std::string&)> log;
};

/// One measured setting (a row of the choice's log).
struct AutoPoint {
    std::string what;  ///< "sweep", "bisect", "path", "cap"
    std::string deformation;  ///< the tier measured: "linear", "warped" or "nonlinear"
    int modes = 0;
    int cap = -1;
    EmbeddingPath path = EmbeddingPath::ThroughNodes;
    double rms = 0, max_node = 0, boundary = 0, ms = 0;
    int free_dofs = 0;
    bool ok = false;
};

/// Per deformable region: which of its modes the time step resolves.
struct ModeResolution {
    std::string region;
    int modes = 0;               ///< modes in the probed model
    int resolved = 0;            ///< modes with omega dt <= 2
    double omega_dt_last = 0;    ///< omega dt of the highest mode probed
    double cutoff_hz = 0;        ///< 2 / (2 pi dt)
};

struct AutoChoice {
    bool budget_met = false;
    std::string mode;            ///< "error" or "frame"
    double budget = 0;
    int modes = 0;               ///< per deformable region (the knob)
    std::string deformation;     ///< the tier chosen ("linear", "warped", "nonlinear"; knobs.nonlinear)
    bool rotation_aware = false; ///< nonlinear with the rotation-aware (warped) kinematics (a model with a rigid region)
    int constrained_cap = -2;    ///< as Knobs::constrained_cap (-2: the scene's)
    EmbeddingPath path = EmbeddingPath::ThroughNodes;
    double rms = 0, max_node = 0, boundary = 0, ms = 0;  ///< measured at the choice
    int free_dofs = 0;
    int wasted_modes = 0;        ///< modes of the choice with omega dt > 2
    std::vector<ModeResolution> resolution;
    std::vector<AutoPoint> points;
    std::vector<std::string> notes;
    Knobs knobs;                 ///< the chosen knobs
    ModelPtr model;              ///< baked with them
};

/// Counts, per deformable region of `m`, the modes with omega dt <= 2.
std::vector<ModeResolution> mode_resolution(const Model& m, double dt);

/// Measures and chooses. Errors only when the scene cannot be baked or run at all.
Result<AutoChoice> choose_settings(const SceneCase& c, const AutoBudget& budget, const AutoOptions& o = {});

/// The choice as the JSON report `hybridmodal autobake` prints (budget, choice, measured,
/// resolution, points, notes), `indent` spaces per level (-1: one line).
std::string to_json_text(const AutoChoice& c, int indent = 2);

}  // namespace hm::eval
