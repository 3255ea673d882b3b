// The engine owns the Vulkan device; hybridmodal computes on it and the engine's
// renderer binds hybridmodal's output buffer as its vertex buffer (zero copy).
//
// The "engine" here is a tiny entity-component loop plus the tools' renderer
// (src/render: GpuContext = the engine's instance/device/queue, SceneRenderer =
// its mesh pass). What an engine does, in order, every frame:
//   1. physics system: world.step(dt) for all bodies (CPU, reduced solve);
//   2. one reconstruct per model: world.reconstruct_model_batch(model, Render,
//      nullptr, &order) -> the compute passes are submitted on the engine's queue
//      (asynchronous, no read-back);
//   3. render system: for each entity, bind VulkanOutputBuffers::positions/normals
//      at byte offset (index of its body in `order`) * vertices * 12 as vertex
//      buffers; order the draw after the compute with the backend's timeline
//      semaphore (or its fence) — here OffscreenTarget::render waits on it.
// Entities are created and destroyed at runtime; all bodies share one model.
//
//   ecs_vulkan_sample [MESH.node] [OUT.png]
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <hybridmodal/hybridmodal.hpp>
#include <hybridmodal/vulkan_backend.hpp>

#include "render/scene_renderer.hpp"

namespace engine {
using Entity = uint32_t;
struct Transform {  // written by the physics system (the body's floating frame)
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};
struct SpectralBody {  // the only hybridmodal state an entity holds: a handle
    uint64_t body = 0;  ///< hm::BodyId::to_u64()
};
struct MeshRenderer {  // the renderer's state for the entity
    int slot = -1;
};
struct Registry {
    Entity next = 1;
    std::map<Entity, Transform> transforms;
    std::map<Entity, SpectralBody> bodies;
    std::map<Entity, MeshRenderer> meshes;
};
}  // namespace engine

