// hybridmodal — Vulkan backend internals: function tables, the device context,
// buffers and pipelines. Private to src/backend/vulkan.
//
// Every Vulkan entry point is called through a table loaded from the
// vkGetInstanceProcAddr we were given (own loader: dlopen'ed libvulkan; adopted
// device: the engine's), never through the global prototypes (VK_NO_PROTOTYPES).
#pragma once
#ifndef VK_NO_PROTOTYPES
#define VK_NO_PROTOTYPES
#endif
#include <vulkan/vulkan.h>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "backend/vulkan/vk_struct.hpp"
#include "hybridmodal/status.hpp"
#include "hybridmodal/vulkan_backend.hpp"

namespace hm::vk {

// ---- function tables ----------------------------------------------------------
#define HM_VK_GLOBAL_FUNCS(X)              \
    X(vkCreateInstance)                    \
    X(vkEnumerateInstanceVersion)          \
    X(vkEnumerateInstanceLayerProperties)  \
    X(vkEnumerateInstanceExtensionProperties)

#define HM_VK_INSTANCE_FUNCS(X)                 \
    X(vkDestroyInstance)                        \
    X(vkEnumeratePhysicalDevices)               \
    X(vkGetPhysicalDeviceProperties)            \
    X(vkGetPhysicalDeviceQueueFamilyProperties) \
    X(vkGetPhysicalDeviceMemoryProperties)      \
    X(vkGetPhysicalDeviceFeatures2)             \
    X(vkEnumerateDeviceExtensionProperties)     \
    X(vkCreateDevice)                           \
    X(vkGetDeviceProcAddr)

#define HM_VK_DEBUG_FUNCS(X)          \
    X(vkCreateDebugUtilsMessengerEXT) \
    X(vkDestroyDebugUtilsMessengerEXT)

#define HM_VK_DEVICE_FUNCS(X)        \
    X(vkDestroyDevice)               \
    X(vkGetDeviceQueue)              \
    X(vkDeviceWaitIdle)              \
    X(vkQueueSubmit)                 \
    X(vkQueueWaitIdle)               \
    X(vkCreateBuffer)                \
    X(vkDestroyBuffer)               \
    X(vkGetBufferMemoryRequirements) \
    X(vkAllocateMemory)              \
    X(vkFreeMemory)                  \
    X(vkBindBufferMemory)            \
    X(vkMapMemory)                   \
    X(vkUnmapMemory)                 \
    X(vkCreateShaderModule)          \
    X(vkDestroyShaderModule)         \
    X(vkCreateDescriptorSetLayout)   \
    X(vkDestroyDescriptorSetLayout)  \
    X(vkCreatePipelineLayout)        \
    X(vkDestroyPipelineLayout)       \
    X(vkCreateComputePipelines)      \
    X(vkDestroyPipeline)             \
    X(vkCreateDescriptorPool)        \
    X(vkDestroyDescriptorPool)       \
    X(vkAllocateDescriptorSets)      \
    X(vkUpdateDescriptorSets)        \
    X(vkCreateCommandPool)           \
    X(vkDestroyCommandPool)          \
    X(vkAllocateCommandBuffers)      \
    X(vkFreeCommandBuffers)          \
    X(vkBeginCommandBuffer)          \
    X(vkEndCommandBuffer)            \
    X(vkResetCommandBuffer)          \
    X(vkCmdBindPipeline)             \
    X(vkCmdBindDescriptorSets)       \
    X(vkCmdPushConstants)            \
    X(vkCmdDispatch)                 \
    X(vkCmdPipelineBarrier)          \
    X(vkCmdCopyBuffer)               \
    X(vkCmdWriteTimestamp)           \
    X(vkCmdResetQueryPool)           \
    X(vkCreateQueryPool)             \
    X(vkDestroyQueryPool)            \
    X(vkGetQueryPoolResults)         \
    X(vkCreateFence)                 \
    X(vkDestroyFence)                \
    X(vkResetFences)                 \
    X(vkWaitForFences)               \
    X(vkGetFenceStatus)              \
    X(vkCreateSemaphore)             \
    X(vkDestroySemaphore)

#define HM_VK_DECLARE(name) PFN_##name name = nullptr;

struct GlobalFns {
    HM_VK_GLOBAL_FUNCS(HM_VK_DECLARE)
};
struct InstanceFns {
    HM_VK_INSTANCE_FUNCS(HM_VK_DECLARE)
    HM_VK_DEBUG_FUNCS(HM_VK_DECLARE)
};
struct DeviceFns {
    HM_VK_DEVICE_FUNCS(HM_VK_DECLARE)
    PFN_vkWaitSemaphores vkWaitSemaphores = nullptr;  // core 1.2 or KHR; only with timeline semaphores
};

/// "VK_ERROR_OUT_OF_DEVICE_MEMORY (out of device memory)"-style text.
std::string result_string(VkResult r);

/// Debug-utils messenger sink: counts warnings + errors, prints them.
struct MessageCounter {
    std::atomic<uint64_t> count{0};
};

// ---- the device context -------------------------------------------------------
/// Instance + device + queue, owned (make_vulkan_backend) or borrowed (adopt).
struct Context {
    void* loader_library = nullptr;  // dlopen handle when we loaded libvulkan ourselves
    PFN_vkGetInstanceProcAddr gipa = nullptr;
    GlobalFns gfn;
    InstanceFns ifn;
    DeviceFns dfn;

