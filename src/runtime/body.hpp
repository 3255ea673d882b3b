// Internal per-body state of the runtime (not public).
#pragma once
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "hybridmodal/world.hpp"

namespace hm::rt {

/// A manipulation constraint on one body.
struct Manip {
    enum class Kind : uint8_t { Position, RegionOrientation, NodeOrientation } kind = Kind::Position;
    int node = -1;       ///< input node (position / node orientation)
    int region = -1;     ///< region (region orientation), or the region of the node's copy
    int local = -1;      ///< local index of the node's copy in `region`
    Eigen::Vector3d target = Eigen::Vector3d::Zero();  ///< world point [m] or model-space rotation vector [rad]
    double stiffness = 0;  ///< 0 = hard; else spring [N/m] or [N m/rad]
};

/// Cached factor of the boundary Schur complement S_bb = G_b A^-1 G_b^T for one
/// (h, integrator, alpha, beta): rebuilt only when one of them changes.
struct SchurCache {
    double h = -1, alpha = 0, beta = 0;
    Integrator integrator = Integrator::BackwardEuler;
    Eigen::VectorXd Ainv;                  ///< diag of A^-1
    Eigen::MatrixXd GbAinv;                ///< G_b A^-1 (r x Q)
    Eigen::LLT<Eigen::MatrixXd> Sbb;       ///< factor of S_bb
    bool valid = false;
};

struct Body {
    ModelPtr model;
    BodyDesc desc;
    Eigen::VectorXd q, v;                 ///< reduced state
    std::vector<std::pair<int, Eigen::Vector3d>> forces;  ///< (copy index, model-space force [N]) this step
    std::vector<uint32_t> constraints;    ///< constraint slots (world-level) on this body
    SchurCache schur;
    double last_residual = 0;
    int last_free_dofs = 0;
    int last_active = 0;
};

/// One implicit step of one body. `manips` are the active manipulation
/// constraints with their world targets. Writes the new state into body.q/v
/// only when every value is finite; otherwise returns an error and leaves it.
Status step_body(Body& body, const std::vector<const Manip*>& manips, const Eigen::Vector3d& gravity_world, double h);

/// Reduced generalised force: f_hat = sum_i Phi_i^T R_i^T f_i (+ gravity from lumped masses),
/// all in model space.
Eigen::VectorXd reduced_force(const Body& body, const Eigen::Vector3d& gravity_model);

/// Model-space positions of every node copy (3 per copy).
void copy_positions(const Body& body, std::vector<double>& out);

}  // namespace hm::rt
