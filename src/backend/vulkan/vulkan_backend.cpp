// hybridmodal — the Vulkan reconstruction backend: per-model static GPU data
// (uploaded once, keyed by the Model's address, shared by all bodies), per
// (model, target) slots with the per-frame buffers, outputs, command buffer and
// fence, and the three-pass command recording.
#include <algorithm>
#include <cstring>
#include <map>
#include <optional>

#include "backend/vulkan/vk_common.hpp"
#include "backend/vulkan/vk_model_data.hpp"
#include "hybridmodal/vulkan_backend.hpp"

namespace hm {

using vk::Buffer;
using vk::MemoryUse;

namespace {

constexpr uint64_t kWaitTimeoutNs = 60'000'000'000ull;  // a reconstruct that takes a minute is a hang

struct TargetGpu {
    int vertices = 0;
    uint64_t adjacency = 0;  // incidences
    Buffer embed, adj_off, adj, rest_nrm;
};

struct ModelGpu {
    uint64_t fingerprint = 0;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    int copies = 0, modes = 0;
    Buffer copies_buf, basis;
    std::optional<TargetGpu> targets[2];
};

struct Slot {
    const Model* model = nullptr;
    ReconstructTarget target = ReconstructTarget::Render;
    int capacity = 0;      // bodies the per-body buffers hold
    int copy_planes = 0;   // 1 (x) or 3 (x, w, uL)
    bool has_normals = false;
    Buffer q, bodies, copy_out, vmodel, out_pos, out_nrm, rb_pos, rb_nrm;
    VkDescriptorPool pool = VK_NULL_HANDLE;
    VkDescriptorSet set = VK_NULL_HANDLE;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    VkFence fence = VK_NULL_HANDLE;
    bool in_flight = false;
    uint64_t timeline_value = 0;
    int last_bodies = 0;
    int vertices = 0;
    bool last_normals = false;
    bool descriptors_valid = false;
};

/// Cheap identity of a Model, checked on every reconstruct: the GPU data is keyed
/// by the Model's address, and a new Model built where a dead one lived (same
/// address, often the same heap blocks) must not reuse stale data. Model::instance_id
/// (unique per finalize()) plus sizes, buffer addresses and sampled values
/// (FNV-1a): O(regions), not O(model size).
uint64_t fingerprint_of(const Model& m) {
    uint64_t h = 1469598103934665603ull;
    auto mix = [&h](const void* p, size_t n) {
        const auto* b = static_cast<const unsigned char*>(p);
        for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
    };
    auto mix_value = [&mix](auto v) { mix(&v, sizeof(v)); };
    auto sample = [&](const double* data, size_t n) {
        mix_value(reinterpret_cast<uintptr_t>(data));
        mix_value(n);
        if (n == 0) return;
        for (size_t i = 0; i < 16; ++i) mix_value(data[(i * 2654435761ull) % n]);
        mix_value(data[n - 1]);
    };
    mix_value(m.instance_id);  // unique per Model::finalize() in this process
    mix_value(m.total_copies);
    mix_value(m.total_modes);
    sample(m.rest_positions.empty() ? nullptr : m.rest_positions[0].data(), 3 * m.rest_positions.size());
    for (const auto& R : m.regions) {
        sample(R.phi.data(), static_cast<size_t>(R.phi.size()));
        sample(R.psi.data(), static_cast<size_t>(R.psi.size()));
    }
    sample(m.render.rest.empty() ? nullptr : m.render.rest[0].data(), 3 * m.render.rest.size());
    mix_value(m.render.triangles.size());
    mix_value(m.boundary_triangles.size());
    if (!m.render.embedding.empty()) {
        mix_value(m.render.embedding.front().weight);
        mix_value(m.render.embedding.back().copy);
    }
    return h;
}

}  // namespace

struct VulkanBackend::Impl {
    std::unique_ptr<vk::Context> ctx;
    VulkanBackendDesc desc;
    bool mode_major = false;
    bool fp64 = false;
    vk::Pipelines pipes;
    VkCommandPool pool = VK_NULL_HANDLE;
    VkSemaphore timeline = VK_NULL_HANDLE;
    uint64_t timeline_counter = 0;
    Buffer dummy;
    std::map<const Model*, std::unique_ptr<ModelGpu>> models;
    std::map<std::pair<const Model*, int>, std::unique_ptr<Slot>> slots;
    std::vector<std::pair<VkSemaphore, uint64_t>> waits;

    ~Impl() { shutdown(); }

