// hybridmodal — Vulkan instance / device creation, device selection, the
// validation messenger, and adoption of an engine's device.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#if defined(_WIN32)
#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#ifndef NOMINMAX
#define NOMINMAX  // no min/max macros over std::min / std::max
#endif
#include <windows.h>
// minwindef.h's 16-bit leftovers: empty macros that would erase ActionDesc::near (scene.hpp).
#undef near
#undef far
#else
#include <dlfcn.h>
#endif

#include "backend/vulkan/vk_common.hpp"

namespace hm::vk {

std::string result_string(VkResult r) {
    switch (r) {
        case VK_SUCCESS: return "VK_SUCCESS";
        case VK_NOT_READY: return "VK_NOT_READY";
        case VK_TIMEOUT: return "VK_TIMEOUT (the GPU did not finish in time)";
        case VK_INCOMPLETE: return "VK_INCOMPLETE";
        case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY (out of host memory)";
        case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY (out of device memory)";
        case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
        case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST (device lost; the backend must be recreated)";
        case VK_ERROR_MEMORY_MAP_FAILED: return "VK_ERROR_MEMORY_MAP_FAILED";
        case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
        case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
        case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
        case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER (no Vulkan driver / ICD)";
        case VK_ERROR_TOO_MANY_OBJECTS: return "VK_ERROR_TOO_MANY_OBJECTS";
        case VK_ERROR_FORMAT_NOT_SUPPORTED: return "VK_ERROR_FORMAT_NOT_SUPPORTED";
        case VK_ERROR_FRAGMENTED_POOL: return "VK_ERROR_FRAGMENTED_POOL";
        case VK_ERROR_OUT_OF_POOL_MEMORY: return "VK_ERROR_OUT_OF_POOL_MEMORY";
        case VK_ERROR_INVALID_EXTERNAL_HANDLE: return "VK_ERROR_INVALID_EXTERNAL_HANDLE";
        case VK_ERROR_FRAGMENTATION: return "VK_ERROR_FRAGMENTATION";
        case VK_ERROR_UNKNOWN: return "VK_ERROR_UNKNOWN";
        default: return "VkResult " + std::to_string(static_cast<int>(r));
    }
}

Status Context::check(VkResult r, const char* what) {
    if (r == VK_SUCCESS) return Status::ok();
    if (r == VK_ERROR_DEVICE_LOST) lost = true;
    return Status::error(std::string("vulkan: ") + what + " failed: " + result_string(r));
}

VkResult Context::submit(const VkSubmitInfo& info, VkFence fence) {
    if (queue_mutex) {
        std::lock_guard<std::mutex> lock(*queue_mutex);
        return dfn.vkQueueSubmit(queue, 1, &info, fence);
    }
    return dfn.vkQueueSubmit(queue, 1, &info, fence);
}

Context::~Context() {
    if (own_device && device != VK_NULL_HANDLE) {
        dfn.vkDeviceWaitIdle(device);
        dfn.vkDestroyDevice(device, nullptr);
    }
    if (own_instance && instance != VK_NULL_HANDLE) {
        if (messenger != VK_NULL_HANDLE && ifn.vkDestroyDebugUtilsMessengerEXT)
            ifn.vkDestroyDebugUtilsMessengerEXT(instance, messenger, nullptr);
        ifn.vkDestroyInstance(instance, nullptr);
    }
    if (loader_library) {
#if defined(_WIN32)
        FreeLibrary(static_cast<HMODULE>(loader_library));
#else
        dlclose(loader_library);
#endif
    }
}

Status Context::load_device_functions() {
#define HM_VK_LOAD_DEVICE(name)                                                                    \
    dfn.name = reinterpret_cast<PFN_##name>(ifn.vkGetDeviceProcAddr(device, #name));               \
    if (!dfn.name) return Status::error("vulkan: device function " #name " not found");
    HM_VK_DEVICE_FUNCS(HM_VK_LOAD_DEVICE)
#undef HM_VK_LOAD_DEVICE
    if (timeline) {
        dfn.vkWaitSemaphores = reinterpret_cast<PFN_vkWaitSemaphores>(ifn.vkGetDeviceProcAddr(device, "vkWaitSemaphores"));
        if (!dfn.vkWaitSemaphores)
            dfn.vkWaitSemaphores =
                reinterpret_cast<PFN_vkWaitSemaphores>(ifn.vkGetDeviceProcAddr(device, "vkWaitSemaphoresKHR"));
        if (!dfn.vkWaitSemaphores) timeline = false;
    }
    return Status::ok();
}

namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

VKAPI_ATTR VkBool32 VKAPI_CALL debug_callback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                              VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                              const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
    if (severity & (VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT)) {
        static_cast<MessageCounter*>(user)->count.fetch_add(1);
        std::fprintf(stderr, "[hybridmodal vulkan %s] %s\n",
                     (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error" : "warning",
                     data && data->pMessage ? data->pMessage : "(no message)");
    }
    return VK_FALSE;
}

Status load_loader(Context& ctx) {
#if defined(_WIN32)
    HMODULE lib = LoadLibraryA("vulkan-1.dll");
    if (!lib) return Status::error("vulkan: no Vulkan loader (vulkan-1.dll not found)");
    ctx.loader_library = lib;
    // Through void (*)(void), the generic function pointer type (no -Wcast-function-type):
    // FARPROC is the untyped address GetProcAddress returns for any export.
    ctx.gipa = reinterpret_cast<PFN_vkGetInstanceProcAddr>(
        reinterpret_cast<void (*)(void)>(GetProcAddress(lib, "vkGetInstanceProcAddr")));
#else
#if defined(__APPLE__)
    const char* names[] = {"libvulkan.1.dylib", "libvulkan.dylib", "libMoltenVK.dylib"};
#else
    const char* names[] = {"libvulkan.so.1", "libvulkan.so"};
#endif
    for (const char* n : names) {
        ctx.loader_library = dlopen(n, RTLD_NOW | RTLD_LOCAL);
        if (ctx.loader_library) break;
    }
    if (!ctx.loader_library) return Status::error("vulkan: no Vulkan loader (libvulkan.so.1 not found)");
    ctx.gipa = reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(ctx.loader_library, "vkGetInstanceProcAddr"));
#endif
    if (!ctx.gipa) return Status::error("vulkan: the loader has no vkGetInstanceProcAddr");
#define HM_VK_LOAD_GLOBAL(name) ctx.gfn.name = reinterpret_cast<PFN_##name>(ctx.gipa(VK_NULL_HANDLE, #name));
    HM_VK_GLOBAL_FUNCS(HM_VK_LOAD_GLOBAL)
#undef HM_VK_LOAD_GLOBAL
    if (!ctx.gfn.vkCreateInstance || !ctx.gfn.vkEnumerateInstanceExtensionProperties ||
        !ctx.gfn.vkEnumerateInstanceLayerProperties)
        return Status::error("vulkan: the loader lacks global entry points");
    if (!ctx.gfn.vkEnumerateInstanceVersion) return Status::error("vulkan: Vulkan 1.0 loader; 1.2 is required");
    uint32_t version = 0;
    ctx.gfn.vkEnumerateInstanceVersion(&version);
    if (version < VK_API_VERSION_1_2)
        return Status::error("vulkan: loader supports Vulkan " + std::to_string(VK_API_VERSION_MAJOR(version)) + "." +
                             std::to_string(VK_API_VERSION_MINOR(version)) + "; 1.2 is required");
    return Status::ok();
}

Status load_instance_functions(Context& ctx) {
#define HM_VK_LOAD_INSTANCE(name)                                                          \
    ctx.ifn.name = reinterpret_cast<PFN_##name>(ctx.gipa(ctx.instance, #name));             \
    if (!ctx.ifn.name) return Status::error("vulkan: instance function " #name " not found");
    HM_VK_INSTANCE_FUNCS(HM_VK_LOAD_INSTANCE)
#undef HM_VK_LOAD_INSTANCE
    // optional (VK_EXT_debug_utils)
    ctx.ifn.vkCreateDebugUtilsMessengerEXT =
        reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(ctx.gipa(ctx.instance, "vkCreateDebugUtilsMessengerEXT"));
    ctx.ifn.vkDestroyDebugUtilsMessengerEXT =
        reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(ctx.gipa(ctx.instance, "vkDestroyDebugUtilsMessengerEXT"));
    return Status::ok();
}

bool has_extension(const std::vector<VkExtensionProperties>& list, const char* name) {
    for (const auto& e : list)
        if (std::strcmp(e.extensionName, name) == 0) return true;
    return false;
}

std::vector<VkExtensionProperties> instance_extensions(const Context& ctx, const char* layer) {
    uint32_t n = 0;
    if (ctx.gfn.vkEnumerateInstanceExtensionProperties(layer, &n, nullptr) != VK_SUCCESS) return {};
    std::vector<VkExtensionProperties> v(n);
    if (ctx.gfn.vkEnumerateInstanceExtensionProperties(layer, &n, v.data()) != VK_SUCCESS) return {};
    v.resize(n);
    return v;
}

Status create_instance(Context& ctx, bool validation) {
    std::vector<const char*> layers, extensions;
    bool debug_utils = false, validation_features = false;
    if (validation) {
        uint32_t n = 0;
        ctx.gfn.vkEnumerateInstanceLayerProperties(&n, nullptr);
        std::vector<VkLayerProperties> props(n);
        ctx.gfn.vkEnumerateInstanceLayerProperties(&n, props.data());
        bool found = false;
        for (uint32_t i = 0; i < n; ++i)
            if (std::strcmp(props[i].layerName, kValidationLayer) == 0) found = true;
        if (!found)
            return Status::error("vulkan: validation requested but VK_LAYER_KHRONOS_validation is not installed "
                                 "(Debian: vulkan-validationlayers)");
        layers.push_back(kValidationLayer);
        const auto global = instance_extensions(ctx, nullptr);
        const auto from_layer = instance_extensions(ctx, kValidationLayer);
        debug_utils = has_extension(global, VK_EXT_DEBUG_UTILS_EXTENSION_NAME) ||
                      has_extension(from_layer, VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
        if (!debug_utils) return Status::error("vulkan: validation requested but VK_EXT_debug_utils is unavailable");
        extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
        validation_features = has_extension(from_layer, VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
        if (validation_features) extensions.push_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
    }
    auto app = vk::make<VkApplicationInfo>(VK_STRUCTURE_TYPE_APPLICATION_INFO);
    app.pApplicationName = "hybridmodal";
    app.pEngineName = "hybridmodal";
    app.apiVersion = VK_API_VERSION_1_2;

    auto mci = vk::make<VkDebugUtilsMessengerCreateInfoEXT>(VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT);
    mci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    mci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    mci.pfnUserCallback = debug_callback;
    mci.pUserData = &ctx.messages;

    const VkValidationFeatureEnableEXT enables[] = {VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT};
    auto features = vk::make<VkValidationFeaturesEXT>(VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT);
    features.enabledValidationFeatureCount = 1;
    features.pEnabledValidationFeatures = enables;

    auto ci = vk::make<VkInstanceCreateInfo>(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO);
    ci.pApplicationInfo = &app;
    ci.enabledLayerCount = static_cast<uint32_t>(layers.size());
    ci.ppEnabledLayerNames = layers.data();
    ci.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
    ci.ppEnabledExtensionNames = extensions.data();
    if (debug_utils) {
        ci.pNext = &mci;  // also covers vkCreateInstance / vkDestroyInstance
        if (validation_features) mci.pNext = &features;
    }
    VkResult r = ctx.gfn.vkCreateInstance(&ci, nullptr, &ctx.instance);
    if (r != VK_SUCCESS) return ctx.check(r, "vkCreateInstance");
    ctx.own_instance = true;
    ctx.validation = validation;
    if (auto s = load_instance_functions(ctx); !s) return s;
    if (debug_utils) {
        if (!ctx.ifn.vkCreateDebugUtilsMessengerEXT) return Status::error("vulkan: vkCreateDebugUtilsMessengerEXT missing");
        mci.pNext = nullptr;
        if (auto s = ctx.check(ctx.ifn.vkCreateDebugUtilsMessengerEXT(ctx.instance, &mci, nullptr, &ctx.messenger),
                               "vkCreateDebugUtilsMessengerEXT");
            !s)
            return s;
    }
    return Status::ok();
}

std::vector<VkPhysicalDevice> physical_devices(Context& ctx, Status& status) {
    uint32_t n = 0;
    status = ctx.check(ctx.ifn.vkEnumeratePhysicalDevices(ctx.instance, &n, nullptr), "vkEnumeratePhysicalDevices");
    if (!status) return {};
    std::vector<VkPhysicalDevice> v(n);
    VkResult r = ctx.ifn.vkEnumeratePhysicalDevices(ctx.instance, &n, v.data());
    if (r != VK_SUCCESS && r != VK_INCOMPLETE) {
        status = ctx.check(r, "vkEnumeratePhysicalDevices");
        return {};
    }
    v.resize(n);
    return v;
}

int compute_family(const InstanceFns& ifn, VkPhysicalDevice pd) {
    uint32_t n = 0;
    ifn.vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, nullptr);
    std::vector<VkQueueFamilyProperties> f(n);
    ifn.vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, f.data());
    for (uint32_t i = 0; i < n; ++i)
        if ((f[i].queueFlags & VK_QUEUE_COMPUTE_BIT) && f[i].queueCount > 0) return static_cast<int>(i);
    return -1;
}

/// Index of the auto choice: first discrete GPU with compute, else first with compute; -1 if none.
int auto_select(const std::vector<VulkanDeviceInfo>& infos) {
    for (size_t i = 0; i < infos.size(); ++i)
        if (infos[i].discrete && infos[i].has_compute) return static_cast<int>(i);
    for (size_t i = 0; i < infos.size(); ++i)
        if (infos[i].has_compute) return static_cast<int>(i);
    return -1;
}

}  // namespace

VulkanDeviceInfo describe_device(const InstanceFns& ifn, VkPhysicalDevice pd) {
    VkPhysicalDeviceProperties p{};
    ifn.vkGetPhysicalDeviceProperties(pd, &p);
    VulkanDeviceInfo info;
    info.name = p.deviceName;
    info.discrete = p.deviceType == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU;
    info.api_version = p.apiVersion;
    info.has_compute = p.apiVersion >= VK_API_VERSION_1_2 && compute_family(ifn, pd) >= 0;
    return info;
}

Result<std::unique_ptr<Context>> create_context(const VulkanBackendDesc& desc) {
    auto ctx = std::make_unique<Context>();
    const char* fs = std::getenv("HM_VK_FORCE_STAGING");
    ctx->force_staging = fs && std::strcmp(fs, "1") == 0;
    if (auto s = load_loader(*ctx); !s) return s;
    if (auto s = create_instance(*ctx, desc.validation); !s) return s;

    Status st;
    const auto devices = physical_devices(*ctx, st);
    if (!st) return st;
    if (devices.empty()) return Status::error("vulkan: no Vulkan device found (no driver / ICD installed?)");
    std::vector<VulkanDeviceInfo> infos;
    for (auto pd : devices) infos.push_back(describe_device(ctx->ifn, pd));
    int pick = desc.device_index;
    if (pick < 0) {
        pick = auto_select(infos);
        if (pick < 0) return Status::error("vulkan: no device with a compute queue and Vulkan >= 1.2");
    } else if (pick >= static_cast<int>(devices.size())) {
        return Status::error("vulkan: device_index " + std::to_string(pick) + " out of range (" +
                             std::to_string(devices.size()) + " devices)");
    } else if (!infos[pick].has_compute) {
        return Status::error("vulkan: device " + std::to_string(pick) + " '" + infos[pick].name +
                             "' has no compute queue or is older than Vulkan 1.2");
    }
    ctx->physical = devices[pick];
    ctx->ifn.vkGetPhysicalDeviceProperties(ctx->physical, &ctx->props);
    ctx->ifn.vkGetPhysicalDeviceMemoryProperties(ctx->physical, &ctx->memory);
    ctx->queue_family = static_cast<uint32_t>(compute_family(ctx->ifn, ctx->physical));
    ctx->queue_index = 0;

    auto f12 = vk::make<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
    auto f2 = vk::make<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
    f2.pNext = &f12;
    ctx->ifn.vkGetPhysicalDeviceFeatures2(ctx->physical, &f2);
    auto enable12 = vk::make<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
    enable12.timelineSemaphore = f12.timelineSemaphore;
    ctx->timeline = f12.timelineSemaphore == VK_TRUE;
    auto enable = vk::make<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
    enable.pNext = &enable12;
    enable.features.shaderFloat64 = desc.precision == VulkanPrecision::Float ? VK_FALSE : f2.features.shaderFloat64;
    ctx->fp64 = enable.features.shaderFloat64 == VK_TRUE;

    const float priority = 1.0f;
    auto qci = vk::make<VkDeviceQueueCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO);
    qci.queueFamilyIndex = ctx->queue_family;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    auto dci = vk::make<VkDeviceCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO);
    dci.pNext = &enable;  // VkPhysicalDeviceFeatures2 chain (pEnabledFeatures stays null)
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    if (auto s = ctx->check(ctx->ifn.vkCreateDevice(ctx->physical, &dci, nullptr, &ctx->device), "vkCreateDevice"); !s)
        return s;
    ctx->own_device = true;
    ctx->queue_mutex = &ctx->own_queue_mutex;
    if (auto s = ctx->load_device_functions(); !s) return s;
    ctx->dfn.vkGetDeviceQueue(ctx->device, ctx->queue_family, ctx->queue_index, &ctx->queue);
    ctx->share_families = {ctx->queue_family};
    return ctx;
}

