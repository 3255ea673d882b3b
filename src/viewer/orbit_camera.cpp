#include "viewer/orbit_camera.hpp"

#include <algorithm>
#include <cmath>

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

Eigen::Matrix4d OrbitCamera::view() const {
    const Eigen::Vector3d f = forward(), r = right(), u = up(), e = eye();
    Eigen::Matrix4d V = Eigen::Matrix4d::Identity();
    V.block<1, 3>(0, 0) = r.transpose();
    V.block<1, 3>(1, 0) = u.transpose();
    V.block<1, 3>(2, 0) = -f.transpose();
    V(0, 3) = -r.dot(e);
    V(1, 3) = -u.dot(e);
    V(2, 3) = f.dot(e);
    return V;
}

Eigen::Matrix4d OrbitCamera::projection(double aspect) const {
    const double n = near_plane(), f = far_plane();
    const double t = 1.0 / std::tan(0.5 * fov_y);
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    P(0, 0) = t / aspect;
    P(1, 1) = -t;  // Vulkan: y down
    P(2, 2) = f / (n - f);
    P(2, 3) = n * f / (n - f);
    P(3, 2) = -1.0;
    return P;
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
