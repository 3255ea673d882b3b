// `hybridmodal view`: set-up, the frame loop and an ordered teardown.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "backend/vulkan/vk_struct.hpp"
#include "viewer/viewer_state.hpp"

namespace hm::viewer {
namespace {

using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

void ema(double& avg, double x, double k = 0.1) { avg = avg == 0 ? x : avg + k * (x - avg); }

}  // namespace

ViewerApp::~ViewerApp() { shutdown(); }

Status ViewerApp::set_mesh_from_model() {
    const Model& m = *sim->model();
    // Slot 0: the body; slots 1..: the other instances (the same model).
    const int bodies = 1 + static_cast<int>(sim->other_bodies().size());
    for (int b = 0; b < bodies; ++b)
        if (auto st = renderer->set_mesh(b, m.render.triangles, render::render_vertex_tint(m), render::default_shading(m));
            !st)
            return st;
    other_host_vertices.resize(sim->other_bodies().size());
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
    std::vector<Eigen::Vector3d> x;
    std::vector<BodyId> all{sim->body()};
    all.insert(all.end(), sim->other_bodies().begin(), sim->other_bodies().end());
    for (const BodyId b : all) {
        if (auto st = sim->world().node_positions(b, x); !st) return st;
        for (const auto& p : x) {
            lo = lo.cwiseMin(p.cast<float>());
            hi = hi.cwiseMax(p.cast<float>());
        }
    }
    // The ground: an anchored body swings below its rest shape (it hangs, it is dragged
    // down), so its ground lies well below (0.8 of the size); a free body's just under it.
    renderer->set_style(render::style_for_bounds(lo, hi, m.floating ? 0.02f : 0.8f));
    // Colliders: the first upward plane carries the ground grid, the others are meshes.
    for (const auto& c : drawn_colliders) renderer->remove_mesh(c.slot);
    auto dc = render::add_collider_meshes(*renderer, sim->scene().colliders, lo, hi, kColliderSlot);
    if (!dc) return dc.status();
    drawn_colliders = std::move(dc.value());
    return Status::ok();
}

Status ViewerApp::init() {
    soft_drag = opt.soft;
    // Script first: a bad line fails before any window opens.
    if (!opt.script.empty() || !opt.script_inline.empty()) {
        auto s = opt.script.empty() ? parse_script(opt.script_inline, "--script-inline") : load_script(opt.script);
        if (!s) return s.status();
        script.emplace(std::move(s.value()));
    }
    if (opt.backend != "vulkan" && opt.backend != "cpu") return Status::error("--backend must be cpu or vulkan");
    // Scene + bake (CPU backend until the device exists).
    auto s = ViewerSim::create(opt.scene, opt.model, nullptr);
    if (!s) return s.status();
    sim = std::move(s.value());

    auto w = Window::create(opt.width, opt.height, "hybridmodal view - " + opt.scene);
    if (!w) return w.status();
    window = std::move(w.value());
    install_glfw_callbacks(window->handle(), &events, &resized);

    render::GpuContextDesc cd;
    cd.validation = opt.validation;
    cd.device_index = opt.device;
    cd.instance_extensions = Window::required_instance_extensions();
    cd.device_extensions = {VK_KHR_SWAPCHAIN_EXTENSION_NAME};
    cd.can_present = &glfw_can_present;
    auto c = render::GpuContext::create(cd);
    if (!c) return c.status();
    ctx = std::move(c.value());

    auto sc = Swapchain::create(*ctx, *window);
    if (!sc) return sc.status();
    swapchain = std::move(sc.value());

    render::SceneRendererDesc rd;
    rd.color_format = swapchain->format();
    rd.frames_in_flight = kFrames;
    auto r = render::SceneRenderer::create(*ctx, rd);
    if (!r) return r.status();
    renderer = std::move(r.value());
    readback = std::make_unique<Readback>(*ctx);

    if (opt.backend == "vulkan") {
        auto b = adopt_vulkan_device(ctx->external_device());
        if (!b) return Status::error("vulkan backend: " + b.message());
        vk_backend = b->get();
        sim->world().set_backend(std::move(b.value()));
    }
    if (auto st = set_mesh_from_model(); !st) return st;

    // Frames in flight: command buffers, fences (signalled: the first wait passes), semaphores.
    auto pci = vk::make<VkCommandPoolCreateInfo>(VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO);
    pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pci.queueFamilyIndex = ctx->queue_family;
    if (auto st = render::GpuContext::check(ctx->vk.vkCreateCommandPool(ctx->device, &pci, nullptr, &pool), "vkCreateCommandPool"); !st)
        return st;
    auto ai = vk::make<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
    ai.commandPool = pool;
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = kFrames;
    if (auto st = render::GpuContext::check(ctx->vk.vkAllocateCommandBuffers(ctx->device, &ai, cmd), "vkAllocateCommandBuffers"); !st)
        return st;
    for (uint32_t i = 0; i < kFrames; ++i) {
        auto fi = vk::make<VkFenceCreateInfo>(VK_STRUCTURE_TYPE_FENCE_CREATE_INFO);
        fi.flags = VK_FENCE_CREATE_SIGNALED_BIT;
        if (auto st = render::GpuContext::check(ctx->vk.vkCreateFence(ctx->device, &fi, nullptr, &fence[i]), "vkCreateFence"); !st)
            return st;
        auto si = vk::make<VkSemaphoreCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO);
        if (auto st = render::GpuContext::check(ctx->vk.vkCreateSemaphore(ctx->device, &si, nullptr, &acquired[i]), "vkCreateSemaphore"); !st)
            return st;
    }
    if (ctx->timeline_semaphores) {
        auto ti = vk::make<VkSemaphoreTypeCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_TYPE_CREATE_INFO);
        ti.semaphoreType = VK_SEMAPHORE_TYPE_TIMELINE;
        auto si = vk::make<VkSemaphoreCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO);
        si.pNext = &ti;
        if (auto st = render::GpuContext::check(ctx->vk.vkCreateSemaphore(ctx->device, &si, nullptr, &render_timeline), "vkCreateSemaphore");
            !st)
            return st;
    }

    // Camera on the rest bounds.
    const Model& m = *sim->model();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
    std::vector<Eigen::Vector3d> x;
    if (auto st = sim->world().node_positions(sim->body(), x); !st) return st;
    for (const auto& p : x) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    camera.fov_y = 0.70;
    follow = m.floating;
    camera.frame_box(lo, hi);
    return Status::ok();
}

