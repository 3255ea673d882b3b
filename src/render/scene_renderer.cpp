// hybridmodal renderer — pipelines, meshes, ring buffers and record() (see scene_renderer.hpp).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>

#include "backend/vulkan/vk_struct.hpp"
#include "hybridmodal_render_shaders.hpp"
#include "render/scene_renderer.hpp"

namespace hm::render {
namespace {

using vk::make;

struct MeshPush {
    float view_proj[16];
    float eye[4];
    float light[4];
    uint32_t misc[4];
};
struct GridPush {
    float view_proj[16];
    float eye_height[4];
    float grid[4];
    float shadow[4];
    uint32_t misc[4];
};
struct OverlayPush {
    float viewport[4];
    uint32_t misc[4];
};
static_assert(sizeof(GridPush) == 128, "push constants must fit the guaranteed 128 bytes");

bool is_srgb(VkFormat f) {
    switch (f) {
        case VK_FORMAT_R8G8B8A8_SRGB:
        case VK_FORMAT_B8G8R8A8_SRGB:
        case VK_FORMAT_A8B8G8R8_SRGB_PACK32:
        case VK_FORMAT_R8G8B8_SRGB:
        case VK_FORMAT_B8G8R8_SRGB: return true;
        default: return false;
    }
}
bool is_unorm(VkFormat f) {
    switch (f) {
        case VK_FORMAT_R8G8B8A8_UNORM:
        case VK_FORMAT_B8G8R8A8_UNORM:
        case VK_FORMAT_A8B8G8R8_UNORM_PACK32:
        case VK_FORMAT_A2B10G10R10_UNORM_PACK32:
        case VK_FORMAT_A2R10G10B10_UNORM_PACK32:
        case VK_FORMAT_R5G6B5_UNORM_PACK16:
        case VK_FORMAT_B5G6R5_UNORM_PACK16: return true;
        default: return false;
    }
}

uint32_t pack_rgb(const std::array<float, 3>& c) {
    auto b = [](float v) { return static_cast<uint32_t>(std::lround(std::clamp(v, 0.f, 1.f) * 255.f)); };
    return b(c[0]) | (b(c[1]) << 8) | (b(c[2]) << 16) | 0xff000000u;
}

void copy_matrix(float* dst, const Eigen::Matrix4f& m) { std::memcpy(dst, m.data(), 64); }  // column-major = GLSL

}  // namespace

struct SceneRenderer::Impl {
    GpuContext& ctx;
    uint32_t manual_gamma = 0;
    VkShaderModule modules[6]{};
    VkPipelineLayout mesh_layout = VK_NULL_HANDLE, grid_layout = VK_NULL_HANDLE, overlay_layout = VK_NULL_HANDLE;
    VkPipeline background = VK_NULL_HANDLE, ground = VK_NULL_HANDLE, mesh = VK_NULL_HANDLE, overlay = VK_NULL_HANDLE;

    struct Mesh {
        GpuBuffer indices, tint;
        uint32_t index_count = 0;
        uint32_t vertices = 0;
        bool visible = true;
        MeshShading shading = MeshShading::Smooth;
        enum class Source { None, Host, Device } source = Source::None;
        std::vector<GpuBuffer> ring;  // per frame in flight: positions then normals
        VkBuffer dev_pos = VK_NULL_HANDLE, dev_nrm = VK_NULL_HANDLE;
        VkDeviceSize dev_offset = 0;
        uint32_t host_frame = 0;      // ring entry written last
    };
    std::map<int, Mesh> meshes;
    std::vector<GpuBuffer> overlay_ring;
    std::vector<uint32_t> overlay_count;
    uint32_t frame = 0;

    GpuImage depth, msaa;
    VkExtent2D extent{};

