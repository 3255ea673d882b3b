// hybridmodal — the renderer of the tools: a small Vulkan 1.3 (dynamic
// rendering) scene renderer for hybrid bodies, used offscreen by
// `hybridmodal render` and the tests, and on a swapchain by `hybridmodal view`.
// Static library hybridmodal_render (not installed, not part of the public API).
//
// Usage
// -----
//   auto ctx = GpuContext::create({.validation = true});          // instance, device, one GRAPHICS|COMPUTE queue
//   auto backend = hm::adopt_vulkan_device((*ctx)->external_device());  // compute on the same device + queue
//   auto r = SceneRenderer::create(**ctx, {.color_format = swapchain_format});  // Result<unique_ptr>
//   r->set_mesh(0, model.render.triangles, render_vertex_tint(model), default_shading(model));  // once
//   r->set_style(style_for_bounds(lo, hi));                     // ground under the body, blob shadow
//   per frame:
//     r->begin_frame(frame_in_flight);                            // picks the host ring entry, clears the overlay
//     r->set_vertices_host(0, positions, normals)                 // CPU backend (HostVertices) ...
//     r->set_vertices_device(0, VkBuffer pos, VkBuffer nrm, offset)  // ... or the compute output (zero copy)
//     r->style().shadow_from_bounds(lo, hi);                      // optional: blob shadow follows the body
//     r->set_overlay(triangles_in_pixels);                        // optional 2D overlay (text ...)
//     r->record(cmd, target, camera);                             // whole frame into YOUR command buffer
//   Offscreen: OffscreenTarget::create(ctx, w, h) then target->render(*r, camera) -> Image (RGBA8), write_png().
//   Viewer: record(cmd, {swapchain image, view, extent, UNDEFINED, PRESENT_SRC_KHR, ...}, camera) and submit
//   with the acquire semaphore (wait at COLOR_ATTACHMENT_OUTPUT) + the backend's timeline (VERTEX_INPUT).
//
// record() does, into the caller's command buffer (outside any render pass):
//   * a memory barrier (compute/transfer writes -> vertex input) when a visible mesh's
//     vertices come from a device buffer (the reconstruct ran earlier on the same queue);
//   * layout transition of the target colour image (old contents discarded);
//   * dynamic rendering into the renderer's own depth (and MSAA colour, resolved into
//     the target when samples > 1) attachments: background gradient, ground grid with
//     a blob shadow, the meshes (two-sided soft lighting), the 2D overlay (alpha blend);
//   * transition of the colour image to target.final_layout (PRESENT_SRC_KHR for a
//     swapchain, TRANSFER_SRC_OPTIMAL for a readback, ...).
// The caller submits. For device vertices it must also order the submit after the
// reconstruct: a wait on the backend's timeline semaphore (VulkanOutputBuffers::
// timeline_semaphore/value at VK_PIPELINE_STAGE_VERTEX_INPUT_BIT), or a host wait on its
// fence; then the barrier above makes the writes visible. Before the *next* reconstruct
// rewrites those buffers, the draw must be finished (host wait on the frame fence, or
// VulkanBackend::wait_before_next_submit with a semaphore the frame signals).
//
// Frames in flight: host vertex and overlay data go into host-visible buffers ring-
// buffered by begin_frame(i) (i < SceneRendererDesc::frames_in_flight); the caller
// guarantees that the GPU finished the previous frame that used index i (its fence).
// set_mesh() / remove_mesh() / a size change of the target wait for the device to be idle.
//
// Function loading: NOT volk (volk.c defines global `vkCreateInstance`... data symbols
// that clash with code linking libvulkan's prototypes, e.g. the backend tests). Like the
// compute backend, every entry point is called through tables loaded from the
// vkGetInstanceProcAddr of a dlopen'ed libvulkan: GpuContext::vki (instance level,
// surface queries included) and GpuContext::vk (device level, swapchain + dynamic
// rendering included). This header includes <vulkan/vulkan.h> with VK_NO_PROTOTYPES;
// include it before GLFW (GLFW_INCLUDE_VULKAN then adds nothing that clashes) and call
// glfwCreateWindowSurface(ctx.instance, ...) as usual. Optional functions (those of an
// extension not enabled) are null.
//
// Threading: one thread records/submits at a time; GpuContext::queue_mutex is held
// around vkQueueSubmit by the renderer and by an adopted VulkanBackend.
#pragma once
#ifndef VK_NO_PROTOTYPES
#define VK_NO_PROTOTYPES
#endif
#include <vulkan/vulkan.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hybridmodal/model.hpp"
#include "hybridmodal/status.hpp"
#include "hybridmodal/vulkan_backend.hpp"

