// hybridmodal — full-space reference solvers (for accuracy measurements, not the fast path).
#pragma once
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "hybridmodal/colliders.hpp"
#include "hybridmodal/mesh.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"

namespace hm::reference {

/// Full-space linear FEM, backward Euler:
///   (M + hC + h^2 K) v1 = M v0 + h (f - K u0),  u1 = u0 + h v1,  C = alpha M + beta K,
/// on every node of the mesh; anchored nodes are fixed (Dirichlet). One sparse
/// LDLT factorisation per time step size.
class LinearFem {
public:
    struct Desc {
        std::vector<double> E, nu, rho;      ///< per tet
        std::vector<uint8_t> anchored;       ///< per node
        bool lumped = false;
        double alpha = 0, beta = 0;
    };
    LinearFem(const TetMesh& mesh, const Desc& desc);
    ~LinearFem();
    /// One step with nodal forces f (3n, [N]).
    void step(double h, const Eigen::VectorXd& f);
    [[nodiscard]] const Eigen::VectorXd& displacement() const { return u_; }  ///< 3n [m]
    [[nodiscard]] const Eigen::VectorXd& velocity() const { return v_; }
    [[nodiscard]] const Eigen::VectorXd& lumped_mass() const { return lumped_; }  ///< n [kg]
    [[nodiscard]] const Eigen::SparseMatrix<double>& K() const { return K_; }
    [[nodiscard]] const Eigen::SparseMatrix<double>& M() const { return M_; }

private:
    struct Factor;
    Eigen::SparseMatrix<double> K_, M_, S_;  // S_: free-DOF selection (3n x nf)
    Eigen::VectorXd u_, v_, lumped_;
    double alpha_, beta_, h_ = -1;
    std::unique_ptr<Factor> factor_;
};

/// Full-space co-rotational linear FEM (the accuracy reference for large
/// rotations; docs/ACCURACY.md). Per tet e with rest nodes X_e and current nodes
/// x_e (12-vectors), the rotation R_e is the polar rotation of the deformation
/// gradient F = Ds Dm^-1 (SVD with the reflection fix, det R_e = +1), and
///   f_e = -R_e K_e (R_e^T x_e - X_e),   K_e the rest linear stiffness,
/// which is exactly zero under any rigid motion, whatever the angle.
///
/// Time stepping is LINEARLY IMPLICIT backward Euler, i.e. ONE Newton iteration
/// per step (no iteration to convergence): with the rotations of the current
/// state x0, K(x0) = sum_e R_e K_e R_e^T (rotation derivatives neglected) and
///   (M + h C + h^2 K(x0)) v1 = M v0 + h (f_ext + f_el(x0)),   C = alpha M + beta K(x0),
///   x1 = x0 + h v1,
/// solved with a sparse LDLT (Eigen SimplicialLDLT, pattern analysed once,
/// refactorised every step) on the free DOFs. Anchored nodes stay at rest.
/// For small deformations it reduces to LinearFem.
///
/// Rigid regions are NOT modelled as rigid bodies: their tets are a very stiff
/// isotropic material, E_rigid = rigid_factor * (max E of the non-rigid tets),
/// nu = 0.3, with their own rho (rigid_factor default 1e4).
///
/// CONTACT (docs/CONTACT.md, "Reference"; src/reference/reference_contact.cpp). The same
/// colliders as the runtime (hm::Collider: plane, sphere, box, capsule, triangle mesh, each
/// with Coulomb friction mu and restitution e), tested at every node of the tet boundary
/// (or Desc::contact.nodes) against every collider, as unilateral node constraints with
/// Coulomb friction, solved to a tolerance inside the linearly implicit step:
///  1. the unconstrained step v* = A^-1 b (A = (1 + h alpha) M + (h beta + h^2) K(x0));
///  2. detection: per tested node and collider, the swept query x0 -> x0 + h (v* - v_c)
///     (v_c the collider's surface velocity) with the speculative margin; a contact gets
///     a frame B = [n t1 t2] and the linear gap g(v) = phi0 + h n.(v - v_c) [m], where
///     phi0 = n.(x0 - p) with the surface point p and normal n where the segment enters
///     (or at the nearer end) — so a node fast enough to cross a thin collider in one step
///     is caught;
///  3. node impulses lambda = B [ln lt1 lt2] [N s] change the step's velocity by
///     A^-1 J^T lambda, exactly as forces do in the implicit system (the Delassus matrix
///     W = J A^-1 J^T from the step's own LDLT factor, dense, every contact coupled to every
///     other through the whole body); the conditions, per contact:
///       ln >= 0,  g >= -slop,  ln (g + slop) = 0            (unilateral, no adhesion)
///       |lt| <= mu ln, and lt opposes the end-of-step slip when |lt| = mu ln (Coulomb,
///       implicit: static friction holds exactly, sliding dissipates maximally),
///     solved by projected Gauss-Seidel over the contacts (normal with the exact diagonal,
///     friction in the isotropic metric of the tangential block's largest eigenvalue, then
///     onto the disk), warm-started from the last step's impulses, sweeping until no
///     impulse changes a velocity by more than tolerance * diag / h (or max_iterations);
///  4. restitution: a contact whose unconstrained approach speed -u_n* exceeds the impact
///     threshold (max(restitution_speed, 2 h |f_ext,i| / m_i)) and which would cross the
///     surface this step leaves with u_n >= -e u_n* instead of a closing gap;
///  5. the end positions are swept again; new contacts are added and the step re-solved
///     (at most max_detection_passes).
/// Energy: every contact impulse is dissipative (inelastic closing, kinetic friction
/// against the slip, restitution e <= 1); only a penetration deeper than the slop at the
/// start of a step (an initial overlap, or a curved surface's linearisation) is pushed
/// out, in one step. Colliders are kinematic (set_collider_pose), never pushed.
///
/// BODY-BODY CONTACT (ContactDesc::bodies; docs/CONTACT.md "Reference"). Several bodies are one
/// FEM system on the disjoint union of their meshes (make_body_union: body b owns a node range;
/// one step matrix, one factorisation, so all contacts are coupled exactly). In step 2, each
/// tested node i of body a is also tested against every other body b: the nearest of b's
/// tet-boundary triangles to i at the start of the step (both bodies at x0; ties at an edge or
/// corner go to the face whose normal points most towards i; the face i pressed on last step is
/// kept while it is within slop + margin of the nearest), a contact when the planned step brings
/// the gap along that face's outward normal n below the margin (a node deeper than a quarter of
/// b's diagonal is left alone; no swept test between bodies). The contact point on b is the
/// closest point's barycentric combination of the triangle's nodes with weights w, fixed for
/// the step, so the gap is linear in v:
///   g(v) = n.(x0_i - sum_j w_j x0_j) + h n.(v_i - sum_j w_j v_j),
/// and the impulse acts +B lambda on node i and -w_j B lambda on the triangle's nodes (equal
/// and opposite: momentum is kept). The same conditions and sweeps as collider contacts, with
/// body_friction and body_restitution. Both ways (b's nodes against a's triangles too), as the
/// runtime does. Self-contact is not detected.
class CorotationalFem {
public:
    /// Contact settings of the reference (lengths as fractions of the mesh's bbox diagonal).
    struct ContactDesc {
        std::vector<Collider> colliders;     ///< kinematic shapes (empty: no contact)
        std::vector<int32_t> nodes;          ///< tested nodes (empty: every node of the tet boundary)
        double margin = 1e-3;                ///< speculative distance [fraction of diag], >= 0
        double slop = 1e-4;                  ///< penetration left alone [fraction of diag], >= 0
        double restitution_speed = 0;        ///< [m/s] impacts slower than this do not bounce (>= 0; the
                                             ///< threshold is also at least 2 h |f_ext,i| / m_i per node)
        int max_iterations = 2000;           ///< Gauss-Seidel sweeps per detection pass, >= 1
        double tolerance = 1e-8;             ///< stop when a sweep changes no velocity by more than
                                             ///< tolerance * diag / h [m/s] (> 0)
        int max_detection_passes = 4;        ///< >= 1
        /// BODIES: per node, the body it belongs to (empty: the mesh is one body). With two or
        /// more bodies the mesh is their disjoint union (make_body_union; no tet may join two
        /// bodies) and bodies touch each other: every tested node against the tet-boundary
        /// triangles of every other body (below). margin and slop are then fractions of each
        /// body's own diagonal (as the runtime's), not of the whole mesh's.
        std::vector<int32_t> bodies;
        double body_friction = 0.5;          ///< Coulomb mu between two bodies (the runtime's default)
        double body_restitution = 0;         ///< restitution between two bodies, in [0, 1]
    };
    /// What the last step's contact did.
    struct ContactStats {
        int candidates = 0;            ///< node-collider pairs detected (incl. speculative)
        int active = 0;                ///< with a positive normal impulse
        int sticking = 0, sliding = 0; ///< of the active ones
        int iterations = 0;            ///< Gauss-Seidel sweeps over all detection passes
        int passes = 0;                ///< detection passes
        bool converged = true;         ///< the sweeps reached the tolerance in every pass
        double max_penetration = 0;    ///< deepest tested node inside a collider at the end of the step [m]
        double normal_impulse = 0;     ///< sum of ln [N s]
        int body_active = 0;           ///< active contacts between two bodies (of `active`)
        double max_body_penetration = 0;  ///< deepest tested node inside another body at the end of the step [m]
    };
    struct Desc {
        std::vector<double> E, nu, rho;      ///< per tet ([Pa], -, [kg/m^3]); E, nu of rigid tets are replaced
        std::vector<uint8_t> anchored;       ///< per node: fixed at its rest position (empty: none)
        std::vector<uint8_t> rigid;          ///< per tet: part of a rigid region (empty: none)
        bool lumped = false;                 ///< lumped (row-sum) instead of consistent mass
        double alpha = 0, beta = 0;          ///< Rayleigh damping C = alpha M + beta K(x)
        double rigid_factor = 1e4;           ///< E_rigid = rigid_factor * max deformable E
        double rigid_nu = 0.3;               ///< Poisson ratio of the rigid tets
        ContactDesc contact;                 ///< colliders and contact settings (none by default)
    };
    /// The mesh should be valid (validate_tet_mesh). desc sizes must match it
    /// (E, nu, rho, rigid: one per tet or rigid empty; anchored: one per node or
    /// empty) with E > 0 for non-rigid tets; otherwise the solver is unusable:
    /// status() says why and step() returns that error. Never throws.
    CorotationalFem(const TetMesh& mesh, const Desc& desc);
    /// Constructs and returns status() as an error if the desc was rejected.
    static Result<CorotationalFem> create(const TetMesh& mesh, const Desc& desc);
    [[nodiscard]] const Status& status() const { return status_; }
    ~CorotationalFem();
    CorotationalFem(CorotationalFem&&) noexcept;
    CorotationalFem& operator=(CorotationalFem&&) noexcept;