void ViewerApp::follow_body() {
    // A free body: the camera target moves with its centre of mass (F toggles). Not while a
    // drag holds it: the drag target is the mouse ray on a plane seen by this camera, so a
    // camera moving with the body would move the target with it, and the body would run away
    // from the mouse (and be thrown too hard). After the release it follows the flight again.
    auto fr = sim->world().frame(sim->body());
    if (!fr || !fr->floating) return;
    if (follow && have_com && mouse != Mouse::Drag) camera.target += fr->position - last_com;
    last_com = fr->position;
    have_com = true;
}

void ViewerApp::update_shadow() {
    // The blob shadow follows the body (node positions: cheap next to a step).
    std::vector<Eigen::Vector3d> x;
    if (!sim->world().node_positions(sim->body(), x) || x.empty()) return;
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
    for (const auto& p : x) {
        lo = lo.cwiseMin(p.cast<float>());
        hi = hi.cwiseMax(p.cast<float>());
    }
    renderer->style().shadow_from_bounds(lo, hi);
}

Status ViewerApp::simulate(double real_dt) {
    const double h = sim->dt();
    int steps = 0;
    if (!paused) {
        if (opt.steps_per_frame >= 0) {
            steps = opt.steps_per_frame;
        } else {
            accumulator += std::min(real_dt, 0.25);
            steps = static_cast<int>(std::floor(accumulator / h));
            if (steps > opt.max_steps_per_frame) {  // cannot keep up: drop the rest (slow motion)
                steps = opt.max_steps_per_frame;
                accumulator = 0;
            } else {
                accumulator -= steps * h;
            }
        }
    }
    if (single_step) steps += 1, single_step = false;
    if (steps == 0) return Status::ok();
    sim->spread_drag(steps);  // a hard drag moves its node at the mouse's speed in each of them
    const auto t0 = Clock::now();
    for (int i = 0; i < steps; ++i) {
        if (auto st = sim->step(); !st) {
            paused = true;
            step_error = st.message();
            flash("step failed: " + st.message() + " (paused; R resets)");
            std::cerr << "hybridmodal view: step failed at t = " << sim->time() << " s: " << st.message() << "\n";
            break;
        }
    }
    const double ms = ms_between(t0, Clock::now()) / steps;
    ema(timing.step_ms, ms);
    timing.sum_step += ms * steps;
    timing.steps += steps;
    return Status::ok();
}

