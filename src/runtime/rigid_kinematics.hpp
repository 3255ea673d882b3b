// Exact rigid-body kinematics of the rigid regions of a hybrid body (docs/RUNTIME.md,
// "Rigid regions"). Internal to the runtime.
//
// A rigid region's basis is the rigid motion about its centre of mass c0:
//   Phi_i q = t + theta x (X_i - c0),  Psi_i q = theta,  (t; theta) = L q,
// L = [T; Omega] (6 x k, k <= 6, fewer when anchors hold it), M-orthonormal
// (L^T diag(m I, J) L = I). The paper warps it like flesh, u = W(theta) Phi q, so
// its translation t is turned by its own rotation and a displaced part orbits.
//
// Exact form: the region is a rigid body, x_i = c0 + d + R (X_i - c0), R = exp(theta).
// Its reduced VELOCITY v (k) is the body twist L v = (V; omega), the centre-of-mass
// velocity and the angular velocity in body axes, so 1/2 |v|^2 is its kinetic
// energy; a step moves the pose by the SE(3) exponential of the twist increment
// (a fixed point or axis of an anchored part stays fixed exactly). Its reduced
// COORDINATES q hold the "equivalent" coordinates
//   theta = Omega q (a continuous rotation vector of R),  t~ = T q = W(theta)^-1 d,
// for which the modal-warping reconstruction X + W(theta) (t~ + theta x (X - c0))
// is exactly c0 + d + R (X - c0). So the backends (CPU and Vulkan) reconstruct the
// exact rigid motion unchanged, the fortified interface rows G q = 0 still state
// "equal position, equal rotation" exactly, and the state stays (q, v). The rows
// become nonlinear in the twist: dq = N(q) dv, N from jacobian() below.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "hybridmodal/model.hpp"
#include "hybridmodal/status.hpp"

namespace hm::rt {

struct RigidMap {
    int region = -1;
    int offset = 0;  ///< first reduced coordinate in q
    int k = 0;       ///< reduced coordinates (<= 6)
    /// Shares fortified interface rows with flesh: theta is kept continuous (it may
    /// pass 2 pi, as the flesh's modal rotation it is tied to does). Otherwise the
    /// principal rotation vector (|theta| <= pi) is used, exact at any angle.
    bool tied = false;
    Eigen::Vector3d c0 = Eigen::Vector3d::Zero();  ///< rest centre of mass, model space [m]
    Eigen::Matrix<double, 6, Eigen::Dynamic> L;    ///< (t; theta) per unit q [m, rad]
    Eigen::Matrix<double, Eigen::Dynamic, 6> Lp;   ///< left inverse of L (k x 6)
    double mass = 0;                               ///< [kg]
    Eigen::Matrix3d J = Eigen::Matrix3d::Zero();   ///< inertia about c0, body axes [kg m^2]
    /// Per body: the part is within kSingularBand of |theta| = 2 pi n (n >= 1), where rotation
    /// vectors are singular (a small turn across the axis makes theta jump by 2 pi). There it
    /// moves with the paper's linear coordinates (velocity = dq/dt, advance linear, N = I, no
    /// Euler-Poincare term) until it leaves the band; the velocity is converted at both edges.
    bool linear_now = false;
};

/// Half-width [rad] of the band around |theta| = 2 pi n (n >= 1) of RigidMap::linear_now.
inline constexpr double kSingularBand = 0.7853981633974483;
/// Updates g.linear_now from the coordinates qr and converts the velocity vr (k) between the
/// body twist and dq/dt when it changes (tied parts only). Returns true when it changed.
bool update_singular_band(RigidMap& g, const double* qr, double* vr);

/// Damping of W(theta)^-1 near |theta| = 2 pi n (n >= 1), where W is singular: the
/// smallest singular value below which the inverse is damped (see warp_inverse).
inline constexpr double kWarpDamping = 1e-2;
/// W(theta)^-1, damped near its singularities (docs/RUNTIME.md, "Rigid regions").
Eigen::Matrix3d warp_inverse(const Eigen::Vector3d& theta);

/// One map per rigid region with reduced coordinates. Error if a rigid region's basis
/// is not a rigid motion (a corrupt model), naming the region.
Result<std::vector<RigidMap>> build_rigid_maps(const Model& m);

/// Pose from the equivalent coordinates qr (k): rotation vector theta, rotation R and
/// centre-of-mass displacement d [m] (model space).
struct RigidPose {
    Eigen::Vector3d theta = Eigen::Vector3d::Zero();
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
};
RigidPose pose_of(const RigidMap& g, const double* qr);

/// qr1 = the equivalent coordinates after moving the pose of qr0 by the body-twist
/// increment L delta (delta: k, [unit q]): R1 = R0 exp(dw), d1 = d0 + R0 W(dw) dV.
void advance(const RigidMap& g, const double* qr0, const double* delta, double* qr1);

/// N = d qr1 / d delta at delta = 0 (k x k): the reduced rows' change per twist increment.
Eigen::MatrixXd jacobian(const RigidMap& g, const double* qr);

/// Generalised inertial (gyroscopic) force of the body twist vr: -L^T (m w x V; w x J w).
Eigen::VectorXd gyroscopic_force(const RigidMap& g, const double* vr);

}  // namespace hm::rt
