// The Vulkan backend for a test, on lavapipe with the validation layers on; without a usable
// device the test fails, unless HM_ALLOW_NO_VULKAN=1 (then null: the test skips itself).
#pragma once
#include <doctest/doctest.h>

#include <cstdlib>
#include <memory>
#include <string>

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

}  // namespace hmtest
