// hybridmodal viewer — orbit camera (yaw/pitch/distance about a target) and
// the mouse ray through it. Vulkan clip conventions: x right, y DOWN, depth in
// [0, 1], right-handed world with +y up.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hm::render {
struct Camera;  // render/scene_renderer.hpp
}

namespace hm::viewer {

struct Ray {
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    Eigen::Vector3d dir = Eigen::Vector3d::UnitZ();  ///< unit
};

class OrbitCamera {
public:
    Eigen::Vector3d target = Eigen::Vector3d::Zero();
    double distance = 2.0;
    double yaw = 0.6;     ///< about +y [rad]; 0 = looking along -z
    double pitch = 0.35;  ///< elevation [rad], clamped to (-1.5, 1.5)
    double fov_y = 0.7854;  ///< vertical field of view [rad]

    /// Frames a bounding box (centre + diagonal): the whole box in view.
    void frame_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

    [[nodiscard]] Eigen::Vector3d eye() const;
    [[nodiscard]] Eigen::Vector3d forward() const;  ///< unit, eye -> target
    [[nodiscard]] Eigen::Vector3d right() const;    ///< unit
    [[nodiscard]] Eigen::Vector3d up() const;       ///< unit, camera up
    [[nodiscard]] double near_plane() const { return distance * 0.01; }
    [[nodiscard]] double far_plane() const { return distance * 100.0; }

    /// The renderer's camera for this view (eye, target, +y up, fov, near/far planes):
    /// render::Camera builds the view and Vulkan projection matrices; eye(), forward(),
    /// right() and up() here are the same basis in double, for rays and mouse gestures.
    [[nodiscard]] render::Camera render_camera() const;

    /// Ray from the eye through pixel (px, py) of a width x height window (pixels, y down).
    [[nodiscard]] Ray pixel_ray(double px, double py, double width, double height) const;

    // Mouse gestures (pixel deltas; height: window height in pixels).
    void orbit(double dx, double dy);
    void pan(double dx, double dy, double height);
    void zoom(double scroll_steps);
};

}  // namespace hm::viewer
