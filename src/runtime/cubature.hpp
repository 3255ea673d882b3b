// Cubature for the nonlinear tier (docs/ACCURACY.md "Nonlinear tier"): a few tets of each
// deformable region with non-negative weights whose weighted reduced forces match the whole
// region's on training poses (An, Kim and James, "Optimizing cubature for efficient integration
// of subspace deformations", 2008: greedy selection, non-negative least squares).
#pragma once
#include <cstdint>
#include <vector>

#include "runtime/nonlinear_force.hpp"

namespace hm::rt {

struct RegionCubature {
    ElementSamples samples;    ///< empty for regions without elements (rigid, no modes)
    double training_error = 0; ///< |sum_s w_s g_s - sum_e g_e| / |sum_e g_e| over the training poses
    int poses = 0;             ///< training poses used
};

/// Per region of m. tolerance: the relative training error to reach (> 0); max_samples caps
/// the tets per region (0: no cap but the region's count). Deterministic for a seed. Training
/// poses: random modal coordinates (vibration modes, amplitude ~ 1/sqrt(eigenvalue)) scaled so
/// the largest node displacement is 2 % to 35 % of the model's diagonal. warped: the forces of the
/// rotation-aware kinematics (corotational_region's `warped`), which the cubature then matches.
std::vector<RegionCubature> build_cubature(const Model& m, double tolerance, int max_samples = 0, uint64_t seed = 1,
                                           bool warped = false);

/// The sample tets of region r for corotational_region: null (every tet) without a cubature
/// or where it has none for the region.
inline const ElementSamples* region_samples(const std::vector<RegionCubature>* cubature, size_t r) {
    return cubature && r < cubature->size() && !(*cubature)[r].samples.empty() ? &(*cubature)[r].samples : nullptr;
}

}  // namespace hm::rt
