// Contact broadphase: which of a body's contact samples can touch anything this step
// (docs/CONTACT.md, "Cost"). Internal to the runtime.
//
// A body's samples (tet-boundary nodes, or render vertices through their embedding) are
// grouped once, in rest space, into clusters of nearby samples. A cluster is a ball: its
// rest centre C, radius rho (the farthest member's rest distance), and per region r a reach
// a_j = max over members of sum_c |w_c| |Phi_c,j| per reduced coordinate j (the member's node
// copies c, embedding weights w_c, |Phi_c,j| the length of column j's 3 rows of copy c). A
// member's displacement is u = W(Psi q) Phi q with ||W|| <= 1 (modal warping averages rotations:
// W(w) = int_0^1 exp(s [w]) ds; without warping W = I; exact rigid regions reconstruct through
// the same form), so
//     |x_i(q) - C| <= rho + sum_j a_j |q_j|        (model space, any q)
// is a rigorous bound at the cost of one dot product per cluster. The world ball moves with the body
// transform (and the floating frame's first-order end pose). A cluster whose swept ball stays
// farther than the margin from a collider (signed distances are exact distances, so
// 1-Lipschitz) cannot touch it: its members are skipped without being reconstructed.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <utility>
#include <vector>

#include "hybridmodal/model.hpp"

namespace hm::rt {

using SampleCopies = std::vector<std::pair<int, double>>;  ///< node copies and weights of one point

struct SampleCluster {
    Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< rest space [m]
    double radius = 0;                                 ///< [m]
    /// Per reduced coordinate j (all regions, Q): max over members of sum_copies |w| |Phi_copy,j|
    /// [m per unit q_j]; the displacement bound is reach . |q| (tighter than per region).
    Eigen::VectorXd reach;
    std::vector<int> members;                          ///< sample indices
};

/// The contact samples of one body and their clusters (built once per body, on first use).
struct ContactSampling {
    bool built = false;
    std::vector<SampleCopies> samples;
    std::vector<SampleCluster> clusters;
    /// Each sample's node copies with their basis rows gathered contiguously (the model's basis
    /// is column-major, so one node's rows are strided: one cache line per coefficient).
    struct CopyRows {
        int region = 0;
        double weight = 0;
        Eigen::Vector3d rest = Eigen::Vector3d::Zero();
        Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows;  ///< 6 x k: Phi (3), Psi (3)
    };
    std::vector<std::vector<CopyRows>> rows;  ///< per sample
    /// Per sample: its rest point [m] and, per region of its copies, the gain g_r = sum over the
    /// copies in r of |w| ||Phi_copy||_2 (spectral norm of the copy's 3 x k rows), so that
    /// |x(q) - rest| <= sum_r g_r |q_r| (the per-sample bound below the cluster's).
    std::vector<Eigen::Vector3d> rest;
    std::vector<std::vector<std::pair<int, double>>> gain;
};

/// The node copies and non-zero weights of an embedded point.
SampleCopies copies_of(const EmbeddedVertex& e);

/// Samples of `model`: the render surface through its embedding, or the tet-boundary nodes.
ContactSampling build_contact_sampling(const Model& model, bool render_surface);

/// A cluster's ball in the world for the start and the end of the step.
struct ClusterBall {
    Eigen::Vector3d c0, c1;  ///< world centres at the start and at the end [m]
    double r = 0;            ///< radius covering both [m]
    /// The swept ball: centre and radius of a ball holding every member at every instant of
    /// the step (members move between their start and end points along straight segments).
    [[nodiscard]] Eigen::Vector3d mid() const { return 0.5 * (c0 + c1); }
    [[nodiscard]] double swept_radius() const { return r + 0.5 * (c1 - c0).norm(); }
};

/// Displacement bound reach . |q| of a cluster [m] (model space); `abs_q` = |q| elementwise.
double cluster_reach(const SampleCluster& c, const Eigen::VectorXd& abs_q);

/// Displacement bound of sample k [m] (model space); `region_norm` = |q_r| per region.
double sample_reach(const ContactSampling& s, int k, const std::vector<double>& region_norm);

/// Model-space position of sample k at coordinates q (the backends' maths: X + W(Psi q) Phi q
/// per copy, weighted), from the gathered rows.
Eigen::Vector3d sample_position(const ContactSampling& s, const Model& model, int k, const double* q, bool warping);

}  // namespace hm::rt
