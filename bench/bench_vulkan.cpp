// hybridmodal — Vulkan reconstruction throughput.
//
//   bench_vulkan [--grid NX NY NZ] [--modes K] [--reps N] [--bodies 1,16,256]
//
// Builds a synthetic hybrid model (grid of Kuhn tets, a deformable region with
// K modes and a rigid one, render mesh = the tet boundary, subdivided once and
// embedded barycentrically), then for 1 / 16 / 256 bodies and every
// (basis layout x arithmetic precision x normals: none / recomputed / rotated
// rest normals) reports the best time per reconstruct (submit + wait) of N,
// vertices/s, and the bytes the passes move
// against the device's measured buffer-copy bandwidth (vkCmdCopyBuffer of
// 64 MiB). The CPU backend is timed on the same batches for reference.
// The device is created here (the loader's vkCreateDevice) and adopted, the
// way an engine would hand its device over.
#include <vulkan/vulkan.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/vulkan_backend.hpp"

namespace {

using Eigen::Vector3d;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

template <class T>
T vk_struct(VkStructureType type) {
    T v{};
    v.sType = type;
    return v;
}

hm::Model make_model(int nx, int ny, int nz, int modes, std::mt19937_64& rng) {
    const double h = 1.0 / std::max({nx, ny, nz});
    hm::Model m;
    auto id = [&](int i, int j, int k) { return (k * (ny + 1) + j) * (nx + 1) + i; };
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i) m.rest_positions.push_back(h * Vector3d(i, j, k));
    static constexpr int kuhn[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i) {
                int v[8];
                for (int c = 0; c < 8; ++c) v[c] = id(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
                for (const auto& t : kuhn) {
                    std::array<int32_t, 4> tet{v[t[0]], v[t[1]], v[t[2]], v[t[3]]};
                    const auto& P = m.rest_positions;
                    if ((P[tet[1]] - P[tet[0]]).cross(P[tet[2]] - P[tet[0]]).dot(P[tet[3]] - P[tet[0]]) < 0)
                        std::swap(tet[2], tet[3]);
                    m.tets.push_back(tet);
                    m.tet_region.push_back(i < (nx * 4) / 5 ? 0 : 1);
                }
            }
    std::normal_distribution<double> N(0.0, 1.0);
    for (int r = 0; r < 2; ++r) {
        hm::RegionModel R;
        R.name = r ? "rigid" : "soft";
        R.kind = r ? hm::RegionKind::Rigid : hm::RegionKind::Deformable;
        std::set<int> nodes;
        for (size_t e = 0; e < m.tets.size(); ++e)
            if (m.tet_region[e] == r) {
                R.tets.push_back(static_cast<int32_t>(e));
                for (int a : m.tets[e]) nodes.insert(a);
            }
        R.nodes.assign(nodes.begin(), nodes.end());
        const int n = R.local_nodes(), k = r ? 6 : std::max(6, modes);
        R.phi.setZero(3 * n, k);
        R.psi.setZero(3 * n, k);
        std::vector<Vector3d> A(k), F(k);
        for (int j = 0; j < k; ++j) A[j] = Vector3d(N(rng), N(rng), N(rng)), F[j] = 3.0 * Vector3d(N(rng), N(rng), N(rng));
        for (int i = 0; i < n; ++i) {
            const Vector3d X = m.rest_positions[R.nodes[i]];
            for (int a = 0; a < 3; ++a) {
                R.phi(3 * i + a, a) = 1;
                R.phi.block<3, 1>(3 * i, 3 + a) = Vector3d::Unit(a).cross(X);
                R.psi(3 * i + a, 3 + a) = 1;
            }
            for (int j = 6; j < k; ++j) {
                R.phi.block<3, 1>(3 * i, j) = 0.1 * A[j] * std::sin(F[j].dot(X));
                R.psi.block<3, 1>(3 * i, j) = 0.3 * A[j] * std::cos(F[j].dot(X));
            }
        }
        R.eigenvalues.setZero(k);
        R.node_mass.setOnes(n);
        R.anchored.assign(static_cast<size_t>(n), 0);
        R.rigid_modes = 6;
        m.regions.push_back(std::move(R));
    }
    if (!m.finalize()) std::abort();
    // render mesh: the boundary, each triangle split in 4, embedded in the tet owning the face
    auto& rm = m.render;
    rm.from_tet_boundary = false;
    std::map<std::pair<int, int>, int> mid;
    std::map<int, int> corner;
    std::map<std::array<int, 3>, int> face_tet;
    for (size_t e = 0; e < m.tets.size(); ++e)
        for (int f = 0; f < 4; ++f) {
            std::array<int, 3> key{};
            for (int a = 0, b = 0; a < 4; ++a)
                if (a != f) key[b++] = m.tets[e][a];
            std::sort(key.begin(), key.end());
            face_tet[key] = static_cast<int>(e);
        }
    auto add_vertex = [&](int tet, const Vector3d& p) {
        const auto& t = m.tets[tet];
        Eigen::Matrix3d T;
        for (int a = 0; a < 3; ++a) T.col(a) = m.rest_positions[t[a + 1]] - m.rest_positions[t[0]];
        const Vector3d l = T.inverse() * (p - m.rest_positions[t[0]]);
        hm::EmbeddedVertex ev;
        ev.tet = tet;
        ev.region = m.tet_region[tet];
        const double w[4] = {1 - l.sum(), l.x(), l.y(), l.z()};
        for (int a = 0; a < 4; ++a) {
            ev.copy[a] = m.regions[ev.region].copy_offset + m.local_index(ev.region, t[a]);
            ev.weight[a] = w[a];
        }
        rm.rest.push_back(p);
        rm.embedding.push_back(ev);
        return static_cast<int>(rm.rest.size()) - 1;
    };
    for (const auto& tri : m.boundary_triangles) {
        std::array<int, 3> key{tri[0], tri[1], tri[2]};
        std::sort(key.begin(), key.end());
        const int tet = face_tet[key];
        int c[3], e[3];
        for (int a = 0; a < 3; ++a) {
            // corner and edge vertices are shared by neighbouring faces (first owner embeds them)
            auto it = corner.find(tri[a]);
            c[a] = it != corner.end() ? it->second : (corner[tri[a]] = add_vertex(tet, m.rest_positions[tri[a]]));
            const int u = tri[a], v = tri[(a + 1) % 3];
            auto ek = std::make_pair(std::min(u, v), std::max(u, v));
            auto jt = mid.find(ek);
            e[a] = jt != mid.end() ? jt->second
                                   : (mid[ek] = add_vertex(tet, 0.5 * (m.rest_positions[u] + m.rest_positions[v])));
        }
        rm.triangles.push_back({c[0], e[0], e[2]});
        rm.triangles.push_back({e[0], c[1], e[1]});
        rm.triangles.push_back({e[2], e[1], c[2]});
        rm.triangles.push_back({e[0], e[1], e[2]});
    }
    if (!m.finalize()) std::abort();
    return m;
}

struct Device {
    VkInstance instance = VK_NULL_HANDLE;
    VkPhysicalDevice physical = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    VkQueue queue = VK_NULL_HANDLE;
    uint32_t family = 0;
    bool timeline = false, fp64 = false;
    VkPhysicalDeviceMemoryProperties mem{};
    std::string name;

