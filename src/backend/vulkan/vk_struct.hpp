// hybridmodal — a zeroed Vulkan struct with its sType set: vk::make<VkBufferCreateInfo>(
// VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO). Header only, shared by the compute backend
// (vk_common.hpp), the tools' renderer (src/render) and the viewer (src/viewer).
#pragma once
#ifndef VK_NO_PROTOTYPES
#define VK_NO_PROTOTYPES
#endif
#include <vulkan/vulkan.h>

namespace hm::vk {

template <class T>
T make(VkStructureType type) {
    T v{};
    v.sType = type;
    return v;
}

}  // namespace hm::vk
