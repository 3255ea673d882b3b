#include "viewer/window_swapchain.hpp"

#include <algorithm>

#include "backend/vulkan/vk_struct.hpp"

namespace hm::viewer {

Result<std::unique_ptr<Window>> Window::create(int width, int height, const std::string& title) {
    glfwSetErrorCallback(nullptr);
    if (!glfwInit()) {
        const char* what = nullptr;
        glfwGetError(&what);
        return Result<std::unique_ptr<Window>>::failure(std::string("cannot open a window: glfwInit failed") +
                                                        (what ? std::string(": ") + what : std::string()) +
                                                        " (no display? run under xvfb-run)");
    }
    if (!glfwVulkanSupported()) {
        glfwTerminate();
        return Result<std::unique_ptr<Window>>::failure("GLFW found no Vulkan loader with surface support");
    }
    glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
    glfwWindowHint(GLFW_RESIZABLE, GLFW_TRUE);
    std::unique_ptr<Window> w(new Window());
    w->window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
    if (!w->window_) {
        const char* what = nullptr;
        glfwGetError(&what);
        glfwTerminate();
        return Result<std::unique_ptr<Window>>::failure(std::string("glfwCreateWindow failed") +
                                                        (what ? std::string(": ") + what : std::string()));
    }
    return w;
}

Window::~Window() {
    if (window_) glfwDestroyWindow(window_);
    glfwTerminate();
}

std::vector<std::string> Window::required_instance_extensions() {
    uint32_t n = 0;
    const char** names = glfwGetRequiredInstanceExtensions(&n);
    std::vector<std::string> out;
    for (uint32_t i = 0; names && i < n; ++i) out.emplace_back(names[i]);
    return out;
}

VkExtent2D Window::framebuffer_extent() const {
    int w = 0, h = 0;
    glfwGetFramebufferSize(window_, &w, &h);
    return {static_cast<uint32_t>(std::max(0, w)), static_cast<uint32_t>(std::max(0, h))};
}

bool glfw_can_present(VkInstance instance, VkPhysicalDevice device, uint32_t family) {
    return glfwGetPhysicalDevicePresentationSupport(instance, device, family) == GLFW_TRUE;
}

Result<std::unique_ptr<Swapchain>> Swapchain::create(render::GpuContext& ctx, const Window& window) {
    std::unique_ptr<Swapchain> s(new Swapchain(ctx, window));
    if (auto st = render::GpuContext::check(glfwCreateWindowSurface(ctx.instance, window.handle(), nullptr, &s->surface_),
                                            "glfwCreateWindowSurface");
        !st)
        return st;
    VkBool32 supported = VK_FALSE;
    ctx.vki.vkGetPhysicalDeviceSurfaceSupportKHR(ctx.physical_device, ctx.queue_family, s->surface_, &supported);
    if (!supported) return Result<std::unique_ptr<Swapchain>>::failure("the device's queue cannot present to the window");
    // Format: an sRGB 8-bit BGRA/RGBA (the renderer shades in linear light).
    uint32_t n = 0;
    ctx.vki.vkGetPhysicalDeviceSurfaceFormatsKHR(ctx.physical_device, s->surface_, &n, nullptr);
    std::vector<VkSurfaceFormatKHR> formats(n);
    ctx.vki.vkGetPhysicalDeviceSurfaceFormatsKHR(ctx.physical_device, s->surface_, &n, formats.data());
    if (formats.empty()) return Result<std::unique_ptr<Swapchain>>::failure("the surface reports no formats");
    s->format_ = formats[0].format;
    s->color_space_ = formats[0].colorSpace;
    for (VkFormat want : {VK_FORMAT_B8G8R8A8_SRGB, VK_FORMAT_R8G8B8A8_SRGB}) {
        auto it = std::find_if(formats.begin(), formats.end(), [&](const VkSurfaceFormatKHR& f) {
            return f.format == want && f.colorSpace == VK_COLOR_SPACE_SRGB_NONLINEAR_KHR;
        });
        if (it != formats.end()) {
            s->format_ = it->format;
            s->color_space_ = it->colorSpace;
            break;
        }
    }
    if (auto st = s->build(VK_NULL_HANDLE); !st) return st;
    return s;
}

Status Swapchain::build(VkSwapchainKHR old) {
    VkSurfaceCapabilitiesKHR caps{};
    if (auto st = render::GpuContext::check(
            ctx_.vki.vkGetPhysicalDeviceSurfaceCapabilitiesKHR(ctx_.physical_device, surface_, &caps),
            "vkGetPhysicalDeviceSurfaceCapabilitiesKHR");
        !st)
        return st;
    VkExtent2D e = caps.currentExtent;
    if (e.width == 0xffffffffu) {
        e = window_.framebuffer_extent();
        e.width = std::clamp(e.width, caps.minImageExtent.width, caps.maxImageExtent.width);
        e.height = std::clamp(e.height, caps.minImageExtent.height, caps.maxImageExtent.height);
    }
    extent_ = e;
    uint32_t count = std::max(caps.minImageCount + 1, 2u);
    if (caps.maxImageCount > 0) count = std::min(count, caps.maxImageCount);
    transfer_src_ = (caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_SRC_BIT) != 0;
    auto ci = vk::make<VkSwapchainCreateInfoKHR>(VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR);
    ci.surface = surface_;
    ci.minImageCount = count;
    ci.imageFormat = format_;
    ci.imageColorSpace = color_space_;
    ci.imageExtent = extent_;
    ci.imageArrayLayers = 1;
    ci.imageUsage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | (transfer_src_ ? VK_IMAGE_USAGE_TRANSFER_SRC_BIT : 0);
    ci.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
    ci.preTransform = (caps.supportedTransforms & VK_SURFACE_TRANSFORM_IDENTITY_BIT_KHR) ? VK_SURFACE_TRANSFORM_IDENTITY_BIT_KHR
                                                                                           : caps.currentTransform;
    ci.compositeAlpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR;
    for (auto a : {VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR, VK_COMPOSITE_ALPHA_INHERIT_BIT_KHR,
                   VK_COMPOSITE_ALPHA_PRE_MULTIPLIED_BIT_KHR, VK_COMPOSITE_ALPHA_POST_MULTIPLIED_BIT_KHR})
        if (caps.supportedCompositeAlpha & a) {
            ci.compositeAlpha = a;
            break;
        }
    ci.presentMode = VK_PRESENT_MODE_FIFO_KHR;  // always supported; vsync
    ci.clipped = VK_TRUE;
    ci.oldSwapchain = old;
    VkSwapchainKHR sc = VK_NULL_HANDLE;
    if (auto st = render::GpuContext::check(ctx_.vk.vkCreateSwapchainKHR(ctx_.device, &ci, nullptr, &sc), "vkCreateSwapchainKHR");
        !st)
        return st;
    swapchain_ = sc;
    uint32_t n = 0;
    ctx_.vk.vkGetSwapchainImagesKHR(ctx_.device, swapchain_, &n, nullptr);
    images_.resize(n);
    ctx_.vk.vkGetSwapchainImagesKHR(ctx_.device, swapchain_, &n, images_.data());
    for (VkImage img : images_) {
        auto vi = vk::make<VkImageViewCreateInfo>(VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO);
        vi.image = img;
        vi.viewType = VK_IMAGE_VIEW_TYPE_2D;
        vi.format = format_;
        vi.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        VkImageView view = VK_NULL_HANDLE;
        if (auto st = render::GpuContext::check(ctx_.vk.vkCreateImageView(ctx_.device, &vi, nullptr, &view), "vkCreateImageView");
            !st)
            return st;
        views_.push_back(view);
        auto si = vk::make<VkSemaphoreCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO);
        VkSemaphore sem = VK_NULL_HANDLE;
        if (auto st = render::GpuContext::check(ctx_.vk.vkCreateSemaphore(ctx_.device, &si, nullptr, &sem), "vkCreateSemaphore");
            !st)
            return st;
        finished_.push_back(sem);
    }
    return Status::ok();
}