Status ViewerApp::draw_frame() {
    const std::vector<std::string>& screenshots = pending_shots;
    const auto t_wait = Clock::now();
    auto& d = ctx->vk;
    d.vkWaitForFences(ctx->device, 1, &fence[fif], VK_TRUE, UINT64_MAX);
    uint32_t image = 0;
    VkResult ar = swapchain->acquire(acquired[fif], image);
    if (ar == VK_ERROR_OUT_OF_DATE_KHR) return swapchain->recreate();  // nothing drawn this time
    if (ar != VK_SUCCESS && ar != VK_SUBOPTIMAL_KHR) return render::GpuContext::check(ar, "vkAcquireNextImageKHR");
    d.vkResetFences(ctx->device, 1, &fence[fif]);
    ema(timing.wait_ms, ms_between(t_wait, Clock::now()));

    // Reconstruct: on the GPU into the backend's buffers (drawn in place), or on the CPU.
    const auto t_recon = Clock::now();
    renderer->begin_frame(fif);
    VkSemaphore compute_sem = VK_NULL_HANDLE;
    uint64_t compute_value = 0;
    if (vk_backend) {
        // The previous frame read the buffers this reconstruct rewrites.
        if (render_timeline) {
            if (render_value > 0)
                vk_backend->wait_before_next_submit(reinterpret_cast<uint64_t>(render_timeline), render_value);
        } else {
            ctx->wait_idle();  // no timeline semaphores: the host waits for the frames in flight
        }
        if (auto st = sim->world().reconstruct_model_batch(sim->model(), ReconstructTarget::Render, nullptr, &batch_order);
            !st)
            return st;
        auto ob = vk_backend->output_buffers(*sim->model(), ReconstructTarget::Render);
        if (!ob) return ob.status();
        // Slot b draws body b (0: the body, 1..: the other instances): its range of the batch.
        const auto& others = sim->other_bodies();
        for (size_t b = 0; b <= others.size(); ++b) {
            const BodyId id = b == 0 ? sim->body() : others[b - 1];
            const auto it = std::find(batch_order.begin(), batch_order.end(), id);
            if (it == batch_order.end()) return Status::error("view: a body is missing from the reconstruct batch");
            const VkDeviceSize offset = VkDeviceSize(it - batch_order.begin()) * VkDeviceSize(ob->vertices) * 12;
            if (auto st = renderer->set_vertices_device(static_cast<int>(b), reinterpret_cast<VkBuffer>(ob->positions),
                                                        reinterpret_cast<VkBuffer>(ob->normals), offset);
                !st)
                return st;
        }
        if (ob->timeline_semaphore) {
            compute_sem = reinterpret_cast<VkSemaphore>(ob->timeline_semaphore);
            compute_value = ob->timeline_value;
        } else {
            const VkFence f = reinterpret_cast<VkFence>(ob->fence);
            d.vkWaitForFences(ctx->device, 1, &f, VK_TRUE, UINT64_MAX);
        }
    } else {
        if (auto st = sim->world().render_vertices(sim->body(), host_vertices); !st) return st;
        if (auto st = renderer->set_vertices_host(0, host_vertices.positions, host_vertices.normals); !st) return st;
        const auto& others = sim->other_bodies();
        for (size_t b = 0; b < others.size(); ++b) {
            if (auto st = sim->world().render_vertices(others[b], other_host_vertices[b]); !st) return st;
            if (auto st = renderer->set_vertices_host(static_cast<int>(b + 1), other_host_vertices[b].positions,
                                                      other_host_vertices[b].normals);
                !st)
                return st;
        }
    }
    for (const auto& c : drawn_colliders)
        if (auto st = renderer->set_vertices_host(c.slot, c.positions, {}); !st) return st;
    const double recon_ms = ms_between(t_recon, Clock::now());
    ema(timing.recon_ms, recon_ms);
    timing.sum_recon += recon_ms;

    const auto t_draw = Clock::now();
    update_shadow();
    build_overlay();
    if (auto st = renderer->set_overlay(overlay.triangles()); !st) return st;
    const bool shot = !screenshots.empty() && swapchain->can_read_back();
    VkCommandBuffer cb = cmd[fif];
    d.vkResetCommandBuffer(cb, 0);
    auto bi = vk::make<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    d.vkBeginCommandBuffer(cb, &bi);
    render::RenderTarget target;
    target.color_image = swapchain->image(image);
    target.color_view = swapchain->view(image);
    target.extent = swapchain->extent();
    target.initial_layout = VK_IMAGE_LAYOUT_UNDEFINED;
    target.initial_stage = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
    if (shot) {
        target.final_layout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
        target.final_stage = VK_PIPELINE_STAGE_TRANSFER_BIT;
        target.final_access = VK_ACCESS_TRANSFER_READ_BIT;
    } else {
        target.final_layout = VK_IMAGE_LAYOUT_PRESENT_SRC_KHR;
        target.final_stage = VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT;
        target.final_access = 0;
    }
    if (auto st = renderer->record(cb, target, camera.render_camera()); !st) return st;
    if (shot)
        if (auto st = readback->record(cb, target.color_image, target.extent); !st) return st;
    d.vkEndCommandBuffer(cb);

    VkSemaphore waits[2] = {acquired[fif], compute_sem};
    VkPipelineStageFlags stages[2] = {VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT, VK_PIPELINE_STAGE_VERTEX_INPUT_BIT};
    uint64_t wait_values[2] = {0, compute_value};
    VkSemaphore signals[2] = {swapchain->render_finished(image), render_timeline};
    const uint64_t next_value = render_value + 1;
    uint64_t signal_values[2] = {0, next_value};
    auto si = vk::make<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
    si.waitSemaphoreCount = compute_sem ? 2 : 1;
    si.pWaitSemaphores = waits;
    si.pWaitDstStageMask = stages;
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cb;
    si.signalSemaphoreCount = render_timeline ? 2 : 1;
    si.pSignalSemaphores = signals;
    auto tsi = vk::make<VkTimelineSemaphoreSubmitInfo>(VK_STRUCTURE_TYPE_TIMELINE_SEMAPHORE_SUBMIT_INFO);
    if (render_timeline || compute_sem) {
        tsi.waitSemaphoreValueCount = si.waitSemaphoreCount;
        tsi.pWaitSemaphoreValues = wait_values;
        tsi.signalSemaphoreValueCount = si.signalSemaphoreCount;
        tsi.pSignalSemaphoreValues = signal_values;
        si.pNext = &tsi;
    }
    if (auto st = render::GpuContext::check(ctx->submit(si, fence[fif]), "vkQueueSubmit"); !st) return st;
    if (render_timeline) render_value = next_value;
    frame_render_value[fif] = render_value;
    const VkResult pr = swapchain->present(image);
    const double draw_ms = ms_between(t_draw, Clock::now());
    ema(timing.draw_ms, draw_ms);
    timing.sum_draw += draw_ms;
    ++frames_drawn;

    if (shot) {
        d.vkWaitForFences(ctx->device, 1, &fence[fif], VK_TRUE, UINT64_MAX);
        const render::Image img = readback->read(swapchain->format());
        for (const auto& path : screenshots) {
            if (auto st = render::write_png(path, img); !st) return st;
            screenshots_written.push_back(path);
        }
        pending_shots.clear();
    } else if (!screenshots.empty()) {
        return Status::error("screenshot: the swapchain images cannot be read back (no TRANSFER_SRC usage)");
    }
    fif = (fif + 1) % kFrames;
    if (pr == VK_ERROR_OUT_OF_DATE_KHR || pr == VK_SUBOPTIMAL_KHR || resized) {
        resized = false;
        return swapchain->recreate();
    }
    if (pr != VK_SUCCESS) return render::GpuContext::check(pr, "vkQueuePresentKHR");
    return Status::ok();
}

