// hybridmodal — Vulkan buffers: one VkDeviceMemory per buffer (the backend
// creates a handful per model and per slot, so a sub-allocator would buy
// nothing), memory type by use with fall-backs when a heap is full, persistent
// mapping of host-visible memory, and one-time staging uploads.
#include <algorithm>
#include <cstring>

#include "backend/vulkan/vk_common.hpp"
#include "backend/vulkan/vk_memory_type.hpp"

namespace hm::vk {

namespace {

std::vector<VkMemoryPropertyFlags> preferences(MemoryUse use) {
    constexpr VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    switch (use) {
        case MemoryUse::Device: return {VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0};
        case MemoryUse::Upload: return {host | VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, host};
        case MemoryUse::Readback: return {host | VK_MEMORY_PROPERTY_HOST_CACHED_BIT, host};
        case MemoryUse::Staging: return {host};
    }
    return {0};
}

}  // namespace

void destroy_buffer(Context& ctx, Buffer& b) {
    if (b.mapped) ctx.dfn.vkUnmapMemory(ctx.device, b.memory);
    if (b.buffer != VK_NULL_HANDLE) ctx.dfn.vkDestroyBuffer(ctx.device, b.buffer, nullptr);
    if (b.memory != VK_NULL_HANDLE) ctx.dfn.vkFreeMemory(ctx.device, b.memory, nullptr);
    b = Buffer{};
}

Result<Buffer> create_buffer(Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use,
                             bool concurrent) {
    if (ctx.lost) return Status::error("vulkan: device lost");
    Buffer b;
    b.size = std::max<VkDeviceSize>(size, 16);
    auto ci = vk::make<VkBufferCreateInfo>(VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO);
    ci.size = b.size;
    ci.usage = usage;
    if (concurrent && ctx.share_families.size() > 1) {
        ci.sharingMode = VK_SHARING_MODE_CONCURRENT;
        ci.queueFamilyIndexCount = static_cast<uint32_t>(ctx.share_families.size());
        ci.pQueueFamilyIndices = ctx.share_families.data();
    } else {
        ci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    }
    if (auto s = ctx.check(ctx.dfn.vkCreateBuffer(ctx.device, &ci, nullptr, &b.buffer), "vkCreateBuffer"); !s)
        return s;
    VkMemoryRequirements req{};
    ctx.dfn.vkGetBufferMemoryRequirements(ctx.device, b.buffer, &req);

    VkResult last = VK_ERROR_OUT_OF_DEVICE_MEMORY;
    uint32_t chosen = UINT32_MAX;
    bool tried = false;
    for (VkMemoryPropertyFlags want : preferences(use)) {
        for (uint32_t t = 0; t < ctx.memory.memoryTypeCount && b.memory == VK_NULL_HANDLE; ++t) {
            if (!memory_type_fits(ctx.memory, req.memoryTypeBits, t, want)) continue;
            auto ai = vk::make<VkMemoryAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO);
            ai.allocationSize = req.size;
            ai.memoryTypeIndex = t;
            tried = true;
            last = ctx.dfn.vkAllocateMemory(ctx.device, &ai, nullptr, &b.memory);
            if (last == VK_SUCCESS) {
                chosen = t;
            } else {
                b.memory = VK_NULL_HANDLE;
                if (last != VK_ERROR_OUT_OF_DEVICE_MEMORY && last != VK_ERROR_OUT_OF_HOST_MEMORY) break;
            }
        }
        if (b.memory != VK_NULL_HANDLE || (last != VK_ERROR_OUT_OF_DEVICE_MEMORY && last != VK_ERROR_OUT_OF_HOST_MEMORY))
            break;
    }
    if (b.memory == VK_NULL_HANDLE) {
        ctx.dfn.vkDestroyBuffer(ctx.device, b.buffer, nullptr);
        if (!tried) return Status::error("vulkan: no memory type fits a buffer of " + std::to_string(b.size) + " bytes");
        return ctx.check(last, ("vkAllocateMemory (" + std::to_string(req.size) + " bytes)").c_str());
    }
    if (auto s = ctx.check(ctx.dfn.vkBindBufferMemory(ctx.device, b.buffer, b.memory, 0), "vkBindBufferMemory"); !s) {
        destroy_buffer(ctx, b);
        return s;
    }
    const VkMemoryPropertyFlags flags = ctx.memory.memoryTypes[chosen].propertyFlags;
    constexpr VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    const bool map = (flags & host) == host && !(use == MemoryUse::Device && ctx.force_staging);
    if (map) {
        if (auto s = ctx.check(ctx.dfn.vkMapMemory(ctx.device, b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped), "vkMapMemory");
            !s) {
            b.mapped = nullptr;
            destroy_buffer(ctx, b);
            return s;
        }
    }
    return b;
}

