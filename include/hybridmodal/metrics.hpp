// hybridmodal — accuracy metrics: trajectories against a reference, boundary
// deviation, volume change, natural frequencies (docs/ACCURACY.md).
// Lengths are made relative by the rest bounding-box diagonal where stated.
#pragma once
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <array>
#include <cstdint>
#include <vector>

#include "hybridmodal/model.hpp"
#include "hybridmodal/status.hpp"

namespace hm::metrics {

using Frame = std::vector<Eigen::Vector3d>;  ///< node positions of one frame [m]
using Trajectory = std::vector<Frame>;       ///< frames in time order

/// Diagonal of the axis-aligned bounding box of `points` [m] (0 if empty).
double bbox_diagonal(const std::vector<Eigen::Vector3d>& points);

/// Node error of a trajectory against a reference, relative to `diagonal`.
/// Per frame f: rms[f] = sqrt(mean_i |a_i - r_i|^2) / diagonal and
/// max[f] = max_i |a_i - r_i| / diagonal; then over the run the maximum and
/// the mean of both.
struct TrajectoryError {
    std::vector<double> rms, max;  ///< per frame
    double max_rms = 0, mean_rms = 0;
    double max_max = 0, mean_max = 0;
};
/// Errors if the frame counts or node counts differ, a frame is empty, or diagonal <= 0.
Result<TrajectoryError> trajectory_error(const Trajectory& a, const Trajectory& reference, double diagonal);

/// Error of one node over the run: per frame |a_node - r_node| / diagonal, its max and mean.
struct NodeError {
    std::vector<double> per_frame;
    double max = 0, mean = 0;
};
Result<NodeError> node_error(const Trajectory& a, const Trajectory& reference, int node, double diagonal);

/// Boundary deviation of a reduced model state: for every interface node, the
/// distance between its two copies (one per region), relative to the model's
/// bbox diagonal. `copies` are the reconstructed copy positions (3 per copy,
/// as reconstruct_copies in cpu_backend.hpp writes them).
struct BoundaryDeviation {
    double max = 0;                ///< over all interface nodes
    double rms = 0;                ///< over all interface nodes
    double max_constrained = 0;    ///< over the constrained (fortified) nodes only
    double max_unconstrained = 0;  ///< over the nodes that are only measured
    int nodes = 0;                 ///< interface nodes measured
};
Result<BoundaryDeviation> boundary_deviation(const Model& model, const std::vector<double>& copies);

/// Sum of the signed tet volumes at positions x [m^3].
double mesh_volume(const std::vector<Eigen::Vector3d>& x, const std::vector<std::array<int32_t, 4>>& tets);
/// Relative volume change V(x) / V(rest) - 1 (0 = volume kept).
double volume_change(const std::vector<Eigen::Vector3d>& rest, const std::vector<Eigen::Vector3d>& x,
                     const std::vector<std::array<int32_t, 4>>& tets);

/// Natural frequencies [Hz] of a reduced region: sqrt(max(lambda, 0)) / (2 pi)
/// of the model's eigenvalues (ascending; rigid modes give 0).
Eigen::VectorXd model_frequencies(const RegionModel& region);

/// The `count` lowest natural frequencies [Hz] of the full-space problem
/// K phi = omega^2 M phi on the free DOFs (anchored nodes removed; `anchored`
/// one flag per node, or empty). Dense solve for up to 1200 free DOFs or when
/// count is close to the DOF count, else Spectra shift-invert with a small
/// negative shift (never factorises a singular matrix: free bodies give 0 Hz
/// rigid modes). Ascending.
Result<Eigen::VectorXd> reference_frequencies(const Eigen::SparseMatrix<double>& K,
                                              const Eigen::SparseMatrix<double>& M,
                                              const std::vector<uint8_t>& anchored, int count);

/// Relative errors |a_i - b_i| / |b_i| over the common leading entries; 0 where
/// |b_i| < zero (rigid modes) and |a_i| < zero too, infinity where only b_i is ~0.
Eigen::VectorXd relative_errors(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double zero = 1e-6);

}  // namespace hm::metrics