namespace hm::render {

// ---- device -----------------------------------------------------------------------

// Entry points loaded into the tables below: X(name) required, O(name) optional (null when
// the extension is not enabled / not available).
#define HM_RENDER_INSTANCE_FUNCS(X, O)              \
    X(vkDestroyInstance)                            \
    X(vkEnumeratePhysicalDevices)                   \
    X(vkGetPhysicalDeviceProperties)                \
    X(vkGetPhysicalDeviceFeatures2)                 \
    X(vkGetPhysicalDeviceQueueFamilyProperties)     \
    X(vkGetPhysicalDeviceMemoryProperties)          \
    X(vkGetPhysicalDeviceFormatProperties)          \
    X(vkGetPhysicalDeviceImageFormatProperties)     \
    X(vkEnumerateDeviceExtensionProperties)         \
    X(vkCreateDevice)                               \
    X(vkGetDeviceProcAddr)                          \
    O(vkCreateDebugUtilsMessengerEXT)               \
    O(vkDestroyDebugUtilsMessengerEXT)              \
    O(vkDestroySurfaceKHR)                          \
    O(vkGetPhysicalDeviceSurfaceSupportKHR)         \
    O(vkGetPhysicalDeviceSurfaceCapabilitiesKHR)    \
    O(vkGetPhysicalDeviceSurfaceFormatsKHR)         \
    O(vkGetPhysicalDeviceSurfacePresentModesKHR)

#define HM_RENDER_DEVICE_FUNCS(X, O)                \
    X(vkDestroyDevice) X(vkGetDeviceQueue) X(vkDeviceWaitIdle) X(vkQueueSubmit) X(vkQueueWaitIdle) \
    X(vkCreateBuffer) X(vkDestroyBuffer) X(vkGetBufferMemoryRequirements) X(vkBindBufferMemory)   \
    X(vkCreateImage) X(vkDestroyImage) X(vkGetImageMemoryRequirements) X(vkBindImageMemory)       \
    X(vkCreateImageView) X(vkDestroyImageView)                                                    \
    X(vkAllocateMemory) X(vkFreeMemory) X(vkMapMemory) X(vkUnmapMemory)                           \
    X(vkFlushMappedMemoryRanges) X(vkInvalidateMappedMemoryRanges)                                \
    X(vkCreateShaderModule) X(vkDestroyShaderModule)                                              \
    X(vkCreatePipelineLayout) X(vkDestroyPipelineLayout)                                          \
    X(vkCreateGraphicsPipelines) X(vkCreateComputePipelines) X(vkDestroyPipeline)                 \
    X(vkCreateDescriptorSetLayout) X(vkDestroyDescriptorSetLayout)                                \
    X(vkCreateDescriptorPool) X(vkDestroyDescriptorPool) X(vkAllocateDescriptorSets)              \
    X(vkUpdateDescriptorSets) X(vkCreateSampler) X(vkDestroySampler)                              \
    X(vkCreateCommandPool) X(vkDestroyCommandPool) X(vkResetCommandPool)                          \
    X(vkAllocateCommandBuffers) X(vkFreeCommandBuffers)                                           \
    X(vkBeginCommandBuffer) X(vkEndCommandBuffer) X(vkResetCommandBuffer)                         \
    X(vkCmdBindPipeline) X(vkCmdBindVertexBuffers) X(vkCmdBindIndexBuffer)                        \
    X(vkCmdBindDescriptorSets) X(vkCmdPushConstants)                                              \
    X(vkCmdSetViewport) X(vkCmdSetScissor) X(vkCmdDraw) X(vkCmdDrawIndexed) X(vkCmdDispatch)      \
    X(vkCmdPipelineBarrier) X(vkCmdCopyBuffer) X(vkCmdCopyImageToBuffer) X(vkCmdCopyBufferToImage)\
    X(vkCmdBlitImage) X(vkCmdClearColorImage) X(vkCmdBeginRendering) X(vkCmdEndRendering)        \
    X(vkCreateFence) X(vkDestroyFence) X(vkResetFences) X(vkWaitForFences) X(vkGetFenceStatus)    \
    X(vkCreateSemaphore) X(vkDestroySemaphore)                                                    \
    O(vkWaitSemaphores) O(vkSignalSemaphore) O(vkGetSemaphoreCounterValue)                        \
    O(vkCreateSwapchainKHR) O(vkDestroySwapchainKHR) O(vkGetSwapchainImagesKHR)                   \
    O(vkAcquireNextImageKHR) O(vkQueuePresentKHR)

#define HM_RENDER_DECLARE_FN(name) PFN_##name name = nullptr;
struct InstanceFns {
    HM_RENDER_INSTANCE_FUNCS(HM_RENDER_DECLARE_FN, HM_RENDER_DECLARE_FN)
};
struct DeviceFns {
    HM_RENDER_DEVICE_FUNCS(HM_RENDER_DECLARE_FN, HM_RENDER_DECLARE_FN)
};
#undef HM_RENDER_DECLARE_FN

struct GpuContextDesc {
    /// VK_LAYER_KHRONOS_validation (+ synchronization validation) and a debug-utils
    /// messenger counting errors + warnings (printed to stderr). Fails if missing.
    bool validation = false;
    /// Physical device index (vkEnumeratePhysicalDevices order); -1 = the first discrete
    /// GPU with a GRAPHICS|COMPUTE queue and Vulkan 1.3 (or 1.2 + VK_KHR_dynamic_rendering),
    /// else the first such device.
    int device_index = -1;
    /// Extra instance extensions (e.g. glfwGetRequiredInstanceExtensions()).
    std::vector<std::string> instance_extensions;
    /// Extra device extensions (e.g. VK_KHR_swapchain).
    std::vector<std::string> device_extensions;
    /// Optional: a queue family must also present to this surface-check callback
    /// (viewer: glfwGetPhysicalDevicePresentationSupport). Null = any family.
    bool (*can_present)(VkInstance, VkPhysicalDevice, uint32_t family) = nullptr;
};

/// Instance + device + one GRAPHICS|COMPUTE queue, with their function tables.
struct GpuContext {
    PFN_vkGetInstanceProcAddr get_instance_proc_addr = nullptr;  ///< from the dlopen'ed loader
    InstanceFns vki;            ///< instance-level functions of `instance`
    VkInstance instance = VK_NULL_HANDLE;
    VkPhysicalDevice physical_device = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    uint32_t queue_family = 0;  ///< GRAPHICS | COMPUTE (| present if can_present was given)
    VkQueue queue = VK_NULL_HANDLE;
    DeviceFns vk;               ///< device-level functions of `device`
    VkPhysicalDeviceProperties properties{};
    VkPhysicalDeviceMemoryProperties memory{};
    bool shader_float64 = false;       ///< enabled on the device
    bool timeline_semaphores = false;  ///< enabled on the device
    bool validation = false;
    std::mutex queue_mutex;            ///< held around every vkQueueSubmit / vkQueueWaitIdle

