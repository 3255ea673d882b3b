// World: body and constraint slots with generation-checked handles, stepping,
// read-back. Every API call validates its arguments and leaves the world
// unchanged on error.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "backend/cpu/worker_pool.hpp"
#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "runtime/nonlinear_force.hpp"
#include "runtime/contact_solve.hpp"
#include "hybridmodal/world.hpp"
#include "runtime/body.hpp"

namespace hm {

struct World::Impl {
    WorldDesc desc;
    struct BodySlot {
        std::optional<rt::Body> body;
        uint32_t generation = 1;
    };
    struct ConstraintSlot {
        std::optional<rt::Manip> c;
        BodyId body;
        uint32_t generation = 1;
    };
    std::vector<BodySlot> bodies;
    std::vector<uint32_t> free_bodies;
    std::vector<ConstraintSlot> constraints;
    std::vector<uint32_t> free_constraints;
    /// Nonlinear tier: cubatures built so far, per (model, tolerance); shared by the bodies.
    struct CubatureEntry {
        std::weak_ptr<const Model> model;
        double tolerance = 0;
        bool warped = false;  ///< trained on the rotation-aware kinematics
        std::shared_ptr<const std::vector<rt::RegionCubature>> cubature;
    };
    std::vector<CubatureEntry> cubatures;
    struct ColliderSlot {
        std::optional<Collider> c;
        uint32_t generation = 1;
    };
    std::vector<ColliderSlot> colliders;
    std::vector<uint32_t> free_colliders;
    Collider* getcol(ColliderId id) {
        if (id.index == 0 || id.index > colliders.size()) return nullptr;
        auto& s = colliders[id.index - 1];
        return (s.c && s.generation == id.generation) ? &*s.c : nullptr;
    }
    // Without the engine's parallel_for: one persistent pool for the steps and the default
    // backend (declared before the backend, which may use it, so it is destroyed after it).
    std::unique_ptr<cpu::WorkerPool> pool;
    ParallelFor pool_pf;
    std::unique_ptr<ReconstructionBackend> backend;
    /// The task system: the engine's, else the pool's (null: serial).
    [[nodiscard]] const ParallelFor* tasks() const {
        return desc.parallel_for ? &desc.parallel_for : (pool ? &pool_pf : nullptr);
    }