Result<std::unique_ptr<Context>> adopt_context(const VulkanExternalDevice& ext) {
    if (!ext.instance || !ext.physical_device || !ext.device || !ext.get_instance_proc_addr)
        return Status::error("vulkan: adopt_vulkan_device: instance, physical_device, device and "
                             "get_instance_proc_addr are required");
    auto ctx = std::make_unique<Context>();
    const char* fs = std::getenv("HM_VK_FORCE_STAGING");
    ctx->force_staging = fs && std::strcmp(fs, "1") == 0;
    ctx->gipa = reinterpret_cast<PFN_vkGetInstanceProcAddr>(ext.get_instance_proc_addr);
    ctx->instance = ext.instance;
    if (auto s = load_instance_functions(*ctx); !s) return s;
    ctx->physical = ext.physical_device;
    ctx->ifn.vkGetPhysicalDeviceProperties(ctx->physical, &ctx->props);
    ctx->ifn.vkGetPhysicalDeviceMemoryProperties(ctx->physical, &ctx->memory);
    if (ctx->props.apiVersion < VK_API_VERSION_1_2)
        return Status::error(std::string("vulkan: adopt_vulkan_device: '") + ctx->props.deviceName +
                             "' is older than Vulkan 1.2");
    uint32_t n = 0;
    ctx->ifn.vkGetPhysicalDeviceQueueFamilyProperties(ctx->physical, &n, nullptr);
    std::vector<VkQueueFamilyProperties> fam(n);
    ctx->ifn.vkGetPhysicalDeviceQueueFamilyProperties(ctx->physical, &n, fam.data());
    if (ext.queue_family >= n || !(fam[ext.queue_family].queueFlags & VK_QUEUE_COMPUTE_BIT))
        return Status::error("vulkan: adopt_vulkan_device: queue family " + std::to_string(ext.queue_family) +
                             " does not exist or has no compute support");
    if (ext.queue_index >= fam[ext.queue_family].queueCount)
        return Status::error("vulkan: adopt_vulkan_device: queue index out of range");
    ctx->device = ext.device;
    ctx->queue_family = ext.queue_family;
    ctx->queue_index = ext.queue_index;
    ctx->queue_mutex = ext.queue_mutex;
    ctx->timeline = ext.timeline_semaphores;
    ctx->fp64 = ext.shader_float64;
    if (auto s = ctx->load_device_functions(); !s) return s;
    ctx->dfn.vkGetDeviceQueue(ctx->device, ctx->queue_family, ctx->queue_index, &ctx->queue);
    ctx->share_families = {ctx->queue_family};
    for (uint32_t f : ext.share_with_queue_families) {
        if (f >= n) return Status::error("vulkan: adopt_vulkan_device: share_with_queue_families: bad family");
        bool seen = false;
        for (uint32_t g : ctx->share_families) seen = seen || g == f;
        if (!seen) ctx->share_families.push_back(f);
    }
    return ctx;
}

}  // namespace hm::vk

namespace hm {

Result<std::vector<VulkanDeviceInfo>> list_vulkan_devices() {
    vk::Context ctx;
    if (auto s = vk::load_loader(ctx); !s) return s;
    if (auto s = vk::create_instance(ctx, false); !s) return s;
    Status st;
    const auto devices = vk::physical_devices(ctx, st);
    if (!st) return st;
    std::vector<VulkanDeviceInfo> infos;
    for (auto pd : devices) infos.push_back(vk::describe_device(ctx.ifn, pd));
    const int pick = vk::auto_select(infos);
    if (pick >= 0) infos[pick].selected = true;
    return infos;
}

}  // namespace hm
