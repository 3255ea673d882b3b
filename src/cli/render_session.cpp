// A scene simulated and drawn offscreen (see render_session.hpp).
// Compiled only with the renderer (HM_WITH_VULKAN and HM_BUILD_TOOLS).
#ifdef HM_HAS_RENDER
#include "cli/render_session.hpp"
#include "cli/model_cache.hpp"
#include "render/collider_mesh.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace hm::cli {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

void grow(Eigen::Vector3f& lo, Eigen::Vector3f& hi, const Eigen::Vector3d& p) {
    if (!p.allFinite()) return;
    lo = lo.cwiseMin(p.cast<float>());
    hi = hi.cwiseMax(p.cast<float>());
}

}  // namespace

Result<ModelPtr> RenderSession::bake(const SceneDesc& scene, int mode_cap) {
    SceneDesc s = scene;
    if (mode_cap > 0)
        for (auto& r : s.regions)
            if (r.kind == RegionKind::Deformable) {
                if (r.all_modes || r.modes > mode_cap) r.modes = mode_cap;
                r.all_modes = false;
            }
    auto m = bake_scene_cached(s);  // baked on first use, then from the cache
    if (!m) return m.status();
    return ModelPtr(std::make_shared<const Model>(std::move(m.value())));
}

RenderSession::~RenderSession() {
    if (ctx_) ctx_->wait_idle();
    world_.reset();  // the adopted backend first
    target_.reset();
    renderer_.reset();
}