    explicit Impl(GpuContext& c) : ctx(c) {}
    ~Impl() {
        ctx.wait_idle();
        auto& vk = ctx.vk;
        for (auto& [slot, m] : meshes) destroy_mesh(m);
        for (auto& b : overlay_ring) b.destroy(ctx);
        depth.destroy(ctx);
        msaa.destroy(ctx);
        for (VkPipeline p : {background, ground, mesh, overlay})
            if (p) vk.vkDestroyPipeline(ctx.device, p, nullptr);
        for (VkPipelineLayout l : {mesh_layout, grid_layout, overlay_layout})
            if (l) vk.vkDestroyPipelineLayout(ctx.device, l, nullptr);
        for (VkShaderModule m : modules)
            if (m) vk.vkDestroyShaderModule(ctx.device, m, nullptr);
    }
    void destroy_mesh(Mesh& m) {
        m.indices.destroy(ctx);
        m.tint.destroy(ctx);
        for (auto& b : m.ring) b.destroy(ctx);
        m.ring.clear();
    }

    Result<VkShaderModule> module(const uint32_t* code, size_t bytes) {
        auto ci = make<VkShaderModuleCreateInfo>(VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO);
        ci.codeSize = bytes;
        ci.pCode = code;
        VkShaderModule m = VK_NULL_HANDLE;
        if (auto s = GpuContext::check(ctx.vk.vkCreateShaderModule(ctx.device, &ci, nullptr, &m), "vkCreateShaderModule"); !s)
            return s;
        return m;
    }

    Result<VkPipelineLayout> layout(uint32_t push_bytes) {
        VkPushConstantRange range{VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, push_bytes};
        auto ci = make<VkPipelineLayoutCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO);
        ci.pushConstantRangeCount = 1;
        ci.pPushConstantRanges = &range;
        VkPipelineLayout l = VK_NULL_HANDLE;
        if (auto s = GpuContext::check(ctx.vk.vkCreatePipelineLayout(ctx.device, &ci, nullptr, &l), "vkCreatePipelineLayout");
            !s)
            return s;
        return l;
    }

    enum class Kind { Background, Ground, Mesh, Overlay };

    Result<VkPipeline> pipeline(Kind kind, const SceneRendererDesc& d, VkShaderModule vs, VkShaderModule fs,
                                VkPipelineLayout pl) {
        VkPipelineShaderStageCreateInfo stages[2];
        stages[0] = make<VkPipelineShaderStageCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO);
        stages[0].stage = VK_SHADER_STAGE_VERTEX_BIT;
        stages[0].module = vs;
        stages[0].pName = "main";
        stages[1] = stages[0];
        stages[1].stage = VK_SHADER_STAGE_FRAGMENT_BIT;
        stages[1].module = fs;