    static Result<std::unique_ptr<GpuContext>> create(const GpuContextDesc& desc = {});
    ~GpuContext();
    GpuContext() = default;
    GpuContext(const GpuContext&) = delete;
    GpuContext& operator=(const GpuContext&) = delete;

    /// For hm::adopt_vulkan_device(): same device, queue family/index 0, queue_mutex,
    /// get_instance_proc_addr, shader_float64 / timeline_semaphores as enabled.
    [[nodiscard]] hm::VulkanExternalDevice external_device();
    /// Errors + warnings counted by the messenger (0 without validation).
    [[nodiscard]] uint64_t validation_messages() const { return messages_.load(); }
    /// Memory type index with `bits` allowed and `want` flags, -1 if none.
    [[nodiscard]] int find_memory_type(uint32_t bits, VkMemoryPropertyFlags want) const;
    /// vkQueueSubmit under queue_mutex.
    VkResult submit(const VkSubmitInfo& info, VkFence fence);
    /// vkDeviceWaitIdle under queue_mutex.
    void wait_idle();
    /// "vulkan: what failed: VK_ERROR_..." for r != VK_SUCCESS, ok otherwise.
    static Status check(VkResult r, const char* what);

    // internal
    std::atomic<uint64_t> messages_{0};
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    void* loader_library_ = nullptr;
};

/// A buffer (or image) with its own memory; helpers used by the renderer.
struct GpuBuffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkDeviceSize size = 0;
    void* mapped = nullptr;  ///< host-visible buffers stay mapped
    void destroy(GpuContext& ctx);
};
/// Host-visible + coherent (mapped) or device-local buffer.
Result<GpuBuffer> create_buffer(GpuContext& ctx, VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible);