Result<std::unique_ptr<RenderSession>> RenderSession::create(const RenderSessionOptions& o) {
    if (o.width <= 0 || o.height <= 0)
        return Status::error("--width and --height must be positive (got " + std::to_string(o.width) + "x" +
                             std::to_string(o.height) + ")");
    if (o.backend != "vulkan" && o.backend != "cpu") return Status::error("--backend must be cpu or vulkan");
    if (o.samples != 1 && o.samples != 2 && o.samples != 4 && o.samples != 8)
        return Status::error("--msaa must be 1, 2, 4 or 8");
    std::unique_ptr<RenderSession> s(new RenderSession());
    auto sc = load_scene(o.scene);
    if (!sc) return sc.status();
    s->scene_ = std::move(sc.value());
    s->sim_ = s->scene_.simulation;
    if (o.model) {
        s->model_ = o.model;
    } else if (!o.model_path.empty()) {
        auto m = load_model(o.model_path);
        if (!m) return m.status();
        s->model_ = std::make_shared<const Model>(std::move(m.value()));
    } else {
        auto m = bake(s->scene_, o.mode_cap);
        if (!m) return m.status();
        s->model_ = *m;
    }
    const Model& m = *s->model_;
    if (auto st = check_model_matches(m, s->scene_); !st)
        return Status::error("the model does not match " + o.scene + ": " + st.message());
    if (m.render.rest.empty() || m.render.triangles.empty()) return Status::error("the model has no render mesh");

    // ---- device, renderer, target
    render::GpuContextDesc cd;
    cd.validation = o.validation;
    cd.device_index = o.device_index;
    auto ctx = render::GpuContext::create(cd);
    if (!ctx) return ctx.status();
    s->ctx_ = std::move(ctx.value());
    render::SceneRendererDesc rd;
    rd.color_format = VK_FORMAT_R8G8B8A8_SRGB;
    rd.samples = static_cast<VkSampleCountFlagBits>(o.samples);
    rd.frames_in_flight = 1;
    auto r = render::SceneRenderer::create(*s->ctx_, rd);
    if (!r) return r.status();
    s->renderer_ = std::move(r.value());
    auto t = render::OffscreenTarget::create(*s->ctx_, o.width, o.height, rd.color_format);
    if (!t) return t.status();
    s->target_ = std::move(t.value());
    // One mesh slot per body (instance order).
    const std::vector<InitialState> instances = scene_instances(s->scene_);
    for (size_t b = 0; b < instances.size(); ++b)
        if (auto st = s->renderer_->set_mesh(static_cast<int>(b), m.render.triangles, render::render_vertex_tint(m),
                                             render::default_shading(m));
            !st)
            return st;

    // ---- world: the scene's colliders, one body per instance, the actions on body 0
    auto make_world = [&](World& w, std::vector<BodyId>& bodies, SceneActions& actions) -> Status {
        if (auto cs = add_scene_colliders(w, s->scene_); !cs) return cs.status();
        auto bs = create_scene_bodies(w, s->model_, s->scene_, s->sim_);
        if (!bs) return bs.status();
        bodies = std::move(bs.value());
        return actions.attach(w, bodies[0], m, s->scene_);
    };
    WorldDesc wd;
    wd.gravity = s->sim_.gravity;

    // ---- camera: rest bounds of the render mesh (every instance's placement) + what the
    // nodes sweep (CPU pre-run)
    Eigen::Vector3f rlo = Eigen::Vector3f::Constant(1e30f), rhi = Eigen::Vector3f::Constant(-1e30f);
    for (const auto& in : instances) {
        const BodyDesc bd = scene_body_desc(in, s->sim_, m, nullptr);
        for (const auto& p : m.render.rest) grow(rlo, rhi, bd.transform * p);
    }
    Eigen::Vector3f lo = rlo, hi = rhi;
    // Per node of body 0 (the one the actions drive): the bounds it sweeps, for the close-up.
    std::vector<Eigen::Vector3f> nlo, nhi;
    std::vector<int> driven;
    if (o.planned_frames > 0) {
        World pre(wd);
        std::vector<BodyId> pb;
        SceneActions pa;
        if (auto st = make_world(pre, pb, pa); !st) return st;
        driven = pa.driven_nodes(m);
        std::vector<Eigen::Vector3d> x;
        if (auto st = pre.node_positions(pb[0], x); !st) return st;
        nlo.assign(x.size(), Eigen::Vector3f::Constant(1e30f));
        nhi.assign(x.size(), Eigen::Vector3f::Constant(-1e30f));
        auto sweep = [&](const std::vector<Eigen::Vector3d>& body0) {
            for (size_t i = 0; i < body0.size() && i < nlo.size(); ++i) grow(nlo[i], nhi[i], body0[i]);
        };
        sweep(x);
        for (int f = 1; f <= o.planned_frames; ++f) {
            if (!pa.apply(pre, pb[0], f, s->sim_.dt)) break;  // the real run reports the failure
            if (!pre.step(s->sim_.dt)) break;  // the real run reports the failure
            for (const BodyId b : pb) {
                if (auto st = pre.node_positions(b, x); !st) return st;
                for (const auto& p : x) grow(lo, hi, p);
                if (b == pb[0]) sweep(x);
            }
        }
    }
    {
        // A run that blows up (or flies far away) must not shrink the body to a dot:
        // the swept bounds are clipped to the rest bounds grown by twice their size.
        const Eigen::Vector3f pad = Eigen::Vector3f::Constant(2.f * (rhi - rlo).maxCoeff());
        lo = lo.cwiseMax(rlo - pad);
        hi = hi.cwiseMin(rhi + pad);
    }
    // Close-up: what the actions move directly (the regions they turn, the nodes they drag),
    // over the bounds it sweeps. When that is small (under 40 % of the scene's largest side:
    // jaws opening on a dragon) the camera frames it, with a margin of a tenth of its size,
    // instead of the whole scene.
    Eigen::Vector3f flo = Eigen::Vector3f::Constant(1e30f), fhi = Eigen::Vector3f::Constant(-1e30f);
    for (const int n : driven)
        if (size_t(n) < nlo.size()) flo = flo.cwiseMin(nlo[size_t(n)]), fhi = fhi.cwiseMax(nhi[size_t(n)]);
    flo = flo.cwiseMax(lo), fhi = fhi.cwiseMin(hi);
    s->close_up_ = flo.x() <= fhi.x() && (fhi - flo).maxCoeff() < 0.4f * (hi - lo).maxCoeff();
    const float aspect = float(o.width) / float(o.height);
    if (s->close_up_) {
        const Eigen::Vector3f margin = Eigen::Vector3f::Constant(0.1f * (fhi - flo).maxCoeff());
        s->camera_ = render::Camera::fit((flo - margin).cwiseMax(lo), (fhi + margin).cwiseMin(hi), aspect, 1.12f);
        // near / far for the whole scene, which now extends past the fitted box
        const render::Camera whole = render::Camera::fit(lo, hi, aspect, 1.12f);
        s->camera_.near_plane = 0.01f * (s->camera_.eye - s->camera_.target).norm();
        s->camera_.far_plane = std::max(s->camera_.far_plane, whole.far_plane + (s->camera_.eye - whole.eye).norm());
    } else {
        s->camera_ = render::Camera::fit(lo, hi, aspect, 1.12f);
    }
    s->renderer_->set_style(render::style_for_bounds(lo, hi));

    // ---- colliders: the ground grid on an upward plane, meshes for the others
    {
        auto dc = render::add_collider_meshes(*s->renderer_, s->scene_.colliders, lo, hi, kColliderSlot);
        if (!dc) return dc.status();
        s->colliders_ = std::move(dc.value());
    }

    s->world_ = std::make_unique<World>(wd);
    if (o.backend == "vulkan") {
        auto vb = adopt_vulkan_device(s->ctx_->external_device(), VulkanBackendDesc{});
        if (!vb) return vb.status();
        s->vk_backend_ = vb->get();
        s->world_->set_backend(std::move(vb.value()));
    }
    if (auto st = make_world(*s->world_, s->bodies_, s->actions_); !st) return st;
    s->body_ = s->bodies_[0];
    s->host_.resize(s->bodies_.size());
    if (auto st = s->reconstruct(); !st) return st;
    return s;
}