        std::vector<VkVertexInputBindingDescription> bindings;
        std::vector<VkVertexInputAttributeDescription> attrs;
        if (kind == Kind::Mesh) {
            for (uint32_t b = 0; b < 3; ++b) {
                bindings.push_back({b, 12, VK_VERTEX_INPUT_RATE_VERTEX});
                attrs.push_back({b, b, VK_FORMAT_R32G32B32_SFLOAT, 0});
            }
        } else if (kind == Kind::Overlay) {
            bindings.push_back({0, sizeof(OverlayVertex), VK_VERTEX_INPUT_RATE_VERTEX});
            attrs.push_back({0, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(OverlayVertex, x)});
            attrs.push_back({1, 0, VK_FORMAT_R8G8B8A8_UNORM, offsetof(OverlayVertex, rgba)});
        }
        auto vi = make<VkPipelineVertexInputStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO);
        vi.vertexBindingDescriptionCount = static_cast<uint32_t>(bindings.size());
        vi.pVertexBindingDescriptions = bindings.data();
        vi.vertexAttributeDescriptionCount = static_cast<uint32_t>(attrs.size());
        vi.pVertexAttributeDescriptions = attrs.data();
        auto ia = make<VkPipelineInputAssemblyStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO);
        ia.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
        auto vp = make<VkPipelineViewportStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO);
        vp.viewportCount = 1;
        vp.scissorCount = 1;
        auto rs = make<VkPipelineRasterizationStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO);
        rs.polygonMode = VK_POLYGON_MODE_FILL;
        rs.cullMode = VK_CULL_MODE_NONE;  // two-sided
        rs.frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE;
        rs.lineWidth = 1.0f;
        auto ms = make<VkPipelineMultisampleStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO);
        ms.rasterizationSamples = d.samples;
        auto ds = make<VkPipelineDepthStencilStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO);
        ds.depthTestEnable = kind == Kind::Mesh || kind == Kind::Ground;
        ds.depthWriteEnable = kind == Kind::Mesh;
        ds.depthCompareOp = kind == Kind::Ground ? VK_COMPARE_OP_LESS_OR_EQUAL : VK_COMPARE_OP_LESS;
        VkPipelineColorBlendAttachmentState blend{};
        blend.colorWriteMask = VK_COLOR_COMPONENT_R_BIT | VK_COLOR_COMPONENT_G_BIT | VK_COLOR_COMPONENT_B_BIT |
                               VK_COLOR_COMPONENT_A_BIT;
        if (kind == Kind::Ground || kind == Kind::Overlay) {
            blend.blendEnable = VK_TRUE;
            blend.srcColorBlendFactor = VK_BLEND_FACTOR_SRC_ALPHA;
            blend.dstColorBlendFactor = VK_BLEND_FACTOR_ONE_MINUS_SRC_ALPHA;
            blend.colorBlendOp = VK_BLEND_OP_ADD;
            blend.srcAlphaBlendFactor = VK_BLEND_FACTOR_ZERO;
            blend.dstAlphaBlendFactor = VK_BLEND_FACTOR_ONE;  // keep the opaque alpha of the background
            blend.alphaBlendOp = VK_BLEND_OP_ADD;
        }
        auto cb = make<VkPipelineColorBlendStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO);
        cb.attachmentCount = 1;
        cb.pAttachments = &blend;
        const VkDynamicState dyn[] = {VK_DYNAMIC_STATE_VIEWPORT, VK_DYNAMIC_STATE_SCISSOR};
        auto dy = make<VkPipelineDynamicStateCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO);
        dy.dynamicStateCount = 2;
        dy.pDynamicStates = dyn;
        auto ri = make<VkPipelineRenderingCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_RENDERING_CREATE_INFO);
        ri.colorAttachmentCount = 1;
        ri.pColorAttachmentFormats = &d.color_format;
        ri.depthAttachmentFormat = d.depth_format;
        auto ci = make<VkGraphicsPipelineCreateInfo>(VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO);
        ci.pNext = &ri;
        ci.stageCount = 2;
        ci.pStages = stages;
        ci.pVertexInputState = &vi;
        ci.pInputAssemblyState = &ia;
        ci.pViewportState = &vp;
        ci.pRasterizationState = &rs;
        ci.pMultisampleState = &ms;
        ci.pDepthStencilState = &ds;
        ci.pColorBlendState = &cb;
        ci.pDynamicState = &dy;
        ci.layout = pl;
        VkPipeline p = VK_NULL_HANDLE;
        if (auto s = GpuContext::check(ctx.vk.vkCreateGraphicsPipelines(ctx.device, VK_NULL_HANDLE, 1, &ci, nullptr, &p),
                                       "vkCreateGraphicsPipelines");
            !s)
            return s;
        return p;
    }

    Status build(const SceneRendererDesc& d) {
        const std::pair<const uint32_t*, size_t> code[6] = {
            {shaders::mesh_vert_spv, shaders::mesh_vert_spv_size},     {shaders::mesh_frag_spv, shaders::mesh_frag_spv_size},
            {shaders::grid_vert_spv, shaders::grid_vert_spv_size},     {shaders::grid_frag_spv, shaders::grid_frag_spv_size},
            {shaders::overlay_vert_spv, shaders::overlay_vert_spv_size}, {shaders::overlay_frag_spv, shaders::overlay_frag_spv_size}};
        for (int i = 0; i < 6; ++i) {
            auto m = module(code[i].first, code[i].second);
            if (!m) return m.status();
            modules[i] = *m;
        }
        auto l0 = layout(sizeof(MeshPush));
        if (!l0) return l0.status();
        mesh_layout = *l0;
        auto l1 = layout(sizeof(GridPush));
        if (!l1) return l1.status();
        grid_layout = *l1;
        auto l2 = layout(sizeof(OverlayPush));
        if (!l2) return l2.status();
        overlay_layout = *l2;
        auto p0 = pipeline(Kind::Background, d, modules[2], modules[3], grid_layout);
        if (!p0) return p0.status();
        background = *p0;
        auto p1 = pipeline(Kind::Ground, d, modules[2], modules[3], grid_layout);
        if (!p1) return p1.status();
        ground = *p1;
        auto p2 = pipeline(Kind::Mesh, d, modules[0], modules[1], mesh_layout);
        if (!p2) return p2.status();
        mesh = *p2;
        auto p3 = pipeline(Kind::Overlay, d, modules[4], modules[5], overlay_layout);
        if (!p3) return p3.status();
        overlay = *p3;
        return Status::ok();
    }

    Status ensure_attachments(VkExtent2D e, const SceneRendererDesc& d) {
        if (depth.image && e.width == extent.width && e.height == extent.height) return Status::ok();
        ctx.wait_idle();
        depth.destroy(ctx);
        msaa.destroy(ctx);
        auto dimg = create_image(ctx, e, d.depth_format, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT, d.samples,
                                 VK_IMAGE_ASPECT_DEPTH_BIT);
        if (!dimg) return dimg.status();
        depth = *dimg;
        if (d.samples != VK_SAMPLE_COUNT_1_BIT) {
            auto m = create_image(ctx, e, d.color_format, VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT, d.samples,
                                  VK_IMAGE_ASPECT_COLOR_BIT);
            if (!m) return m.status();
            msaa = *m;
        }
        extent = e;
        return Status::ok();
    }
};