    /// One linearly implicit step of size h [s] with world nodal forces f_ext (3n, [N]).
    /// Returns an error (state unchanged) if the factorisation fails or the result is not finite.
    Status step(double h, const Eigen::VectorXd& f_ext);

    /// Kinematic collider i: its pose now and its velocity over the next step (validated by
    /// Collider::set_pose / set_velocity; an unknown index is an error; nothing changes on error).
    Status set_collider_pose(size_t i, const ColliderPose& pose, const ColliderVelocity& velocity = {});
    [[nodiscard]] const std::vector<Collider>& colliders() const;
    [[nodiscard]] const std::vector<int32_t>& contact_nodes() const;  ///< the tested nodes
    [[nodiscard]] const ContactStats& last_contact() const;            ///< of the last step

    /// SOFT POSITION CONSTRAINT: the reference's form of the runtime's soft drag
    /// (World::add_position_constraint with stiffness > 0, docs/RUNTIME.md): a zero-length
    /// spring of stiffness k [N/m] between node `node` and a target point p [m],
    ///   f_node = -k (x_node - p),
    /// integrated implicitly like the elastic forces: h^2 k joins the node's diagonal of the
    /// step matrix and the step applies the end-of-step force -k (x0 + h v1 - p), with p the
    /// target set for the end of the step (set_soft_target before step()). Not damped (no
    /// Rayleigh term), as the runtime's soft rows have none. On an anchored node it does
    /// nothing (the anchor takes the pull). Returns the constraint's index; errors (node out of
    /// range, k not finite and > 0, target not finite) change nothing.
    Result<size_t> add_soft_constraint(int node, const Eigen::Vector3d& target, double stiffness);
    /// New target [m] of soft constraint i (an unknown index or a non-finite target is an error).
    Status set_soft_target(size_t i, const Eigen::Vector3d& target);
    /// The spring force -k (x_node - p) [N] of soft constraint i at the current state (zero for
    /// an unknown index).
    [[nodiscard]] Eigen::Vector3d soft_force(size_t i) const;
    [[nodiscard]] size_t soft_constraints() const;

