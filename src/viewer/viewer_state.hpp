// hybridmodal viewer — the application object shared by viewer_app.cpp (set-up,
// frame loop, teardown), viewer_controls.cpp (input handling) and viewer_hud.cpp
// (the overlay). Private to src/viewer.
#pragma once
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "render/collider_mesh.hpp"
#include "viewer/orbit_camera.hpp"
#include "viewer/screenshot.hpp"
#include "viewer/text_overlay.hpp"
#include "viewer/viewer_app.hpp"
#include "viewer/viewer_input.hpp"
#include "viewer/viewer_sim.hpp"
#include "viewer/window_swapchain.hpp"

namespace hm::viewer {

/// Running means of the per-frame timings shown on screen (exponential, ~1 s).
struct Timings {
    double fps = 0, step_ms = 0, recon_ms = 0, draw_ms = 0, wait_ms = 0;
    // whole-run sums for the summary
    double sum_step = 0, sum_recon = 0, sum_draw = 0;
    int steps = 0;
};

class ViewerApp {
public:
    explicit ViewerApp(const ViewOptions& o) : opt(o) {}
    ~ViewerApp();
    Status init();
    Status run();           ///< the frame loop, until quit
    void shutdown();        ///< destroys every Vulkan object in order (idempotent)

    // ---- input (viewer_controls.cpp) ----
    void handle_event(const InputEvent& e);
    void on_key(int key, int mods);
    void begin_mouse(int button, int mods, double x, double y);
    void end_mouse();
    void flash(const std::string& message);  ///< a message shown for ~2 s

    // ---- overlay (viewer_hud.cpp) ----
    void build_overlay();

    // ---- frame (viewer_app.cpp) ----
    Status draw_frame();  ///< also writes pending_shots
    Status simulate(double real_dt);
    Status set_mesh_from_model();
    void update_shadow();
    void follow_body();

    ViewOptions opt;
    std::unique_ptr<ViewerSim> sim;
    std::unique_ptr<Window> window;
    std::unique_ptr<render::GpuContext> ctx;
    std::unique_ptr<Swapchain> swapchain;
    std::unique_ptr<render::SceneRenderer> renderer;
    std::unique_ptr<Readback> readback;
    VulkanBackend* vk_backend = nullptr;  ///< owned by the world; null with --backend cpu
    std::optional<ScriptPlayer> script;
    EventQueue events;
    bool resized = false;

    // frames in flight
    static constexpr uint32_t kFrames = 2;
    VkCommandPool pool = VK_NULL_HANDLE;
    VkCommandBuffer cmd[kFrames]{};
    VkFence fence[kFrames]{};
    VkSemaphore acquired[kFrames]{};
    VkSemaphore render_timeline = VK_NULL_HANDLE;  ///< signalled by each frame (value = frame number)
    uint64_t render_value = 0;
    uint64_t frame_render_value[kFrames]{};
    uint32_t fif = 0;

    OrbitCamera camera;
    bool follow = false, have_com = false;  ///< camera follows a free body's centre of mass
    Eigen::Vector3d last_com = Eigen::Vector3d::Zero();
    TextOverlay overlay;
    Timings timing;
    HostVertices host_vertices;
    // The other instances' bodies: mesh slot 1 + i draws sim->other_bodies()[i].
    std::vector<HostVertices> other_host_vertices;  ///< CPU path
    std::vector<BodyId> batch_order;                ///< Vulkan path: body of each batch output range
    // Colliders drawn as meshes (render/collider_mesh; an upward plane is the ground grid).
    static constexpr int kColliderSlot = 1 << 20;
    std::vector<render::DrawnCollider> drawn_colliders;

    // interaction
    enum class Mouse { None, Orbit, Pan, Drag, Twist } mouse = Mouse::None;
    double cursor_x = 0, cursor_y = 0, press_x = 0, press_y = 0;
    Eigen::Vector3d drag_plane_point = Eigen::Vector3d::Zero(), drag_plane_normal = Eigen::Vector3d::UnitZ();
    Eigen::Vector3d drag_start = Eigen::Vector3d::Zero();
    bool soft_drag = false;
    bool paused = false, single_step = false, show_help = false, quit = false;
    double accumulator = 0;
    std::chrono::steady_clock::time_point fps_since{};
    std::string flash_text;
    std::chrono::steady_clock::time_point flash_until{};
    std::string bake_note;  ///< "baking 62 modes..." while a rebake runs

    // summary
    int frames_drawn = 0, drags = 0, twists = 0, dragged_node = -1;
    double drag_displacement = 0, max_drag_displacement = 0;
    Eigen::Vector3d release_velocity = Eigen::Vector3d::Zero();  ///< a free body's frame velocity at the last drag's release [m/s]
    double max_release_speed = 0;                                ///< the largest of those speeds [m/s]
    Eigen::Vector3d twist_start = Eigen::Vector3d::Zero();
    double twist_angle = 0, max_twist_angle = 0;  ///< [rad] the rigid part turned by the last / largest twist
    std::vector<std::string> pending_shots, screenshots_written;
    std::string step_error;
    uint64_t validation_messages = 0;
    bool clean_shutdown = false;
    bool shut = false;
};

}  // namespace hm::viewer