    rt::Body* get(BodyId id) {
        if (id.index == 0 || id.index > bodies.size()) return nullptr;
        auto& s = bodies[id.index - 1];
        return (s.body && s.generation == id.generation) ? &*s.body : nullptr;
    }
    const rt::Body* get(BodyId id) const { return const_cast<Impl*>(this)->get(id); }
    void wake_all() {
        for (auto& s : bodies)
            if (s.body) rt::wake(*s.body);
    }
    Result<ConstraintId> add_constraint(BodyId id, const rt::Manip& c);
    /// Reconstructs a batch of `bodies` (batch order) and, when the backend can, projects each
    /// warped body's next-step field in the same pass (rt::Body::fused; reduced_force uses it).
    Status reconstruct_fused(ReconstructBatch& batch, rt::Body* const* list, HostVertices* out) {
        const int nb = batch.bodies;
        std::vector<ForceField> fields(nb);
        std::vector<const ForceField*> ptrs(nb, nullptr);
        std::vector<double> proj;
        bool any = false;
        if (backend->supports_projection() && nb > 0) {
            for (int i = 0; i < nb; ++i) {
                list[i]->fused.valid = false;
                if (!list[i]->desc.warping) continue;
                fields[i] = rt::predicted_field(*list[i], desc.gravity);
                if (fields[i].accel.squaredNorm() > 0 || fields[i].omega.squaredNorm() > 0) ptrs[i] = &fields[i], any = true;
            }
            if (any) {
                proj.resize(static_cast<size_t>(nb) * batch.model->total_modes);
                batch.fields = ptrs.data();
                batch.projections = proj.data();
            }
        }
        const Status st = backend->reconstruct(batch, out);
        if (!st || !any) return st;
        const int Q = batch.model->total_modes;
        for (int i = 0; i < nb; ++i) {
            if (!ptrs[i]) continue;
            auto& F = list[i]->fused;
            F.valid = true;
            F.q = list[i]->q;
            F.field = fields[i];
            F.f = Eigen::Map<const Eigen::VectorXd>(proj.data() + static_cast<size_t>(i) * Q, Q);
        }
        return st;
    }
    ConstraintSlot* getc(ConstraintId id) {
        if (id.index == 0 || id.index > constraints.size()) return nullptr;
        auto& s = constraints[id.index - 1];
        return (s.c && s.generation == id.generation) ? &s : nullptr;
    }
};

namespace {
std::string bad_body(BodyId id) {
    return "unknown or destroyed body handle (index " + std::to_string(id.index) + ", generation " +
           std::to_string(id.generation) + ")";
}
bool finite3(const Eigen::Vector3d& v) { return v.allFinite(); }

// Can the model move at all, and can every region that has reduced coordinates move?
// A free model always can (its floating frame carries 6 DOFs). For an anchored model a
// region with no coordinate (fully held by its anchors) is simply static; a region with
// coordinates that the fortified boundary rows fix completely is a bake mistake (more
// constrained interface nodes than its modes can follow): its modes are dead weight and
// its free interface nodes tear away from the neighbour. Coordinate j is fixed by the rows
// iff it lies in their row space: |boundary_G e_j| = 1 (boundary_G has orthonormal rows).
Status check_movable(const Model& m) {
    if (m.floating) return Status::ok();
    if (m.total_modes == 0)
        return Status::error("the model cannot move: every region is held by its anchors (0 reduced coordinates); "
                             "a static object needs no body");
    if (m.free_dofs() <= 0)
        return Status::error("the model cannot move: the fortified boundary constraints (rank " +
                             std::to_string(m.boundary_rank) + ") fix all " + std::to_string(m.total_modes) +
                             " reduced coordinates; bake with fewer constrained interface nodes "
                             "(interface.max_constrained_nodes) or more modes");
    for (const auto& R : m.regions) {
        if (R.modes() == 0) continue;
        bool fixed = m.boundary_rank > 0;
        for (int j = 0; j < R.modes() && fixed; ++j) fixed = 1 - m.boundary_G.col(R.offset + j).squaredNorm() < 1e-8;
        if (!fixed) continue;
        std::string with;
        for (const auto& I : m.interfaces) {
            const int other = &m.regions[I.region_a] == &R ? I.region_b : &m.regions[I.region_b] == &R ? I.region_a : -1;
            if (other >= 0 && !I.constrained.empty())
                with += (with.empty() ? "'" : ", '") + m.regions[other].name + "' (" + std::to_string(I.constrained.size()) +
                        " constrained nodes)";
        }
        return Status::error("region '" + R.name + "' cannot move: the fortified boundary constraints" +
                             (with.empty() ? std::string() : " with " + with) + " fix all " + std::to_string(R.modes()) +
                             " of its reduced coordinates; bake with fewer constrained interface nodes "
                             "(interface.max_constrained_nodes) or more modes");
    }
    return Status::ok();
}
}  // namespace

World::World(const WorldDesc& desc) : impl_(std::make_unique<Impl>()) {
    impl_->desc = desc;
    impl_->desc.threads = std::clamp(desc.threads, 1, cpu::WorkerPool::kMaxThreads);
    if (!desc.parallel_for && impl_->desc.threads > 1) {
        impl_->pool = std::make_unique<cpu::WorkerPool>(impl_->desc.threads);
        impl_->desc.threads = impl_->pool->threads();
        impl_->pool_pf = impl_->pool->as_parallel_for();
    }
    impl_->backend = make_cpu_backend(impl_->desc.threads, impl_->tasks() ? *impl_->tasks() : ParallelFor{});
}
World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

Result<BodyId> World::create_body(ModelPtr model, const BodyDesc& desc) {
    if (!model) return Result<BodyId>::failure("create_body: null model");
    if (model->total_modes <= 0 && model->regions.empty()) return Result<BodyId>::failure("create_body: model is empty");
    if (!desc.transform.matrix().allFinite()) return Result<BodyId>::failure("create_body: non-finite transform");
    if (!std::isfinite(desc.alpha) || !std::isfinite(desc.beta) || desc.alpha < 0 || desc.beta < 0)
        return Result<BodyId>::failure("create_body: damping alpha, beta must be finite and >= 0");
    if (desc.force_projection != ForceProjection::Consistent && desc.force_projection != ForceProjection::Rotated)
        return Result<BodyId>::failure("create_body: force_projection must be Consistent or Rotated (got " +
                                       std::to_string(static_cast<int>(desc.force_projection)) + ")");
    if (desc.max_constraint_iterations < 1 || desc.max_constraint_iterations > 100)
        return Result<BodyId>::failure("create_body: max_constraint_iterations must be in [1, 100] (got " +
                                       std::to_string(desc.max_constraint_iterations) + ")");
    if (!std::isfinite(desc.constraint_tolerance) || !(desc.constraint_tolerance > 0))
        return Result<BodyId>::failure("create_body: constraint_tolerance must be finite and > 0");
    if (!(desc.max_step_rotation > 0))
        return Result<BodyId>::failure("create_body: max_step_rotation must be > 0 (infinity: off), got " +
                                       std::to_string(desc.max_step_rotation));
    if (auto st = check_movable(*model); !st) return Result<BodyId>::failure("create_body: " + st.message());
    if (desc.nonlinear) {
        // Linear kinematics (x = X + Phi q) cannot carry a rigid region's exact motion; the
        // rotation-aware kinematics (warping on) are the warped tier's, rigid parts included.
        if (!desc.warping)
            for (const auto& R : model->regions)
                if (R.kind == RegionKind::Rigid)
                    return Result<BodyId>::failure("create_body: nonlinear with warping = false: the model has a rigid region ('" +
                                                   R.name + "'), which linear kinematics cannot move rigidly (use the "
                                                   "nonlinear tier with warping = true, its rotation-aware kinematics)");
        if (!std::isfinite(desc.cubature_tolerance) || desc.cubature_tolerance < 0 || desc.cubature_tolerance >= 1)
            return Result<BodyId>::failure("create_body: cubature_tolerance must be in [0, 1) (got " +
                                           std::to_string(desc.cubature_tolerance) + ")");
    }
    rt::Body b;
    b.model = std::move(model);
    b.desc = desc;
    b.q = Eigen::VectorXd::Zero(b.model->total_modes);
    b.v = Eigen::VectorXd::Zero(b.model->total_modes);
    if (!desc.linear_velocity.allFinite() || !desc.angular_velocity.allFinite())
        return Result<BodyId>::failure("create_body: non-finite initial velocity");
    b.floating = b.model->floating;
    if (desc.nonlinear && desc.cubature_tolerance > 0) {
        auto& cache = impl_->cubatures;
        std::erase_if(cache, [](const Impl::CubatureEntry& e) { return e.model.expired(); });
        for (const auto& e : cache)
            if (e.model.lock() == b.model && e.tolerance == desc.cubature_tolerance && e.warped == desc.warping) b.cubature = e.cubature;
        if (!b.cubature) {
            b.cubature = std::make_shared<const std::vector<rt::RegionCubature>>(
                rt::build_cubature(*b.model, desc.cubature_tolerance, 0, 1, desc.warping));
            cache.push_back({b.model, desc.cubature_tolerance, desc.warping, b.cubature});
        }
    }
    auto rigid = rt::build_rigid_maps(*b.model);
    if (!rigid) return Result<BodyId>::failure("create_body: " + rigid.status().message());
    b.rigid = std::move(*rigid);
    if (b.floating) rt::init_frame(b, desc.linear_velocity, desc.angular_velocity);
    uint32_t slot;
    if (!impl_->free_bodies.empty()) {
        slot = impl_->free_bodies.back();
        impl_->free_bodies.pop_back();
    } else {
        slot = static_cast<uint32_t>(impl_->bodies.size());
        impl_->bodies.emplace_back();
    }
    impl_->bodies[slot].body = std::move(b);
    return BodyId{slot + 1, impl_->bodies[slot].generation};
}

Status World::destroy_body(BodyId id) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("destroy_body: " + bad_body(id));
    for (uint32_t c : b->constraints) {
        impl_->constraints[c].c.reset();
        impl_->constraints[c].generation++;
        impl_->free_constraints.push_back(c);
    }
    auto& s = impl_->bodies[id.index - 1];
    s.body.reset();
    s.generation++;
    impl_->free_bodies.push_back(id.index - 1);
    return Status::ok();
}

