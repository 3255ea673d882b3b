// The nonlinear tier's elastic forces (BodyDesc::nonlinear, docs/ACCURACY.md "Nonlinear tier"):
// for each deformable region, x = X + Phi q at its tets, the exact co-rotational linear element
// force f_e = -R K_e (R^T x_e - X_e) (R the polar rotation of F = sum_a x_a g_a^T, as the
// full-space reference computes it), projected on the basis, and the tangent the reference
// steps with, K_t = sum_e B_e^T R K_e R^T B_e (B_e: the element's rows of Phi).
#pragma once
#include <Eigen/Core>

#include "hybridmodal/model.hpp"

namespace hm::rt {

/// Region r's reduced elastic force f = -dE/dq [N per unit q] at its coordinates q (k), its
/// tangent K (k x k, symmetric, [N/m per unit q^2]) when K is not null, and returns the elastic
/// energy sum_e V (mu |sym H|^2 + lambda/2 tr(H)^2), H = R^T F - I [J].
double corotational_region(const Model& m, const RegionModel& R, const Eigen::Ref<const Eigen::VectorXd>& q,
                           Eigen::Ref<Eigen::VectorXd> f, Eigen::MatrixXd* K);

}  // namespace hm::rt
