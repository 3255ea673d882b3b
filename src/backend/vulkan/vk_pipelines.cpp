// hybridmodal — the compute pipelines: one descriptor-set layout (12 storage
// buffers, shaders/hm_layout.glsl), one pipeline layout with a 32-byte push
// constant block, and the three embedded SPIR-V modules (cmake/HmShaders.cmake).
#include "backend/vulkan/vk_common.hpp"
#include "hybridmodal_shaders.hpp"

namespace hm::vk {

namespace {

Status make_pipeline(Context& ctx, const Pipelines& p, const uint32_t* words, size_t bytes, const char* name,
                     VkPipeline* out) {
    auto mci = vk::make<VkShaderModuleCreateInfo>(VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO);
    mci.codeSize = bytes;
    mci.pCode = words;
    VkShaderModule module = VK_NULL_HANDLE;
    const std::string what = std::string("vkCreateShaderModule (") + name + ")";
    if (auto s = ctx.check(ctx.dfn.vkCreateShaderModule(ctx.device, &mci, nullptr, &module), what.c_str()); !s)
        return s;
    auto ci = vk::make<VkComputePipelineCreateInfo>(VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO);
    ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    ci.stage.module = module;
    ci.stage.pName = "main";
    ci.layout = p.layout;
    const std::string pwhat = std::string("vkCreateComputePipelines (") + name + ")";
    Status s = ctx.check(ctx.dfn.vkCreateComputePipelines(ctx.device, VK_NULL_HANDLE, 1, &ci, nullptr, out), pwhat.c_str());
    ctx.dfn.vkDestroyShaderModule(ctx.device, module, nullptr);
    return s;
}

}  // namespace

Status create_pipelines(Context& ctx, Pipelines& p, bool fp64) {
    VkDescriptorSetLayoutBinding bindings[kBindings]{};
    for (uint32_t i = 0; i < kBindings; ++i) {
        bindings[i].binding = i;
        bindings[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        bindings[i].descriptorCount = 1;
        bindings[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    auto lci = vk::make<VkDescriptorSetLayoutCreateInfo>(VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO);
    lci.bindingCount = kBindings;
    lci.pBindings = bindings;
    if (auto s = ctx.check(ctx.dfn.vkCreateDescriptorSetLayout(ctx.device, &lci, nullptr, &p.set_layout),
                           "vkCreateDescriptorSetLayout");
        !s)
        return s;
    VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(PushConstants)};
    auto pci = vk::make<VkPipelineLayoutCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO);
    pci.setLayoutCount = 1;
    pci.pSetLayouts = &p.set_layout;
    pci.pushConstantRangeCount = 1;
    pci.pPushConstantRanges = &range;
    if (auto s = ctx.check(ctx.dfn.vkCreatePipelineLayout(ctx.device, &pci, nullptr, &p.layout), "vkCreatePipelineLayout");
        !s)
        return s;
    if (fp64 && !ctx.fp64) return Status::error("vulkan: double-precision shaders need shaderFloat64");
    using namespace shaders;
    if (auto s = fp64 ? make_pipeline(ctx, p, reconstruct_copies_fp64_spv, reconstruct_copies_fp64_spv_size,
                                      "reconstruct_copies_fp64", &p.copies)
                      : make_pipeline(ctx, p, reconstruct_copies_spv, reconstruct_copies_spv_size, "reconstruct_copies",
                                      &p.copies);
        !s)
        return s;
    if (auto s = fp64 ? make_pipeline(ctx, p, gather_vertices_fp64_spv, gather_vertices_fp64_spv_size,
                                      "gather_vertices_fp64", &p.gather)
                      : make_pipeline(ctx, p, gather_vertices_spv, gather_vertices_spv_size, "gather_vertices", &p.gather);
        !s)
        return s;
    return fp64 ? make_pipeline(ctx, p, vertex_normals_fp64_spv, vertex_normals_fp64_spv_size, "vertex_normals_fp64",
                                &p.normals)
                : make_pipeline(ctx, p, vertex_normals_spv, vertex_normals_spv_size, "vertex_normals", &p.normals);
}

void destroy_pipelines(Context& ctx, Pipelines& p) {
    if (ctx.device == VK_NULL_HANDLE) return;
    for (VkPipeline* pl : {&p.copies, &p.gather, &p.normals}) {
        if (*pl != VK_NULL_HANDLE) ctx.dfn.vkDestroyPipeline(ctx.device, *pl, nullptr);
        *pl = VK_NULL_HANDLE;
    }
    if (p.layout != VK_NULL_HANDLE) ctx.dfn.vkDestroyPipelineLayout(ctx.device, p.layout, nullptr);
    if (p.set_layout != VK_NULL_HANDLE) ctx.dfn.vkDestroyDescriptorSetLayout(ctx.device, p.set_layout, nullptr);
    p.layout = VK_NULL_HANDLE;
    p.set_layout = VK_NULL_HANDLE;
}

}  // namespace hm::vk