bool World::is_valid(BodyId id) const { return impl_->get(id) != nullptr; }
int World::body_count() const {
    int n = 0;
    for (const auto& s : impl_->bodies) n += s.body ? 1 : 0;
    return n;
}
std::vector<BodyId> World::bodies() const {
    std::vector<BodyId> out;
    for (size_t i = 0; i < impl_->bodies.size(); ++i)
        if (impl_->bodies[i].body) out.push_back({static_cast<uint32_t>(i + 1), impl_->bodies[i].generation});
    return out;
}
ModelPtr World::model(BodyId id) const {
    const auto* b = impl_->get(id);
    return b ? b->model : nullptr;
}

Status World::set_transform(BodyId id, const Eigen::Isometry3d& T) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("set_transform: " + bad_body(id));
    if (!T.matrix().allFinite()) return Status::error("set_transform: non-finite transform");
    const Eigen::Matrix3d R = T.linear();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0)
        return Status::error("set_transform: the linear part is not a rotation");
    b->desc.transform = T;
    if (b->floating) {
        b->frame.R = Eigen::Quaterniond(R).normalized();
        b->frame.p = T * b->model->frame_com;
        rt::sync_transform(*b);
    }
    rt::wake(*b);
    return Status::ok();
}
Status World::set_warping(BodyId id, bool on) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("set_warping: " + bad_body(id));
    if (b->desc.nonlinear && on != b->desc.warping)
        return Status::error(std::string("set_warping: the body is in the nonlinear tier with ") +
                             (b->desc.warping ? "rotation-aware" : "linear") +
                             " kinematics, chosen at create_body (its cubature is trained on them)");
    b->desc.warping = on;
    rt::wake(*b);
    return Status::ok();
}
Status World::set_damping(BodyId id, double alpha, double beta) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("set_damping: " + bad_body(id));
    if (!std::isfinite(alpha) || !std::isfinite(beta) || alpha < 0 || beta < 0)
        return Status::error("set_damping: alpha, beta must be finite and >= 0");
    b->desc.alpha = alpha;
    b->desc.beta = beta;
    rt::wake(*b);
    return Status::ok();
}
Status World::set_integrator(BodyId id, Integrator in) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("set_integrator: " + bad_body(id));
    b->desc.integrator = in;
    rt::wake(*b);
    return Status::ok();
}
void World::set_gravity(const Eigen::Vector3d& g) {
    if (g.allFinite() && g != impl_->desc.gravity) impl_->desc.gravity = g, impl_->wake_all();
}

Status World::get_state(BodyId id, Eigen::VectorXd& q, Eigen::VectorXd& v) const {
    const auto* b = impl_->get(id);
    if (!b) return Status::error("get_state: " + bad_body(id));
    q = b->q;
    v = b->v;
    return Status::ok();
}
Status World::set_state(BodyId id, const Eigen::VectorXd& q, const Eigen::VectorXd& v) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("set_state: " + bad_body(id));
    if (q.size() != b->q.size() || v.size() != b->v.size())
        return Status::error("set_state: expected " + std::to_string(b->q.size()) + " reduced coordinates, got " +
                             std::to_string(q.size()) + " / " + std::to_string(v.size()));
    if (!q.allFinite() || !v.allFinite()) return Status::error("set_state: non-finite state");
    if (auto st = rt::check_coordinates(*b, q, "set_state"); !st) return st;
    // The first step moves q by about h v: a velocity that would leave the limit within a
    // millisecond is as absurd (a finite v of 1e200 makes the next q overflow).
    if (auto st = rt::check_coordinates(*b, 1e-3 * v, "set_state: velocity"); !st) return st;
    b->q = q;
    b->v = v;
    if (b->floating) rt::set_frame_inertia(*b);  // L kept: the spin follows the new shape
    rt::wake(*b);
    return Status::ok();
}