Result<Buffer> create_static_buffer(Context& ctx, VkCommandPool pool, const void* data, size_t bytes,
                                    VkBufferUsageFlags usage) {
    auto rb = create_buffer(ctx, bytes, usage | VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::Device);
    if (!rb) return rb.status();
    Buffer b = rb.value();
    if (bytes == 0) return b;
    if (b.mapped) {
        std::memcpy(b.mapped, data, bytes);
        return b;
    }
    auto rs = create_buffer(ctx, bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::Staging);
    if (!rs) {
        destroy_buffer(ctx, b);
        return rs.status();
    }
    Buffer staging = rs.value();
    std::memcpy(staging.mapped, data, bytes);

    VkCommandBuffer cmd = VK_NULL_HANDLE;
    VkFence fence = VK_NULL_HANDLE;
    auto fail = [&](Status s) -> Result<Buffer> {
        if (fence != VK_NULL_HANDLE) ctx.dfn.vkDestroyFence(ctx.device, fence, nullptr);
        if (cmd != VK_NULL_HANDLE) ctx.dfn.vkFreeCommandBuffers(ctx.device, pool, 1, &cmd);
        destroy_buffer(ctx, staging);
        destroy_buffer(ctx, b);
        return s;
    };
    auto ai = vk::make<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
    ai.commandPool = pool;
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = 1;
    if (auto s = ctx.check(ctx.dfn.vkAllocateCommandBuffers(ctx.device, &ai, &cmd), "vkAllocateCommandBuffers"); !s) {
        cmd = VK_NULL_HANDLE;
        return fail(s);
    }
    auto fci = vk::make<VkFenceCreateInfo>(VK_STRUCTURE_TYPE_FENCE_CREATE_INFO);
    if (auto s = ctx.check(ctx.dfn.vkCreateFence(ctx.device, &fci, nullptr, &fence), "vkCreateFence"); !s) {
        fence = VK_NULL_HANDLE;
        return fail(s);
    }
    auto bi = vk::make<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    if (auto s = ctx.check(ctx.dfn.vkBeginCommandBuffer(cmd, &bi), "vkBeginCommandBuffer"); !s) return fail(s);
    VkBufferCopy region{0, 0, bytes};
    ctx.dfn.vkCmdCopyBuffer(cmd, staging.buffer, b.buffer, 1, &region);
    // Make the copy visible to the compute shaders of later submissions.
    auto mb = vk::make<VkMemoryBarrier>(VK_STRUCTURE_TYPE_MEMORY_BARRIER);
    mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
    ctx.dfn.vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &mb, 0,
                                 nullptr, 0, nullptr);
    if (auto s = ctx.check(ctx.dfn.vkEndCommandBuffer(cmd), "vkEndCommandBuffer"); !s) return fail(s);
    auto si = vk::make<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cmd;
    if (auto s = ctx.check(ctx.submit(si, fence), "vkQueueSubmit (upload)"); !s) return fail(s);
    if (auto s = ctx.check(ctx.dfn.vkWaitForFences(ctx.device, 1, &fence, VK_TRUE, 60'000'000'000ull), "vkWaitForFences (upload)");
        !s)
        return fail(s);
    ctx.dfn.vkDestroyFence(ctx.device, fence, nullptr);
    ctx.dfn.vkFreeCommandBuffers(ctx.device, pool, 1, &cmd);
    destroy_buffer(ctx, staging);
    return b;
}

}  // namespace hm::vk
