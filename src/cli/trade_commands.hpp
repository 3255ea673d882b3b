// Subcommands of the speed/accuracy work (bench, tradeoff, autobake, atlas).
// add_bench() (declared in commands.hpp) registers all four.
#pragma once
#include <CLI/CLI.hpp>

namespace hm::cli {
void add_tradeoff(CLI::App& app, int& rc);
void add_autobake(CLI::App& app, int& rc);
void add_atlas(CLI::App& app, int& rc);
}  // namespace hm::cli
