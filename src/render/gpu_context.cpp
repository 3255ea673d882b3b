// hybridmodal renderer — instance / device creation (GRAPHICS|COMPUTE queue, Vulkan 1.3
// dynamic rendering), function tables, the validation messenger, buffer/image helpers.
#include <dlfcn.h>

#include <cstdio>
#include <cstring>

#include "backend/vulkan/vk_memory_type.hpp"
#include "backend/vulkan/vk_struct.hpp"
#include "render/scene_renderer.hpp"

namespace hm::render {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

std::string result_string(VkResult r) {
    switch (r) {
        case VK_SUCCESS: return "VK_SUCCESS";
        case VK_TIMEOUT: return "VK_TIMEOUT";
        case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY";
        case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
        case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
        case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST";
        case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
        case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
        case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
        case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER (no Vulkan driver / ICD)";
        case VK_ERROR_FORMAT_NOT_SUPPORTED: return "VK_ERROR_FORMAT_NOT_SUPPORTED";
        case VK_ERROR_SURFACE_LOST_KHR: return "VK_ERROR_SURFACE_LOST_KHR";
        case VK_ERROR_OUT_OF_DATE_KHR: return "VK_ERROR_OUT_OF_DATE_KHR";
        case VK_SUBOPTIMAL_KHR: return "VK_SUBOPTIMAL_KHR";
        default: return "VkResult " + std::to_string(static_cast<int>(r));
    }
}

VKAPI_ATTR VkBool32 VKAPI_CALL debug_callback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                              VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                              const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
    if (severity & (VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT)) {
        static_cast<std::atomic<uint64_t>*>(user)->fetch_add(1);
        std::fprintf(stderr, "[hybridmodal render vulkan %s] %s\n",
                     (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error" : "warning",
                     data && data->pMessage ? data->pMessage : "(no message)");
    }
    return VK_FALSE;
}

using vk::make;

bool has_extension(const std::vector<VkExtensionProperties>& list, const std::string& name) {
    for (const auto& e : list)
        if (name == e.extensionName) return true;
    return false;
}

struct Candidate {
    VkPhysicalDevice pd = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties props{};
    int family = -1;
    std::string why_not;
};

}  // namespace

Status GpuContext::check(VkResult r, const char* what) {
    if (r == VK_SUCCESS) return Status::ok();
    return Status::error(std::string("vulkan: ") + what + " failed: " + result_string(r));
}

int GpuContext::find_memory_type(uint32_t bits, VkMemoryPropertyFlags want) const {
    return vk::find_memory_type(memory, bits, want);
}

VkResult GpuContext::submit(const VkSubmitInfo& info, VkFence fence) {
    std::lock_guard<std::mutex> lock(queue_mutex);
    return vk.vkQueueSubmit(queue, 1, &info, fence);
}

void GpuContext::wait_idle() {
    if (device == VK_NULL_HANDLE) return;
    std::lock_guard<std::mutex> lock(queue_mutex);
    vk.vkDeviceWaitIdle(device);
}

hm::VulkanExternalDevice GpuContext::external_device() {
    hm::VulkanExternalDevice e;
    e.instance = instance;
    e.physical_device = physical_device;
    e.device = device;
    e.queue_family = queue_family;
    e.queue_index = 0;
    e.get_instance_proc_addr = reinterpret_cast<hm::VkGetInstanceProcAddrFn>(get_instance_proc_addr);
    e.timeline_semaphores = timeline_semaphores;
    e.shader_float64 = shader_float64;
    e.queue_mutex = &queue_mutex;
    return e;
}

GpuContext::~GpuContext() {
    if (device != VK_NULL_HANDLE) {
        vk.vkDeviceWaitIdle(device);
        vk.vkDestroyDevice(device, nullptr);
    }
    if (instance != VK_NULL_HANDLE) {
        if (messenger_ != VK_NULL_HANDLE && vki.vkDestroyDebugUtilsMessengerEXT)
            vki.vkDestroyDebugUtilsMessengerEXT(instance, messenger_, nullptr);
        vki.vkDestroyInstance(instance, nullptr);
    }
    if (loader_library_) dlclose(loader_library_);
}