    bool create() {
        auto app = vk_struct<VkApplicationInfo>(VK_STRUCTURE_TYPE_APPLICATION_INFO);
        app.apiVersion = VK_API_VERSION_1_2;
        auto ci = vk_struct<VkInstanceCreateInfo>(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO);
        ci.pApplicationInfo = &app;
        if (vkCreateInstance(&ci, nullptr, &instance) != VK_SUCCESS) return false;
        uint32_t n = 0;
        vkEnumeratePhysicalDevices(instance, &n, nullptr);
        std::vector<VkPhysicalDevice> pds(n);
        vkEnumeratePhysicalDevices(instance, &n, pds.data());
        for (int pass = 0; pass < 2 && !physical; ++pass)
            for (VkPhysicalDevice pd : pds) {
                VkPhysicalDeviceProperties p;
                vkGetPhysicalDeviceProperties(pd, &p);
                if (p.apiVersion < VK_API_VERSION_1_2) continue;
                if (pass == 0 && p.deviceType != VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU) continue;
                uint32_t nf = 0;
                vkGetPhysicalDeviceQueueFamilyProperties(pd, &nf, nullptr);
                std::vector<VkQueueFamilyProperties> f(nf);
                vkGetPhysicalDeviceQueueFamilyProperties(pd, &nf, f.data());
                for (uint32_t i = 0; i < nf && !physical; ++i)
                    if (f[i].queueFlags & VK_QUEUE_COMPUTE_BIT) physical = pd, family = i, name = p.deviceName;
                if (physical) break;
            }
        if (!physical) return false;
        vkGetPhysicalDeviceMemoryProperties(physical, &mem);
        auto f12 = vk_struct<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
        auto f2 = vk_struct<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
        f2.pNext = &f12;
        vkGetPhysicalDeviceFeatures2(physical, &f2);
        auto e12 = vk_struct<VkPhysicalDeviceVulkan12Features>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES);
        e12.timelineSemaphore = f12.timelineSemaphore;
        auto e2 = vk_struct<VkPhysicalDeviceFeatures2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2);
        e2.pNext = &e12;
        e2.features.shaderFloat64 = f2.features.shaderFloat64;
        timeline = f12.timelineSemaphore, fp64 = f2.features.shaderFloat64;
        const float prio = 1;
        auto qci = vk_struct<VkDeviceQueueCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO);
        qci.queueFamilyIndex = family;
        qci.queueCount = 1;
        qci.pQueuePriorities = &prio;
        auto dci = vk_struct<VkDeviceCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO);
        dci.pNext = &e2;
        dci.queueCreateInfoCount = 1;
        dci.pQueueCreateInfos = &qci;
        if (vkCreateDevice(physical, &dci, nullptr, &device) != VK_SUCCESS) return false;
        vkGetDeviceQueue(device, family, 0, &queue);
        return true;
    }
    ~Device() {
        if (device) vkDestroyDevice(device, nullptr);
        if (instance) vkDestroyInstance(instance, nullptr);
    }
    uint32_t memory_type(uint32_t bits, VkMemoryPropertyFlags want) const {
        for (uint32_t i = 0; i < mem.memoryTypeCount; ++i)
            if ((bits & (1u << i)) && (mem.memoryTypes[i].propertyFlags & want) == want) return i;
        for (uint32_t i = 0; i < mem.memoryTypeCount; ++i)
            if (bits & (1u << i)) return i;
        return 0;
    }

    /// Device-local buffer-to-buffer copy bandwidth [bytes/s] (read + write counted once each).
    double copy_bandwidth(VkDeviceSize bytes, int reps) {
        VkBuffer buf[2];
        VkDeviceMemory mems[2];
        for (int i = 0; i < 2; ++i) {
            auto bci = vk_struct<VkBufferCreateInfo>(VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO);
            bci.size = bytes;
            bci.usage = VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
            vkCreateBuffer(device, &bci, nullptr, &buf[i]);
            VkMemoryRequirements req;
            vkGetBufferMemoryRequirements(device, buf[i], &req);
            auto ai = vk_struct<VkMemoryAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO);
            ai.allocationSize = req.size;
            ai.memoryTypeIndex = memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
            vkAllocateMemory(device, &ai, nullptr, &mems[i]);
            vkBindBufferMemory(device, buf[i], mems[i], 0);
        }
        auto pci = vk_struct<VkCommandPoolCreateInfo>(VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO);
        pci.queueFamilyIndex = family;
        VkCommandPool pool;
        vkCreateCommandPool(device, &pci, nullptr, &pool);
        auto cai = vk_struct<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
        cai.commandPool = pool;
        cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
        cai.commandBufferCount = 1;
        VkCommandBuffer cmd;
        vkAllocateCommandBuffers(device, &cai, &cmd);
        auto bi = vk_struct<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
        vkBeginCommandBuffer(cmd, &bi);
        VkBufferCopy region{0, 0, bytes};
        for (int r = 0; r < reps; ++r) {
            vkCmdCopyBuffer(cmd, buf[r & 1], buf[(r + 1) & 1], 1, &region);
            auto mb = vk_struct<VkMemoryBarrier>(VK_STRUCTURE_TYPE_MEMORY_BARRIER);
            mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
            mb.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
            vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0,
                                 nullptr, 0, nullptr);
        }
        vkEndCommandBuffer(cmd);
        auto si = vk_struct<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
        si.commandBufferCount = 1;
        si.pCommandBuffers = &cmd;
        const auto t0 = Clock::now();
        vkQueueSubmit(queue, 1, &si, VK_NULL_HANDLE);
        vkQueueWaitIdle(queue);
        const double s = seconds_since(t0);
        vkDestroyCommandPool(device, pool, nullptr);
        for (int i = 0; i < 2; ++i) vkDestroyBuffer(device, buf[i], nullptr), vkFreeMemory(device, mems[i], nullptr);
        return 2.0 * static_cast<double>(bytes) * reps / s;
    }
};