    Status init() {
        vk::Context& c = *ctx;
        if (desc.basis_layout == 1)
            mode_major = false;
        else if (desc.basis_layout == 2)
            mode_major = true;
        else
            mode_major = c.props.deviceType != VK_PHYSICAL_DEVICE_TYPE_CPU;
        // Auto: double arithmetic on CPU devices (lavapipe: measured within ~0-20% of
        // float), float on GPUs, whose fp64 rate is often 1/32-1/64 (docs/VULKAN.md).
        fp64 = c.fp64 && (desc.precision == VulkanPrecision::Double ||
                          (desc.precision == VulkanPrecision::Auto && c.props.deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU));
        if (auto s = vk::create_pipelines(c, pipes, fp64); !s) return s;
        auto pci = vk::make<VkCommandPoolCreateInfo>(VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO);
        pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
        pci.queueFamilyIndex = c.queue_family;
        if (auto s = c.check(c.dfn.vkCreateCommandPool(c.device, &pci, nullptr, &pool), "vkCreateCommandPool"); !s)
            return s;
        if (c.timeline) {
            auto tci = vk::make<VkSemaphoreTypeCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_TYPE_CREATE_INFO);
            tci.semaphoreType = VK_SEMAPHORE_TYPE_TIMELINE;
            tci.initialValue = 0;
            auto sci = vk::make<VkSemaphoreCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO);
            sci.pNext = &tci;
            if (auto s = c.check(c.dfn.vkCreateSemaphore(c.device, &sci, nullptr, &timeline), "vkCreateSemaphore"); !s)
                return s;
        }
        auto d = vk::create_buffer(c, 16, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, MemoryUse::Device);
        if (!d) return d.status();
        dummy = d.value();
        return Status::ok();
    }

    void shutdown() {
        if (!ctx || ctx->device == VK_NULL_HANDLE) return;
        vk::Context& c = *ctx;
        for (auto& [key, slot] : slots) destroy_slot(*slot);
        slots.clear();
        for (auto& [key, mg] : models) destroy_model(*mg);
        models.clear();
        vk::destroy_buffer(c, dummy);
        if (timeline != VK_NULL_HANDLE) {
            // Fences covered every submission; still wait for the semaphore's last value:
            // Mesa 22.3 lavapipe frees a timeline point after the batch's fence signals and
            // crashes later if the semaphore is destroyed before the host saw that value.
            if (timeline_counter > 0 && !c.lost) {
                auto wi = vk::make<VkSemaphoreWaitInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_WAIT_INFO);
                wi.semaphoreCount = 1;
                wi.pSemaphores = &timeline;
                wi.pValues = &timeline_counter;
                c.dfn.vkWaitSemaphores(c.device, &wi, kWaitTimeoutNs);
            }
            c.dfn.vkDestroySemaphore(c.device, timeline, nullptr);
        }
        timeline = VK_NULL_HANDLE;
        if (pool != VK_NULL_HANDLE) c.dfn.vkDestroyCommandPool(c.device, pool, nullptr);
        pool = VK_NULL_HANDLE;
        vk::destroy_pipelines(c, pipes);
    }

    // ---- static model data ------------------------------------------------------
    void destroy_model(ModelGpu& mg) {
        vk::destroy_buffer(*ctx, mg.copies_buf);
        vk::destroy_buffer(*ctx, mg.basis);
        for (auto& t : mg.targets)
            if (t) {
                vk::destroy_buffer(*ctx, t->embed);
                vk::destroy_buffer(*ctx, t->adj_off);
                vk::destroy_buffer(*ctx, t->adj);
                vk::destroy_buffer(*ctx, t->rest_nrm);
                t.reset();
            }
    }

    Result<ModelGpu*> model_data(const Model& m) {
        auto it = models.find(&m);
        if (it != models.end()) {
            if (it->second->fingerprint == fingerprint_of(m)) return it->second.get();
            // A different model at a recycled address: drop the stale data.
            release(m);
        }
        auto mg = std::make_unique<ModelGpu>();
        mg->fingerprint = fingerprint_of(m);
        mg->centre = vk::model_centre(m);
        mg->copies = m.total_copies;
        mg->modes = m.total_modes;
        std::vector<vk::GpuCopy> copies;
        std::vector<float> basis;
        if (auto s = vk::pack_copies(m, mode_major, mg->centre, copies, basis); !s) return s;
        auto cb = vk::create_static_buffer(*ctx, pool, copies.data(), copies.size() * sizeof(vk::GpuCopy),
                                           VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
        if (!cb) return cb.status();
        mg->copies_buf = cb.value();
        auto bb = vk::create_static_buffer(*ctx, pool, basis.data(), basis.size() * sizeof(float),
                                           VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
        if (!bb) {
            destroy_model(*mg);
            return bb.status();
        }
        mg->basis = bb.value();
        ModelGpu* raw = mg.get();
        models.emplace(&m, std::move(mg));
        return raw;
    }

    Result<TargetGpu*> target_data(const Model& m, ModelGpu& mg, ReconstructTarget t) {
        auto& slot = mg.targets[static_cast<int>(t)];
        if (slot) return &*slot;
        vk::TargetData td;
        if (auto s = vk::pack_target(m, t, mg.centre, td); !s) return s;
        TargetGpu g;
        g.vertices = td.vertices;
        g.adjacency = td.adj.size() / 2;
        auto fail = [&](Status s) -> Result<TargetGpu*> {
            vk::destroy_buffer(*ctx, g.embed);
            vk::destroy_buffer(*ctx, g.adj_off);
            vk::destroy_buffer(*ctx, g.adj);
            vk::destroy_buffer(*ctx, g.rest_nrm);
            return s;
        };
        constexpr VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
        auto e = vk::create_static_buffer(*ctx, pool, td.embed.data(), td.embed.size() * sizeof(vk::GpuEmbed), ssbo);
        if (!e) return fail(e.status());
        g.embed = e.value();
        auto o = vk::create_static_buffer(*ctx, pool, td.adj_off.data(), td.adj_off.size() * sizeof(uint32_t), ssbo);
        if (!o) return fail(o.status());
        g.adj_off = o.value();
        auto a = vk::create_static_buffer(*ctx, pool, td.adj.data(), td.adj.size() * sizeof(int32_t), ssbo);
        if (!a) return fail(a.status());
        g.adj = a.value();
        if (desc.rotate_rest_normals) {
            auto r = vk::create_static_buffer(*ctx, pool, td.rest_normals.data(), td.rest_normals.size() * sizeof(float),
                                              ssbo);
            if (!r) return fail(r.status());
            g.rest_nrm = r.value();
        }
        slot = g;
        return &*slot;
    }

    // ---- slots ------------------------------------------------------------------
    void destroy_slot(Slot& s) {
        vk::Context& c = *ctx;
        if (s.in_flight) c.dfn.vkWaitForFences(c.device, 1, &s.fence, VK_TRUE, kWaitTimeoutNs);
        for (Buffer* b : {&s.q, &s.bodies, &s.copy_out, &s.vmodel, &s.out_pos, &s.out_nrm, &s.rb_pos, &s.rb_nrm})
            vk::destroy_buffer(c, *b);
        if (s.pool != VK_NULL_HANDLE) c.dfn.vkDestroyDescriptorPool(c.device, s.pool, nullptr);
        if (s.cmd != VK_NULL_HANDLE) c.dfn.vkFreeCommandBuffers(c.device, pool, 1, &s.cmd);
        if (s.fence != VK_NULL_HANDLE) c.dfn.vkDestroyFence(c.device, s.fence, nullptr);
        s = Slot{};
    }

    Result<Slot*> slot_for(const Model& m, ReconstructTarget t) {
        auto key = std::make_pair(&m, static_cast<int>(t));
        auto it = slots.find(key);
        if (it != slots.end()) return it->second.get();
        vk::Context& c = *ctx;
        auto s = std::make_unique<Slot>();
        s->model = &m;
        s->target = t;
        VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, vk::kBindings};
        auto dpi = vk::make<VkDescriptorPoolCreateInfo>(VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO);
        dpi.maxSets = 1;
        dpi.poolSizeCount = 1;
        dpi.pPoolSizes = &size;
        if (auto st = c.check(c.dfn.vkCreateDescriptorPool(c.device, &dpi, nullptr, &s->pool), "vkCreateDescriptorPool");
            !st)
            return st;
        auto cleanup = [&](Status st) -> Result<Slot*> {
            destroy_slot(*s);
            return st;
        };
        auto dai = vk::make<VkDescriptorSetAllocateInfo>(VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO);
        dai.descriptorPool = s->pool;
        dai.descriptorSetCount = 1;
        dai.pSetLayouts = &pipes.set_layout;
        if (auto st = c.check(c.dfn.vkAllocateDescriptorSets(c.device, &dai, &s->set), "vkAllocateDescriptorSets"); !st)
            return cleanup(st);
        auto cai = vk::make<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
        cai.commandPool = pool;
        cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
        cai.commandBufferCount = 1;
        if (auto st = c.check(c.dfn.vkAllocateCommandBuffers(c.device, &cai, &s->cmd), "vkAllocateCommandBuffers"); !st)
            return cleanup(st);
        auto fci = vk::make<VkFenceCreateInfo>(VK_STRUCTURE_TYPE_FENCE_CREATE_INFO);
        if (auto st = c.check(c.dfn.vkCreateFence(c.device, &fci, nullptr, &s->fence), "vkCreateFence"); !st)
            return cleanup(st);
        Slot* raw = s.get();
        slots.emplace(key, std::move(s));
        return raw;
    }

    Status wait_slot(Slot& s) {
        if (!s.in_flight) return Status::ok();
        vk::Context& c = *ctx;
        Status st = c.check(c.dfn.vkWaitForFences(c.device, 1, &s.fence, VK_TRUE, kWaitTimeoutNs), "vkWaitForFences");
        if (!st) return st;
        s.in_flight = false;
        return Status::ok();
    }

    /// Grows the per-body buffers to `bodies` (and the optional planes / normals);
    /// rewrites the descriptor set when a buffer changed. The slot must be idle.
    Status ensure_capacity(Slot& s, const ModelGpu& mg, const TargetGpu& tg, int bodies, int planes, bool normals) {
        vk::Context& c = *ctx;
        auto grow = [&](Buffer& b, VkDeviceSize bytes, VkBufferUsageFlags usage, MemoryUse use, bool concurrent) -> Status {
            if (b.buffer != VK_NULL_HANDLE && b.size >= bytes) return Status::ok();
            vk::destroy_buffer(c, b);
            auto r = vk::create_buffer(c, bytes, usage, use, concurrent);
            if (!r) return r.status();
            b = r.value();
            s.descriptors_valid = false;
            return Status::ok();
        };
        constexpr VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
        constexpr VkBufferUsageFlags out =
            VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_VERTEX_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
        if (bodies > s.capacity || planes > s.copy_planes || (normals && !s.has_normals)) {
            const VkDeviceSize B = static_cast<VkDeviceSize>(std::max(bodies, s.capacity));
            const VkDeviceSize V = static_cast<VkDeviceSize>(tg.vertices), C = static_cast<VkDeviceSize>(mg.copies);
            const VkDeviceSize P = static_cast<VkDeviceSize>(std::max(planes, s.copy_planes));
            const bool nrm = normals || s.has_normals;
            if (auto st = grow(s.q, B * std::max(mg.modes, 1) * sizeof(float), ssbo, MemoryUse::Upload, false); !st) return st;
            if (auto st = grow(s.bodies, B * sizeof(vk::GpuBody), ssbo, MemoryUse::Upload, false); !st) return st;
            if (auto st = grow(s.copy_out, B * C * 16 * P, ssbo, MemoryUse::Device, false); !st) return st;
            if (auto st = grow(s.out_pos, B * V * 12, out, MemoryUse::Device, true); !st) return st;
            if (nrm) {
                if (auto st = grow(s.vmodel, B * V * 16, ssbo, MemoryUse::Device, false); !st) return st;
                if (auto st = grow(s.out_nrm, B * V * 12, out, MemoryUse::Device, true); !st) return st;
            }
            s.capacity = static_cast<int>(B);
            s.copy_planes = static_cast<int>(P);
            s.has_normals = nrm;
        }
        if (!s.descriptors_valid) {
            write_descriptors(s, mg, tg);
            s.descriptors_valid = true;
        }
        return Status::ok();
    }

    void write_descriptors(Slot& s, const ModelGpu& mg, const TargetGpu& tg) {
        const Buffer* bufs[vk::kBindings] = {&s.q,       &s.bodies,  &mg.copies_buf, &mg.basis,
                                             &s.copy_out, &tg.embed,  &s.vmodel,      &s.out_pos,
                                             &s.out_nrm,  &tg.adj_off, &tg.adj,       &tg.rest_nrm};
        VkDescriptorBufferInfo infos[vk::kBindings];
        VkWriteDescriptorSet writes[vk::kBindings];
        for (uint32_t i = 0; i < vk::kBindings; ++i) {
            const VkBuffer b = bufs[i]->buffer != VK_NULL_HANDLE ? bufs[i]->buffer : dummy.buffer;
            infos[i] = VkDescriptorBufferInfo{b, 0, VK_WHOLE_SIZE};
            writes[i] = vk::make<VkWriteDescriptorSet>(VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET);
            writes[i].dstSet = s.set;
            writes[i].dstBinding = i;
            writes[i].descriptorCount = 1;
            writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
            writes[i].pBufferInfo = &infos[i];
        }
        ctx->dfn.vkUpdateDescriptorSets(ctx->device, vk::kBindings, writes, 0, nullptr);
    }

    Status ensure_readback(Slot& s, bool normals) {
        vk::Context& c = *ctx;
        const VkDeviceSize need = s.out_pos.size;
        auto grow = [&](Buffer& b, VkDeviceSize bytes) -> Status {
            if (b.buffer != VK_NULL_HANDLE && b.size >= bytes) return Status::ok();
            vk::destroy_buffer(c, b);
            auto r = vk::create_buffer(c, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::Readback);
            if (!r) return r.status();
            b = r.value();
            return Status::ok();
        };
        if (auto st = grow(s.rb_pos, need); !st) return st;
        if (normals)
            if (auto st = grow(s.rb_nrm, s.out_nrm.size); !st) return st;
        return Status::ok();
    }

    // ---- recording ----------------------------------------------------------------
    void barrier(VkCommandBuffer cmd, VkPipelineStageFlags src, VkAccessFlags src_access, VkPipelineStageFlags dst,
                 VkAccessFlags dst_access) {
        auto mb = vk::make<VkMemoryBarrier>(VK_STRUCTURE_TYPE_MEMORY_BARRIER);
        mb.srcAccessMask = src_access;
        mb.dstAccessMask = dst_access;
        ctx->dfn.vkCmdPipelineBarrier(cmd, src, dst, 0, 1, &mb, 0, nullptr, 0, nullptr);
    }

    /// Orders this submission after earlier ones on the queue that touched the same
    /// buffers (our previous passes, a transfer, the engine's vertex fetch).
    void entry_barrier(VkCommandBuffer cmd) {
        VkPipelineStageFlags src = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
        if (queue_has_graphics())
            src |= VK_PIPELINE_STAGE_VERTEX_INPUT_BIT | VK_PIPELINE_STAGE_VERTEX_SHADER_BIT;
        barrier(cmd, src, VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT,
                VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                    VK_ACCESS_TRANSFER_WRITE_BIT);
    }

    bool queue_has_graphics() {
        if (graphics_known) return graphics;
        uint32_t n = 0;
        ctx->ifn.vkGetPhysicalDeviceQueueFamilyProperties(ctx->physical, &n, nullptr);
        std::vector<VkQueueFamilyProperties> f(n);
        ctx->ifn.vkGetPhysicalDeviceQueueFamilyProperties(ctx->physical, &n, f.data());
        graphics = ctx->queue_family < n && (f[ctx->queue_family].queueFlags & VK_QUEUE_GRAPHICS_BIT);
        graphics_known = true;
        return graphics;
    }
    bool graphics_known = false, graphics = false;

    void dispatch(VkCommandBuffer cmd, VkPipeline pipeline, vk::PushConstants pc, uint32_t count, uint32_t bodies) {
        if (count == 0 || bodies == 0) return;
        ctx->dfn.vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline);
        const uint32_t groups = (count + vk::kLocalSize - 1) / vk::kLocalSize;
        const uint32_t max_y = std::max<uint32_t>(1, ctx->props.limits.maxComputeWorkGroupCount[1]);
        for (uint32_t b0 = 0; b0 < bodies; b0 += max_y) {
            pc.body_base = b0;
            ctx->dfn.vkCmdPushConstants(cmd, pipes.layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(pc), &pc);
            ctx->dfn.vkCmdDispatch(cmd, groups, std::min(max_y, bodies - b0), 1);
        }
    }

    void record_readback(VkCommandBuffer cmd, Slot& s, bool normals) {
        const VkDeviceSize pos_bytes = static_cast<VkDeviceSize>(s.last_bodies) * s.vertices * 12;
        if (pos_bytes == 0) return;
        VkBufferCopy region{0, 0, pos_bytes};
        ctx->dfn.vkCmdCopyBuffer(cmd, s.out_pos.buffer, s.rb_pos.buffer, 1, &region);
        if (normals) ctx->dfn.vkCmdCopyBuffer(cmd, s.out_nrm.buffer, s.rb_nrm.buffer, 1, &region);
        barrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                VK_ACCESS_HOST_READ_BIT);
    }

    Status submit(Slot& s, bool signal_timeline) {
        vk::Context& c = *ctx;
        if (auto st = c.check(c.dfn.vkResetFences(c.device, 1, &s.fence), "vkResetFences"); !st) return st;
        auto si = vk::make<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
        si.commandBufferCount = 1;
        si.pCommandBuffers = &s.cmd;
        std::vector<VkSemaphore> wait_sems;
        std::vector<uint64_t> wait_values;
        std::vector<VkPipelineStageFlags> wait_stages;
        for (const auto& [sem, value] : waits) {
            wait_sems.push_back(sem);
            wait_values.push_back(value);
            wait_stages.push_back(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT);
        }
        waits.clear();
        si.waitSemaphoreCount = static_cast<uint32_t>(wait_sems.size());
        si.pWaitSemaphores = wait_sems.data();
        si.pWaitDstStageMask = wait_stages.data();
        auto tsi = vk::make<VkTimelineSemaphoreSubmitInfo>(VK_STRUCTURE_TYPE_TIMELINE_SEMAPHORE_SUBMIT_INFO);
        uint64_t signal_value = 0;
        if (c.timeline) {
            tsi.waitSemaphoreValueCount = si.waitSemaphoreCount;
            tsi.pWaitSemaphoreValues = wait_values.data();
            if (signal_timeline) {
                signal_value = ++timeline_counter;
                tsi.signalSemaphoreValueCount = 1;
                tsi.pSignalSemaphoreValues = &signal_value;
                si.signalSemaphoreCount = 1;
                si.pSignalSemaphores = &timeline;
            }
            si.pNext = &tsi;
        }
        if (auto st = c.check(c.submit(si, s.fence), "vkQueueSubmit"); !st) return st;
        s.in_flight = true;
        if (signal_timeline && c.timeline) s.timeline_value = signal_value;
        return Status::ok();
    }

    void copy_out(const Slot& s, HostVertices* out, bool normals) const {
        out->bodies = s.last_bodies;
        out->vertices = s.vertices;
        const size_t n = 3ull * s.last_bodies * s.vertices;
        out->positions.resize(n);
        if (n) std::memcpy(out->positions.data(), s.rb_pos.mapped, n * sizeof(float));
        if (normals) {
            out->normals.resize(n);
            if (n) std::memcpy(out->normals.data(), s.rb_nrm.mapped, n * sizeof(float));
        } else {
            out->normals.clear();
        }
    }

    Status reconstruct(const ReconstructBatch& batch, HostVertices* out) {
        if (ctx->lost) return Status::error("vulkan backend: device lost; recreate the backend");
        if (!batch.model) return Status::error("vulkan backend: batch has no model");
        if (batch.bodies < 0 || (batch.bodies > 0 && !batch.q)) return Status::error("vulkan backend: bad batch");
        const Model& m = *batch.model;
        if (m.regions.empty() || m.total_copies == 0 || m.copy_region.size() != static_cast<size_t>(m.total_copies) ||
            m.node_embedding.size() != m.rest_positions.size())
            return Status::error("vulkan backend: model is not finalized (call Model::finalize())");
        const int nv = target_vertex_count(m, batch.target);
        if (batch.bodies == 0) {
            if (out) {
                *out = HostVertices{};
                out->vertices = nv;
            }
            return Status::ok();
        }
        const uint64_t bv = static_cast<uint64_t>(batch.bodies) * static_cast<uint64_t>(std::max(nv, m.total_copies));
        if (3 * bv >= (1ull << 32) || static_cast<uint64_t>(batch.bodies) * std::max(m.total_modes, 1) >= (1ull << 32))
            return Status::error("vulkan backend: batch too large for 32-bit indexing; split it");
        const uint64_t max_x = static_cast<uint64_t>(ctx->props.limits.maxComputeWorkGroupCount[0]) * vk::kLocalSize;
        if (static_cast<uint64_t>(std::max(nv, m.total_copies)) > max_x)
            return Status::error("vulkan backend: more vertices than one dispatch covers (" + std::to_string(max_x) + ")");

        auto rm = model_data(m);
        if (!rm) return rm.status();
        ModelGpu& mg = *rm.value();
        auto rt = target_data(m, mg, batch.target);
        if (!rt) return rt.status();
        TargetGpu& tg = *rt.value();
        auto rs = slot_for(m, batch.target);
        if (!rs) return rs.status();
        Slot& s = *rs.value();
        if (auto st = wait_slot(s); !st) return st;

        const bool render = batch.target == ReconstructTarget::Render;
        const bool direct = render && batch.path == EmbeddingPath::Direct;
        const bool rotate = batch.normals && desc.rotate_rest_normals;
        const int planes = (direct || rotate) ? 3 : 1;
        if (auto st = ensure_capacity(s, mg, tg, batch.bodies, planes, batch.normals); !st) return st;
        s.vertices = tg.vertices;
        if (out)
            if (auto st = ensure_readback(s, batch.normals); !st) return st;

        // per-frame data
        {
            float* q = static_cast<float*>(s.q.mapped);
            const size_t n = static_cast<size_t>(batch.bodies) * m.total_modes;
            for (size_t i = 0; i < n; ++i) q[i] = static_cast<float>(batch.q[i]);
            std::vector<vk::GpuBody> bodies;
            vk::pack_bodies(batch, mg.centre, bodies);
            std::memcpy(s.bodies.mapped, bodies.data(), bodies.size() * sizeof(vk::GpuBody));
        }
        s.last_bodies = batch.bodies;
        s.last_normals = batch.normals;

        vk::Context& c = *ctx;
        VkCommandBuffer cmd = s.cmd;
        if (auto st = c.check(c.dfn.vkResetCommandBuffer(cmd, 0), "vkResetCommandBuffer"); !st) return st;
        auto bi = vk::make<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
        bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        if (auto st = c.check(c.dfn.vkBeginCommandBuffer(cmd, &bi), "vkBeginCommandBuffer"); !st) return st;
        entry_barrier(cmd);
        c.dfn.vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipes.layout, 0, 1, &s.set, 0, nullptr);
        vk::PushConstants pc;
        pc.copies = static_cast<uint32_t>(mg.copies);
        pc.vertices = static_cast<uint32_t>(tg.vertices);
        pc.modes = static_cast<uint32_t>(m.total_modes);
        pc.bodies = static_cast<uint32_t>(batch.bodies);
        pc.flags = (planes == 3 ? vk::kFlagWriteWU : 0u) | (direct ? vk::kFlagDirect : 0u) |
                   (batch.normals && !rotate ? vk::kFlagWriteModel : 0u) | (rotate ? vk::kFlagRotateNormals : 0u);
        const uint32_t B = pc.bodies;
        constexpr VkPipelineStageFlags cs = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
        dispatch(cmd, pipes.copies, pc, pc.copies, B);
        barrier(cmd, cs, VK_ACCESS_SHADER_WRITE_BIT, cs, VK_ACCESS_SHADER_READ_BIT);
        dispatch(cmd, pipes.gather, pc, pc.vertices, B);
        if (batch.normals) {
            barrier(cmd, cs, VK_ACCESS_SHADER_WRITE_BIT, cs, VK_ACCESS_SHADER_READ_BIT);
            dispatch(cmd, pipes.normals, pc, pc.vertices, B);
        }
        if (out) {
            barrier(cmd, cs, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
            record_readback(cmd, s, batch.normals);
        }
        if (auto st = c.check(c.dfn.vkEndCommandBuffer(cmd), "vkEndCommandBuffer"); !st) return st;
        if (auto st = submit(s, true); !st) return st;
        if (!out) return Status::ok();
        if (auto st = wait_slot(s); !st) return st;
        copy_out(s, out, batch.normals);
        return Status::ok();
    }

    Status read_back(const Model& m, ReconstructTarget t, HostVertices* out) {
        if (ctx->lost) return Status::error("vulkan backend: device lost; recreate the backend");
        if (!out) return Status::error("vulkan backend: read_back: out is null");
        auto it = slots.find(std::make_pair(&m, static_cast<int>(t)));
        if (it == slots.end() || it->second->capacity == 0)
            return Status::error("vulkan backend: read_back: nothing reconstructed for this model and target");
        Slot& s = *it->second;
        if (auto st = wait_slot(s); !st) return st;
        if (auto st = ensure_readback(s, s.last_normals); !st) return st;
        vk::Context& c = *ctx;
        VkCommandBuffer cmd = s.cmd;
        if (auto st = c.check(c.dfn.vkResetCommandBuffer(cmd, 0), "vkResetCommandBuffer"); !st) return st;
        auto bi = vk::make<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
        bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        if (auto st = c.check(c.dfn.vkBeginCommandBuffer(cmd, &bi), "vkBeginCommandBuffer"); !st) return st;
        entry_barrier(cmd);
        record_readback(cmd, s, s.last_normals);
        if (auto st = c.check(c.dfn.vkEndCommandBuffer(cmd), "vkEndCommandBuffer"); !st) return st;
        if (auto st = submit(s, false); !st) return st;
        if (auto st = wait_slot(s); !st) return st;
        copy_out(s, out, s.last_normals);
        return Status::ok();
    }

    Status wait_all() {
        Status first = Status::ok();
        for (auto& [key, s] : slots)
            if (auto st = wait_slot(*s); !st && first) first = st;
        return first;
    }

    void release(const Model& m) {
        for (int t = 0; t < 2; ++t) {
            auto it = slots.find(std::make_pair(&m, t));
            if (it == slots.end()) continue;
            destroy_slot(*it->second);
            slots.erase(it);
        }
        auto it = models.find(&m);
        if (it == models.end()) return;
        destroy_model(*it->second);
        models.erase(it);
    }
};