Result<std::unique_ptr<GpuContext>> GpuContext::create(const GpuContextDesc& desc) {
    auto ctx = std::make_unique<GpuContext>();
    // ---- loader
    for (const char* n : {"libvulkan.so.1", "libvulkan.so"}) {
        ctx->loader_library_ = dlopen(n, RTLD_NOW | RTLD_LOCAL);
        if (ctx->loader_library_) break;
    }
    if (!ctx->loader_library_) return Status::error("vulkan: no Vulkan loader (libvulkan.so.1 not found)");
    ctx->get_instance_proc_addr =
        reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(ctx->loader_library_, "vkGetInstanceProcAddr"));
    if (!ctx->get_instance_proc_addr) return Status::error("vulkan: the loader has no vkGetInstanceProcAddr");
    auto gipa = ctx->get_instance_proc_addr;
    auto create_instance = reinterpret_cast<PFN_vkCreateInstance>(gipa(VK_NULL_HANDLE, "vkCreateInstance"));
    auto enum_version =
        reinterpret_cast<PFN_vkEnumerateInstanceVersion>(gipa(VK_NULL_HANDLE, "vkEnumerateInstanceVersion"));
    auto enum_layers = reinterpret_cast<PFN_vkEnumerateInstanceLayerProperties>(
        gipa(VK_NULL_HANDLE, "vkEnumerateInstanceLayerProperties"));
    auto enum_ext = reinterpret_cast<PFN_vkEnumerateInstanceExtensionProperties>(
        gipa(VK_NULL_HANDLE, "vkEnumerateInstanceExtensionProperties"));
    if (!create_instance || !enum_version || !enum_layers || !enum_ext)
        return Status::error("vulkan: the loader lacks global entry points (Vulkan 1.0 loader?)");
    uint32_t version = 0;
    enum_version(&version);
    if (version < VK_API_VERSION_1_3)
        return Status::error("vulkan: the loader supports Vulkan " + std::to_string(VK_API_VERSION_MAJOR(version)) + "." +
                             std::to_string(VK_API_VERSION_MINOR(version)) + "; the renderer needs 1.3");

    // ---- instance
    auto list_ext = [&](const char* layer) {
        uint32_t n = 0;
        enum_ext(layer, &n, nullptr);
        std::vector<VkExtensionProperties> v(n);
        if (n) enum_ext(layer, &n, v.data());
        v.resize(n);
        return v;
    };
    const auto global_ext = list_ext(nullptr);
    std::vector<std::string> ext_names = desc.instance_extensions;
    std::vector<const char*> layers;
    bool debug_utils = false, validation_features = false;
    if (desc.validation) {
        uint32_t n = 0;
        enum_layers(&n, nullptr);
        std::vector<VkLayerProperties> props(n);
        if (n) enum_layers(&n, props.data());
        bool found = false;
        for (uint32_t i = 0; i < n; ++i) found = found || std::strcmp(props[i].layerName, kValidationLayer) == 0;
        if (!found)
            return Status::error("vulkan: validation requested but VK_LAYER_KHRONOS_validation is not installed "
                                 "(Debian: vulkan-validationlayers)");
        layers.push_back(kValidationLayer);
        const auto layer_ext = list_ext(kValidationLayer);
        debug_utils = has_extension(global_ext, VK_EXT_DEBUG_UTILS_EXTENSION_NAME) ||
                      has_extension(layer_ext, VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
        if (!debug_utils) return Status::error("vulkan: validation requested but VK_EXT_debug_utils is unavailable");
        ext_names.emplace_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
        validation_features = has_extension(layer_ext, VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
        if (validation_features) ext_names.emplace_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
    }
    for (const auto& e : desc.instance_extensions)
        if (!has_extension(global_ext, e))
            return Status::error("vulkan: instance extension " + e + " is not available");
    std::vector<const char*> ext_ptrs;
    for (const auto& e : ext_names) {
        bool dup = false;
        for (const char* p : ext_ptrs) dup = dup || e == p;
        if (!dup) ext_ptrs.push_back(e.c_str());
    }
    auto app = make<VkApplicationInfo>(VK_STRUCTURE_TYPE_APPLICATION_INFO);
    app.pApplicationName = "hybridmodal render";
    app.pEngineName = "hybridmodal";
    app.apiVersion = VK_API_VERSION_1_3;
    auto mci = make<VkDebugUtilsMessengerCreateInfoEXT>(VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT);
    mci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    mci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    mci.pfnUserCallback = debug_callback;
    mci.pUserData = &ctx->messages_;
    const VkValidationFeatureEnableEXT enables[] = {VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT};
    auto features = make<VkValidationFeaturesEXT>(VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT);
    features.enabledValidationFeatureCount = 1;
    features.pEnabledValidationFeatures = enables;
    auto ici = make<VkInstanceCreateInfo>(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO);
    ici.pApplicationInfo = &app;
    ici.enabledLayerCount = static_cast<uint32_t>(layers.size());
    ici.ppEnabledLayerNames = layers.data();
    ici.enabledExtensionCount = static_cast<uint32_t>(ext_ptrs.size());
    ici.ppEnabledExtensionNames = ext_ptrs.data();
    if (debug_utils) {
        ici.pNext = &mci;
        if (validation_features) mci.pNext = &features;
    }
    if (auto s = check(create_instance(&ici, nullptr, &ctx->instance), "vkCreateInstance"); !s) return s;
    ctx->validation = desc.validation;
#define HM_LOAD_I(name)                                                                              \
    ctx->vki.name = reinterpret_cast<PFN_##name>(gipa(ctx->instance, #name));                        \
    if (!ctx->vki.name) return Status::error("vulkan: instance function " #name " not found");
#define HM_LOAD_I_OPT(name) ctx->vki.name = reinterpret_cast<PFN_##name>(gipa(ctx->instance, #name));
    HM_RENDER_INSTANCE_FUNCS(HM_LOAD_I, HM_LOAD_I_OPT)
#undef HM_LOAD_I
#undef HM_LOAD_I_OPT
    if (debug_utils) {
        if (!ctx->vki.vkCreateDebugUtilsMessengerEXT) return Status::error("vulkan: vkCreateDebugUtilsMessengerEXT missing");
        mci.pNext = nullptr;
        if (auto s = check(ctx->vki.vkCreateDebugUtilsMessengerEXT(ctx->instance, &mci, nullptr, &ctx->messenger_),
                           "vkCreateDebugUtilsMessengerEXT");
            !s)
            return s;
    }

    // ---- physical device
    uint32_t count = 0;
    if (auto s = check(ctx->vki.vkEnumeratePhysicalDevices(ctx->instance, &count, nullptr), "vkEnumeratePhysicalDevices"); !s)
        return s;
    if (count == 0) return Status::error("vulkan: no Vulkan device found (no driver / ICD installed?)");
    std::vector<VkPhysicalDevice> pds(count);
    ctx->vki.vkEnumeratePhysicalDevices(ctx->instance, &count, pds.data());
    pds.resize(count);
    std::vector<Candidate> cands;
    for (auto pd : pds) {
        Candidate c;
        c.pd = pd;
        ctx->vki.vkGetPhysicalDeviceProperties(pd, &c.props);
        uint32_t nf = 0;
        ctx->vki.vkGetPhysicalDeviceQueueFamilyProperties(pd, &nf, nullptr);
        std::vector<VkQueueFamilyProperties> fam(nf);
        ctx->vki.vkGetPhysicalDeviceQueueFamilyProperties(pd, &nf, fam.data());
        for (uint32_t f = 0; f < nf && c.family < 0; ++f) {
            const VkQueueFlags need = VK_QUEUE_GRAPHICS_BIT | VK_QUEUE_COMPUTE_BIT;
            if ((fam[f].queueFlags & need) != need || fam[f].queueCount == 0) continue;
            if (desc.can_present && !desc.can_present(ctx->instance, pd, f)) continue;
            c.family = static_cast<int>(f);
        }
        uint32_t ne = 0;
        ctx->vki.vkEnumerateDeviceExtensionProperties(pd, nullptr, &ne, nullptr);
        std::vector<VkExtensionProperties> dev_ext(ne);
        if (ne) ctx->vki.vkEnumerateDeviceExtensionProperties(pd, nullptr, &ne, dev_ext.data());
        dev_ext.resize(ne);
        if (c.props.apiVersion < VK_API_VERSION_1_3) c.why_not = "is older than Vulkan 1.3";
        else if (c.family < 0) c.why_not = desc.can_present ? "has no GRAPHICS|COMPUTE queue that can present"
                                                            : "has no GRAPHICS|COMPUTE queue family";
        for (const auto& e : desc.device_extensions)
            if (c.why_not.empty() && !has_extension(dev_ext, e)) c.why_not = "lacks device extension " + e;
        cands.push_back(c);
    }
    int pick = desc.device_index;
    if (pick >= static_cast<int>(cands.size()))
        return Status::error("vulkan: device_index " + std::to_string(pick) + " out of range (" +
                             std::to_string(cands.size()) + " devices)");
    if (pick < 0) {
        for (size_t i = 0; i < cands.size() && pick < 0; ++i)
            if (cands[i].why_not.empty() && cands[i].props.deviceType == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU)
                pick = static_cast<int>(i);
        for (size_t i = 0; i < cands.size() && pick < 0; ++i)
            if (cands[i].why_not.empty()) pick = static_cast<int>(i);
        if (pick < 0)
            return Status::error(std::string("vulkan: no usable device for the renderer ('") + cands[0].props.deviceName +
                                 "' " + cands[0].why_not + ")");
    } else if (!cands[pick].why_not.empty()) {
        return Status::error("vulkan: device " + std::to_string(pick) + " '" + cands[pick].props.deviceName + "' " +
                             cands[pick].why_not);
    }
    const Candidate& c = cands[pick];
    ctx->physical_device = c.pd;
    ctx->properties = c.props;
    ctx->queue_family = static_cast<uint32_t>(c.family);
    ctx->vki.vkGetPhysicalDeviceMemoryProperties(c.pd, &ctx->memory);

    // ---- features
    auto have13 = make<VkPhysicalDeviceVulkan13Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES);
    auto have12 = make<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
    auto have = make<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
    have.pNext = &have12;
    have12.pNext = &have13;
    ctx->vki.vkGetPhysicalDeviceFeatures2(c.pd, &have);
    if (!have13.dynamicRendering)
        return Status::error(std::string("vulkan: '") + c.props.deviceName + "' lacks dynamicRendering");
    auto en13 = make<VkPhysicalDeviceVulkan13Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES);
    en13.dynamicRendering = VK_TRUE;
    en13.synchronization2 = have13.synchronization2;
    auto en12 = make<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
    en12.timelineSemaphore = have12.timelineSemaphore;
    en12.pNext = &en13;
    auto en = make<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
    en.pNext = &en12;
    en.features.shaderFloat64 = have.features.shaderFloat64;
    ctx->shader_float64 = have.features.shaderFloat64 == VK_TRUE;
    ctx->timeline_semaphores = have12.timelineSemaphore == VK_TRUE;

    std::vector<const char*> dev_ext;
    for (const auto& e : desc.device_extensions) dev_ext.push_back(e.c_str());
    const float priority = 1.0f;
    auto qci = make<VkDeviceQueueCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO);
    qci.queueFamilyIndex = ctx->queue_family;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    auto dci = make<VkDeviceCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO);
    dci.pNext = &en;
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    dci.enabledExtensionCount = static_cast<uint32_t>(dev_ext.size());
    dci.ppEnabledExtensionNames = dev_ext.data();
    if (auto s = check(ctx->vki.vkCreateDevice(c.pd, &dci, nullptr, &ctx->device), "vkCreateDevice"); !s) return s;
    auto gdpa = ctx->vki.vkGetDeviceProcAddr;
    VkDevice dev = ctx->device;
