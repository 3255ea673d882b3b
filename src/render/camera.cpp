// hybridmodal renderer — camera matrices, fitting a box, and the scene style for bounds.
#include <algorithm>
#include <cmath>

#include "render/scene_renderer.hpp"

namespace hm::render {

Eigen::Matrix4f Camera::view() const {
    const Eigen::Vector3f f = (target - eye).normalized();
    Eigen::Vector3f s = f.cross(up);
    if (s.norm() < 1e-8f) s = f.cross(Eigen::Vector3f::UnitZ());
    s.normalize();
    const Eigen::Vector3f u = s.cross(f);
    Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
    m.block<1, 3>(0, 0) = s.transpose();
    m.block<1, 3>(1, 0) = u.transpose();
    m.block<1, 3>(2, 0) = -f.transpose();
    m(0, 3) = -s.dot(eye);
    m(1, 3) = -u.dot(eye);
    m(2, 3) = f.dot(eye);
    return m;
}

Eigen::Matrix4f Camera::projection(float aspect) const {
    const float f = 1.f / std::tan(0.5f * fov_y);
    const float n = near_plane, fa = far_plane;
    Eigen::Matrix4f p = Eigen::Matrix4f::Zero();
    p(0, 0) = f / aspect;
    p(1, 1) = -f;  // Vulkan: y down
    p(2, 2) = fa / (n - fa);
    p(2, 3) = n * fa / (n - fa);
    p(3, 2) = -1.f;
    return p;
}

Camera Camera::fit(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float aspect, float margin,
                   const Eigen::Vector3f& direction, float fov_y) {
    Camera c;
    c.fov_y = fov_y;
    const Eigen::Vector3f center = 0.5f * (lo + hi);
    Eigen::Vector3f d = direction.norm() > 0 ? direction.normalized() : Eigen::Vector3f(0, 0, 1);
    c.target = center;
    c.up = Eigen::Vector3f::UnitY();
    if (std::abs(d.dot(c.up)) > 0.999f) c.up = Eigen::Vector3f::UnitZ();
    // camera basis for the view direction -d
    const Eigen::Vector3f f = -d;
    const Eigen::Vector3f s = f.cross(c.up).normalized();
    const Eigen::Vector3f u = s.cross(f);
    const float ty = std::tan(0.5f * fov_y) / std::max(margin, 1.f);
    const float tx = ty * std::max(aspect, 1e-3f);
    float dist = 0.f, radius = 0.f;
    for (int i = 0; i < 8; ++i) {
        const Eigen::Vector3f p((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
        const Eigen::Vector3f q = p - center;
        radius = std::max(radius, q.norm());
        const float along = q.dot(d);  // towards the camera
        dist = std::max(dist, along + std::abs(q.dot(s)) / tx);
        dist = std::max(dist, along + std::abs(q.dot(u)) / ty);
    }
    if (!(dist > 0.f)) dist = 1.f;
    if (radius <= 0.f) radius = 0.5f;
    dist = std::max(dist, 1.05f * radius);
    c.eye = center + d * dist;
    c.near_plane = std::max(0.02f * dist, dist - 1.5f * radius) * 0.5f;
    c.far_plane = dist + 20.f * radius;
    return c;
}

namespace {
float nice_step(float x) {
    if (!(x > 0)) return 0.1f;
    const float e = std::pow(10.f, std::floor(std::log10(x)));
    const float m = x / e;
    return (m < 1.5f ? 1.f : m < 3.5f ? 2.f : m < 7.5f ? 5.f : 10.f) * e;
}
}  // namespace

SceneStyle style_for_bounds(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float ground_gap) {
    SceneStyle s;
    const Eigen::Vector3f size = (hi - lo).cwiseMax(Eigen::Vector3f::Constant(1e-4f));
    const float extent = size.maxCoeff();
    s.ground_height = lo.y() - ground_gap * extent;
    s.grid_spacing = nice_step(extent / 10.f);
    s.grid_extent = 3.f * extent;
    s.grid_center = Eigen::Vector2f(0.5f * (lo.x() + hi.x()), 0.5f * (lo.z() + hi.z()));
    s.shadow_from_bounds(lo, hi);
    return s;
}

void SceneStyle::shadow_from_bounds(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
    shadow_center = Eigen::Vector3f(0.5f * (lo.x() + hi.x()), lo.y(), 0.5f * (lo.z() + hi.z()));
    // a little larger than the footprint, and never a sliver
    const float hx = 0.5f * (hi.x() - lo.x()), hz = 0.5f * (hi.z() - lo.z());
    const float m = std::max(hx, hz);
    shadow_half_size = Eigen::Vector2f(1.15f * std::max(hx, 0.35f * m), 1.15f * std::max(hz, 0.35f * m));
}

}  // namespace hm::render