Status RenderSession::reconstruct() {
    const auto t0 = Clock::now();
    if (vk_backend_) {
        // Asynchronous: the output stays in the backend's buffers; wait for its fence so
        // that the reconstruction is timed on its own (the draw also waits on the timeline).
        if (auto st = world_->reconstruct_model_batch(model_, ReconstructTarget::Render, nullptr, &batch_order_); !st)
            return st;
        auto ob = vk_backend_->output_buffers(*model_, ReconstructTarget::Render);
        if (!ob) return ob.status();
        VkFence fence = reinterpret_cast<VkFence>(ob->fence);
        if (auto st = render::GpuContext::check(
                ctx_->vk.vkWaitForFences(ctx_->device, 1, &fence, VK_TRUE, 60ull * 1000 * 1000 * 1000), "vkWaitForFences");
            !st)
            return st;
    } else {
        for (size_t b = 0; b < bodies_.size(); ++b)
            if (auto st = world_->render_vertices(bodies_[b], host_[b]); !st) return st;
    }
    recon_ms.push_back(ms_since(t0));
    return Status::ok();
}

Status RenderSession::advance() {
    ++frame_;
    if (auto st = actions_.apply(*world_, body_, frame_, sim_.dt); !st) return st;
    const auto t0 = Clock::now();
    if (auto st = world_->step(sim_.dt); !st) return Status::error("frame " + std::to_string(frame_) + ": " + st.message());
    step_ms.push_back(ms_since(t0));
    return reconstruct();
}

void RenderSession::update_shadow() {
    // One blob shadow under the bounds of all bodies.
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
    for (const BodyId b : bodies_) {
        if (!world_->node_positions(b, nodes_)) return;  // keep the last shadow bounds
        for (const auto& p : nodes_) grow(lo, hi, p);
    }
    if (!(lo.x() <= hi.x())) return;
    renderer_->style().shadow_from_bounds(lo, hi);
}

Result<render::Image> RenderSession::draw() {
    const auto t0 = Clock::now();
    update_shadow();
    renderer_->begin_frame(0);
    render::SubmitWait wait;
    const render::SubmitWait* wait_ptr = nullptr;
    if (vk_backend_) {
        auto ob = vk_backend_->output_buffers(*model_, ReconstructTarget::Render);
        if (!ob) return ob.status();
        // Slot b draws body b: its range of the batch output (batch order from the reconstruct).
        for (size_t b = 0; b < bodies_.size(); ++b) {
            const auto it = std::find(batch_order_.begin(), batch_order_.end(), bodies_[b]);
            if (it == batch_order_.end())
                return Status::error("render: body " + std::to_string(b) + " missing from the reconstruct batch");
            const VkDeviceSize offset = VkDeviceSize(it - batch_order_.begin()) * VkDeviceSize(ob->vertices) * 12;
            if (auto st = renderer_->set_vertices_device(static_cast<int>(b), reinterpret_cast<VkBuffer>(ob->positions),
                                                         reinterpret_cast<VkBuffer>(ob->normals), offset);
                !st)
                return st;
        }
        if (ob->timeline_semaphore) {
            wait.semaphore = reinterpret_cast<VkSemaphore>(ob->timeline_semaphore);
            wait.value = ob->timeline_value;
            wait.timeline = true;
            wait.stage = VK_PIPELINE_STAGE_VERTEX_INPUT_BIT;
            wait_ptr = &wait;
        }
    } else {
        for (size_t b = 0; b < bodies_.size(); ++b)
            if (auto st = renderer_->set_vertices_host(static_cast<int>(b), host_[b].positions, host_[b].normals); !st)
                return st;
    }
    for (const auto& c : colliders_)
        if (auto st = renderer_->set_vertices_host(c.slot, c.positions, {}); !st) return st;
    auto img = target_->render(*renderer_, camera_, wait_ptr);
    if (!img) return img.status();
    draw_ms.push_back(ms_since(t0));
    return img;
}

}  // namespace hm::cli

#endif  // HM_HAS_RENDER