#define HM_LOAD_D(name)                                                                              \
    ctx->vk.name = reinterpret_cast<PFN_##name>(gdpa(dev, #name));                                   \
    if (!ctx->vk.name) return Status::error("vulkan: device function " #name " not found");
#define HM_LOAD_D_OPT(name) ctx->vk.name = reinterpret_cast<PFN_##name>(gdpa(dev, #name));
    HM_RENDER_DEVICE_FUNCS(HM_LOAD_D, HM_LOAD_D_OPT)
#undef HM_LOAD_D
#undef HM_LOAD_D_OPT
    if (ctx->timeline_semaphores && !ctx->vk.vkWaitSemaphores) ctx->timeline_semaphores = false;
    ctx->vk.vkGetDeviceQueue(ctx->device, ctx->queue_family, 0, &ctx->queue);
    return ctx;
}

// ---- buffers and images ----------------------------------------------------------------

namespace {
// Memory for a buffer's or an image's requirements: the first type with the `want` flags,
// else (any_type_fallback) the first type the resource allows. `no_type` is the error
// when none fits; `memory` is left null on failure.
Status allocate_memory(GpuContext& ctx, const VkMemoryRequirements& req, VkMemoryPropertyFlags want,
                       bool any_type_fallback, const char* no_type, VkDeviceMemory& memory) {
    int type = ctx.find_memory_type(req.memoryTypeBits, want);
    if (type < 0 && any_type_fallback) type = ctx.find_memory_type(req.memoryTypeBits, 0);
    if (type < 0) return Status::error(no_type);
    auto mai = make<VkMemoryAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO);
    mai.allocationSize = req.size;
    mai.memoryTypeIndex = static_cast<uint32_t>(type);
    if (auto s = GpuContext::check(ctx.vk.vkAllocateMemory(ctx.device, &mai, nullptr, &memory), "vkAllocateMemory"); !s) {
        memory = VK_NULL_HANDLE;
        return s;
    }
    return Status::ok();
}
}  // namespace

