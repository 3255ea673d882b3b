// hybridmodal — the Vulkan memory-type search shared by the compute backend
// (vk_buffers.cpp) and the tools' renderer (src/render/gpu_context.cpp). Header only:
// the renderer includes it without linking anything of the backend's.
#pragma once
#ifndef VK_NO_PROTOTYPES
#define VK_NO_PROTOTYPES
#endif
#include <vulkan/vulkan.h>

#include <cstdint>

namespace hm::vk {

/// Whether memory type `t` is allowed by `type_bits` (VkMemoryRequirements::memoryTypeBits)
/// and has every flag of `want`.
inline bool memory_type_fits(const VkPhysicalDeviceMemoryProperties& memory, uint32_t type_bits, uint32_t t,
                             VkMemoryPropertyFlags want) {
    return t < memory.memoryTypeCount && t < 32 && (type_bits & (1u << t)) &&
           (memory.memoryTypes[t].propertyFlags & want) == want;
}

/// The first memory type at or after `first` that fits (memory_type_fits), -1 if none.
inline int find_memory_type(const VkPhysicalDeviceMemoryProperties& memory, uint32_t type_bits,
                            VkMemoryPropertyFlags want, uint32_t first = 0) {
    for (uint32_t t = first; t < memory.memoryTypeCount; ++t)
        if (memory_type_fits(memory, type_bits, t, want)) return static_cast<int>(t);
    return -1;
}

}  // namespace hm::vk