namespace {

int fail(const std::string& what) {
    std::fprintf(stderr, "ecs_vulkan_sample: %s\n", what.c_str());
    return 1;
}

// A bar with a rigid block at one end, free-floating (baked offline in a real game).
hm::Result<hm::Model> bake_bar(const std::string& mesh_path) {
    auto mesh = hm::read_tet_mesh(mesh_path);
    if (!mesh) return hm::Result<hm::Model>::failure(mesh.message());
    Eigen::Vector3d lo = mesh->nodes[0], hi = lo;
    for (const auto& p : mesh->nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    hm::SceneDesc scene;
    scene.materials["rubber"] = hm::Material{3e5, 0.45, 1100};
    scene.materials["steel"] = hm::Material{0, 0, 3000};
    hm::RegionDesc block;
    block.name = "block";
    block.kind = hm::RegionKind::Rigid;
    block.material = "steel";
    block.select.type = hm::RegionSelect::Type::Box;
    block.select.box = hm::Box{lo, Eigen::Vector3d(lo.x() + 0.25 * (hi.x() - lo.x()), hi.y(), hi.z())};
    hm::RegionDesc flesh;
    flesh.name = "flesh";
    flesh.material = "rubber";
    flesh.modes = 24;
    scene.regions = {block, flesh};
    return hm::bake(*mesh, nullptr, scene);
}

}  // namespace

int main(int argc, char** argv) {
    const std::string mesh_path = argc > 1 ? argv[1] : "data/meshes/bar1.node";
    const std::string out_png = argc > 2 ? argv[2] : "ecs_vulkan_sample.png";

    // ---- the engine's device (hybridmodal never creates one here) -----------------------
    auto ctx = hm::render::GpuContext::create({});
    if (!ctx) return fail(ctx.message());
    auto backend = hm::adopt_vulkan_device((*ctx)->external_device());
    if (!backend) return fail(backend.message());
    hm::VulkanBackend* vk_backend = backend->get();

    auto baked = bake_bar(mesh_path);
    if (!baked) return fail(baked.message());
    const auto model = std::make_shared<const hm::Model>(std::move(baked.value()));
    const int vertices = hm::target_vertex_count(*model, hm::ReconstructTarget::Render);

    hm::World world;
    world.set_backend(std::move(backend.value()));  // the world keeps it; vk_backend stays valid

    auto renderer = hm::render::SceneRenderer::create(**ctx);
    if (!renderer) return fail(renderer.message());
    auto& rend = **renderer;
    const auto tint = hm::render::render_vertex_tint(*model);
    auto target = hm::render::OffscreenTarget::create(**ctx, 480, 270);
    if (!target) return fail(target.message());

    engine::Registry reg;
    auto spawn = [&](int k) -> bool {
        hm::BodyDesc d;
        d.transform.translation() = Eigen::Vector3d(-1.0 + 0.45 * (k % 5), 0.6 + 0.1 * (k % 3), -0.3 * (k % 2));
        d.linear_velocity = Eigen::Vector3d(0.2, 1.5, 0);
        d.angular_velocity = Eigen::Vector3d(0.5 * (k % 3), 2.0, 1.0);
        auto id = world.create_body(model, d);
        if (!id) return fail(id.message()) == 0;
        const engine::Entity e = reg.next++;
        reg.bodies[e].body = id->to_u64();
        reg.transforms[e] = {};
        reg.meshes[e].slot = static_cast<int>(e);
        return rend.set_mesh(static_cast<int>(e), model->render.triangles, tint, hm::render::default_shading(*model))
            .is_ok();
    };
    auto despawn = [&](engine::Entity e) {
        if (auto st = world.destroy_body(hm::BodyId::from_u64(reg.bodies[e].body)); !st)
            std::fprintf(stderr, "despawn: %s\n", st.message().c_str());
        rend.remove_mesh(reg.meshes[e].slot);
        reg.bodies.erase(e);
        reg.transforms.erase(e);
        reg.meshes.erase(e);
    };

    const double dt = 1.0 / 60;
    int spawned = 0;
    for (int frame = 0; frame < 90; ++frame) {
        if (frame % 12 == 0 && !spawn(spawned++)) return 1;
        if (frame % 40 == 39) despawn(reg.bodies.begin()->first);

        // 1. physics system
        if (auto st = world.step(dt); !st) return fail(st.message());
        for (auto& [e, sb] : reg.bodies)
            if (auto f = world.frame(hm::BodyId::from_u64(sb.body))) reg.transforms[e] = {f->position, f->orientation};

        // 2. one compute batch per model, on the engine's queue, no read-back
        std::vector<hm::BodyId> order;
        if (auto st = world.reconstruct_model_batch(model, hm::ReconstructTarget::Render, nullptr, &order); !st)
            return fail(st.message());
        auto out = vk_backend->output_buffers(*model, hm::ReconstructTarget::Render);
        if (!out) return fail(out.message());

        // 3. render system: bind each entity's slice of the output buffer as its vertex buffer
        rend.begin_frame(0);
        Eigen::Vector3f lo(-2, -0.2f, -1.5f), hi(2, 1.5f, 1.5f);
        for (const auto& [e, mr] : reg.meshes) {
            const uint64_t handle = reg.bodies[e].body;
            size_t b = 0;
            while (b < order.size() && order[b].to_u64() != handle) ++b;
            if (b == order.size()) return fail("entity without a reconstructed body");
            const VkDeviceSize offset = VkDeviceSize(b) * VkDeviceSize(vertices) * 12;
            auto st = rend.set_vertices_device(mr.slot, reinterpret_cast<VkBuffer>(out->positions),
                                               reinterpret_cast<VkBuffer>(out->normals), offset);
            if (!st) return fail(st.message());
        }
        rend.set_style(hm::render::style_for_bounds(lo, hi, 0.4f));
        const auto cam = hm::render::Camera::fit(lo, hi, 480.f / 270.f);
        hm::render::SubmitWait wait;
        const hm::render::SubmitWait* wp = nullptr;
        if (out->timeline_semaphore) {  // the draw waits for the compute on the GPU, no host stall
            wait.semaphore = reinterpret_cast<VkSemaphore>(out->timeline_semaphore);
            wait.value = out->timeline_value;
            wp = &wait;
        } else if (auto st = vk_backend->wait_idle(); !st) {
            return fail(st.message());
        }
        auto img = (*target)->render(rend, cam, wp);
        if (!img) return fail(img.message());
        if (frame == 89)
            if (auto st = hm::render::write_png(out_png, *img); !st) return fail(st.message());
    }
    std::printf("ecs_vulkan_sample: %zu live bodies sharing one model on '%s', drawn from the compute output buffer; "
                "wrote %s\n",
                reg.bodies.size(), vk_backend->device_info().name.c_str(), out_png.c_str());
    return 0;
}