// ---- creation ------------------------------------------------------------------------------

SceneRenderer::SceneRenderer(GpuContext& ctx, const SceneRendererDesc& desc)
    : ctx_(ctx), desc_(desc), impl_(std::make_unique<Impl>(ctx)) {}

SceneRenderer::~SceneRenderer() = default;

Result<std::unique_ptr<SceneRenderer>> SceneRenderer::create(GpuContext& ctx, const SceneRendererDesc& desc) {
    if (desc.frames_in_flight == 0 || desc.frames_in_flight > 8)
        return Status::error("render: frames_in_flight must be 1..8");
    VkFormatProperties fp{};
    ctx.vki.vkGetPhysicalDeviceFormatProperties(ctx.physical_device, desc.color_format, &fp);
    if (!(fp.optimalTilingFeatures & VK_FORMAT_FEATURE_COLOR_ATTACHMENT_BLEND_BIT))
        return Status::error("render: colour format " + std::to_string(desc.color_format) +
                             " is not a blendable colour attachment on this device");
    ctx.vki.vkGetPhysicalDeviceFormatProperties(ctx.physical_device, desc.depth_format, &fp);
    if (!(fp.optimalTilingFeatures & VK_FORMAT_FEATURE_DEPTH_STENCIL_ATTACHMENT_BIT))
        return Status::error("render: depth format " + std::to_string(desc.depth_format) + " is not supported");
    const auto& lim = ctx.properties.limits;
    if (!(lim.framebufferColorSampleCounts & lim.framebufferDepthSampleCounts & desc.samples))
        return Status::error("render: " + std::to_string(desc.samples) + " samples per pixel are not supported");
    std::unique_ptr<SceneRenderer> r(new SceneRenderer(ctx, desc));
    r->impl_->manual_gamma = (!is_srgb(desc.color_format) && is_unorm(desc.color_format)) ? 1u : 0u;
    if (auto s = r->impl_->build(desc); !s) return s;
    r->impl_->overlay_ring.resize(desc.frames_in_flight);
    r->impl_->overlay_count.assign(desc.frames_in_flight, 0);
    return r;
}

// ---- meshes --------------------------------------------------------------------------------

