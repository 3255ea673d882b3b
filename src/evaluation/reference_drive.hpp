// Orient actions in the full-space reference (tradeoff, autobake, atlas): a rigid region turned
// by an orientation-only constraint is driven rigidly with free translation, as the reduced
// runtime's exact rigid kinematics does (docs/ACCURACY.md, "Rigid parts that turn").
#pragma once
#include <Eigen/Core>
#include <vector>

#include "hybridmodal/mesh.hpp"
#include "hybridmodal/reference.hpp"
#include "hybridmodal/scene.hpp"

namespace hm::eval {

/// One orient action on a rigid region of the reference's mesh.
struct RigidDrive {
    const ActionDesc* action = nullptr;
    std::vector<int> nodes;            ///< the region's mesh nodes
    std::vector<double> mass;          ///< their lumped masses [kg]
    std::vector<Eigen::Vector3d> rest; ///< their rest positions [m]
    Eigen::Vector3d c0 = Eigen::Vector3d::Zero();  ///< rest centre of mass [m]
    /// A node of the region held by a drag (position constraint), or -1: then the region turns
    /// about that node (where the drag put it) instead of its centre of mass, so both hold.
    int pivot = -1;
};

/// Drives for the scene's orient actions that the reference can apply: actions on rigid regions
/// without an anchored node, on an anchored body (world = model axes, as the orientation target).
/// `skipped` lists the others by their index in scene.actions (orient on deformable regions, on
/// anchored rigid regions or on a free body: the reference leaves them out).
std::vector<RigidDrive> rigid_drives(const SceneDesc& scene, const TetMesh& mesh, const std::vector<int32_t>& tet_region,
                                     const reference::CorotationalFem& ref, std::vector<int>& skipped);

/// After the reference's step from t0 to t1 [s]: every driven region's nodes placed rigidly at
/// the target rotation R(t1) about their current centre of mass (x = c + R (X - c0)), moving
/// with their mean velocity and the target's angular velocity (log(R(t1) R(t0)^T) / (t1 - t0));
/// about the pivot node instead where one is set.
void apply_rigid_drives(reference::CorotationalFem& ref, const std::vector<RigidDrive>& drives, double t0, double t1);

}  // namespace hm::eval