struct GpuImage {
    VkImage image = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkImageView view = VK_NULL_HANDLE;
    VkFormat format = VK_FORMAT_UNDEFINED;
    VkExtent2D extent{};
    void destroy(GpuContext& ctx);
};
Result<GpuImage> create_image(GpuContext& ctx, VkExtent2D extent, VkFormat format, VkImageUsageFlags usage,
                              VkSampleCountFlagBits samples, VkImageAspectFlags aspect);

// ---- camera ----------------------------------------------------------------------

struct Camera {
    Eigen::Vector3f eye{0.f, 0.5f, 2.f};
    Eigen::Vector3f target{0.f, 0.f, 0.f};
    Eigen::Vector3f up{0.f, 1.f, 0.f};
    float fov_y = 0.70f;  ///< vertical field of view [rad]
    float near_plane = 0.01f;
    float far_plane = 100.f;

    [[nodiscard]] Eigen::Matrix4f view() const;
    /// Vulkan clip space (y down, depth 0..1), right-handed view.
    [[nodiscard]] Eigen::Matrix4f projection(float aspect) const;
    [[nodiscard]] Eigen::Matrix4f view_projection(float aspect) const { return projection(aspect) * view(); }

    /// A camera looking at the box [lo, hi] from `direction` (from the target towards the
    /// eye; default: front-right, a little above), far enough that the whole box fits the
    /// image of `aspect` with `margin` (1.15 = 15 % around), near/far planes set around it.
    static Camera fit(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float aspect, float margin = 1.15f,
                      const Eigen::Vector3f& direction = Eigen::Vector3f(0.55f, 0.45f, 1.0f), float fov_y = 0.70f);
};

// ---- colours ---------------------------------------------------------------------

struct TintColors {
    std::array<float, 3> deformable{0.85f, 0.50f, 0.34f};  ///< warm clay (linear rgb)
    std::array<float, 3> rigid{0.22f, 0.42f, 0.80f};       ///< steel blue
    std::array<float, 3> anchored{0.35f, 0.35f, 0.38f};    ///< unused unless anchored_shade
    bool anchored_shade = false;                           ///< vertices at anchored nodes darker
};
/// How a mesh is shaded. Smooth: the vertex normals, except across creases (where they
/// deviate strongly from the face); Flat: face normals (coarse tet-boundary meshes, whose
/// averaged vertex normals smear across the box edges).
enum class MeshShading : uint8_t { Smooth = 0, Flat = 1 };
/// Flat for a render mesh that is the tet boundary (no scene surface), else Smooth.
MeshShading default_shading(const hm::Model& model);

/// Per render vertex rgb (3 floats each, model.render.rest.size() vertices): rigid if the
/// vertex's embedding region is rigid (its tet's region; tet-node vertices: first copy).
std::vector<float> render_vertex_tint(const hm::Model& model, const TintColors& colors = {});