Status ViewerApp::run() {
    auto last = Clock::now();
    const auto start = last;
    fps_since = last;
    int fps_frames = 0;
    while (!quit) {
        glfwPollEvents();
        if (window->should_close()) break;
        ScriptRequests req;
        if (script) {
            const VkExtent2D e = swapchain->extent();
            script->tick(e.width, e.height, sim->baking(), events, req);
            if (req.quit) quit = true;
            if (req.resize_width > 0) glfwSetWindowSize(window->handle(), req.resize_width, req.resize_height);
        }
        while (!events.empty()) {
            const InputEvent e = events.front();
            events.pop_front();
            handle_event(e);
        }
        if (resized) {
            resized = false;
            if (auto st = swapchain->recreate(); !st) return st;
        }
        // A finished rebake: swap the body (GPU data of the old model released first).
        auto swapped = sim->poll_rebake([this](const ModelPtr& old) {
            ctx->wait_idle();
            if (vk_backend) vk_backend->release_model(*old);
        });
        if (!swapped) {
            flash(swapped.message());
            bake_note.clear();
        } else if (*swapped) {
            bake_note.clear();
            if (auto st = set_mesh_from_model(); !st) return st;
            flash("now " + std::to_string(sim->deformable_modes()) + " deformable modes");
        }
        const auto now = Clock::now();
        const double real_dt = std::chrono::duration<double>(now - last).count();
        last = now;
        // FPS over the last ~0.5 s of frames.
        ++fps_frames;
        if (const double span = std::chrono::duration<double>(now - fps_since).count(); span >= 0.5) {
            timing.fps = fps_frames / span;
            fps_frames = 0;
            fps_since = now;
        }
        if (auto st = simulate(real_dt); !st) return st;
        follow_body();
        pending_shots.insert(pending_shots.end(), req.screenshots.begin(), req.screenshots.end());
        if (auto st = draw_frame(); !st) return st;
        if (opt.frames > 0 && frames_drawn >= opt.frames) quit = true;
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    timing.fps = seconds > 0 ? frames_drawn / seconds : 0;  // the mean over the run, for the summary
    return Status::ok();
}

void ViewerApp::shutdown() {
    if (shut) return;
    shut = true;
    if (ctx) {
        ctx->wait_idle();
        auto& d = ctx->vk;
        readback.reset();
        renderer.reset();
        // The world's VulkanBackend lives on ctx's device: back to the CPU backend first.
        if (sim) sim->world().set_backend(make_cpu_backend());
        vk_backend = nullptr;
        for (uint32_t i = 0; i < kFrames; ++i) {
            if (fence[i]) d.vkDestroyFence(ctx->device, fence[i], nullptr);
            if (acquired[i]) d.vkDestroySemaphore(ctx->device, acquired[i], nullptr);
            fence[i] = VK_NULL_HANDLE;
            acquired[i] = VK_NULL_HANDLE;
        }
        if (render_timeline) d.vkDestroySemaphore(ctx->device, render_timeline, nullptr);
        render_timeline = VK_NULL_HANDLE;
        if (pool) d.vkDestroyCommandPool(ctx->device, pool, nullptr);
        pool = VK_NULL_HANDLE;
        swapchain.reset();  // swapchain, then the surface
        // The device goes first so that what validation says about it (leaks) is counted;
        // ~GpuContext skips a null device and destroys the messenger and the instance.
        ctx->wait_idle();
        d.vkDestroyDevice(ctx->device, nullptr);
        ctx->device = VK_NULL_HANDLE;
        validation_messages = ctx->validation_messages();
        ctx.reset();
    }
    sim.reset();
    window.reset();  // glfwTerminate
}

const char* controls_text() {
    return "left-drag body    drag a node (S: hard/soft)\n"
           "left-drag empty   orbit    middle-drag  orbit\n"
           "shift+drag        pan      scroll       zoom\n"
           "right-drag rigid  twist it about the view axis\n"
           "space pause   N step   R reset   W warping\n"
           "A scene actions   C frame the body\n"
           "F camera follows a free body\n"
           "+ / -  more / fewer modes (background rebake)\n"
           "H help   Esc / Q quit";
}

int run_view(const ViewOptions& o) {
    ViewerApp app(o);
    Status st = app.init();
    if (st) st = app.run();
    if (!st) {
        std::cerr << "hybridmodal view: " << st.message() << "\n";
        app.shutdown();
        return 1;
    }
    const std::string backend = app.vk_backend ? "vulkan" : "cpu";
    const std::string device = app.ctx ? app.ctx->properties.deviceName : "";
    const int modes = app.sim->deformable_modes();
    const int constraints = app.sim->constraints_created();
    const int rebakes = app.sim->rebakes();
    const VkExtent2D extent = app.swapchain->extent();
    // Body 0 at the end: its floating frame (free bodies) and its lowest node's y.
    nlohmann::json body = nlohmann::json::object();
    if (auto fr = app.sim->world().frame(app.sim->body()); fr && fr->floating) {
        body["position"] = {fr->position.x(), fr->position.y(), fr->position.z()};
        body["velocity"] = {fr->velocity.x(), fr->velocity.y(), fr->velocity.z()};
        body["angular_velocity"] = {fr->angular_velocity.x(), fr->angular_velocity.y(), fr->angular_velocity.z()};
    }
    if (std::vector<Eigen::Vector3d> x; app.sim->world().node_positions(app.sim->body(), x) && !x.empty()) {
        double lowest = x[0].y();
        for (const auto& p : x) lowest = std::min(lowest, p.y());
        body["lowest_y"] = lowest;
    }
    app.shutdown();
    app.clean_shutdown = true;
    const double n = std::max(1, app.frames_drawn);
    nlohmann::json out;
    out["frames"] = app.frames_drawn;
    out["mean_fps"] = app.timing.fps;
    out["window"] = {extent.width, extent.height};
    out["backend"] = backend;
    out["device"] = device;
    out["modes"] = modes;
    out["rebakes"] = rebakes;
    out["steps"] = app.timing.steps;
    out["step_ms"] = app.timing.steps ? app.timing.sum_step / app.timing.steps : 0.0;
    out["reconstruct_ms"] = app.timing.sum_recon / n;
    out["draw_ms"] = app.timing.sum_draw / n;
    out["constraints_created"] = constraints;
    out["drags"] = app.drags;
    out["twists"] = app.twists;
    out["max_twist_angle"] = app.max_twist_angle;
    out["dragged_node"] = app.dragged_node;
    out["dragged_node_displacement"] = app.drag_displacement;
    out["max_dragged_node_displacement"] = app.max_drag_displacement;
    const Eigen::Vector3d& rv = app.release_velocity;
    out["release_velocity"] = {rv.x(), rv.y(), rv.z()};
    out["max_release_speed"] = app.max_release_speed;
    out["body"] = body;
    out["screenshots"] = app.screenshots_written;
    out["step_error"] = app.step_error;
    out["validation"] = o.validation;
    out["validation_messages"] = app.validation_messages;
    out["clean_shutdown"] = app.clean_shutdown;
    std::cout << out.dump() << "\n";
    return 0;
}

}  // namespace hm::viewer
