// The Vulkan backend for a test, on lavapipe with the validation layers on; without a usable
// device the test fails, unless HM_ALLOW_NO_VULKAN=1 (then null: the test skips itself).
#pragma once
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "hybridmodal/vulkan_backend.hpp"

namespace hmtest {

inline std::unique_ptr<hm::VulkanBackend> vulkan_or_skip() {
    hm::VulkanBackendDesc desc;
    desc.validation = true;
    auto r = hm::make_vulkan_backend(desc);
    if (!r) {
        const char* e = std::getenv("HM_ALLOW_NO_VULKAN");
        if (e && std::string(e) == "1") return nullptr;
        FAIL("no usable Vulkan device: " << r.message() << " (set HM_ALLOW_NO_VULKAN=1 to skip)");
    }
    return std::move(r.value());
}

/// Render positions per recorded frame.
using Frames = std::vector<std::vector<float>>;
/// One run of a test scene on `backend` (null: the CPU backend): fills the recorded frames and
/// the final reduced state.
using BackendRun = std::function<void(std::unique_ptr<hm::ReconstructionBackend>, Frames&, Eigen::VectorXd&)>;

/// Runs `run` on the CPU backend and on `vk`: the states must be bit-identical (the step is the
/// CPU's whatever the backend); returns the largest render-position difference [m] over the
/// frames, and the CPU's frames in `cpu`.
inline double cpu_vs_vulkan(const BackendRun& run, std::unique_ptr<hm::ReconstructionBackend> vk, Frames& cpu) {
    Frames gpu;
    Eigen::VectorXd q_cpu, q_gpu;
    run(nullptr, cpu, q_cpu);
    run(std::move(vk), gpu, q_gpu);
    REQUIRE(cpu.size() == gpu.size());
    CHECK((q_cpu - q_gpu).cwiseAbs().maxCoeff() == 0.0);
    double worst = 0;
    for (size_t f = 0; f < cpu.size(); ++f) {
        REQUIRE(cpu[f].size() == gpu[f].size());
        for (size_t i = 0; i < cpu[f].size(); ++i) worst = std::max(worst, double(std::abs(cpu[f][i] - gpu[f][i])));
    }
    return worst;
}

}  // namespace hmtest