// ---- the renderer ---------------------------------------------------------------------

struct SceneRendererDesc {
    VkFormat color_format = VK_FORMAT_R8G8B8A8_SRGB;  ///< the target's format (e.g. the swapchain's)
    VkFormat depth_format = VK_FORMAT_D32_SFLOAT;     ///< the renderer's own depth attachment
    VkSampleCountFlagBits samples = VK_SAMPLE_COUNT_1_BIT;  ///< > 1: own MSAA colour, resolved into the target
    uint32_t frames_in_flight = 2;                    ///< ring entries of host vertex / overlay data
};

/// The image to draw into, with its layouts. The renderer transitions it.
struct RenderTarget {
    VkImage color_image = VK_NULL_HANDLE;
    VkImageView color_view = VK_NULL_HANDLE;  ///< 2D view of mip 0 / layer 0 in SceneRendererDesc::color_format
    VkExtent2D extent{};
    /// Informational: the old contents are always discarded (the transition is from UNDEFINED).
    VkImageLayout initial_layout = VK_IMAGE_LAYOUT_UNDEFINED;
    VkImageLayout final_layout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;  ///< or PRESENT_SRC_KHR
    /// Stage that last touched the image before (e.g. the acquire semaphore's wait stage).
    VkPipelineStageFlags initial_stage = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
    /// Stage / access of the caller's next use (TRANSFER + TRANSFER_READ for a copy;
    /// BOTTOM_OF_PIPE + 0 for present).
    VkPipelineStageFlags final_stage = VK_PIPELINE_STAGE_TRANSFER_BIT;
    VkAccessFlags final_access = VK_ACCESS_TRANSFER_READ_BIT;
};

/// 2D overlay vertex: pixel coordinates (origin top-left, y down), colour RGBA8
/// (R in the low byte, as stb_easy_font writes it), alpha blended, no depth.
struct OverlayVertex {
    float x = 0, y = 0;
    uint32_t rgba = 0xffffffffu;
};

/// Ground, background and shadow settings.
struct SceneStyle {
    float ground_height = 0.f;     ///< y of the ground plane [m]
    float grid_spacing = 0.1f;     ///< minor grid lines [m] (major every 10)
    float grid_extent = 3.f;       ///< the grid fades out towards this distance from grid_center [m]
    Eigen::Vector2f grid_center{0.f, 0.f};  ///< xz
    bool grid = true;
    /// Blob (contact) shadow on the ground under the body: an ellipse around shadow_center
    /// (x, z; y = the body's lowest point) with half-axes shadow_half_size (x, z) [m];
    /// zero size = none. Its darkness fades with the height of the body above the ground.
    Eigen::Vector3f shadow_center{0.f, 0.f, 0.f};
    Eigen::Vector2f shadow_half_size{0.f, 0.f};
    float shadow_strength = 0.45f;  ///< darkening at the centre when touching the ground
    /// Shadow under the world bounds [lo, hi] of the body (call per frame as it moves).
    void shadow_from_bounds(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi);
    std::array<float, 3> background_top{0.62f, 0.70f, 0.80f};     ///< linear rgb
    std::array<float, 3> background_bottom{0.93f, 0.92f, 0.90f};
};

class SceneRenderer {
public:
    /// Checks the formats (colour attachment, depth, sample count) and builds the pipelines.
    static Result<std::unique_ptr<SceneRenderer>> create(GpuContext& ctx, const SceneRendererDesc& desc = {});
    ~SceneRenderer();
    SceneRenderer(const SceneRenderer&) = delete;
    SceneRenderer& operator=(const SceneRenderer&) = delete;

    /// Mesh `slot` (any small int >= 0): triangles (indices into the vertices) and a
    /// per-vertex rgb tint (3 floats per vertex; defines the vertex count). Waits idle.
    Status set_mesh(int slot, std::span<const std::array<int32_t, 3>> triangles, std::span<const float> tint_rgb,
                    MeshShading shading = MeshShading::Smooth);
    void remove_mesh(int slot);
    void set_visible(int slot, bool visible);

