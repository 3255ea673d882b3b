// hybridmodal viewer — reading a presented swapchain image back for `screenshot`.
#pragma once
#include "render/scene_renderer.hpp"

namespace hm::viewer {

/// A host-visible buffer the frame's command buffer copies the swapchain image into.
class Readback {
public:
    explicit Readback(render::GpuContext& ctx) : ctx_(ctx) {}
    ~Readback() { buffer_.destroy(ctx_); }
    Readback(const Readback&) = delete;
    Readback& operator=(const Readback&) = delete;

    /// Records: image (TRANSFER_SRC_OPTIMAL, written by the renderer) -> buffer, then
    /// the image -> PRESENT_SRC_KHR and the buffer -> host read. Grows the buffer.
    Status record(VkCommandBuffer cmd, VkImage image, VkExtent2D extent);
    /// After the frame's fence: the pixels as RGBA8 (swizzled from BGRA formats).
    [[nodiscard]] render::Image read(VkFormat format) const;

private:
    render::GpuContext& ctx_;
    render::GpuBuffer buffer_;
    VkExtent2D extent_{};
};

}  // namespace hm::viewer
