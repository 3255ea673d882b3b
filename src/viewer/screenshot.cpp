#include "viewer/screenshot.hpp"

#include <cstring>

#include "backend/vulkan/vk_struct.hpp"

namespace hm::viewer {

Status Readback::record(VkCommandBuffer cmd, VkImage image, VkExtent2D extent) {
    const VkDeviceSize bytes = VkDeviceSize(extent.width) * extent.height * 4;
    if (buffer_.size < bytes) {
        ctx_.wait_idle();
        buffer_.destroy(ctx_);
        auto b = render::create_buffer(ctx_, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true);
        if (!b) return b.status();
        buffer_ = *b;
    }
    extent_ = extent;
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {extent.width, extent.height, 1};
    ctx_.vk.vkCmdCopyImageToBuffer(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, buffer_.buffer, 1, &region);
    auto ib = vk::make<VkImageMemoryBarrier>(VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER);
    ib.srcAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
    ib.dstAccessMask = 0;
    ib.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
    ib.newLayout = VK_IMAGE_LAYOUT_PRESENT_SRC_KHR;
    ib.srcQueueFamilyIndex = ib.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    ib.image = image;
    ib.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    auto bb = vk::make<VkBufferMemoryBarrier>(VK_STRUCTURE_TYPE_BUFFER_MEMORY_BARRIER);
    bb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    bb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    bb.srcQueueFamilyIndex = bb.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    bb.buffer = buffer_.buffer;
    bb.size = VK_WHOLE_SIZE;
    ctx_.vk.vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, 0, 0, nullptr, 0,
                                 nullptr, 1, &ib);
    ctx_.vk.vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 0, nullptr, 1, &bb, 0,
                                 nullptr);
    return Status::ok();
}

render::Image Readback::read(VkFormat format) const {
    render::Image img;
    img.width = static_cast<int>(extent_.width);
    img.height = static_cast<int>(extent_.height);
    img.rgba.resize(size_t(img.width) * size_t(img.height) * 4);
    std::memcpy(img.rgba.data(), buffer_.mapped, img.rgba.size());
    const bool bgra = format == VK_FORMAT_B8G8R8A8_SRGB || format == VK_FORMAT_B8G8R8A8_UNORM;
    for (size_t i = 0; i < img.rgba.size(); i += 4) {
        if (bgra) std::swap(img.rgba[i], img.rgba[i + 2]);
        img.rgba[i + 3] = 255;  // the swapchain's alpha is not meaningful
    }
    return img;
}

}  // namespace hm::viewer