namespace {
// Point loads modal warping (or the nonlinear tier) cannot carry: with this step's point forces
// plus `extra` (copy, model-space force), the linear static response q = K^-1 Phi^T f of each
// warped (or nonlinear-tier) deformable
// region must not turn any loaded node by more than kLoadTurns * pi (|Psi_c q|). The limit is
// empirical (docs/STABILITY.md): warping stiffens a bending region, so its real rotation stays far
// below the linear one while the load is one it carries (the stability atlas's 1e4 N tip force on
// a soft bar: 4.1 rad linear static, 1.79 rad at most in the warped run, bounded), and a load far
// past it folds the geometry through W(w)'s singular set at 2 pi and gains energy (1 MN: 137 rad
// linear static, 393 rad and 1.34 x the work put in; the nonlinear tier: 11.7 x the work put in,
// while the 1e4 N row stays bounded there too). Cost: the loaded nodes' rows, O(loads x k).
constexpr double kPi = 3.14159265358979323846;
constexpr double kLoadTurns = 4;
Status check_point_loads(const rt::Body& b, const std::vector<std::pair<int, Eigen::Vector3d>>& extra, const char* where) {
    if (!b.desc.warping && !b.desc.nonlinear) return Status::ok();
    const Model& m = *b.model;
    for (size_t r = 0; r < m.regions.size(); ++r) {
        const auto& R = m.regions[r];
        if (R.kind != RegionKind::Deformable || R.modes() == 0) continue;
        Eigen::VectorXd g = Eigen::VectorXd::Zero(R.modes());
        std::vector<int> loaded;
        auto add = [&](int c, const Eigen::Vector3d& F) {
            if (m.copy_region[c] != static_cast<int>(r)) return;
            const int l = m.copy_local[c];
            g += R.phi.middleRows<3>(3 * l).transpose() * F;
            loaded.push_back(l);
        };
        for (const auto& [c, F] : b.forces) add(c, F);
        for (const auto& [c, F] : extra) add(c, F);
        if (loaded.empty()) continue;
        Eigen::VectorXd qs = Eigen::VectorXd::Zero(R.modes());
        for (int j = 0; j < R.modes(); ++j)
            if (R.eigenvalues[j] > 0) qs[j] = g[j] / R.eigenvalues[j];
        for (int l : loaded) {
            const double w = (R.psi.middleRows<3>(3 * l) * qs).norm();
            if (w > kLoadTurns * kPi)
                return Status::error(std::string(where) + ": with this step's point forces, region '" + R.name +
                                     "' would turn node " + std::to_string(R.nodes[l]) + " by " + std::to_string(w) +
                                     " rad in its linear static response, past the " + std::to_string(kLoadTurns * kPi) +
                                     (b.desc.nonlinear
                                          ? " rad the nonlinear tier carries (beyond it its linearly implicit step of the "
                                            "co-rotational forces gains energy); the force is refused, this step's other "
                                            "forces stay (use a smaller or spread load, a stiffer material, or the linear tier)"
                                          : " rad modal warping carries (beyond it the shape folds through W(w)'s singular set "
                                            "at 2 pi); the force is refused, this step's other forces stay (use a smaller or "
                                            "spread load, a stiffer material, or warping off)"));
        }
    }
    return Status::ok();
}
}  // namespace

Status World::add_node_force(BodyId id, int node, const Eigen::Vector3d& force) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("add_node_force: " + bad_body(id));
    const Model& m = *b->model;
    if (node < 0 || node >= static_cast<int>(m.rest_positions.size()))
        return Status::error("add_node_force: node " + std::to_string(node) + " out of range [0, " +
                             std::to_string(m.rest_positions.size()) + ")");
    if (!finite3(force)) return Status::error("add_node_force: non-finite force on node " + std::to_string(node));
    const auto [r, l] = m.node_copies[node].front();
    const std::pair<int, Eigen::Vector3d> f(m.regions[r].copy_offset + l, b->desc.transform.linear().transpose() * force);
    if (auto st = check_point_loads(*b, {f}, "add_node_force"); !st) return st;
    b->forces.push_back(f);
    rt::wake(*b);
    return Status::ok();
}
Status World::add_region_force(BodyId id, int region, const Eigen::Vector3d& force) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("add_region_force: " + bad_body(id));
    const Model& m = *b->model;
    if (region < 0 || region >= static_cast<int>(m.regions.size()))
        return Status::error("add_region_force: region " + std::to_string(region) + " out of range");
    if (!finite3(force)) return Status::error("add_region_force: non-finite force");
    const auto& R = m.regions[region];
    const double total = R.node_mass.sum();
    const Eigen::Vector3d fm = b->desc.transform.linear().transpose() * force;
    std::vector<std::pair<int, Eigen::Vector3d>> add;
    for (int i = 0; i < R.local_nodes(); ++i) add.emplace_back(R.copy_offset + i, fm * (R.node_mass[i] / total));
    if (auto st = check_point_loads(*b, add, "add_region_force"); !st) return st;
    b->forces.insert(b->forces.end(), add.begin(), add.end());
    rt::wake(*b);
    return Status::ok();
}
Status World::clear_forces(BodyId id) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("clear_forces: " + bad_body(id));
    b->forces.clear();
    return Status::ok();
}