void GpuBuffer::destroy(GpuContext& ctx) {
    if (buffer) ctx.vk.vkDestroyBuffer(ctx.device, buffer, nullptr);
    if (memory) ctx.vk.vkFreeMemory(ctx.device, memory, nullptr);
    *this = GpuBuffer{};
}

Result<GpuBuffer> create_buffer(GpuContext& ctx, VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible) {
    GpuBuffer b;
    b.size = size;
    auto bci = make<VkBufferCreateInfo>(VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO);
    bci.size = size > 0 ? size : 16;
    bci.usage = usage;
    bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    if (auto s = GpuContext::check(ctx.vk.vkCreateBuffer(ctx.device, &bci, nullptr, &b.buffer), "vkCreateBuffer"); !s)
        return s;
    VkMemoryRequirements req{};
    ctx.vk.vkGetBufferMemoryRequirements(ctx.device, b.buffer, &req);
    const VkMemoryPropertyFlags want = host_visible
                                           ? (VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT)
                                           : VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
    if (auto s = allocate_memory(ctx, req, want, !host_visible, "vulkan: no suitable memory type for a buffer", b.memory);
        !s) {
        b.destroy(ctx);
        return s;
    }
    ctx.vk.vkBindBufferMemory(ctx.device, b.buffer, b.memory, 0);
    if (host_visible) {
        if (auto s = GpuContext::check(ctx.vk.vkMapMemory(ctx.device, b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped), "vkMapMemory");
            !s) {
            b.destroy(ctx);
            return s;
        }
    }
    return b;
}