    /// Selects the ring entry for this frame's host data (see the top comment) and clears
    /// the overlay: call it first each frame, then set_vertices_host / set_overlay.
    void begin_frame(uint32_t frame_in_flight);
    /// CPU path: copies positions + normals (3 floats per vertex each, vertex count of
    /// set_mesh) into this frame's ring entry; normals may be empty (flat shading from derivatives).
    Status set_vertices_host(int slot, std::span<const float> positions, std::span<const float> normals);
    /// GPU path: binds the buffers directly (12-byte stride) at `offset` bytes (body b of
    /// VulkanBackend output: b * vertices * 12). Both are required (reconstruct with normals).
    Status set_vertices_device(int slot, VkBuffer positions, VkBuffer normals, VkDeviceSize offset = 0);
    /// 2D triangles (3 vertices each) for this frame's overlay; replaces the previous list.
    Status set_overlay(std::span<const OverlayVertex> triangles);

    void set_style(const SceneStyle& style) { style_ = style; }
    [[nodiscard]] const SceneStyle& style() const { return style_; }
    SceneStyle& style() { return style_; }

    /// Records the frame into `cmd` (in the recording state, outside a render pass).
    Status record(VkCommandBuffer cmd, const RenderTarget& target, const Camera& camera);

    [[nodiscard]] const SceneRendererDesc& desc() const { return desc_; }
    [[nodiscard]] GpuContext& context() { return ctx_; }

    struct Impl;

private:
    SceneRenderer(GpuContext& ctx, const SceneRendererDesc& desc);
    GpuContext& ctx_;
    SceneRendererDesc desc_;
    SceneStyle style_;
    std::unique_ptr<Impl> impl_;
};

/// Scene bounds helper: ground height just under the lowest point and a blob shadow
/// from axis-aligned bounds [lo, hi] (grid centred under the box, spacing ~ size / 10).
SceneStyle style_for_bounds(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float ground_gap = 0.02f);

// ---- offscreen ----------------------------------------------------------------------

/// RGBA8 pixels, row-major, top row first (sRGB-encoded when the target format is *_SRGB).
struct Image {
    int width = 0, height = 0;
    std::vector<uint8_t> rgba;
    [[nodiscard]] const uint8_t* pixel(int x, int y) const { return &rgba[(size_t(y) * size_t(width) + size_t(x)) * 4]; }
};

/// Optional semaphore the offscreen submit waits on (e.g. the backend's timeline).
struct SubmitWait {
    VkSemaphore semaphore = VK_NULL_HANDLE;
    uint64_t value = 0;          ///< timeline value; ignored for binary semaphores
    bool timeline = true;
    VkPipelineStageFlags stage = VK_PIPELINE_STAGE_VERTEX_INPUT_BIT;
};

/// A colour image of W x H (in the renderer's colour format) + readback buffer.
class OffscreenTarget {
public:
    static Result<std::unique_ptr<OffscreenTarget>> create(GpuContext& ctx, int width, int height,
                                                            VkFormat color_format = VK_FORMAT_R8G8B8A8_SRGB);
    ~OffscreenTarget();
    OffscreenTarget(const OffscreenTarget&) = delete;
    OffscreenTarget& operator=(const OffscreenTarget&) = delete;

    /// Records (renderer.record + copy to the readback buffer), submits (waiting on `wait`
    /// if given), waits for the fence and returns the pixels. Uses ring entry 0.
    Result<Image> render(SceneRenderer& renderer, const Camera& camera, const SubmitWait* wait = nullptr);
    [[nodiscard]] int width() const { return int(extent_.width); }
    [[nodiscard]] int height() const { return int(extent_.height); }

private:
    explicit OffscreenTarget(GpuContext& ctx) : ctx_(ctx) {}
    GpuContext& ctx_;
    VkExtent2D extent_{};
    GpuImage color_;
    GpuBuffer readback_;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
};

/// Writes RGBA8 as PNG (stb_image_write). One-line error if the file cannot be written.
Status write_png(const std::string& path, const Image& image);

}  // namespace hm::render
