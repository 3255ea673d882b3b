// hybridmodal — scene description (JSON scene files, see docs/SCENE.md).
//
// A scene says which mesh to read, how its tets split into deformable and rigid
// regions, the materials, anchors, the interface cap, and (for `simulate`) the
// simulation settings and timed actions. Paths are resolved relative to the
// scene file. Units: SI (m, kg, s, Pa, N, rad).
#pragma once
#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hybridmodal/status.hpp"

namespace hm {

/// Isotropic linear elastic material.
struct Material {
    double E = 1e6;     ///< Young's modulus [Pa]
    double nu = 0.3;    ///< Poisson ratio, in [0, 0.5)
    double rho = 1000;  ///< density [kg/m^3]
};

enum class RegionKind : uint8_t { Deformable = 0, Rigid = 1 };

/// Axis-aligned box [lo, hi] in mesh coordinates [m].
struct Box {
    Eigen::Vector3d lo = Eigen::Vector3d::Zero();
    Eigen::Vector3d hi = Eigen::Vector3d::Zero();
    [[nodiscard]] bool contains(const Eigen::Vector3d& p) const {
        return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
    }
};

/// Which tets a region takes.
struct RegionSelect {
    enum class Type : uint8_t { Rest, Attribute, Box } type = Type::Rest;
    int attribute = 0;  ///< TetGen region attribute or Gmsh physical tag (Type::Attribute)
    Box box;            ///< tets whose centroid is inside (Type::Box)
};

struct RegionDesc {
    std::string name;
    RegionKind kind = RegionKind::Deformable;
    std::string material;  ///< key into SceneDesc::materials
    int modes = 20;        ///< modes kept (deformable); ignored for rigid
    bool all_modes = false;  ///< "modes": "all" — dense solve, every mode (small meshes)
    /// "modal_derivatives": the basis also spans the modal derivatives (Barbic and James 2005)
    /// of this many leading vibration modes, m (m + 1) / 2 vectors more, re-diagonalised so the
    /// rest stiffness stays diagonal (every tier can use the model). -1: the default, 0 unless
    /// the scene's deformation is "nonlinear" (then 9, capped by the region's free DOFs).
    int modal_derivatives = -1;
    RegionSelect select;
};

enum class Integrator : uint8_t { BackwardEuler = 0, Newmark = 1 };

/// Where a body's contact sample points come from (docs/CONTACT.md).
enum class ContactSamples : uint8_t {
    TetBoundary = 0,    ///< the nodes of the tet mesh's boundary faces
    RenderSurface = 1,  ///< the vertices of the embedded render surface (needs "surface")
};

/// How the rigid regions of a hybrid body move (docs/RUNTIME.md, "Rigid regions").
enum class RigidKinematics : uint8_t {
    /// True rigid bodies (default): x = c + R (X - c0), the rotation exact at any angle,
    /// the reduced velocity the body twist, the pose moved by the SE(3) exponential; the
    /// fortified interface rows are linearised each step and corrected until they hold.
    Exact,
    /// The paper's form: the rigid modes warped like the flesh, u = W(theta) Phi q, so
    /// the part's translation is turned by its own rotation (a displaced part that turns
    /// orbits its rest position). Kept to measure the difference.
    Warped,
};

/// How a warped deformable region projects world forces onto its modes (docs/RUNTIME.md
/// "Force projection"). With u_i = W(w_i) Phi_i q and w_i = Psi_i q:
/// - Consistent (default): the generalised force of the warped positions, J^T f with
///   J_i = d u_i / dq = W(w_i) Phi_i + D_i Psi_i (D_i = d(W(w) u_L)/dw, warping.hpp):
///   f_q = sum_i Phi_i^T W(w_i)^T f_i + Psi_i^T D_i^T f_i. A constant force field is then
///   conservative on the warped shape: a soft body under gravity cannot gain energy.
/// - Rotated: the modal-warping paper's f_q = sum_i Phi_i^T R(w_i)^T f_i, not the gradient of
///   any potential; soft bodies under their own weight gain energy (docs/STABILITY.md).
/// Without warping both are Phi_i^T f_i. Rigid regions project as before in both. Point forces
/// (World::add_node_force / add_region_force) project rotated in the warped tier; in the
/// rotation-aware nonlinear tier (nonlinear + warping) they follow this choice, J^T f when
/// Consistent (docs/RUNTIME.md "Force projection").
enum class ForceProjection : uint8_t { Consistent = 0, Rotated = 1 };

struct SimulationDesc {
    double dt = 0.01;                       ///< time step [s]
    Integrator integrator = Integrator::BackwardEuler;
    double alpha = 0.0;                     ///< Rayleigh mass damping [1/s]
    double beta = 0.0;                      ///< Rayleigh stiffness damping [s]
    Eigen::Vector3d gravity{0, -9.81, 0};   ///< [m/s^2]
    bool warping = true;
    /// "deformation": "linear" (warping false), "warped" (the paper, default) or "nonlinear":
    /// exact co-rotational elastic forces in the basis (docs/ACCURACY.md), with x = X + Phi q
    /// (warping false, the default there) or the rotation-aware warped kinematics ("warping": true,
    /// which rigid regions need; BodyDesc::nonlinear).
    bool nonlinear = false;
    /// "cubature": the nonlinear tier's cubature tolerance (BodyDesc::cubature_tolerance; 0 =
    /// every tet), in [0, 1).
    double cubature_tolerance = 1e-2;
    RigidKinematics rigid_kinematics = RigidKinematics::Exact;  ///< "rigid_kinematics": "exact" | "warped"
    ForceProjection force_projection = ForceProjection::Consistent;  ///< "force_projection": "consistent" | "rotated"
    ContactSamples contact_samples = ContactSamples::TetBoundary;  ///< "contact_samples"
};

/// A timed action for `simulate`. Keys are linearly interpolated in time and
/// held after the last key.
struct ActionDesc {
    enum class Type : uint8_t { Force, Drag, Orient } type = Type::Force;
    // force: newtons on EACH node whose rest position is in the box, active in [start, end)
    Box box;
    Eigen::Vector3d force = Eigen::Vector3d::Zero();  ///< [N]
    double start = 0.0, end = 1e300;                  ///< [s]
    // drag: position constraint on the node nearest `near`; keys = (t, x, y, z)
    Eigen::Vector3d near = Eigen::Vector3d::Zero();
    bool soft = false;
    double stiffness = 0.0;  ///< soft drag spring [N/m]; 0 = default (1000 N/m)
    // orient: orientation constraint on region `region`; keys = (t, rx, ry, rz) rotation vector [rad]
    std::string region;
    std::vector<std::array<double, 4>> keys;
};

/// Initial state of a free body (issue 7); about the centre of mass.
struct InitialState {
    std::optional<Eigen::Vector3d> position;  ///< where the centre of mass starts [m]
    Eigen::Vector3d rotation = Eigen::Vector3d::Zero();          ///< rotation vector [rad]
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();          ///< [m/s]
    Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  ///< [rad/s]
};

/// A collider of the scene ("colliders", docs/SCENE.md): shape parameters in world
/// coordinates [m, rad]. Checked by the parser; make_collider (colliders.hpp) builds it.
struct ColliderDesc {
    enum class Type : uint8_t { Plane = 0, Sphere = 1, Box = 2, Capsule = 3, Mesh = 4 } type = Type::Plane;
    Eigen::Vector3d point = Eigen::Vector3d::Zero();      ///< plane: a point on it [m]
    Eigen::Vector3d normal = Eigen::Vector3d::UnitY();    ///< plane: outward normal (normalised)
    Eigen::Vector3d center = Eigen::Vector3d::Zero();     ///< sphere, box [m]
    double radius = 0;                                    ///< sphere, capsule [m], >= 0
    Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();  ///< box [m], > 0
    Eigen::Vector3d rotation = Eigen::Vector3d::Zero();   ///< box: rotation vector [rad]
    Eigen::Vector3d a = Eigen::Vector3d::Zero();          ///< capsule segment ends [m]
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    std::string path;                                     ///< mesh: file, resolved against the scene's folder
    double friction = 0.5;                                ///< Coulomb coefficient, >= 0
    double restitution = 0.0;                             ///< in [0, 1]
    std::string where;                                    ///< "<scene>: colliders[i]" for messages
};

struct SceneDesc {
    std::string path;          ///< the scene file (empty for in-memory scenes)
    std::string mesh;          ///< tet mesh path, resolved against the scene's folder
    std::string surface;       ///< optional render surface path (resolved), empty if none
    /// "surface_weld": merge the render surface's vertices at identical positions when it
    /// is read through assimp (STL, PLY, glTF, ...; SurfaceReadOptions::weld). Default on;
    /// false keeps the vertices as the file gives them (STL: 3 per triangle). OBJ/OFF: no effect.
    bool surface_weld = true;
    std::map<std::string, Material> materials;
    bool lumped_mass = false;  ///< "mass": "lumped" (default "consistent")
    std::vector<RegionDesc> regions;
    std::vector<Box> anchors;
    int max_constrained_nodes = -1;  ///< per interface; -1 = default derived from the modes
    /// "interface": {"attachment_modes": ...}: add to each deformable region, per rigid
    /// region it touches, the 6 static shapes of the region following that rigid part
    /// (docs/SCENE.md). Default on; false = the plain vibration basis.
    bool attachment_modes = true;
    SimulationDesc simulation;
    std::vector<ActionDesc> actions;
    InitialState initial;
    /// "instances": several bodies of the same model, each with its own initial state.
    /// Empty when not given; when given (at least one), `initial` is instances[0].
    std::vector<InitialState> instances;
    std::vector<ColliderDesc> colliders;  ///< "colliders"
};

/// Parses a scene from JSON text. `base_dir` resolves relative paths; `source`
/// names the text in messages (usually the file path). Unknown keys, wrong
/// types, missing materials, E <= 0, nu outside [0, 0.5), rho <= 0, a bad
/// select... are errors that give the JSON path, e.g.
/// "scene.json: regions[1].material: unknown material 'bone'".
Result<SceneDesc> parse_scene(const std::string& json_text, const std::string& base_dir,
                              const std::string& source);

/// Reads and parses a scene file.
Result<SceneDesc> load_scene(const std::string& path);

/// Evaluates keyframes at time t (linear interpolation, held before the first and after the last).
Eigen::Vector3d eval_keys(const std::vector<std::array<double, 4>>& keys, double t);

struct BodyDesc;  // world.hpp
struct Model;     // model.hpp

/// The BodyDesc of a scene's body (include world.hpp to call it; bake component,
/// src/scene/scene_body.cpp): every per-body simulation setting of `sim` (integrator,
/// damping alpha and beta, warping, rigid_kinematics, force_projection, contact_samples)
/// and the placement of `in` (one element of SceneDesc::instances, or SceneDesc::initial):
/// the model rotated by in.rotation about its centre of mass m.frame_com, which is then put
/// at in.position (kept where it is if unset), with in.velocity and in.angular_velocity
/// (World::create_body uses them for a free body only). dt and gravity are the world's and
/// the step's, not the body's. The one fill that `simulate`, `render`, `view` and the
/// evaluation harness's reduced run use.
BodyDesc body_desc(const SimulationDesc& sim, const InitialState& in, const Model& m);

}  // namespace hm