namespace {
Status check_stiffness(double k) {
    if (!std::isfinite(k) || k < 0) return Status::error("stiffness must be finite and >= 0 (0 = hard)");
    return Status::ok();
}
}  // namespace

Result<ConstraintId> World::Impl::add_constraint(BodyId id, const rt::Manip& c) {
    auto& w = *this;
    auto* b = w.get(id);
    if (!b) return Result<ConstraintId>::failure("add constraint: " + bad_body(id));
    uint32_t slot;
    if (!w.free_constraints.empty()) {
        slot = w.free_constraints.back();
        w.free_constraints.pop_back();
    } else {
        slot = static_cast<uint32_t>(w.constraints.size());
        w.constraints.emplace_back();
    }
    w.constraints[slot].c = c;
    w.constraints[slot].body = id;
    b->constraints.push_back(slot);
    rt::wake(*b);
    return ConstraintId{slot + 1, w.constraints[slot].generation};
}

Result<ConstraintId> World::add_position_constraint(BodyId id, int node, const Eigen::Vector3d& target, double k) {
    auto* b = impl_->get(id);
    if (!b) return Result<ConstraintId>::failure("add_position_constraint: " + bad_body(id));
    const Model& m = *b->model;
    if (node < 0 || node >= static_cast<int>(m.rest_positions.size()))
        return Result<ConstraintId>::failure("add_position_constraint: node " + std::to_string(node) + " out of range");
    if (!finite3(target)) return Result<ConstraintId>::failure("add_position_constraint: non-finite target");
    if (auto s = check_stiffness(k); !s) return Result<ConstraintId>::failure("add_position_constraint: " + s.message());
    rt::Manip c;
    c.kind = rt::Manip::Kind::Position;
    c.node = node;
    c.region = m.node_copies[node].front().first;
    c.local = m.node_copies[node].front().second;
    c.target = target;
    c.stiffness = k;
    return impl_->add_constraint(id, c);
}

Result<ConstraintId> World::add_region_orientation_constraint(BodyId id, int region, const Eigen::Vector3d& rot, double k) {
    auto* b = impl_->get(id);
    if (!b) return Result<ConstraintId>::failure("add_region_orientation_constraint: " + bad_body(id));
    if (region < 0 || region >= static_cast<int>(b->model->regions.size()))
        return Result<ConstraintId>::failure("add_region_orientation_constraint: region " + std::to_string(region) + " out of range");
    if (!finite3(rot)) return Result<ConstraintId>::failure("add_region_orientation_constraint: non-finite rotation");
    if (auto s = check_stiffness(k); !s) return Result<ConstraintId>::failure("add_region_orientation_constraint: " + s.message());
    rt::Manip c;
    c.kind = rt::Manip::Kind::RegionOrientation;
    c.region = region;
    c.target = rot;
    c.stiffness = k;
    return impl_->add_constraint(id, c);
}

Result<ConstraintId> World::add_node_orientation_constraint(BodyId id, int node, const Eigen::Vector3d& rot, double k) {
    auto* b = impl_->get(id);
    if (!b) return Result<ConstraintId>::failure("add_node_orientation_constraint: " + bad_body(id));
    const Model& m = *b->model;
    if (node < 0 || node >= static_cast<int>(m.rest_positions.size()))
        return Result<ConstraintId>::failure("add_node_orientation_constraint: node " + std::to_string(node) + " out of range");
    if (!finite3(rot)) return Result<ConstraintId>::failure("add_node_orientation_constraint: non-finite rotation");
    if (auto s = check_stiffness(k); !s) return Result<ConstraintId>::failure("add_node_orientation_constraint: " + s.message());
    rt::Manip c;
    c.kind = rt::Manip::Kind::NodeOrientation;
    c.node = node;
    c.region = m.node_copies[node].front().first;
    c.local = m.node_copies[node].front().second;
    c.target = rot;
    c.stiffness = k;
    return impl_->add_constraint(id, c);
}

Status World::set_constraint_target(ConstraintId id, const Eigen::Vector3d& target) {
    auto* s = impl_->getc(id);
    if (!s) return Status::error("set_constraint_target: unknown or removed constraint handle");
    if (!finite3(target)) return Status::error("set_constraint_target: non-finite target");
    s->c->target = target;
    if (auto* b = impl_->get(s->body)) rt::wake(*b);
    return Status::ok();
}
Status World::remove_constraint(ConstraintId id) {
    auto* s = impl_->getc(id);
    if (!s) return Status::error("remove_constraint: unknown or removed constraint handle");
    if (auto* b = impl_->get(s->body)) std::erase(b->constraints, id.index - 1), rt::wake(*b);
    s->c.reset();
    s->generation++;
    impl_->free_constraints.push_back(id.index - 1);
    return Status::ok();
}
bool World::is_valid(ConstraintId id) const { return const_cast<Impl*>(impl_.get())->getc(id) != nullptr; }