Status SceneRenderer::set_mesh(int slot, std::span<const std::array<int32_t, 3>> triangles, std::span<const float> tint_rgb,
                               MeshShading shading) {
    if (slot < 0) return Status::error("render: set_mesh: negative slot");
    if (tint_rgb.size() % 3 != 0 || tint_rgb.empty())
        return Status::error("render: set_mesh: the tint needs 3 floats per vertex");
    const uint32_t nv = static_cast<uint32_t>(tint_rgb.size() / 3);
    for (const auto& t : triangles)
        for (int32_t i : t)
            if (i < 0 || static_cast<uint32_t>(i) >= nv)
                return Status::error("render: set_mesh: triangle index " + std::to_string(i) + " outside 0.." +
                                     std::to_string(nv - 1));
    ctx_.wait_idle();
    auto& I = *impl_;
    if (auto it = I.meshes.find(slot); it != I.meshes.end()) {
        I.destroy_mesh(it->second);
        I.meshes.erase(it);
    }
    Impl::Mesh m;
    m.shading = shading;
    m.vertices = nv;
    m.index_count = static_cast<uint32_t>(triangles.size() * 3);
    auto ib = create_buffer(ctx_, std::max<VkDeviceSize>(4, m.index_count * 4ull), VK_BUFFER_USAGE_INDEX_BUFFER_BIT, true);
    if (!ib) return ib.status();
    m.indices = *ib;
    if (!triangles.empty()) std::memcpy(m.indices.mapped, triangles.data(), m.index_count * 4ull);
    auto tb = create_buffer(ctx_, tint_rgb.size() * 4ull, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, true);
    if (!tb) {
        m.indices.destroy(ctx_);
        return tb.status();
    }
    m.tint = *tb;
    std::memcpy(m.tint.mapped, tint_rgb.data(), tint_rgb.size() * 4ull);
    I.meshes.emplace(slot, std::move(m));
    return Status::ok();
}

void SceneRenderer::remove_mesh(int slot) {
    auto& I = *impl_;
    auto it = I.meshes.find(slot);
    if (it == I.meshes.end()) return;
    ctx_.wait_idle();
    I.destroy_mesh(it->second);
    I.meshes.erase(it);
}

void SceneRenderer::set_visible(int slot, bool visible) {
    if (auto it = impl_->meshes.find(slot); it != impl_->meshes.end()) it->second.visible = visible;
}

void SceneRenderer::begin_frame(uint32_t frame_in_flight) {
    impl_->frame = frame_in_flight % desc_.frames_in_flight;
    impl_->overlay_count[impl_->frame] = 0;
}

namespace {
/// Area-weighted vertex normals (used when the host path gets no normals).
void compute_normals(std::span<const float> p, std::span<const uint32_t> idx, float* n, size_t nv) {
    std::fill(n, n + nv * 3, 0.f);
    for (size_t t = 0; t + 2 < idx.size(); t += 3) {
        const uint32_t a = idx[t], b = idx[t + 1], c = idx[t + 2];
        const Eigen::Vector3f A(p[3 * a], p[3 * a + 1], p[3 * a + 2]);
        const Eigen::Vector3f B(p[3 * b], p[3 * b + 1], p[3 * b + 2]);
        const Eigen::Vector3f C(p[3 * c], p[3 * c + 1], p[3 * c + 2]);
        const Eigen::Vector3f f = (B - A).cross(C - A);
        for (uint32_t v : {a, b, c})
            for (int k = 0; k < 3; ++k) n[3 * v + k] += f[k];
    }
    for (size_t v = 0; v < nv; ++v) {
        Eigen::Map<Eigen::Vector3f> x(n + 3 * v);
        const float l = x.norm();
        if (l > 0) x /= l;
    }
}
}  // namespace

Status SceneRenderer::set_vertices_host(int slot, std::span<const float> positions, std::span<const float> normals) {
    auto& I = *impl_;
    auto it = I.meshes.find(slot);
    if (it == I.meshes.end()) return Status::error("render: set_vertices_host: no mesh in slot " + std::to_string(slot));
    auto& m = it->second;
    const size_t n = size_t(m.vertices) * 3;
    if (positions.size() != n || (!normals.empty() && normals.size() != n))
        return Status::error("render: set_vertices_host: slot " + std::to_string(slot) + " has " +
                             std::to_string(m.vertices) + " vertices, got " + std::to_string(positions.size() / 3) +
                             " positions and " + std::to_string(normals.size() / 3) + " normals");
    if (m.ring.empty()) {
        m.ring.resize(desc_.frames_in_flight);
        for (auto& b : m.ring) {
            auto buf = create_buffer(ctx_, n * 8, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, true);
            if (!buf) return buf.status();
            b = *buf;
        }
    }
    auto& b = m.ring[I.frame];
    auto* dst = static_cast<float*>(b.mapped);
    std::memcpy(dst, positions.data(), n * 4);
    if (!normals.empty()) {
        std::memcpy(dst + n, normals.data(), n * 4);
    } else {
        const auto* idx = static_cast<const uint32_t*>(m.indices.mapped);
        compute_normals(positions, std::span<const uint32_t>(idx, m.index_count), dst + n, m.vertices);
    }
    m.source = Impl::Mesh::Source::Host;
    m.host_frame = I.frame;
    return Status::ok();
}

