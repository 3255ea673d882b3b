// hybridmodal renderer — offscreen colour image + readback (see scene_renderer.hpp).
#include <cstring>

#include "backend/vulkan/vk_struct.hpp"
#include "render/scene_renderer.hpp"

namespace hm::render {
using vk::make;

Result<std::unique_ptr<OffscreenTarget>> OffscreenTarget::create(GpuContext& ctx, int width, int height,
                                                                  VkFormat color_format) {
    if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
        return Status::error("render: image size " + std::to_string(width) + "x" + std::to_string(height) +
                             " must be 1..16384 on each side");
    if (static_cast<uint32_t>(width) > ctx.properties.limits.maxFramebufferWidth ||
        static_cast<uint32_t>(height) > ctx.properties.limits.maxFramebufferHeight)
        return Status::error("render: image size " + std::to_string(width) + "x" + std::to_string(height) +
                             " exceeds the device's framebuffer limit");
    switch (color_format) {
        case VK_FORMAT_R8G8B8A8_SRGB:
        case VK_FORMAT_R8G8B8A8_UNORM: break;
        default: return Status::error("render: offscreen targets are R8G8B8A8 (SRGB or UNORM)");
    }
    std::unique_ptr<OffscreenTarget> t(new OffscreenTarget(ctx));
    t->extent_ = {static_cast<uint32_t>(width), static_cast<uint32_t>(height)};
    auto img = create_image(ctx, t->extent_, color_format,
                            VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT, VK_SAMPLE_COUNT_1_BIT,
                            VK_IMAGE_ASPECT_COLOR_BIT);
    if (!img) return img.status();
    t->color_ = *img;
    auto buf = create_buffer(ctx, VkDeviceSize(width) * VkDeviceSize(height) * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true);
    if (!buf) return buf.status();
    t->readback_ = *buf;
    auto pci = make<VkCommandPoolCreateInfo>(VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO);
    pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pci.queueFamilyIndex = ctx.queue_family;
    if (auto s = GpuContext::check(ctx.vk.vkCreateCommandPool(ctx.device, &pci, nullptr, &t->pool_), "vkCreateCommandPool");
        !s)
        return s;
    auto cai = make<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
    cai.commandPool = t->pool_;
    cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    cai.commandBufferCount = 1;
    if (auto s = GpuContext::check(ctx.vk.vkAllocateCommandBuffers(ctx.device, &cai, &t->cmd_), "vkAllocateCommandBuffers");
        !s)
        return s;
    auto fci = make<VkFenceCreateInfo>(VK_STRUCTURE_TYPE_FENCE_CREATE_INFO);
    if (auto s = GpuContext::check(ctx.vk.vkCreateFence(ctx.device, &fci, nullptr, &t->fence_), "vkCreateFence"); !s)
        return s;
    return t;
}

OffscreenTarget::~OffscreenTarget() {
    ctx_.wait_idle();
    if (fence_) ctx_.vk.vkDestroyFence(ctx_.device, fence_, nullptr);
    if (pool_) ctx_.vk.vkDestroyCommandPool(ctx_.device, pool_, nullptr);
    readback_.destroy(ctx_);
    color_.destroy(ctx_);
}

Result<Image> OffscreenTarget::render(SceneRenderer& renderer, const Camera& camera, const SubmitWait* wait) {
    auto& vk = ctx_.vk;
    if (renderer.desc().color_format != color_.format)
        return Status::error("render: the renderer's colour format differs from the offscreen target's");
    vk.vkResetCommandBuffer(cmd_, 0);
    auto bi = make<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    if (auto s = GpuContext::check(vk.vkBeginCommandBuffer(cmd_, &bi), "vkBeginCommandBuffer"); !s) return s;
    RenderTarget rt;
    rt.color_image = color_.image;
    rt.color_view = color_.view;
    rt.extent = extent_;
    rt.initial_layout = VK_IMAGE_LAYOUT_UNDEFINED;
    rt.final_layout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
    rt.initial_stage = VK_PIPELINE_STAGE_TRANSFER_BIT;  // last frame's copy (WAR)
    rt.final_stage = VK_PIPELINE_STAGE_TRANSFER_BIT;
    rt.final_access = VK_ACCESS_TRANSFER_READ_BIT;
    if (auto s = renderer.record(cmd_, rt, camera); !s) {
        vk.vkEndCommandBuffer(cmd_);
        return s;
    }
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {extent_.width, extent_.height, 1};
    vk.vkCmdCopyImageToBuffer(cmd_, color_.image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, readback_.buffer, 1, &region);
    auto bb = make<VkBufferMemoryBarrier>(VK_STRUCTURE_TYPE_BUFFER_MEMORY_BARRIER);
    bb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    bb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    bb.srcQueueFamilyIndex = bb.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    bb.buffer = readback_.buffer;
    bb.size = VK_WHOLE_SIZE;
    vk.vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 0, nullptr, 1, &bb, 0,
                            nullptr);
    if (auto s = GpuContext::check(vk.vkEndCommandBuffer(cmd_), "vkEndCommandBuffer"); !s) return s;

    auto si = make<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cmd_;
    auto ts = make<VkTimelineSemaphoreSubmitInfo>(VK_STRUCTURE_TYPE_TIMELINE_SEMAPHORE_SUBMIT_INFO);
    if (wait && wait->semaphore) {
        si.waitSemaphoreCount = 1;
        si.pWaitSemaphores = &wait->semaphore;
        si.pWaitDstStageMask = &wait->stage;
        if (wait->timeline) {
            ts.waitSemaphoreValueCount = 1;
            ts.pWaitSemaphoreValues = &wait->value;
            si.pNext = &ts;
        }
    }
    vk.vkResetFences(ctx_.device, 1, &fence_);
    if (auto s = GpuContext::check(ctx_.submit(si, fence_), "vkQueueSubmit"); !s) return s;
    if (auto s = GpuContext::check(vk.vkWaitForFences(ctx_.device, 1, &fence_, VK_TRUE, 60ull * 1000 * 1000 * 1000),
                                   "vkWaitForFences");
        !s)
        return s;
    Image out;
    out.width = static_cast<int>(extent_.width);
    out.height = static_cast<int>(extent_.height);
    out.rgba.resize(size_t(out.width) * size_t(out.height) * 4);
    std::memcpy(out.rgba.data(), readback_.mapped, out.rgba.size());
    return out;
}

}  // namespace hm::render