Status World::step(double dt) {
    if (!std::isfinite(dt) || dt <= 0) return Status::error("step: dt must be finite and > 0 (got " + std::to_string(dt) + ")");
    std::vector<rt::Body*> list;
    for (auto& s : impl_->bodies)
        if (s.body) list.push_back(&*s.body);
    const int n = static_cast<int>(list.size());
    std::vector<Status> results(n);
    std::vector<rt::StepWork> works(n);
    const auto g = impl_->desc.gravity;
    auto for_all = [&](const std::function<void(int, int)>& run) {
        // tasks() is the engine's parallel_for or the world's pool whenever threads > 1
        if (const ParallelFor* pf = impl_->tasks()) {
            (*pf)(n, run);
        } else {
            run(0, n);
        }
    };
    const auto& cs = impl_->desc.contact;
    if (auto st = rt::validate_contact_settings(cs, "step"); !st) return st;
    // 1. Every awake body's bilateral solve (fortified rows, manipulation constraints).
    std::vector<uint8_t> pushed(n, 0);  // had forces or engine contacts this step (not at rest)
    for (int i = 0; i < n; ++i) pushed[i] = !list[i]->forces.empty() || !list[i]->external.empty();
    auto plan = [&](int i) {
        std::vector<const rt::Manip*> manips;
        for (uint32_t c : list[i]->constraints) manips.push_back(&*impl_->constraints[c].c);
        // One body: its own basis pass may use the world's threads (else bodies run in parallel).
        works[i].pass = n == 1 ? rt::PassContext{std::max(1, impl_->desc.threads), impl_->tasks()} : rt::PassContext{};
        results[i] = rt::plan_step(*list[i], manips, g, dt, works[i]);
        list[i]->forces.clear();
    };
    for_all([&](int b0, int b1) {
        for (int i = b0; i < b1; ++i)
            if (!list[i]->asleep) plan(i);
    });
    // 2. Contact (colliders, engine contacts, other bodies) on the planned steps.
    bool any_external = false;
    for (auto* b : list) any_external = any_external || !b->external.empty();
    std::vector<const Collider*> colliders;
    for (const auto& c : impl_->colliders)
        if (c.c) colliders.push_back(&*c.c);
    bool all_planned = true;
    for (const auto& r : results) all_planned = all_planned && r.is_ok();
    if (cs.enabled && all_planned && (!colliders.empty() || any_external || (cs.body_body && n > 1))) {
        auto wake_one = [&](int i) {
            rt::wake(*list[i]);
            plan(i);
            if (!results[i]) list[i]->asleep = true;  // left out; the step reports the error
            return results[i].is_ok();
        };
        rt::solve_contacts(list, works, colliders, cs, g, wake_one);
        // With warping a point's position is nonlinear in q: the rows linearised at the planned
        // step miss by the square of the contact's correction (a resting warped body crept and
        // gained energy by it, docs/CONTACT.md "Solve"). One pass more, relinearised.
        bool nonlinear = false;
        for (int i = 0; i < n; ++i)
            nonlinear = nonlinear || (!list[i]->asleep && works[i].contact && list[i]->desc.warping);
        if (nonlinear && cs.correction_pass) rt::solve_contacts(list, works, colliders, cs, g, wake_one, true);
    }
    for (auto* b : list) b->external.clear();
    // 3. Commit.
    for_all([&](int b0, int b1) {
        for (int i = b0; i < b1; ++i)
            if (!list[i]->asleep && results[i]) results[i] = rt::commit_step(*list[i], works[i]);
    });
    for (const auto& r : results)
        if (!r) return r;
    // 4. Sleep: bodies at rest for sleep_time stop being stepped.
    for (int i = 0; i < n; ++i) {
        rt::Body& b = *list[i];
        if (b.asleep) continue;
        const double diag = b.model->bbox_diagonal > 0 ? b.model->bbox_diagonal : 1.0;
        const bool resting = cs.sleep && b.desc.allow_sleep && b.constraints.empty() && !pushed[i] &&
                             cs.enabled && b.last_contacts > 0 && rt::rms_speed(b) < cs.sleep_speed * diag;
        b.still_time = resting ? b.still_time + dt : 0.0;
        if (b.still_time >= cs.sleep_time) {
            b.asleep = true;
            b.v.setZero();
            if (b.floating) b.frame.V.setZero(), b.frame.L.setZero();
        }
    }
    return Status::ok();
}

Status World::wake(BodyId id) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("wake: " + bad_body(id));
    rt::wake(*b);
    return Status::ok();
}

Result<ColliderId> World::add_collider(const Collider& c) {
    uint32_t slot;
    if (!impl_->free_colliders.empty()) {
        slot = impl_->free_colliders.back();
        impl_->free_colliders.pop_back();
    } else {
        slot = static_cast<uint32_t>(impl_->colliders.size());
        impl_->colliders.emplace_back();
    }
    impl_->colliders[slot].c = c;
    impl_->wake_all();
    return ColliderId{slot + 1, impl_->colliders[slot].generation};
}

Status World::remove_collider(ColliderId id) {
    if (!impl_->getcol(id)) return Status::error("remove_collider: invalid or stale collider handle");
    auto& s = impl_->colliders[id.index - 1];
    s.c.reset();
    s.generation++;
    impl_->free_colliders.push_back(id.index - 1);
    impl_->wake_all();
    return Status::ok();
}

bool World::is_valid(ColliderId id) const { return const_cast<Impl&>(*impl_).getcol(id) != nullptr; }

const Collider* World::collider(ColliderId id) const { return const_cast<Impl&>(*impl_).getcol(id); }