Status SceneRenderer::set_vertices_device(int slot, VkBuffer positions, VkBuffer normals, VkDeviceSize offset) {
    auto it = impl_->meshes.find(slot);
    if (it == impl_->meshes.end()) return Status::error("render: set_vertices_device: no mesh in slot " + std::to_string(slot));
    if (positions == VK_NULL_HANDLE || normals == VK_NULL_HANDLE)
        return Status::error("render: set_vertices_device: slot " + std::to_string(slot) +
                             " needs a positions and a normals buffer (reconstruct with normals)");
    auto& m = it->second;
    m.dev_pos = positions;
    m.dev_nrm = normals;
    m.dev_offset = offset;
    m.source = Impl::Mesh::Source::Device;
    return Status::ok();
}

Status SceneRenderer::set_overlay(std::span<const OverlayVertex> triangles) {
    auto& I = *impl_;
    auto& b = I.overlay_ring[I.frame];
    const VkDeviceSize bytes = triangles.size() * sizeof(OverlayVertex);
    if (bytes > b.size || !b.buffer) {
        // the entry is not in use by the GPU (begin_frame contract)
        b.destroy(ctx_);
        auto nb = create_buffer(ctx_, std::max<VkDeviceSize>(bytes * 3 / 2, 4096), VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, true);
        if (!nb) return nb.status();
        b = *nb;
    }
    if (bytes) std::memcpy(b.mapped, triangles.data(), bytes);
    I.overlay_count[I.frame] = static_cast<uint32_t>(triangles.size() / 3 * 3);
    return Status::ok();
}

// ---- record --------------------------------------------------------------------------------

