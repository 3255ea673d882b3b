// The nonlinear tier's elastic forces (BodyDesc::nonlinear, docs/ACCURACY.md "Nonlinear tier"):
// for each deformable region, x = X + Phi q at its tets, the exact co-rotational linear element
// force f_e = -R K_e (R^T x_e - X_e) (R the polar rotation of F = sum_a x_a g_a^T, as the
// full-space reference computes it), projected on the basis, and the tangent the reference
// steps with, K_t = sum_e B_e^T R K_e R^T B_e (B_e: the element's rows of Phi). Either over
// every tet of the region or over a cubature: a few tets with weights (cubature.hpp).
// `warped`: rotation-aware kinematics x = X + W(Psi q) Phi q (the warped tier's, so rigid regions
// keep their exact kinematics and the interface rows hold exactly); B_e is then the element's
// rows of the exact Jacobian dx/dq, so f = -dE/dq still and K_t = J^T R K_e R^T J.
#pragma once
#include <Eigen/Core>
#include <utility>
#include <vector>

#include "hybridmodal/model.hpp"

namespace hm::rt {

/// Sample tets of one region: (index into RegionModel::elements, weight >= 0).
using ElementSamples = std::vector<std::pair<int, double>>;

/// Region R's reduced elastic force f = -dE/dq [N per unit q] at its coordinates q (k), its
/// tangent K (k x k, symmetric) when K is not null, and returns the elastic energy
/// sum_e V (mu |sym H|^2 + lambda/2 tr(H)^2), H = R^T F - I [J]. samples: the tets and their
/// weights (null: every tet, weight 1). warped: x = X + W(Psi q) Phi q instead of X + Phi q.
double corotational_region(const Model& m, const RegionModel& R, const Eigen::Ref<const Eigen::VectorXd>& q,
                           Eigen::Ref<Eigen::VectorXd> f, Eigen::MatrixXd* K, const ElementSamples* samples = nullptr,
                           bool warped = false);

/// One element's reduced force B_e^T f_e (k) at q, added to f with weight w.
void add_element_force(const Model& m, const RegionModel& R, const TetElement& e, const Eigen::Ref<const Eigen::VectorXd>& q,
                       double w, Eigen::Ref<Eigen::VectorXd> f, bool warped = false);

}  // namespace hm::rt
