// hybridmodal — Vulkan compute reconstruction backend (SPIR-V, Vulkan 1.2).
//
// The same maths as the CPU backend (cpu_backend.hpp) in three compute passes
// (shaders/: reconstruct_copies, gather_vertices, vertex_normals), in float.
// All bodies of one model are reconstructed by one dispatch per pass.
//
// Two ways to get a backend:
//   make_vulkan_backend()   own headless instance + device (tests, tools);
//   adopt_vulkan_device()   the engine's instance/device/queue; never destroyed
//                           by the backend (the engine keeps ownership).
// Vulkan entry points are loaded through the get_instance_proc_addr you pass
// (per-device tables, volk style), so an engine using volk or its own loader
// works; the library never calls the global loader for an adopted device.
//
// Output: per (model, target) "slot" the backend owns a positions and a normals
// buffer (VK_BUFFER_USAGE_VERTEX_BUFFER_BIT | STORAGE | TRANSFER_SRC), body-major,
// 3 floats per vertex (12-byte stride). A renderer binds them directly
// (output_buffers()); body b starts at byte b * vertices * 12. Completion is
// signalled by a fence and, where available, a timeline semaphore value.
//
// This header does not include vulkan.h: dispatchable handles are
// forward-declared exactly as vulkan_core.h does; non-dispatchable handles
// (VkBuffer, VkFence, VkSemaphore) are passed as uint64_t — on 64-bit
// platforms `reinterpret_cast<VkBuffer>(h)`, elsewhere `VkBuffer(h)`.
//
// Not thread-safe: one thread drives a backend at a time. Several backends may
// share one device (adopt the same device twice; see external_device()).
#pragma once
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hybridmodal/backend.hpp"
#include "hybridmodal/status.hpp"

typedef struct VkInstance_T* VkInstance;              // NOLINT: as in vulkan_core.h
typedef struct VkPhysicalDevice_T* VkPhysicalDevice;  // NOLINT
typedef struct VkDevice_T* VkDevice;                  // NOLINT

namespace hm {

/// Same type as PFN_vkGetInstanceProcAddr on every 64-bit platform (VKAPI_PTR is empty there).
using VkGetInstanceProcAddrFn = void (*(*)(VkInstance, const char*))(void);

/// One physical device as seen by list_vulkan_devices().
struct VulkanDeviceInfo {
    std::string name;          ///< VkPhysicalDeviceProperties::deviceName
    bool discrete = false;     ///< VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU
    uint32_t api_version = 0;  ///< VK_MAKE_API_VERSION encoded
    bool has_compute = false;  ///< has a compute-capable queue family and Vulkan >= 1.2
    bool selected = false;     ///< the device device_index = -1 picks
};

/// Enumerates the physical devices through a temporary instance (no validation).
/// Fails only when there is no Vulkan loader or instance creation fails.
Result<std::vector<VulkanDeviceInfo>> list_vulkan_devices();

/// Shader arithmetic. Storage (basis, q, outputs) is float either way.
enum class VulkanPrecision : uint8_t {
    Auto = 0,    ///< Double on CPU devices (lavapipe) with shaderFloat64, Float on GPUs
    Float = 1,   ///< float arithmetic: fastest; positions ~1e-6 of the bbox, normals ~1e-5 (worst seen 7.4e-6)
    Double = 2,  ///< double arithmetic on the float data: normals ~1e-6 off a double reference; falls back to Float
                 ///< (see double_precision()) when the device lacks shaderFloat64
};

/// Options of the Vulkan backend.
struct VulkanBackendDesc {
    /// Enable VK_LAYER_KHRONOS_validation (+ synchronization validation) and a
    /// debug-utils messenger that counts errors + warnings (validation_messages())
    /// and prints them to stderr. Creation fails if the layer is missing.
    bool validation = false;
    /// Index into list_vulkan_devices(); -1 = auto: the first discrete GPU, else
    /// the first device with a compute queue (Vulkan >= 1.2).
    int device_index = -1;
    /// Basis layout in device memory: 0 = auto (vertex-major on CPU devices such as
    /// lavapipe, where it measured faster; mode-major on GPUs, for coalescing),
    /// 1 = vertex-major, 2 = mode-major. docs/VULKAN.md has the measurements.
    int basis_layout = 0;
    /// Normals: false (default) = area-weighted from the deformed triangles, the
    /// CPU backend's definition; true = rest normals rotated by R(w) (cheaper,
    /// ignores stretching; see docs/VULKAN.md for the difference).
    bool rotate_rest_normals = false;
    /// Arithmetic precision of the shaders (docs/VULKAN.md: accuracy and cost).
    VulkanPrecision precision = VulkanPrecision::Auto;
};

/// An engine's Vulkan device for adopt_vulkan_device(). The device must be
/// Vulkan >= 1.2 (SPIR-V 1.5) with a compute-capable queue.
struct VulkanExternalDevice {
    VkInstance instance = nullptr;
    VkPhysicalDevice physical_device = nullptr;
    VkDevice device = nullptr;
    uint32_t queue_family = 0;  ///< must support VK_QUEUE_COMPUTE_BIT
    uint32_t queue_index = 0;
    /// The engine's loader entry (vkGetInstanceProcAddr, or volk's pointer). Required.
    VkGetInstanceProcAddrFn get_instance_proc_addr = nullptr;
    /// The device was created with VkPhysicalDeviceVulkan12Features::timelineSemaphore;
    /// then every reconstruct also signals a timeline semaphore value.
    bool timeline_semaphores = false;
    /// The device was created with VkPhysicalDeviceFeatures::shaderFloat64 (enables
    /// VulkanPrecision::Double; otherwise the float shaders are used).
    bool shader_float64 = false;
    /// Held around every vkQueueSubmit / vkQueueWaitIdle if the engine submits to
    /// the same queue from other threads (Vulkan requires external sync). Optional.
    std::mutex* queue_mutex = nullptr;
    /// Other queue families that read the output buffers (e.g. the graphics queue
    /// when `queue_family` is a separate compute family): the output buffers are
    /// then VK_SHARING_MODE_CONCURRENT, so no ownership transfer is needed.
    std::vector<uint32_t> share_with_queue_families;
};

/// The GPU output of one (model, target) slot, valid until the next reconstruct
/// of that slot with more bodies than before (buffers grow), release_model() or
/// the backend's destruction. Non-dispatchable handles as uint64_t (see top).
struct VulkanOutputBuffers {
    uint64_t positions = 0;        ///< VkBuffer: [bodies][vertices] x float3, world space [m]
    uint64_t normals = 0;          ///< VkBuffer: same layout, unit (0 if normals were never requested)
    uint64_t positions_bytes = 0;  ///< bytes in use (bodies * vertices * 12)
    uint64_t normals_bytes = 0;
    int bodies = 0;
    int vertices = 0;
    /// VkFence signalled when the last submitted reconstruct of this slot finished.
    /// The backend resets and reuses it: wait on it, never reset it.
    uint64_t fence = 0;
    /// VkSemaphore (timeline), 0 if the device has no timeline semaphores; wait for
    /// `timeline_value` (vkWaitSemaphores on the host, or a VkTimelineSemaphoreSubmitInfo
    /// wait at VK_PIPELINE_STAGE_VERTEX_INPUT_BIT in the engine's submit).
    uint64_t timeline_semaphore = 0;
    uint64_t timeline_value = 0;
};

/// Vulkan implementation of ReconstructionBackend.
class VulkanBackend : public ReconstructionBackend {
public:
    ~VulkanBackend() override;
    VulkanBackend(const VulkanBackend&) = delete;
    VulkanBackend& operator=(const VulkanBackend&) = delete;

