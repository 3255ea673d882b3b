// Subcommands of the `hybridmodal` tool.
#pragma once
#include <CLI/CLI.hpp>

namespace hm::cli {
void add_bake(CLI::App& app, int& rc);
void add_info(CLI::App& app, int& rc);
void add_simulate(CLI::App& app, int& rc);
void add_devices(CLI::App& app, int& rc);
void add_bench(CLI::App& app, int& rc);
void add_render(CLI::App& app, int& rc);  // cmd_render.cpp (offscreen renderer, docs/RENDERING.md)
void add_view(CLI::App& app, int& rc);  // cmd_view.cpp (the viewer, when built with GLFW)
}  // namespace hm::cli
