// Node-level contact of the full-space reference (CorotationalFem; the method is described
// in include/hybridmodal/reference.hpp and docs/CONTACT.md, "Reference"). Internal.
#pragma once
#include <array>
#include <functional>
#include <map>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/colliders.hpp"
#include "hybridmodal/reference.hpp"

namespace hm::reference::detail {

/// One linearly implicit step as the contact solve sees it.
struct ContactStep {
    double h = 0;                        ///< step [s]
    double margin = 0, slop = 0;         ///< [fraction of the node's body's diagonal]
    const std::vector<double>* node_diag = nullptr;  ///< n: the bbox diagonal of each node's body [m]
    double restitution_speed = 0;        ///< [m/s]
    double velocity_tol = 0;             ///< [m/s] the sweeps stop when no impulse changes a velocity more
    int max_iterations = 2000;           ///< Gauss-Seidel sweeps per detection pass
    int max_passes = 4;                  ///< detection passes
    const Eigen::VectorXd* x0 = nullptr;      ///< 3n positions at the start of the step [m]
    const Eigen::VectorXd* f_ext = nullptr;   ///< 3n external forces of the step [N]
    const Eigen::VectorXd* lumped = nullptr;  ///< n lumped masses [kg]
    const std::vector<int>* free_of_dof = nullptr;  ///< 3n -> free index or -1
    int nf = 0;                               ///< free DOFs
    /// A^-1 X for X with nf rows (the step's own factorisation).
    std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)> solve;
    /// Warm start: world impulse [N s] per (node, collider) of the last step; replaced by this
    /// step's (may be null). Body-body contacts use collider index colliders.size() + other body.
    std::map<std::pair<int, int>, Eigen::Vector3d>* warm = nullptr;
    /// Body-body contact (may be null: one body). body_of_node: n body indices; faces[b]: the
    /// outward tet-boundary triangles of body b. Each tested node is tested against the
    /// triangles of every other body at the planned end-of-step positions.
    const std::vector<int32_t>* body_of_node = nullptr;
    const std::vector<std::vector<std::array<int32_t, 3>>>* faces = nullptr;
    double body_friction = 0.5, body_restitution = 0;
    /// Body-body: the triangle each (node, colliders.size() + body) contact pressed on last step;
    /// replaced by this step's (may be null).
    std::map<std::pair<int, int>, std::array<int32_t, 3>>* last_face = nullptr;
};

/// v (3n, [m/s]): in, the unconstrained step's velocity v*; out, v* + A^-1 J^T lambda with
/// the contact impulses lambda. `stats` describes what happened (max_penetration at
/// x0 + h v). Never throws; a non-finite query is skipped.
void solve_node_contacts(const ContactStep& step, const std::vector<int32_t>& nodes,
                         const std::vector<Collider>& colliders, Eigen::VectorXd& v,
                         CorotationalFem::ContactStats& stats);

}  // namespace hm::reference::detail
