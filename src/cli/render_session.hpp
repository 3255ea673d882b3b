// A scene simulated and drawn offscreen, frame by frame: what `hybridmodal render`
// runs, and what the render tests drive (they include this file's .cpp).
//
//   bake (or load) the model -> World with the scene's colliders, one body per instance
//   and the actions on body 0 (cli/scene_actions) -> a GpuContext + SceneRenderer + OffscreenTarget; with the
//   Vulkan backend the World's backend is a VulkanBackend adopted on the renderer's
//   device and queue, and the renderer draws its output buffers in place (zero copy).
//
// Synchronisation of the zero-copy path: advance() submits the reconstruct and waits
// for its fence on the host (so that "reconstruct" is timed on its own); draw() then
// submits the frame with a wait on the backend's timeline semaphore value (at
// VERTEX_INPUT) and SceneRenderer::record's compute->vertex-input barrier makes the
// writes visible; draw() waits for the frame's fence before it returns, so the next
// reconstruct never overwrites buffers still being read.
//
// Bodies: mesh slot b draws body b (instance order); on the Vulkan path each slot binds its
// body's range of the batch output (the batch order of reconstruct_model_batch).
// Colliders (render/collider_mesh): a plane facing up (within 1 degree of +y) puts the ground
// grid at its height; any other collider is a flat grey mesh in slot kColliderSlot + i
// (other planes: a square of 4x the scene's size around its centre). They do not move.
//
// The camera is fixed for the whole run: fitted to the rest bounds of the render
// mesh united with the bounds the tet nodes sweep over the planned frames (a quick
// CPU pre-run), so that motion is visible and the body stays in the picture; the swept
// part is clipped to the rest bounds grown by twice their size (a run that blows up
// does not shrink the body to a dot). When what the actions move directly (the regions
// orient actions turn, the nodes drag actions hold) sweeps under 40 % of the scene's
// largest side, the camera frames that part close up instead (close_up()): the dragon's
// jaws rather than the whole dragon.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "cli/scene_actions.hpp"
#include "hybridmodal/hybridmodal.hpp"
#include "hybridmodal/vulkan_backend.hpp"
#include "render/collider_mesh.hpp"
#include "render/scene_renderer.hpp"

namespace hm::cli {

struct RenderSessionOptions {
    std::string scene;          ///< SCENE.json (required)
    std::string model_path;     ///< pre-baked .hmodel (optional)
    ModelPtr model;             ///< already baked for this scene (tests; wins over model_path)
    int mode_cap = 0;           ///< > 0: bake with at most this many modes per deformable region
    std::string backend = "vulkan";  ///< "vulkan" | "cpu"
    int width = 640, height = 360;
    int samples = 4;            ///< MSAA (1 or 4 on lavapipe)
    bool validation = false;
    int device_index = -1;
    int planned_frames = 100;   ///< frames the camera fit covers (0 = rest bounds only)
};

class RenderSession {
public:
    static Result<std::unique_ptr<RenderSession>> create(const RenderSessionOptions& o);
    ~RenderSession();

    /// One frame: the scene's actions, World::step(dt), reconstruction (timed separately).
    Status advance();
    /// Draws the current state (frame() steps after the start) and reads the image back.
    Result<render::Image> draw();

    [[nodiscard]] int frame() const { return frame_; }
    /// Bodies drawn (one per scene instance); body b is mesh slot b.
    [[nodiscard]] int body_count() const { return static_cast<int>(bodies_.size()); }
    [[nodiscard]] double dt() const { return sim_.dt; }
    [[nodiscard]] const ModelPtr& model() const { return model_; }
    [[nodiscard]] render::SceneRenderer& renderer() { return *renderer_; }
    [[nodiscard]] render::GpuContext& context() { return *ctx_; }
    [[nodiscard]] const render::Camera& camera() const { return camera_; }
    /// Whether the camera frames only the moving part of the scene (see the top comment).
    [[nodiscard]] bool close_up() const { return close_up_; }
    [[nodiscard]] std::string backend_name() { return world_->backend().name(); }
    /// Validation errors + warnings so far (the adopted backend's calls included).
    [[nodiscard]] uint64_t validation_messages() const { return ctx_->validation_messages(); }
    /// Bakes the scene as the session would (for sharing one model between sessions).
    static Result<ModelPtr> bake(const SceneDesc& scene, int mode_cap);

    std::vector<double> step_ms, recon_ms, draw_ms;  ///< per advance() / draw()

private:
    RenderSession() = default;
    Status reconstruct();
    void update_shadow();

    SceneDesc scene_;
    SimulationDesc sim_;
    ModelPtr model_;
    // destruction order: world (adopted backend) before the renderer, target and context
    std::unique_ptr<render::GpuContext> ctx_;
    std::unique_ptr<render::SceneRenderer> renderer_;
    std::unique_ptr<render::OffscreenTarget> target_;
    std::unique_ptr<World> world_;
    VulkanBackend* vk_backend_ = nullptr;  ///< owned by world_ (null on the CPU path)
    BodyId body_;                  ///< body 0: the actions' body
    std::vector<BodyId> bodies_;   ///< every body, instance order (bodies_[0] == body_)
    std::vector<BodyId> batch_order_;  ///< Vulkan path: body of each range of the batch output
    SceneActions actions_;
    render::Camera camera_;
    bool close_up_ = false;
    int frame_ = 0;
    std::vector<HostVertices> host_;  ///< CPU path: per body
    static constexpr int kColliderSlot = 1 << 20;  ///< mesh slot of collider 0 (bodies use 0..n-1)
    std::vector<render::DrawnCollider> colliders_;
    std::vector<Eigen::Vector3d> nodes_;
};

}  // namespace hm::cli
