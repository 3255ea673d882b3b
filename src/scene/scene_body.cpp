// hybridmodal — the BodyDesc of a scene's body (scene.hpp body_desc).
#include <Eigen/Geometry>

#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/world.hpp"

namespace hm {

BodyDesc body_desc(const SimulationDesc& sim, const InitialState& in, const Model& m) {
    BodyDesc bd;
    bd.integrator = sim.integrator;
    bd.alpha = sim.alpha;
    bd.beta = sim.beta;
    bd.warping = sim.warping;
    bd.nonlinear = sim.nonlinear;
    bd.cubature_tolerance = sim.cubature_tolerance;
    bd.rigid_kinematics = sim.rigid_kinematics;
    bd.force_projection = sim.force_projection;
    bd.contact_samples = sim.contact_samples;
    // Rotated about the centre of mass, then placed; the frame's initial motion (free bodies).
    const double angle = in.rotation.norm();
    const Eigen::Matrix3d R =
        angle > 0 ? Eigen::AngleAxisd(angle, in.rotation / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    const Eigen::Vector3d c = m.frame_com;
    const Eigen::Vector3d target = in.position ? *in.position : c;
    bd.transform.linear() = R;
    bd.transform.translation() = target - R * c;
    bd.linear_velocity = in.velocity;
    bd.angular_velocity = in.angular_velocity;
    return bd;
}

}  // namespace hm
