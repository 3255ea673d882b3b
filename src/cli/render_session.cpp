// A scene simulated and drawn offscreen (see render_session.hpp).
// Compiled only with the renderer (HM_WITH_VULKAN and HM_BUILD_TOOLS).
#ifdef HM_HAS_RENDER
#include "cli/render_session.hpp"
#include "cli/model_cache.hpp"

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
    if (auto st = s->renderer_->set_mesh(0, m.render.triangles, render::render_vertex_tint(m), render::default_shading(m)); !st) return st;

    // ---- world
    std::string velocity_warning;
    const BodyDesc bd = scene_body_desc(s->scene_, s->sim_, m, &velocity_warning);
    auto make_world = [&](World& w, BodyId& body, SceneActions& actions) -> Status {
        auto b = w.create_body(s->model_, bd);
        if (!b) return b.status();
        body = *b;
        return actions.attach(w, body, m, s->scene_);
    };
    WorldDesc wd;
    wd.gravity = s->sim_.gravity;

    // ---- camera: rest bounds of the render mesh + what the nodes sweep (CPU pre-run)
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
    for (const auto& p : m.render.rest) grow(lo, hi, bd.transform * p);
    if (o.planned_frames > 0) {
        World pre(wd);
        BodyId pb;
        SceneActions pa;
        if (auto st = make_world(pre, pb, pa); !st) return st;
        std::vector<Eigen::Vector3d> x;
        for (int f = 1; f <= o.planned_frames; ++f) {
            pa.apply(pre, pb, f, s->sim_.dt);
            if (!pre.step(s->sim_.dt)) break;  // the real run reports the failure
            pre.node_positions(pb, x);
            for (const auto& p : x) grow(lo, hi, p);
        }
    }
    {
        // A run that blows up (or flies far away) must not shrink the body to a dot:
        // the swept bounds are clipped to the rest bounds grown by twice their size.
        Eigen::Vector3f rlo = Eigen::Vector3f::Constant(1e30f), rhi = Eigen::Vector3f::Constant(-1e30f);
        for (const auto& p : m.render.rest) grow(rlo, rhi, bd.transform * p);
        const Eigen::Vector3f pad = Eigen::Vector3f::Constant(2.f * (rhi - rlo).maxCoeff());
        lo = lo.cwiseMax(rlo - pad);
        hi = hi.cwiseMin(rhi + pad);
    }
    const float aspect = float(o.width) / float(o.height);
    s->camera_ = render::Camera::fit(lo, hi, aspect, 1.12f);
    s->renderer_->set_style(render::style_for_bounds(lo, hi));

    s->world_ = std::make_unique<World>(wd);
    if (o.backend == "vulkan") {
        auto vb = adopt_vulkan_device(s->ctx_->external_device(), VulkanBackendDesc{});
        if (!vb) return vb.status();
        s->vk_backend_ = vb->get();
        s->world_->set_backend(std::move(vb.value()));
    }
    if (auto st = make_world(*s->world_, s->body_, s->actions_); !st) return st;
    if (auto st = s->reconstruct(); !st) return st;
    return s;
}

Status RenderSession::reconstruct() {
    const auto t0 = Clock::now();
    if (vk_backend_) {
        // Asynchronous: the output stays in the backend's buffers; wait for its fence so
        // that the reconstruction is timed on its own (the draw also waits on the timeline).
        if (auto st = world_->reconstruct_model_batch(model_, ReconstructTarget::Render, nullptr); !st) return st;
        auto ob = vk_backend_->output_buffers(*model_, ReconstructTarget::Render);
        if (!ob) return ob.status();
        VkFence fence = reinterpret_cast<VkFence>(ob->fence);
        if (auto st = render::GpuContext::check(
                ctx_->vk.vkWaitForFences(ctx_->device, 1, &fence, VK_TRUE, 60ull * 1000 * 1000 * 1000), "vkWaitForFences");
            !st)
            return st;
    } else {
        if (auto st = world_->render_vertices(body_, host_); !st) return st;
    }
    recon_ms.push_back(ms_since(t0));
    return Status::ok();
}

Status RenderSession::advance() {
    ++frame_;
    actions_.apply(*world_, body_, frame_, sim_.dt);
    const auto t0 = Clock::now();
    if (auto st = world_->step(sim_.dt); !st) return Status::error("frame " + std::to_string(frame_) + ": " + st.message());
    step_ms.push_back(ms_since(t0));
    return reconstruct();
}

void RenderSession::update_shadow() {
    world_->node_positions(body_, nodes_);
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
    for (const auto& p : nodes_) grow(lo, hi, p);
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
        if (auto st = renderer_->set_vertices_device(0, reinterpret_cast<VkBuffer>(ob->positions),
                                                     reinterpret_cast<VkBuffer>(ob->normals), 0);
            !st)
            return st;
        if (ob->timeline_semaphore) {
            wait.semaphore = reinterpret_cast<VkSemaphore>(ob->timeline_semaphore);
            wait.value = ob->timeline_value;
            wait.timeline = true;
            wait.stage = VK_PIPELINE_STAGE_VERTEX_INPUT_BIT;
            wait_ptr = &wait;
        }
    } else {
        if (auto st = renderer_->set_vertices_host(0, host_.positions, host_.normals); !st) return st;
    }
    auto img = target_->render(*renderer_, camera_, wait_ptr);
    if (!img) return img.status();
    draw_ms.push_back(ms_since(t0));
    return img;
}

}  // namespace hm::cli

#endif  // HM_HAS_RENDER
