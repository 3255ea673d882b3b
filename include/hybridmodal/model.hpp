// hybridmodal — the immutable baked model (asset) and its file format.
//
// A Model holds everything the runtime needs: per-region modal bases Phi,
// modal-rotation matrices Psi, eigenvalues, rest positions, interfaces with
// their constrained nodes, the fortified boundary-constraint matrix G, and the
// render-mesh embedding. It is produced by bake() (bake.hpp) or load_model(),
// never modified afterwards, and shared by any number of bodies.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"

namespace hm {

/// One tet of a deformable region for the nonlinear tier (derived at bake/load time): its
/// local nodes, rest shape gradients g_a (rows, [1/m]; F = sum_a x_a g_a^T), rest volume [m^3]
/// and Lame parameters [Pa] of the region's material.
struct TetElement {
    std::array<int32_t, 4> local{};
    Eigen::Matrix<double, 4, 3> g = Eigen::Matrix<double, 4, 3>::Zero();
    double volume = 0, lambda = 0, mu = 0;
};

/// One region's reduced basis. Local node i of the region is input node nodes[i].
/// Row 3*i+c of phi / psi is node i, component c (x, y, z).
struct RegionModel {
    std::string name;
    RegionKind kind = RegionKind::Deformable;
    std::string material_name;
    Material material;
    std::vector<int32_t> nodes;      ///< local node -> input node index
    std::vector<int32_t> tets;       ///< input tet indices of this region
    std::vector<uint8_t> anchored;   ///< per local node: 1 if fixed to the world
    Eigen::MatrixXd phi;             ///< (3 n) x k displacement basis [m per unit q], M-orthonormal
    Eigen::MatrixXd psi;             ///< (3 n) x k modal rotation [rad per unit q]
    Eigen::VectorXd eigenvalues;     ///< k, ascending [rad^2/s^2]
    Eigen::VectorXd node_mass;       ///< lumped nodal mass per local node [kg]
    int rigid_modes = 0;             ///< leading zero-eigenvalue (rigid-body) modes
    double mass = 0;                 ///< [kg]
    Eigen::Vector3d center_of_mass = Eigen::Vector3d::Zero();  ///< [m]
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();         ///< about the centre of mass [kg m^2]
    /// Derived: float copy of the basis, node-major for one streaming pass: node i's block
    /// is 6 rows of basis_stride floats at basis_f[6 * basis_stride * i]: Phi_i x, y, z,
    /// then Psi_i x, y, z (k values, zero-padded to basis_stride, a multiple of 16). Used
    /// by the CPU reconstruction and the warped force projection (half the bytes of double).
    std::vector<float> basis_f;
    int basis_stride = 0;
    /// Derived: sum_i m_i Phi_i^T (k x 3): the projection of a uniform acceleration a
    /// (gravity without warping) is mass_phi * a.
    Eigen::MatrixXd mass_phi;
    /// Derived (deformable regions): the region's tets for the nonlinear tier (BodyDesc::nonlinear).
    std::vector<TetElement> elements;
    int offset = 0;                  ///< first reduced coordinate of this region in a body's q (derived)
    int copy_offset = 0;             ///< first node copy of this region (derived); copy = copy_offset + local

    [[nodiscard]] int modes() const { return static_cast<int>(eigenvalues.size()); }
    [[nodiscard]] int local_nodes() const { return static_cast<int>(nodes.size()); }
};

/// Nodes shared by two regions. Both copies exist, one in each region.
struct InterfaceModel {
    int region_a = 0, region_b = 0;     ///< region indices (a < b)
    std::vector<int32_t> nodes;         ///< input node indices on the interface
    std::vector<int32_t> local_a;       ///< the same nodes as local indices in region a
    std::vector<int32_t> local_b;       ///< ... and in region b
    std::vector<int32_t> constrained;   ///< positions in `nodes` tied by fortified constraints
};

/// A vertex as a weighted sum of node copies: x = sum_j weight[j] * x(copy[j]).
/// A node copy is a region's local node: copy = regions[r].copy_offset + local.
/// Render vertices use the 4 copies of their tet's nodes (same region); a tet
/// node on an interface uses its copies with equal weights (unused slots: weight 0).
struct EmbeddedVertex {
    int32_t region = 0;                  ///< region of the tet (of the first copy for tet nodes)
    int32_t tet = -1;                    ///< input tet index (-1 for tet nodes)
    std::array<int32_t, 4> copy{};       ///< node copies
    std::array<double, 4> weight{};      ///< barycentric weights (sum 1; may be < 0 just outside)
    double distance = 0;                 ///< distance to the tet [m], 0 if inside
};

/// The render mesh and its embedding. Without a scene surface it is the tet
/// mesh's boundary, each vertex embedded exactly at one node.
struct RenderMesh {
    std::vector<Eigen::Vector3d> rest;               ///< [m]
    std::vector<std::array<int32_t, 3>> triangles;
    std::vector<EmbeddedVertex> embedding;           ///< one per vertex
    std::vector<int32_t> node_of_vertex;             ///< input node if the vertex is a tet node, else -1
    bool from_tet_boundary = true;
};

/// Bake settings and timings, kept for `info`.
struct BakeInfo {
    bool lumped_mass = false;
    int max_constrained_nodes = -1;  ///< as requested (-1 = default)
    std::string mesh_source;
    std::string surface_source;
    std::vector<std::pair<std::string, double>> stage_seconds;  ///< e.g. {"assembly", 0.12}
    double total_seconds = 0;
    std::vector<std::string> warnings;
};

struct Model {
    std::vector<Eigen::Vector3d> rest_positions;  ///< input nodes [m]
    std::vector<std::array<int32_t, 4>> tets;     ///< input tets
    std::vector<int32_t> tet_region;              ///< region index per tet
    std::vector<RegionModel> regions;
    std::vector<InterfaceModel> interfaces;
    RenderMesh render;
    BakeInfo info;