void Swapchain::destroy_images() {
    for (VkImageView v : views_) ctx_.vk.vkDestroyImageView(ctx_.device, v, nullptr);
    for (VkSemaphore s : finished_) ctx_.vk.vkDestroySemaphore(ctx_.device, s, nullptr);
    views_.clear();
    finished_.clear();
    images_.clear();
}

Status Swapchain::recreate() {
    VkExtent2D e = window_.framebuffer_extent();
    while ((e.width == 0 || e.height == 0) && !window_.should_close()) {
        glfwWaitEvents();
        e = window_.framebuffer_extent();
    }
    ctx_.wait_idle();
    destroy_images();
    VkSwapchainKHR old = swapchain_;
    swapchain_ = VK_NULL_HANDLE;
    const Status st = build(old);
    if (old) ctx_.vk.vkDestroySwapchainKHR(ctx_.device, old, nullptr);
    return st;
}

VkResult Swapchain::acquire(VkSemaphore signal, uint32_t& image) {
    return ctx_.vk.vkAcquireNextImageKHR(ctx_.device, swapchain_, UINT64_MAX, signal, VK_NULL_HANDLE, &image);
}

VkResult Swapchain::present(uint32_t image) {
    auto pi = vk::make<VkPresentInfoKHR>(VK_STRUCTURE_TYPE_PRESENT_INFO_KHR);
    pi.waitSemaphoreCount = 1;
    pi.pWaitSemaphores = &finished_[image];
    pi.swapchainCount = 1;
    pi.pSwapchains = &swapchain_;
    pi.pImageIndices = &image;
    std::lock_guard<std::mutex> lock(ctx_.queue_mutex);
    return ctx_.vk.vkQueuePresentKHR(ctx_.queue, &pi);
}

Swapchain::~Swapchain() {
    ctx_.wait_idle();
    destroy_images();
    if (swapchain_) ctx_.vk.vkDestroySwapchainKHR(ctx_.device, swapchain_, nullptr);
    if (surface_) ctx_.vki.vkDestroySurfaceKHR(ctx_.instance, surface_, nullptr);
}

}  // namespace hm::viewer
