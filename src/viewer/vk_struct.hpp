// hybridmodal viewer — a zero-initialised Vulkan struct with its sType set.
#pragma once
#include "render/scene_renderer.hpp"

namespace hm::viewer {

template <class T>
T vk_struct(VkStructureType type) {
    T v{};
    v.sType = type;
    return v;
}

}  // namespace hm::viewer