    // Derived at bake/load time (not stored): the fortified boundary constraints.
    // Rows: for every constrained interface node b of interface (a, r):
    //   Phi_a,b q_a - Phi_r,b q_r = 0 and Psi_a,b q_a - Psi_r,b q_r = 0.
    // boundary_G is the full-row-rank equivalent U_r^T G from an SVD of G.
    Eigen::MatrixXd boundary_G_raw;           ///< 6 * constrained x total_modes
    Eigen::MatrixXd boundary_G;               ///< rank x total_modes (orthonormal rows)
    Eigen::VectorXd boundary_singular_values; ///< of boundary_G_raw, descending
    int boundary_rank = 0;                    ///< rank of [G_raw; floating rows]
    int total_modes = 0;

    // Floating frame (issue 7): a model with no anchored node is free. Its bodies
    // get a rigid frame (position, orientation, momenta) that carries the global
    // motion; the modal coordinates are relative to it, held there by 6 linear
    // mean-axis (Tisserand) conditions on q built from the lumped masses:
    //   sum_i m_i u_i = 0,  sum_i m_i (X_i - c) x u_i = 0   (u_i = Phi_i q, all copies).
    // These rows are stacked under G_raw before the SVD, so boundary_G holds both.
    bool floating = false;
    Eigen::MatrixXd floating_G;                    ///< 6 x total_modes (empty when anchored)
    double frame_mass = 0;                         ///< total lumped mass [kg]
    Eigen::Vector3d frame_com = Eigen::Vector3d::Zero();      ///< rest centre of mass [m]
    Eigen::Matrix3d frame_inertia = Eigen::Matrix3d::Zero();  ///< about frame_com, model axes [kg m^2]
    /// First-order change of frame_inertia with the modal coordinates: column j is
    /// dI/dq_j = sum_i m_i (2 (r_i . phi_ij) 1 - r_i phi_ij^T - phi_ij r_i^T) (r_i = X_i - c, all
    /// copies), packed (xx, yy, zz, xy, xz, yz). A free body turns with the inertia of its
    /// deformed shape, I(q) = frame_inertia + sum_j q_j dI/dq_j (frame_inertia_at), which is what
    /// makes the centrifugal load on the modes conservative (docs/RUNTIME.md "Floating frame").
    /// Derived by finalize(), not stored in the file. Empty when anchored.
    Eigen::Matrix<double, 6, Eigen::Dynamic> frame_inertia_modes;
    double bbox_diagonal = 0;                 ///< of the rest nodes [m]

    /// I(q) of a free model, first order in q (frame_inertia_modes), model axes [kg m^2].
    [[nodiscard]] Eigen::Matrix3d frame_inertia_at(const Eigen::VectorXd& q) const;
    /// Free reduced DOFs left after the boundary constraints (total_modes - rank G).
    [[nodiscard]] int free_dofs() const { return total_modes - boundary_rank; }
    /// Region index that owns local copies of input node `node` (first one), -1 if none.
    [[nodiscard]] int region_of_node(int node) const;
    /// Local index of input node `node` in `region`, -1 if absent.
    [[nodiscard]] int local_index(int region, int node) const;

    /// Recomputes the derived data (offsets, G, bbox, node lookup). Called by
    /// bake() and load_model(); returns an error if the stored data is inconsistent.
    Status finalize();

    // node -> (region, local) list, built by finalize()
    std::vector<std::vector<std::pair<int32_t, int32_t>>> node_copies;
    std::vector<EmbeddedVertex> node_embedding;  ///< per input node: its copies, equal weights
    std::vector<int32_t> copy_region;            ///< region of each copy
    std::vector<int32_t> copy_local;             ///< local index of each copy
    int total_copies = 0;
    uint64_t instance_id = 0;  ///< unique per finalize() in this process (cache keys)
    std::vector<std::array<int32_t, 3>> boundary_triangles;  ///< tet-mesh boundary, input nodes, outward
};

using ModelPtr = std::shared_ptr<const Model>;

/// File format: "HMODEL01" magic, u32 format version, u64 payload size,
/// u64 FNV-1a checksum of the payload, then the payload (little endian).
inline constexpr uint32_t kModelFormatVersion = 1;

Status save_model(const Model& model, const std::string& path);
Result<Model> load_model(const std::string& path);
/// In-memory variants (used by the fuzzer and tests).
std::vector<uint8_t> serialize_model(const Model& model);
Result<Model> deserialize_model(const uint8_t* data, size_t size, const std::string& source);

}  // namespace hm