Status SceneRenderer::record(VkCommandBuffer cmd, const RenderTarget& target, const Camera& camera) {
    auto& I = *impl_;
    auto& vk = ctx_.vk;
    if (!target.color_image || !target.color_view || target.extent.width == 0 || target.extent.height == 0)
        return Status::error("render: record: the target needs an image, a view and a non-empty extent");
    if (auto s = I.ensure_attachments(target.extent, desc_); !s) return s;
    const bool msaa = desc_.samples != VK_SAMPLE_COUNT_1_BIT;

    // Vertex data written by compute (the reconstruct, earlier on this queue) -> vertex input.
    bool device_source = false;
    for (const auto& [slot, m] : I.meshes) device_source = device_source || (m.visible && m.source == Impl::Mesh::Source::Device);
    VkPipelineStageFlags src_stages = target.initial_stage | VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT |
                                      VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT;
    VkPipelineStageFlags dst_stages = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT |
                                      VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT;
    auto mem = make<VkMemoryBarrier>(VK_STRUCTURE_TYPE_MEMORY_BARRIER);
    if (device_source) {
        src_stages |= VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
        dst_stages |= VK_PIPELINE_STAGE_VERTEX_INPUT_BIT;
        mem.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
        mem.dstAccessMask = VK_ACCESS_VERTEX_ATTRIBUTE_READ_BIT;
    }
    VkImageMemoryBarrier img[3];
    uint32_t nimg = 0;
    auto color_barrier = [&](VkImage image, VkImageLayout from, VkAccessFlags src_access) {
        auto b = make<VkImageMemoryBarrier>(VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER);
        b.srcAccessMask = src_access;
        b.dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_READ_BIT;
        b.oldLayout = from;
        b.newLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = image;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        img[nimg++] = b;
    };
    // The target: its previous contents are not needed (cleared or resolved over).
    color_barrier(target.color_image, VK_IMAGE_LAYOUT_UNDEFINED,
                  VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT);
    if (msaa) color_barrier(I.msaa.image, VK_IMAGE_LAYOUT_UNDEFINED, VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT);
    {
        auto b = make<VkImageMemoryBarrier>(VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER);
        b.srcAccessMask = VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_READ_BIT | VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT;
        b.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        b.newLayout = VK_IMAGE_LAYOUT_DEPTH_ATTACHMENT_OPTIMAL;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = I.depth.image;
        b.subresourceRange = {VK_IMAGE_ASPECT_DEPTH_BIT, 0, 1, 0, 1};
        img[nimg++] = b;
    }
    (void)target.initial_layout;  // UNDEFINED is always a valid old layout: contents are discarded
    vk.vkCmdPipelineBarrier(cmd, src_stages, dst_stages, 0, device_source ? 1 : 0, &mem, 0, nullptr, nimg, img);

    auto ca = make<VkRenderingAttachmentInfo>(VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO);
    ca.imageView = msaa ? I.msaa.view : target.color_view;
    ca.imageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    ca.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    ca.storeOp = msaa ? VK_ATTACHMENT_STORE_OP_DONT_CARE : VK_ATTACHMENT_STORE_OP_STORE;
    ca.clearValue.color = {{0.f, 0.f, 0.f, 1.f}};
    if (msaa) {
        ca.resolveMode = VK_RESOLVE_MODE_AVERAGE_BIT;
        ca.resolveImageView = target.color_view;
        ca.resolveImageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    }
    auto da = make<VkRenderingAttachmentInfo>(VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO);
    da.imageView = I.depth.view;
    da.imageLayout = VK_IMAGE_LAYOUT_DEPTH_ATTACHMENT_OPTIMAL;
    da.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    da.storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    da.clearValue.depthStencil = {1.f, 0};
    auto ri = make<VkRenderingInfo>(VK_STRUCTURE_TYPE_RENDERING_INFO);
    ri.renderArea = {{0, 0}, target.extent};
    ri.layerCount = 1;
    ri.colorAttachmentCount = 1;
    ri.pColorAttachments = &ca;
    ri.pDepthAttachment = &da;
    vk.vkCmdBeginRendering(cmd, &ri);

    const VkViewport viewport{0.f, 0.f, float(target.extent.width), float(target.extent.height), 0.f, 1.f};
    const VkRect2D scissor{{0, 0}, target.extent};
    vk.vkCmdSetViewport(cmd, 0, 1, &viewport);
    vk.vkCmdSetScissor(cmd, 0, 1, &scissor);
    const float aspect = float(target.extent.width) / float(target.extent.height);
    const Eigen::Matrix4f vp = camera.view_projection(aspect);

    // background + (later) ground share the push block
    GridPush gp{};
    copy_matrix(gp.view_proj, vp);
    gp.eye_height[0] = camera.eye.x();
    gp.eye_height[1] = camera.eye.y();
    gp.eye_height[2] = camera.eye.z();
    gp.eye_height[3] = style_.ground_height;
    gp.grid[0] = std::max(style_.grid_spacing, 1e-6f);
    gp.grid[1] = std::max(style_.grid_extent, 1e-6f);
    gp.grid[2] = style_.grid_center.x();
    gp.grid[3] = style_.grid_center.y();
    const float size = std::max(style_.shadow_half_size.x(), style_.shadow_half_size.y());
    const float lift = std::max(0.f, style_.shadow_center.y() - style_.ground_height);
    const float strength = size > 0 ? style_.shadow_strength / (1.f + 1.5f * lift / size) : 0.f;
    gp.shadow[0] = style_.shadow_center.x();
    gp.shadow[1] = style_.shadow_center.z();
    gp.shadow[2] = style_.shadow_half_size.x();
    gp.shadow[3] = style_.shadow_half_size.y();
    gp.misc[0] = I.manual_gamma;  // | mode << 8 (0: background)
    std::memcpy(&gp.misc[1], &strength, 4);
    gp.misc[2] = pack_rgb(style_.background_top);
    gp.misc[3] = pack_rgb(style_.background_bottom);
    vk.vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, I.background);
    vk.vkCmdPushConstants(cmd, I.grid_layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof gp, &gp);
    vk.vkCmdDraw(cmd, 3, 1, 0, 0);

    // meshes
    MeshPush mp{};
    copy_matrix(mp.view_proj, vp);
    mp.eye[0] = camera.eye.x();
    mp.eye[1] = camera.eye.y();
    mp.eye[2] = camera.eye.z();
    {
        // key light from the camera's upper right, a little in front
        const Eigen::Vector3f f = (camera.target - camera.eye).normalized();
        Eigen::Vector3f r = f.cross(camera.up);
        if (r.norm() < 1e-6f) r = Eigen::Vector3f::UnitX();
        r.normalize();
        const Eigen::Vector3f u = r.cross(f).normalized();
        const Eigen::Vector3f L = (0.45f * r + 0.75f * u - 0.55f * f).normalized();
        mp.light[0] = L.x();
        mp.light[1] = L.y();
        mp.light[2] = L.z();
    }
    mp.misc[0] = I.manual_gamma;
    bool bound = false;
    for (const auto& [slot, m] : I.meshes) {
        if (!m.visible || m.source == Impl::Mesh::Source::None || m.index_count == 0) continue;
        if (!bound) {
            vk.vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, I.mesh);
            bound = true;
        }
        mp.misc[1] = static_cast<uint32_t>(m.shading);
        vk.vkCmdPushConstants(cmd, I.mesh_layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof mp,
                              &mp);
        VkBuffer bufs[3];
        VkDeviceSize offs[3];
        if (m.source == Impl::Mesh::Source::Host) {
            const auto& b = m.ring[m.host_frame];
            bufs[0] = bufs[1] = b.buffer;
            offs[0] = 0;
            offs[1] = VkDeviceSize(m.vertices) * 12;
        } else {
            bufs[0] = m.dev_pos;
            bufs[1] = m.dev_nrm;
            offs[0] = offs[1] = m.dev_offset;
        }
        bufs[2] = m.tint.buffer;
        offs[2] = 0;
        vk.vkCmdBindVertexBuffers(cmd, 0, 3, bufs, offs);
        vk.vkCmdBindIndexBuffer(cmd, m.indices.buffer, 0, VK_INDEX_TYPE_UINT32);
        vk.vkCmdDrawIndexed(cmd, m.index_count, 1, 0, 0, 0);
    }

    // ground (blended over the background and anything below it, depth-tested against the meshes)
    if (style_.grid) {
        gp.misc[0] = I.manual_gamma | (1u << 8);  // mode 1: ground
        vk.vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, I.ground);
        vk.vkCmdPushConstants(cmd, I.grid_layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof gp,
                              &gp);
        vk.vkCmdDraw(cmd, 3, 1, 0, 0);
    }

    // overlay
    if (const uint32_t n = I.overlay_count[I.frame]; n > 0) {
        OverlayPush op{};
        op.viewport[0] = float(target.extent.width);
        op.viewport[1] = float(target.extent.height);
        op.misc[0] = I.manual_gamma;
        vk.vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, I.overlay);
        vk.vkCmdPushConstants(cmd, I.overlay_layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof op,
                              &op);
        const VkDeviceSize off = 0;
        vk.vkCmdBindVertexBuffers(cmd, 0, 1, &I.overlay_ring[I.frame].buffer, &off);
        vk.vkCmdDraw(cmd, n, 1, 0, 0);
    }
    vk.vkCmdEndRendering(cmd);

    auto fin = make<VkImageMemoryBarrier>(VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER);
    fin.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
    fin.dstAccessMask = target.final_access;
    fin.oldLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    fin.newLayout = target.final_layout;
    fin.srcQueueFamilyIndex = fin.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    fin.image = target.color_image;
    fin.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    vk.vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                            target.final_stage ? target.final_stage : VkPipelineStageFlags(VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT), 0, 0, nullptr, 0,
                            nullptr, 1, &fin);
    return Status::ok();
}

}  // namespace hm::render