    VkInstance instance = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger = VK_NULL_HANDLE;
    MessageCounter messages;
    VkPhysicalDevice physical = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties props{};
    VkPhysicalDeviceMemoryProperties memory{};
    VkDevice device = VK_NULL_HANDLE;
    uint32_t queue_family = 0;
    uint32_t queue_index = 0;
    VkQueue queue = VK_NULL_HANDLE;
    std::mutex* queue_mutex = nullptr;  // the engine's (adopted), or &own_queue_mutex
    std::mutex own_queue_mutex;         // guards our own queue when backends share it (external_device())
    std::vector<uint32_t> share_families;  // CONCURRENT output buffers with these (incl. queue_family)
    bool timeline = false;
    bool fp64 = false;  // shaderFloat64 enabled on the device
    bool own_instance = false;
    bool own_device = false;
    bool validation = false;
    bool force_staging = false;  // HM_VK_FORCE_STAGING=1: never map device buffers (tests the staging path)
    bool lost = false;           // VK_ERROR_DEVICE_LOST seen: every later call fails

    Context() = default;
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;
    ~Context();

    /// Status::ok() for VK_SUCCESS, else an error naming `what`; records device loss.
    Status check(VkResult r, const char* what);
    /// Loads dfn from `device` through vkGetDeviceProcAddr; error if a function is missing.
    Status load_device_functions();
    /// vkQueueSubmit under the engine's queue mutex.
    VkResult submit(const VkSubmitInfo& info, VkFence fence);
};

/// Own instance + device (desc.validation, desc.device_index).
Result<std::unique_ptr<Context>> create_context(const VulkanBackendDesc& desc);
/// The engine's device (not destroyed by ~Context).
Result<std::unique_ptr<Context>> adopt_context(const VulkanExternalDevice& ext);
/// Physical-device description (has_compute: compute queue and Vulkan >= 1.2).
VulkanDeviceInfo describe_device(const InstanceFns& ifn, VkPhysicalDevice pd);

// ---- buffers --------------------------------------------------------------------
enum class MemoryUse : uint8_t {
    Device,    ///< device-local preferred (static data, scratch, outputs)
    Upload,    ///< host-visible coherent, device-local preferred (per-frame q, transforms)
    Readback,  ///< host-visible coherent, cached preferred
    Staging,   ///< host-visible coherent (one-time uploads)
};

struct Buffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkDeviceSize size = 0;
    void* mapped = nullptr;  ///< persistently mapped when host-visible
};

/// One buffer, one allocation (at least 16 bytes). `concurrent` uses ctx.share_families.
Result<Buffer> create_buffer(Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use,
                             bool concurrent = false);
void destroy_buffer(Context& ctx, Buffer& b);
/// Device buffer filled with `bytes` (mapped write if host-visible, else a staging copy).
Result<Buffer> create_static_buffer(Context& ctx, VkCommandPool pool, const void* data, size_t bytes,
                                    VkBufferUsageFlags usage);

// ---- pipelines ------------------------------------------------------------------
inline constexpr uint32_t kBindings = 12;  // shaders/hm_layout.glsl HM_B_*
enum Binding : uint32_t {
    kQ = 0, kBodies, kCopies, kBasis, kCopyOut, kEmbed, kVModel, kOutPos, kOutNrm, kAdjOff, kAdj, kRestNrm
};
inline constexpr uint32_t kFlagWriteWU = 1, kFlagDirect = 2, kFlagWriteModel = 4, kFlagRotateNormals = 8;
inline constexpr uint32_t kLocalSize = 64;

/// Mirrors HmPush in shaders/hm_layout.glsl.
struct PushConstants {
    uint32_t copies = 0, vertices = 0, modes = 0, body_base = 0, bodies = 0, flags = 0, pad0 = 0, pad1 = 0;
};
static_assert(sizeof(PushConstants) == 32);

/// Mirrors HmBody / HmCopy / HmEmbed.
struct GpuBody {
    float rows[3][4];
    uint32_t misc[4];
};
struct GpuCopy {
    float rest[4];
    uint32_t info[4];
};
struct GpuEmbed {
    int32_t copy[4];
    float weight[4];
    float offset[4];  ///< (sum of the weights - 1) * centre, in double then rounded
};
static_assert(sizeof(GpuBody) == 64 && sizeof(GpuCopy) == 32 && sizeof(GpuEmbed) == 48);

struct Pipelines {
    VkDescriptorSetLayout set_layout = VK_NULL_HANDLE;
    VkPipelineLayout layout = VK_NULL_HANDLE;
    VkPipeline copies = VK_NULL_HANDLE;
    VkPipeline gather = VK_NULL_HANDLE;
    VkPipeline normals = VK_NULL_HANDLE;
};

/// `fp64`: the HM_FP64=1 (double arithmetic) variants; needs ctx.fp64.
Status create_pipelines(Context& ctx, Pipelines& p, bool fp64);
void destroy_pipelines(Context& ctx, Pipelines& p);

}  // namespace hm::vk
