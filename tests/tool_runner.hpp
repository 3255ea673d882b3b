// Runs the hybridmodal tool (HM_TOOL_PATH) from a test: popen, output captured, exit code.
#pragma once
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace hmtest {

struct ToolRun {
    int status = -1;  ///< exit code (-1 if signalled)
    std::string out;  ///< stdout and stderr together
};

/// `hybridmodal ARGS 2>&1`.
inline ToolRun run_tool(const std::string& args) {
    const std::string cmd = std::string(HM_TOOL_PATH) + " " + args + " 2>&1";
    ToolRun r;
    FILE* p = popen(cmd.c_str(), "r");
    REQUIRE(p);
    std::array<char, 4096> buf{};
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
    const int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    return r;
}

/// A path in the system's temporary directory.
inline std::string tmp_path(const std::string& name) { return (std::filesystem::temp_directory_path() / name).string(); }

}  // namespace hmtest