    [[nodiscard]] const Eigen::VectorXd& positions() const { return x_; }  ///< 3n world positions [m]
    [[nodiscard]] const Eigen::VectorXd& velocity() const { return v_; }   ///< 3n [m/s]
    [[nodiscard]] std::vector<Eigen::Vector3d> node_positions() const;      ///< positions() as points
    [[nodiscard]] const Eigen::VectorXd& rest_positions() const { return X_; }
    /// Sets the state (3n each). Anchored nodes keep whatever is given.
    void set_state(const Eigen::VectorXd& x, const Eigen::VectorXd& v);

    /// Elastic force f_el(x) = sum_e -R_e K_e (R_e^T x_e - X_e) (3n, [N]) at positions x.
    [[nodiscard]] Eigen::VectorXd elastic_force(const Eigen::VectorXd& x) const;
    /// Per-tet polar rotations at positions x.
    [[nodiscard]] std::vector<Eigen::Matrix3d> rotations(const Eigen::VectorXd& x) const;

    [[nodiscard]] const Eigen::SparseMatrix<double>& rest_stiffness() const { return K0_; }  ///< 3n x 3n, K(X)
    [[nodiscard]] const Eigen::SparseMatrix<double>& mass_matrix() const { return M_; }      ///< 3n x 3n
    [[nodiscard]] const Eigen::VectorXd& lumped_mass() const { return lumped_; }             ///< n [kg]
    [[nodiscard]] const std::vector<uint8_t>& anchored() const { return anchored_; }
    [[nodiscard]] double rigid_E() const { return rigid_E_; }  ///< E used for rigid tets (0 if none)

    /// Builds a Desc for `mesh` from a scene and the region of each tet (e.g.
    /// Model::tet_region, indices into scene.regions): materials per region,
    /// rigid regions flagged (their E is set to the stiff value), anchors from
    /// scene.anchors (same box test as the bake), mass lumping and Rayleigh
    /// damping from the scene. Errors on mismatched sizes or unknown materials.
    static Result<Desc> from_scene(const TetMesh& mesh, const SceneDesc& scene, const std::vector<int32_t>& tet_region);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    Eigen::SparseMatrix<double> K0_, M_;
    Eigen::VectorXd X_, x_, v_, lumped_;
    std::vector<uint8_t> anchored_;
    double rigid_E_ = 0;
    Status status_;
};

/// Several meshes as one (their disjoint union, in order): nodes and tets of mesh k follow those
/// of mesh k-1. `body` (one per node) is ContactDesc::bodies; node_offset[k] the first node of
/// mesh k (node_offset.back() = all nodes), tet_offset likewise for tets.
struct BodyUnion {
    TetMesh mesh;
    std::vector<int32_t> body;
    std::vector<int32_t> node_offset, tet_offset;
};
BodyUnion make_body_union(const std::vector<TetMesh>& meshes);

}  // namespace hm::reference