    [[nodiscard]] std::string name() const override;
    /// Uploads the model's static data on first use (keyed by the Model's address),
    /// uploads q (as float) and the transforms, records and submits the passes.
    /// With `out` == nullptr it returns after the submit (asynchronous: use
    /// output_buffers() and its fence/semaphore); otherwise it waits and reads back.
    Status reconstruct(const ReconstructBatch& batch, HostVertices* out) override;
    /// Waits for the last reconstruct of (model, target) and copies it to the host.
    Status read_back(const Model& model, ReconstructTarget target, HostVertices* out);
    /// Output buffers of (model, target); an error if it was never reconstructed.
    [[nodiscard]] Result<VulkanOutputBuffers> output_buffers(const Model& model, ReconstructTarget target) const;
    /// Host wait for all submitted work of this backend.
    Status wait_idle();
    /// Makes the next submitted reconstruct wait (at the compute stage) for an
    /// engine semaphore: a timeline semaphore reaching `value`, or a binary one
    /// (value ignored) — e.g. "the frame that read last frame's output is done".
    void wait_before_next_submit(uint64_t semaphore, uint64_t value = 0);
    /// Frees the GPU data of a model (call before the Model is destroyed if its
    /// address could be reused by another Model). Waits for its work first.
    void release_model(const Model& model);

    /// Errors + warnings reported by the validation messenger (own instance with
    /// validation on; 0 otherwise).
    [[nodiscard]] uint64_t validation_messages() const;
    /// The device in use, for a second backend (world) sharing it through
    /// adopt_vulkan_device(); this backend must outlive that one.
    [[nodiscard]] VulkanExternalDevice external_device() const;
    /// The selected physical device.
    [[nodiscard]] VulkanDeviceInfo device_info() const;
    /// True when the basis is stored mode-major (see VulkanBackendDesc::basis_layout).
    [[nodiscard]] bool mode_major() const;
    /// True when the shaders run in double arithmetic (VulkanBackendDesc::precision).
    [[nodiscard]] bool double_precision() const;

    struct Impl;

private:
    friend Result<std::unique_ptr<VulkanBackend>> make_vulkan_backend(const VulkanBackendDesc&);
    friend Result<std::unique_ptr<VulkanBackend>> adopt_vulkan_device(const VulkanExternalDevice&,
                                                                       const VulkanBackendDesc&);
    explicit VulkanBackend(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

/// Creates a backend with its own headless instance and device.
Result<std::unique_ptr<VulkanBackend>> make_vulkan_backend(const VulkanBackendDesc& desc = {});

/// Creates a backend on the engine's device and queue. `desc.validation` and
/// `desc.device_index` are ignored (the engine chose them); its messenger, if
/// any, sees this backend's calls. The engine's objects are never destroyed.
/// The device needs no extension; enable shaderFloat64 (and the Vulkan 1.2
/// timelineSemaphore feature) when creating it to get double arithmetic (and
/// timeline signalling), and say so in `device`.
Result<std::unique_ptr<VulkanBackend>> adopt_vulkan_device(const VulkanExternalDevice& device,
                                                           const VulkanBackendDesc& desc = {});

}  // namespace hm