Status World::set_collider_pose(ColliderId id, const ColliderPose& pose, const ColliderVelocity& velocity) {
    Collider* c = impl_->getcol(id);
    if (!c) return Status::error("set_collider_pose: invalid or stale collider handle");
    Collider next = *c;  // both or nothing
    if (auto st = next.set_pose(pose); !st) return Status::error("set_collider_pose: " + st.message());
    if (auto st = next.set_velocity(velocity); !st) return Status::error("set_collider_pose: " + st.message());
    *c = std::move(next);
    impl_->wake_all();
    return Status::ok();
}

Status World::set_collider_material(ColliderId id, const ContactMaterial& material) {
    Collider* c = impl_->getcol(id);
    if (!c) return Status::error("set_collider_material: invalid or stale collider handle");
    if (auto st = c->set_material(material); !st) return st;
    impl_->wake_all();
    return Status::ok();
}

Status World::add_contact(BodyId id, const ExternalContact& e) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("add_contact: " + bad_body(id));
    const Model& m = *b->model;
    if (e.node >= 0) {
        if (e.node >= static_cast<int>(m.rest_positions.size()))
            return Status::error("add_contact: node " + std::to_string(e.node) + " out of range (the model has " +
                                 std::to_string(m.rest_positions.size()) + " nodes)");
    } else if (e.render_vertex < 0 || e.render_vertex >= static_cast<int>(m.render.embedding.size())) {
        return Status::error("add_contact: give a node (>= 0) or a render_vertex in [0, " +
                             std::to_string(m.render.embedding.size()) + ")");
    }
    if (!e.normal.allFinite() || !(e.normal.norm() > 1e-12)) return Status::error("add_contact: normal must be finite and non-zero");
    if (!std::isfinite(e.depth)) return Status::error("add_contact: depth must be finite");
    if (!e.other_velocity.allFinite()) return Status::error("add_contact: other_velocity must be finite");
    if (auto st = validate_contact_material({e.friction, e.restitution}, "add_contact"); !st) return st;
    b->external.push_back(e);
    rt::wake(*b);
    return Status::ok();
}

Status World::node_positions(BodyId id, std::vector<Eigen::Vector3d>& out) const {
    const auto* b = impl_->get(id);
    if (!b) return Status::error("node_positions: " + bad_body(id));
    const Model& m = *b->model;
    std::vector<double> cp;
    rt::copy_positions(*b, cp);
    out.resize(m.rest_positions.size());
    for (size_t i = 0; i < out.size(); ++i) {
        Eigen::Vector3d x = Eigen::Vector3d::Zero();
        for (const auto& [r, l] : m.node_copies[i]) x += Eigen::Map<const Eigen::Vector3d>(&cp[3 * (m.regions[r].copy_offset + l)]);
        out[i] = b->desc.transform * (x / static_cast<double>(m.node_copies[i].size()));
    }
    return Status::ok();
}

Status World::render_vertices(BodyId id, HostVertices& out) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("render_vertices: " + bad_body(id));
    ReconstructBatch batch;
    batch.model = b->model.get();
    batch.target = ReconstructTarget::Render;
    batch.bodies = 1;
    batch.q = b->q.data();
    double T[12];
    const Eigen::Matrix<double, 3, 4> M = b->desc.transform.matrix().topRows<3>();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) T[4 * r + c] = M(r, c);
    batch.transforms = T;
    const uint8_t warp = b->desc.warping ? 1 : 0;
    batch.warping = &warp;
    rt::Body* bodies[1] = {b};
    return impl_->reconstruct_fused(batch, bodies, &out);
}

Status World::reconstruct_model_batch(const ModelPtr& model, ReconstructTarget target, HostVertices* out,
                                      std::vector<BodyId>* order) {
    if (!model) return Status::error("reconstruct_model_batch: null model");
    std::vector<double> q, T;
    std::vector<uint8_t> warp;
    std::vector<rt::Body*> list;
    if (order) order->clear();
    for (const auto& id : bodies()) {
        auto* b = impl_->get(id);
        if (b->model != model) continue;
        q.insert(q.end(), b->q.data(), b->q.data() + b->q.size());
        const Eigen::Matrix<double, 3, 4> M = b->desc.transform.matrix().topRows<3>();
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) T.push_back(M(r, c));
        warp.push_back(b->desc.warping ? 1 : 0);
        list.push_back(b);
        if (order) order->push_back(id);
    }
    ReconstructBatch batch;
    batch.model = model.get();
    batch.target = target;
    batch.bodies = static_cast<int>(warp.size());
    batch.q = q.data();
    batch.transforms = T.data();
    batch.warping = warp.data();
    return impl_->reconstruct_fused(batch, list.data(), out);
}

