#include "viewer/orbit_camera.hpp"

#include <algorithm>
#include <cmath>

#include "render/scene_renderer.hpp"

namespace hm::viewer {

void OrbitCamera::frame_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    target = 0.5 * (lo + hi);
    const double radius = std::max(1e-6, 0.5 * (hi - lo).norm());
    distance = 1.15 * radius / std::sin(0.5 * fov_y);
}

Eigen::Vector3d OrbitCamera::eye() const {
    const Eigen::Vector3d off(std::cos(pitch) * std::sin(yaw), std::sin(pitch), std::cos(pitch) * std::cos(yaw));
    return target + distance * off;
}

Eigen::Vector3d OrbitCamera::forward() const { return (target - eye()).normalized(); }

Eigen::Vector3d OrbitCamera::right() const { return forward().cross(Eigen::Vector3d::UnitY()).normalized(); }

Eigen::Vector3d OrbitCamera::up() const { return right().cross(forward()); }

render::Camera OrbitCamera::render_camera() const {
    render::Camera c;
    c.eye = eye().cast<float>();
    c.target = target.cast<float>();
    c.up = Eigen::Vector3f::UnitY();
    c.fov_y = static_cast<float>(fov_y);
    c.near_plane = static_cast<float>(near_plane());
    c.far_plane = static_cast<float>(far_plane());
    return c;
}

Ray OrbitCamera::pixel_ray(double px, double py, double width, double height) const {
    const double aspect = width / std::max(1.0, height);
    const double t = std::tan(0.5 * fov_y);
    const double nx = (2.0 * (px + 0.5) / std::max(1.0, width) - 1.0) * t * aspect;
    const double ny = (1.0 - 2.0 * (py + 0.5) / std::max(1.0, height)) * t;
    Ray r;
    r.origin = eye();
    r.dir = (forward() + nx * right() + ny * up()).normalized();
    return r;
}

void OrbitCamera::orbit(double dx, double dy) {
    yaw -= dx * 0.01;
    pitch = std::clamp(pitch + dy * 0.01, -1.5, 1.5);
}

void OrbitCamera::pan(double dx, double dy, double height) {
    const double per_pixel = 2.0 * distance * std::tan(0.5 * fov_y) / std::max(1.0, height);
    target += (-dx * right() + dy * up()) * per_pixel;
}

void OrbitCamera::zoom(double scroll_steps) { distance = std::clamp(distance * std::pow(0.9, scroll_steps), 1e-4, 1e6); }

}  // namespace hm::viewer