void GpuImage::destroy(GpuContext& ctx) {
    if (view) ctx.vk.vkDestroyImageView(ctx.device, view, nullptr);
    if (image) ctx.vk.vkDestroyImage(ctx.device, image, nullptr);
    if (memory) ctx.vk.vkFreeMemory(ctx.device, memory, nullptr);
    *this = GpuImage{};
}

Result<GpuImage> create_image(GpuContext& ctx, VkExtent2D extent, VkFormat format, VkImageUsageFlags usage,
                              VkSampleCountFlagBits samples, VkImageAspectFlags aspect) {
    GpuImage img;
    img.format = format;
    img.extent = extent;
    auto ici = make<VkImageCreateInfo>(VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO);
    ici.imageType = VK_IMAGE_TYPE_2D;
    ici.format = format;
    ici.extent = {extent.width, extent.height, 1};
    ici.mipLevels = 1;
    ici.arrayLayers = 1;
    ici.samples = samples;
    ici.tiling = VK_IMAGE_TILING_OPTIMAL;
    ici.usage = usage;
    ici.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    ici.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    if (auto s = GpuContext::check(ctx.vk.vkCreateImage(ctx.device, &ici, nullptr, &img.image), "vkCreateImage"); !s)
        return s;
    VkMemoryRequirements req{};
    ctx.vk.vkGetImageMemoryRequirements(ctx.device, img.image, &req);
    if (auto s = allocate_memory(ctx, req, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, true,
                                 "vulkan: no memory type for an image", img.memory);
        !s) {
        img.destroy(ctx);
        return s;
    }
    ctx.vk.vkBindImageMemory(ctx.device, img.image, img.memory, 0);
    auto vci = make<VkImageViewCreateInfo>(VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO);
    vci.image = img.image;
    vci.viewType = VK_IMAGE_VIEW_TYPE_2D;
    vci.format = format;
    vci.subresourceRange = {aspect, 0, 1, 0, 1};
    if (auto s = GpuContext::check(ctx.vk.vkCreateImageView(ctx.device, &vci, nullptr, &img.view), "vkCreateImageView");
        !s) {
        img.destroy(ctx);
        return s;
    }
    return img;
}

}  // namespace hm::render