Result<BodyStats> World::stats(BodyId id) const {
    const auto* b = impl_->get(id);
    if (!b) return Result<BodyStats>::failure("stats: " + bad_body(id));
    const Model& m = *b->model;
    BodyStats s;
    s.projection_reused = b->last_reused;
    s.kinetic_energy = 0.5 * b->v.squaredNorm();
    if (b->floating) s.kinetic_energy += 0.5 * m.frame_mass * b->frame.V.squaredNorm() + 0.5 * b->frame.omega().dot(b->frame.L);
    for (const auto& R : m.regions) {
        if (b->desc.nonlinear && R.kind == RegionKind::Deformable && R.modes() > 0) {
            Eigen::VectorXd f(R.modes());  // the co-rotational energy of its tets (or its cubature's)
            const size_t r = static_cast<size_t>(&R - m.regions.data());
            s.elastic_energy += rt::corotational_region(m, R, b->q.segment(R.offset, R.modes()), f, nullptr,
                                                        rt::region_samples(b->cubature.get(), r), b->desc.warping);
        } else {
            s.elastic_energy += 0.5 * (R.eigenvalues.array() * b->q.segment(R.offset, R.modes()).array().square()).sum();
        }
    }
    std::vector<double> cp;
    rt::copy_positions(*b, cp);
    auto X = [&](int copy) { return Eigen::Map<const Eigen::Vector3d>(&cp[3 * copy]); };
    const Eigen::Vector3d g = b->desc.gravity ? Eigen::Vector3d(b->desc.transform.linear().transpose() * impl_->desc.gravity)
                                              : Eigen::Vector3d::Zero();
    s.potential_energy = rt::gravity_potential(m, cp, g);
    for (const auto& I : m.interfaces)
        for (size_t j = 0; j < I.nodes.size(); ++j)
            s.boundary_deviation = std::max(
                s.boundary_deviation,
                (X(m.regions[I.region_a].copy_offset + I.local_a[j]) - X(m.regions[I.region_b].copy_offset + I.local_b[j])).norm());
    for (const auto& R : m.regions) {
        if (R.kind != RegionKind::Rigid) continue;
        const int n = R.local_nodes();
        const int stride = std::max(1, n / 64);  // up to ~64 nodes: ~2000 pairs
        for (int i = 0; i < n; i += stride)
            for (int j = i + stride; j < n; j += stride) {
                const double d0 = (m.rest_positions[R.nodes[i]] - m.rest_positions[R.nodes[j]]).norm();
                const double d1 = (X(R.copy_offset + i) - X(R.copy_offset + j)).norm();
                if (d0 > 0) s.rigid_distortion = std::max(s.rigid_distortion, std::abs(d1 - d0) / d0);
            }
    }
    for (const auto& R : m.regions) {
        if (R.kind != RegionKind::Deformable || R.modes() == 0) continue;
        const Eigen::VectorXd w = R.psi * b->q.segment(R.offset, R.modes());
        for (int i = 0; i < R.local_nodes(); ++i) s.max_modal_rotation = std::max(s.max_modal_rotation, w.segment<3>(3 * i).norm());
    }
    s.large_twist = s.max_modal_rotation > kLargeTwist;
    s.constraint_residual = b->last_residual;
    s.constraint_iterations = b->last_iterations;
    s.constraints_relaxed = b->last_relaxed;
    s.energy_bounded = b->last_energy_bounded;
    s.boundary_residual = b->last_boundary_residual;
    s.contacts = b->last_contacts;
    s.asleep = b->asleep;
    s.max_penetration = b->last_penetration;
    s.active_constraints = static_cast<int>(b->constraints.size());
    s.free_dofs = b->last_free_dofs ? b->last_free_dofs : m.free_dofs();
    return s;
}

Result<FrameState> World::frame(BodyId id) const {
    const auto* b = impl_->get(id);
    if (!b) return Result<FrameState>::failure("frame: " + bad_body(id));
    FrameState f;
    f.floating = b->floating;
    if (b->floating) {
        f.position = b->frame.p;
        f.orientation = b->frame.R;
        f.velocity = b->frame.V;
        f.angular_velocity = b->frame.omega();
        f.angular_momentum = b->frame.L;
    } else {
        f.position = b->desc.transform * b->model->frame_com;
        f.orientation = Eigen::Quaterniond(b->desc.transform.linear());
    }
    return f;
}

Status World::set_frame_velocity(BodyId id, const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
    auto* b = impl_->get(id);
    if (!b) return Status::error("set_frame_velocity: " + bad_body(id));
    if (!b->floating) return Status::error("set_frame_velocity: the body is anchored (no floating frame)");
    if (!v.allFinite() || !w.allFinite()) return Status::error("set_frame_velocity: non-finite velocity");
    b->frame.V = v;
    const Eigen::Matrix3d R = b->frame.R.toRotationMatrix();
    b->frame.L = R * b->frame.inertia() * (R.transpose() * w);
    rt::wake(*b);
    return Status::ok();
}

Result<std::vector<ConstraintId>> World::pin_nodes(BodyId id, const Box& box) {
    auto* b = impl_->get(id);
    if (!b) return Result<std::vector<ConstraintId>>::failure("pin_nodes: " + bad_body(id));
    std::vector<Eigen::Vector3d> x;
    if (auto st = node_positions(id, x); !st) return st;
    std::vector<ConstraintId> out;
    for (size_t i = 0; i < x.size(); ++i) {
        if (!box.contains(b->model->rest_positions[i])) continue;
        auto c = add_position_constraint(id, static_cast<int>(i), x[i]);
        if (!c) {  // e.g. a non-finite node position: undo the pins made so far
            for (const ConstraintId done : out) (void)remove_constraint(done);  // valid handles: cannot fail
            return Result<std::vector<ConstraintId>>::failure("pin_nodes: " + c.message());
        }
        out.push_back(*c);
    }
    if (out.empty()) return Result<std::vector<ConstraintId>>::failure("pin_nodes: no node's rest position is inside the box");
    return out;
}

void World::set_backend(std::unique_ptr<ReconstructionBackend> backend) {
    if (backend) impl_->backend = std::move(backend);
}
ReconstructionBackend& World::backend() { return *impl_->backend; }

}  // namespace hm
