// hybridmodal viewer — the GLFW window (no client API) and its Vulkan surface +
// swapchain (FIFO, re-created on resize / out-of-date, images also TRANSFER_SRC
// for screenshots, one "render finished" semaphore per image).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "render/scene_renderer.hpp"  // vulkan.h (no prototypes) first, then GLFW

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

namespace hm::viewer {

/// glfwInit + one window; glfwTerminate on destruction.
class Window {
public:
    static Result<std::unique_ptr<Window>> create(int width, int height, const std::string& title);
    ~Window();
    Window(const Window&) = delete;
    Window& operator=(const Window&) = delete;
    [[nodiscard]] GLFWwindow* handle() const { return window_; }
    /// The instance extensions GLFW needs for a surface.
    [[nodiscard]] static std::vector<std::string> required_instance_extensions();
    /// Framebuffer size in pixels.
    [[nodiscard]] VkExtent2D framebuffer_extent() const;
    [[nodiscard]] bool should_close() const { return glfwWindowShouldClose(window_) != 0; }

private:
    Window() = default;
    GLFWwindow* window_ = nullptr;
};

/// Presentation support check for GpuContextDesc::can_present.
bool glfw_can_present(VkInstance instance, VkPhysicalDevice device, uint32_t family);

class Swapchain {
public:
    /// Creates the surface of `window` and the swapchain. `ctx` must outlive this.
    static Result<std::unique_ptr<Swapchain>> create(render::GpuContext& ctx, const Window& window);
    ~Swapchain();
    Swapchain(const Swapchain&) = delete;
    Swapchain& operator=(const Swapchain&) = delete;

    /// Re-creates the swapchain for the window's current size (waits for the device).
    /// A zero-sized (minimised) window waits for events until it has a size again.
    Status recreate();
    /// vkAcquireNextImageKHR (no timeout); VK_ERROR_OUT_OF_DATE_KHR / VK_SUBOPTIMAL_KHR returned as is.
    VkResult acquire(VkSemaphore signal, uint32_t& image);
    /// vkQueuePresentKHR of `image`, waiting on its render-finished semaphore.
    VkResult present(uint32_t image);

    [[nodiscard]] VkFormat format() const { return format_; }
    [[nodiscard]] VkExtent2D extent() const { return extent_; }
    [[nodiscard]] uint32_t image_count() const { return static_cast<uint32_t>(images_.size()); }
    [[nodiscard]] VkImage image(uint32_t i) const { return images_[i]; }
    [[nodiscard]] VkImageView view(uint32_t i) const { return views_[i]; }
    /// Signalled by the frame's submit, waited by the present of image i.
    [[nodiscard]] VkSemaphore render_finished(uint32_t i) const { return finished_[i]; }
    [[nodiscard]] bool can_read_back() const { return transfer_src_; }
    [[nodiscard]] const char* present_mode_name() const { return "FIFO"; }

private:
    Swapchain(render::GpuContext& ctx, const Window& window) : ctx_(ctx), window_(window) {}
    Status build(VkSwapchainKHR old);
    void destroy_images();

    render::GpuContext& ctx_;
    const Window& window_;
    VkSurfaceKHR surface_ = VK_NULL_HANDLE;
    VkSwapchainKHR swapchain_ = VK_NULL_HANDLE;
    VkFormat format_ = VK_FORMAT_UNDEFINED;
    VkColorSpaceKHR color_space_ = VK_COLOR_SPACE_SRGB_NONLINEAR_KHR;
    VkExtent2D extent_{};
    bool transfer_src_ = false;
    std::vector<VkImage> images_;
    std::vector<VkImageView> views_;
    std::vector<VkSemaphore> finished_;
};

}  // namespace hm::viewer