// ---- public API ---------------------------------------------------------------------
VulkanBackend::VulkanBackend(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
VulkanBackend::~VulkanBackend() = default;

std::string VulkanBackend::name() const {
    return std::string("vulkan (") + impl_->ctx->props.deviceName + (impl_->fp64 ? ", fp64" : ", fp32") +
           (impl_->mode_major ? ", mode-major" : ", vertex-major") + ")";
}

Status VulkanBackend::reconstruct(const ReconstructBatch& batch, HostVertices* out) {
    return impl_->reconstruct(batch, out);
}

Status VulkanBackend::read_back(const Model& model, ReconstructTarget target, HostVertices* out) {
    return impl_->read_back(model, target, out);
}

Result<VulkanOutputBuffers> VulkanBackend::output_buffers(const Model& model, ReconstructTarget target) const {
    auto it = impl_->slots.find(std::make_pair(&model, static_cast<int>(target)));
    if (it == impl_->slots.end() || it->second->capacity == 0)
        return Status::error("vulkan backend: output_buffers: nothing reconstructed for this model and target");
    const Slot& s = *it->second;
    VulkanOutputBuffers o;
    o.positions = reinterpret_cast<uint64_t>(s.out_pos.buffer);
    o.normals = s.has_normals ? reinterpret_cast<uint64_t>(s.out_nrm.buffer) : 0;
    o.bodies = s.last_bodies;
    o.vertices = s.vertices;
    o.positions_bytes = 12ull * s.last_bodies * s.vertices;
    o.normals_bytes = s.last_normals ? o.positions_bytes : 0;
    o.fence = reinterpret_cast<uint64_t>(s.fence);
    o.timeline_semaphore = reinterpret_cast<uint64_t>(impl_->timeline);
    o.timeline_value = s.timeline_value;
    return o;
}

Status VulkanBackend::wait_idle() { return impl_->wait_all(); }

void VulkanBackend::wait_before_next_submit(uint64_t semaphore, uint64_t value) {
    if (semaphore) impl_->waits.emplace_back(reinterpret_cast<VkSemaphore>(semaphore), value);
}

void VulkanBackend::release_model(const Model& model) { impl_->release(model); }

uint64_t VulkanBackend::validation_messages() const { return impl_->ctx->messages.count.load(); }

VulkanExternalDevice VulkanBackend::external_device() const {
    const vk::Context& c = *impl_->ctx;
    VulkanExternalDevice e;
    e.instance = c.instance;
    e.physical_device = c.physical;
    e.device = c.device;
    e.queue_family = c.queue_family;
    e.queue_index = c.queue_index;
    e.get_instance_proc_addr = reinterpret_cast<VkGetInstanceProcAddrFn>(c.gipa);
    e.timeline_semaphores = c.timeline;
    e.shader_float64 = c.fp64;
    e.queue_mutex = c.queue_mutex;
    for (uint32_t f : c.share_families)
        if (f != c.queue_family) e.share_with_queue_families.push_back(f);
    return e;
}

VulkanDeviceInfo VulkanBackend::device_info() const {
    VulkanDeviceInfo info = vk::describe_device(impl_->ctx->ifn, impl_->ctx->physical);
    info.selected = true;
    return info;
}

bool VulkanBackend::mode_major() const { return impl_->mode_major; }

bool VulkanBackend::double_precision() const { return impl_->fp64; }

Result<std::unique_ptr<VulkanBackend>> make_vulkan_backend(const VulkanBackendDesc& desc) {
    auto ctx = vk::create_context(desc);
    if (!ctx) return ctx.status();
    auto impl = std::make_unique<VulkanBackend::Impl>();
    impl->ctx = std::move(ctx.value());
    impl->desc = desc;
    if (auto s = impl->init(); !s) return s;
    return std::unique_ptr<VulkanBackend>(new VulkanBackend(std::move(impl)));
}

Result<std::unique_ptr<VulkanBackend>> adopt_vulkan_device(const VulkanExternalDevice& device,
                                                           const VulkanBackendDesc& desc) {
    auto ctx = vk::adopt_context(device);
    if (!ctx) return ctx.status();
    auto impl = std::make_unique<VulkanBackend::Impl>();
    impl->ctx = std::move(ctx.value());
    impl->desc = desc;
    impl->desc.validation = false;
    impl->desc.device_index = -1;
    if (auto s = impl->init(); !s) return s;
    return std::unique_ptr<VulkanBackend>(new VulkanBackend(std::move(impl)));
}

}  // namespace hm
