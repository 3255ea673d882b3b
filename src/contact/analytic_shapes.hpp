// hybridmodal — signed distance and segment entry for the analytic collider shapes, in
// the collider frame (internal; src/contact/). Lengths in metres; t is a fraction of the
// segment p0 -> p0 + d. The *_entry functions expect p0 outside or on the shape and give
// the first t in [0, 1] at which the segment reaches the surface.
#pragma once
#include <optional>

#include <Eigen/Core>

#include "hybridmodal/colliders.hpp"

namespace hm::contact {

/// Half-space {n . p <= 0}; n unit.
ContactQuery plane_query(const Eigen::Vector3d& p, const Eigen::Vector3d& n);
/// Sphere of radius r about the origin.
ContactQuery sphere_query(const Eigen::Vector3d& p, double r);
/// Box [-h, h].
ContactQuery box_query(const Eigen::Vector3d& p, const Eigen::Vector3d& h);
/// Points within r of segment a-b.
ContactQuery capsule_query(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r);

std::optional<double> plane_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& n);
std::optional<double> sphere_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& c,
                                   double r);
std::optional<double> box_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& h);
std::optional<double> capsule_entry(const Eigen::Vector3d& p0, const Eigen::Vector3d& d, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, double r);

}  // namespace hm::contact