/// Bytes the three passes read + write for one reconstruct, every access counted
/// (no cache reuse: the basis is counted once per body, so a model whose basis
/// stays in cache can exceed the copy bandwidth). Rotated normals are not counted.
double bytes_moved(const hm::Model& m, int bodies, bool normals) {
    double per_body = 0;
    for (const auto& R : m.regions) per_body += R.local_nodes() * (R.modes() * 24.0 + 32.0 + 4.0 * R.modes() + 16.0);
    const double V = static_cast<double>(m.render.rest.size());
    per_body += V * (48.0 + 4 * 16.0 + 12.0);  // gather: embedding, 4 copies, output
    if (normals) per_body += V * 16.0 + m.render.triangles.size() * 3.0 * (8.0 + 2 * 16.0) + V * (16.0 + 8.0 + 12.0);
    return per_body * bodies;
}

}  // namespace

int main(int argc, char** argv) {
    int nx = 12, ny = 6, nz = 6, modes = 40, reps = 5;
    std::vector<int> body_counts = {1, 16, 256};
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--grid" && i + 3 < argc) nx = std::atoi(argv[++i]), ny = std::atoi(argv[++i]), nz = std::atoi(argv[++i]);
        else if (a == "--modes" && i + 1 < argc) modes = std::atoi(argv[++i]);
        else if (a == "--reps" && i + 1 < argc) reps = std::atoi(argv[++i]);
        else if (a == "--bodies" && i + 1 < argc) {
            body_counts.clear();
            for (char* s = argv[++i]; *s;) {
                body_counts.push_back(static_cast<int>(std::strtol(s, &s, 10)));
                if (*s == ',') ++s;
            }
        } else {
            std::fprintf(stderr, "usage: bench_vulkan [--grid NX NY NZ] [--modes K] [--reps N] [--bodies 1,16,256]\n");
            return 2;
        }
    }
    std::mt19937_64 rng(12345);
    const hm::Model m = make_model(nx, ny, nz, modes, rng);
    Device dev;
    if (!dev.create()) {
        std::fprintf(stderr, "no Vulkan 1.2 device\n");
        return 1;
    }
    const double bw = dev.copy_bandwidth(64ull << 20, 8);
    std::printf("device: %s (fp64 %s)\nmodel: %zu tets, %d node copies, %d modes, %zu render vertices, %zu triangles\n",
                dev.name.c_str(), dev.fp64 ? "yes" : "no", m.tets.size(), m.total_copies, m.total_modes,
                m.render.rest.size(), m.render.triangles.size());
    std::printf("buffer copy bandwidth: %.2f GB/s (read + write)\n\n", bw * 1e-9);
    std::printf("%7s %-13s %-6s %-7s %10s %12s %10s %9s %10s\n", "bodies", "layout", "arith", "normals", "ms/frame",
                "vertices/s", "GB/s", "of copy", "cpu ms");

    auto cpu = hm::make_cpu_backend();
    std::normal_distribution<double> N(0.0, 1.0);
    for (int bodies : body_counts) {
        std::vector<double> q(static_cast<size_t>(bodies) * m.total_modes), T(12 * static_cast<size_t>(bodies));
        for (auto& x : q) x = 0.05 * N(rng);
        for (int b = 0; b < bodies; ++b) {
            const Eigen::Matrix3d R = Eigen::Quaterniond(N(rng), N(rng), N(rng), N(rng)).normalized().toRotationMatrix();
            for (int r = 0; r < 3; ++r) {
                for (int c = 0; c < 3; ++c) T[12 * b + 4 * r + c] = R(r, c);
                T[12 * b + 4 * r + 3] = 3.0 * N(rng);
            }
        }
        for (int normals : {0, 1, 2}) {  // none, recomputed, rotated rest normals
            hm::ReconstructBatch batch;
            batch.model = &m;
            batch.bodies = bodies;
            batch.q = q.data();
            batch.transforms = T.data();
            batch.normals = normals != 0;
            hm::HostVertices out;
            double cpu_ms = 1e300;
            for (int r = 0; r < (bodies >= 256 ? 2 : reps); ++r) {
                q[0] += 1e-9;  // a new state every frame (defeats the CPU backend's same-q cache)
                const auto t0 = Clock::now();
                if (auto st = cpu->reconstruct(batch, &out); !st) {
                    std::fprintf(stderr, "bench_vulkan: cpu reconstruct: %s\n", st.message().c_str());
                    return 1;
                }
                cpu_ms = std::min(cpu_ms, 1e3 * seconds_since(t0));
            }
            for (int layout : {1, 2})
                for (auto prec : {hm::VulkanPrecision::Float, hm::VulkanPrecision::Double}) {
                    if (prec == hm::VulkanPrecision::Double && !dev.fp64) continue;
                    hm::VulkanExternalDevice ext;
                    ext.instance = dev.instance;
                    ext.physical_device = dev.physical;
                    ext.device = dev.device;
                    ext.queue_family = dev.family;
                    ext.get_instance_proc_addr = vkGetInstanceProcAddr;
                    ext.timeline_semaphores = dev.timeline;
                    ext.shader_float64 = dev.fp64;
                    hm::VulkanBackendDesc desc;
                    desc.basis_layout = layout;
                    desc.precision = prec;
                    desc.rotate_rest_normals = normals == 2;
                    auto vk = hm::adopt_vulkan_device(ext, desc);
                    if (!vk) {
                        std::fprintf(stderr, "%s\n", vk.message().c_str());
                        return 1;
                    }
                    if (!vk.value()->reconstruct(batch, nullptr) || !vk.value()->wait_idle()) return 1;  // upload + warm-up
                    double s = 1e300;  // best of `reps` (the machine may be shared)
                    for (int r = 0; r < reps; ++r) {
                        q[0] += 1e-9;
                        const auto t0 = Clock::now();
                        if (auto st = vk.value()->reconstruct(batch, nullptr); !st || !(st = vk.value()->wait_idle())) {
                            std::fprintf(stderr, "bench_vulkan: vulkan reconstruct: %s\n", st.message().c_str());
                            return 1;
                        }
                        s = std::min(s, seconds_since(t0));
                    }
                    const double verts = static_cast<double>(bodies) * m.render.rest.size();
                    const double gbs = bytes_moved(m, bodies, normals == 1) / s * 1e-9;
                    std::printf("%7d %-13s %-6s %-7s %10.3f %12.3e %10.2f %8.0f%% %10.3f\n", bodies,
                                layout == 1 ? "vertex-major" : "mode-major",
                                prec == hm::VulkanPrecision::Double ? "fp64" : "fp32",
                                normals == 0 ? "no" : (normals == 1 ? "recomp" : "rotate"), 1e3 * s, verts / s, gbs,
                                100.0 * gbs / (bw * 1e-9), cpu_ms);
                }
        }
    }
    return 0;
}
