// Subcommands of the `hybridmodal` tool.
#pragma once
#include <CLI/CLI.hpp>

namespace hm::cli {
// Exit status of every subcommand (README.md, "The tool"): 0 done; 1 an error (one line on
// stderr); 2 a usage error (bad or missing options); 3 the command ran and wrote what it was
// asked to, but the goal it was given was not met (`bake` with --error-budget or
// --frame-budget-ms, `autobake`: the budget; the printed report says why).
inline constexpr int kExitOk = 0;
inline constexpr int kExitError = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitGoalMissed = 3;

void add_bake(CLI::App& app, int& rc);
void add_info(CLI::App& app, int& rc);
void add_simulate(CLI::App& app, int& rc);
void add_devices(CLI::App& app, int& rc);
void add_bench(CLI::App& app, int& rc);
void add_render(CLI::App& app, int& rc);  // cmd_render.cpp (offscreen renderer, docs/RENDERING.md)
void add_view(CLI::App& app, int& rc);  // cmd_view.cpp (the viewer, when built with GLFW)
}  // namespace hm::cli
