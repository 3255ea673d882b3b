// Scene runner of the evaluation harness (see hybridmodal/evaluation.hpp).
// The action handling is copied from cmd_simulate.cpp (not shared with it).
#include "hybridmodal/evaluation.hpp"

#include "evaluation/reference_drive.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <type_traits>

namespace hm::eval {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// The one body's initial state: the single element of "instances", else "initial".
const InitialState& scene_initial(const SceneDesc& scene) {
    return scene.instances.size() == 1 ? scene.instances[0] : scene.initial;
}

// Stiffness [N/m] of a soft drag: the scene's, else the default (as SceneActions, simulate).
double soft_drag_stiffness(const ActionDesc& a) { return a.stiffness > 0 ? a.stiffness : 1e3; }

int nearest_node(const std::vector<Eigen::Vector3d>& X, const Eigen::Vector3d& p) {
    int best = 0;
    for (size_t i = 0; i < X.size(); ++i)
        if ((X[i] - p).norm() < (X[best] - p).norm()) best = static_cast<int>(i);
    return best;
}

// The scene's colliders, in order, built as `simulate` builds them (make_collider reads
// mesh files); errors start with `who` and the collider's JSON path.
Result<std::vector<Collider>> scene_colliders(const SceneDesc& s, const char* who) {
    std::vector<Collider> out;
    out.reserve(s.colliders.size());
    for (size_t i = 0; i < s.colliders.size(); ++i) {
        const ColliderDesc& d = s.colliders[i];
        auto c = make_collider(d);  // prefixes d.where ("<scene>: colliders[i]") when set
        if (!c)
            return Status::error(std::string(who) + ": " +
                                 (d.where.empty() ? "colliders[" + std::to_string(i) + "]: " : std::string()) +
                                 c.message());
        out.push_back(std::move(c.value()));
    }
    return out;
}

bool finite_vec(const std::vector<Eigen::Vector3d>& x) {
    for (const auto& p : x)
        if (!p.allFinite()) return false;
    return true;
}

}  // namespace

const char* integrator_name(Integrator i) { return i == Integrator::Newmark ? "newmark" : "backward_euler"; }

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

Result<SceneCase> SceneCase::load(const std::string& scene_path) {
    auto sc = load_scene(scene_path);
    if (!sc) return sc.status();
    SceneCase c;
    c.scene = std::move(sc.value());
    c.name = std::filesystem::path(scene_path).stem().string();
    auto mesh = read_tet_mesh(c.scene.mesh);
    if (!mesh) return mesh.status();
    c.mesh = std::move(mesh.value());
    if (!c.scene.surface.empty()) {
        auto s = read_surface(c.scene.surface, SurfaceReadOptions{c.scene.surface_weld});
        if (!s) return s.status();
        c.surface = std::move(s.value());
    }
    return c;
}

SceneCase SceneCase::from_memory(SceneDesc scene, TetMesh mesh, std::string name) {
    SceneCase c;
    c.scene = std::move(scene);
    c.mesh = std::move(mesh);
    c.name = std::move(name);
    return c;
}

std::string Knobs::bake_key() const {
    std::ostringstream s;
    s << "m" << modes << "/c" << constrained_cap << "/l" << (lumped ? (*lumped ? 1 : 0) : -1) << "/n"
      << (nonlinear ? (*nonlinear ? 1 : 0) : -1);
    return s.str();
}

int region_free_dofs(const Model& m, int r) {
    const auto& R = m.regions[r];
    int n = 0;
    for (auto a : R.anchored) n += a ? 0 : 1;
    return 3 * n;
}

SceneDesc apply_knobs(const SceneDesc& scene, const Knobs& k, const Model* base) {
    SceneDesc s = scene;
    if (k.modes > 0)
        for (size_t r = 0; r < s.regions.size(); ++r) {
            auto& R = s.regions[r];
            if (R.kind != RegionKind::Deformable) continue;
            R.all_modes = false;
            int modes = k.modes;
            if (base && r < base->regions.size()) {
                modes = std::min(modes, region_free_dofs(*base, static_cast<int>(r)));
                modes = std::max(modes, base->regions[r].rigid_modes + 1);
            }
            R.modes = modes;
        }
    if (k.constrained_cap != -2) s.max_constrained_nodes = k.constrained_cap;
    if (k.lumped) s.lumped_mass = *k.lumped;
    if (k.integrator) s.simulation.integrator = *k.integrator;
    if (k.warping) s.simulation.warping = *k.warping;
    if (k.nonlinear) {
        s.simulation.nonlinear = *k.nonlinear;
        // The nonlinear tier's kinematics: linear (x = X + Phi q) unless the scene has a rigid
        // region, which only the rotation-aware (warped) kinematics carry, or the knob says.
        bool rigid = false;
        for (const auto& R : s.regions) rigid = rigid || R.kind == RegionKind::Rigid;
        if (*k.nonlinear) s.simulation.warping = k.warping ? *k.warping : rigid;
    }
    if (k.rigid_kinematics) s.simulation.rigid_kinematics = *k.rigid_kinematics;
    return s;
}

Result<ModelPtr> bake_case(const SceneCase& c, const Knobs& k, const Model* base) {
    const SceneDesc s = apply_knobs(c.scene, k, base);
    auto m = bake(c.mesh, c.surface ? &*c.surface : nullptr, s);
    if (!m) return m.status();
    return ModelPtr(std::make_shared<const Model>(std::move(m.value())));
}

int tip_node(const Model& m) {
    const int n = static_cast<int>(m.rest_positions.size());
    std::vector<int> anchored;
    for (int i = 0; i < n; ++i) {
        bool a = false;
        for (const auto& [r, l] : m.node_copies[i]) a = a || m.regions[r].anchored[l];
        if (a) anchored.push_back(i);
    }
    int best = 0;
    double bestd = -1;
    for (int i = 0; i < n; ++i) {
        double d = 1e300;
        if (anchored.empty()) d = (m.rest_positions[i] - m.frame_com).norm();
        for (int a : anchored) d = std::min(d, (m.rest_positions[i] - m.rest_positions[a]).norm());
        if (d > bestd) bestd = d, best = i;
    }
    return best;
}

double max_node_rotation(const Model& m, const Eigen::VectorXd& q, bool deformable_only) {
    double w = 0;
    for (const auto& R : m.regions) {
        if (deformable_only && R.kind != RegionKind::Deformable) continue;
        const Eigen::VectorXd W = R.psi * q.segment(R.offset, R.modes());
        for (int i = 0; i < R.local_nodes(); ++i) w = std::max(w, W.segment<3>(3 * i).norm());
    }
    return w;
}

Result<ReducedRun> run_reduced(const SceneCase& c, const ModelPtr& model, const Knobs& k, const RunOptions& o) {
    if (!model) return Result<ReducedRun>::failure("run_reduced: no model");
    auto colliders = scene_colliders(c.scene, "run_reduced");
    if (!colliders) return colliders.status();
    const Model& m = *model;
    const SceneDesc scene = apply_knobs(c.scene, k, nullptr);
    const SimulationDesc& sim = scene.simulation;
    if (!(k.dt_scale > 0)) return Result<ReducedRun>::failure("run_reduced: dt scale must be positive");
    const double dt = sim.dt * k.dt_scale;
    const int steps = std::max(1, static_cast<int>(std::lround(o.frames / k.dt_scale)));
    // One body per instance (the scene's settings and placement); the actions drive body 0.
    std::vector<BodyDesc> bds;
    if (scene.instances.size() > 1)
        for (const auto& in : scene.instances) bds.push_back(body_desc(sim, in, m));
    else
        bds.push_back(body_desc(sim, scene_initial(scene), m));
    const int n = static_cast<int>(m.rest_positions.size());

    ReducedRun best;
    double best_median = 1e300;
    for (int rep = 0; rep < std::max(1, o.timing_reps); ++rep) {
        const bool record = rep == 0;
        ReducedRun run;
        run.dt = dt;
        run.total_modes = m.total_modes;
        WorldDesc wd;
        wd.gravity = sim.gravity;
        wd.threads = 1;
        World world(wd);
        world.set_backend(o.backend ? o.backend() : make_cpu_backend(1));
        for (size_t i = 0; i < colliders->size(); ++i)
            if (auto id = world.add_collider((*colliders)[i]); !id)
                return Status::error("run_reduced: colliders[" + std::to_string(i) + "]: " + id.message());
        std::vector<BodyId> bodies;
        for (const auto& bd : bds) {
            auto b = world.create_body(model, bd);
            if (!b) return b.status();
            bodies.push_back(*b);
        }
        const BodyId body0 = bodies[0];
        if (o.setup)
            if (auto st = o.setup(world, body0, m); !st) return st;
        struct Live {
            const ActionDesc* a;
            std::vector<int> nodes;
            ConstraintId c;
        };
        std::vector<Live> live;
        for (size_t ai = 0; ai < scene.actions.size(); ++ai) {
            const ActionDesc& act = scene.actions[ai];
            Live l{&act, {}, {}};
            if (act.type == ActionDesc::Type::Force) {
                for (int i = 0; i < n; ++i)
                    if (act.box.contains(m.rest_positions[i])) l.nodes.push_back(i);
            } else if (act.type == ActionDesc::Type::Drag) {
                const int best_node = nearest_node(m.rest_positions, act.near);
                l.nodes.push_back(best_node);
                const double ks = act.soft ? soft_drag_stiffness(act) : 0.0;
                auto cid = world.add_position_constraint(body0, best_node, eval_keys(act.keys, 0.0), ks);
                if (!cid) return cid.status();
                l.c = *cid;
            } else {
                if (o.skip_orient || std::find(o.skip_orient_actions.begin(), o.skip_orient_actions.end(),
                                               static_cast<int>(ai)) != o.skip_orient_actions.end())
                    continue;
                int region = -1;
                for (size_t r = 0; r < m.regions.size(); ++r)
                    if (m.regions[r].name == act.region) region = static_cast<int>(r);
                if (region < 0) return Result<ReducedRun>::failure("orient action: no region '" + act.region + "'");
                auto cid = world.add_region_orientation_constraint(body0, region, eval_keys(act.keys, 0.0));
                if (!cid) return cid.status();
                l.c = *cid;
                ++run.orient_actions;
            }
            live.push_back(std::move(l));
        }
        HostVertices hv;
        Eigen::VectorXd q, v;
        std::vector<Eigen::Vector3d> x, xb, xprev;
        for (const auto& bd : bds)
            for (const auto& p : m.rest_positions) xprev.push_back(bd.transform * p);
        double work_forces = 0;
        run.step_ms.reserve(steps);
        run.recon_ms.reserve(steps);
        for (int s = 1; s <= steps; ++s) {
            const double t0 = (s - 1) * dt, t1 = s * dt;
            std::vector<std::pair<int, Eigen::Vector3d>> applied;
            for (auto& l : live) {
                if (l.a->type == ActionDesc::Type::Force) {
                    if (t0 >= l.a->start && t0 < l.a->end)
                        for (int nd : l.nodes) {
                            if (auto st = world.add_node_force(body0, nd, l.a->force); !st) return st;
                            applied.emplace_back(nd, l.a->force);
                        }
                } else if (auto st = world.set_constraint_target(l.c, eval_keys(l.a->keys, t1)); !st) {
                    return st;
                }
            }
            if (o.per_frame) o.per_frame(world, body0, s, t1);
            const auto c0 = Clock::now();
            const Status st = world.step(dt);
            const double step_ms = ms_since(c0);
            if (!st) {
                run.finite = false;
                run.step_refused = true;
                run.failure = "step " + std::to_string(s) + ": " + st.message();
                break;
            }
            const auto c1 = Clock::now();
            // Every body's render shape is reconstructed (timed); body 0's is the one recorded.
            bool finite_state = true;
            std::vector<float> render0;
            for (size_t b = 0; b < bodies.size(); ++b) {
                if (auto gs = world.get_state(bodies[b], q, v); !gs) return gs;
                finite_state = finite_state && q.allFinite() && v.allFinite();
                ReconstructBatch batch;
                batch.model = &m;
                batch.target = ReconstructTarget::Render;
                batch.path = k.path;
                batch.normals = o.normals;
                batch.bodies = 1;
                batch.q = q.data();
                auto fr = world.frame(bodies[b]);
                Eigen::Isometry3d T = bds[b].transform;
                if (fr && fr->floating) {
                    T.linear() = fr->orientation.toRotationMatrix();
                    T.translation() = fr->position - T.linear() * m.frame_com;
                }
                double Tm[12];
                const Eigen::Matrix<double, 3, 4> M = T.matrix().topRows<3>();
                for (int r = 0; r < 3; ++r)
                    for (int cc = 0; cc < 4; ++cc) Tm[4 * r + cc] = M(r, cc);
                batch.transforms = Tm;
                const uint8_t warp = sim.warping ? 1 : 0;
                batch.warping = &warp;
                const Status rs = world.backend().reconstruct(batch, &hv);
                if (!rs) return rs;
                if (b == 0 && o.record_render && record) render0 = hv.positions;
                if (o.measure_w && record) {
                    run.max_w = std::max(run.max_w, max_node_rotation(m, q));
                    run.max_w_deformable = std::max(run.max_w_deformable, max_node_rotation(m, q, true));
                }
            }
            const double recon_ms = ms_since(c1);
            run.step_ms.push_back(step_ms);
            run.recon_ms.push_back(recon_ms);
            if (!record) continue;
            // ---- measurements (not timed); x: every body's nodes, in instance order ----
            if (!finite_state) {
                run.finite = false;
                run.failure = "step " + std::to_string(s) + ": non-finite reduced state";
                break;
            }
            x.clear();
            double mech = 0, potential = 0;
            bool have_stats = true;
            for (const BodyId b : bodies) {
                if (auto np = world.node_positions(b, xb); !np) return np;
                x.insert(x.end(), xb.begin(), xb.end());
                run.max_abs_volume_change =
                    std::max(run.max_abs_volume_change, std::abs(metrics::volume_change(m.rest_positions, xb, m.tets)));
                auto stt = world.stats(b);
                if (!stt) {
                    have_stats = false;
                    continue;
                }
                const double diag = m.bbox_diagonal > 0 ? m.bbox_diagonal : 1.0;
                run.max_boundary_deviation = std::max(run.max_boundary_deviation, stt->boundary_deviation / diag);
                run.max_rigid_distortion = std::max(run.max_rigid_distortion, stt->rigid_distortion);
                run.max_constraint_residual = std::max(run.max_constraint_residual, stt->constraint_residual);
                mech += stt->kinetic_energy + stt->elastic_energy;
                potential += stt->potential_energy;
                if (b == body0) run.free_dofs = stt->free_dofs;
            }
            if (!finite_vec(x)) {
                run.finite = false;
                run.failure = "step " + std::to_string(s) + ": non-finite positions";
                break;
            }
            for (const auto& [nd, f] : applied) work_forces += f.dot(x[nd] - xprev[nd]);
            if (have_stats) {
                run.mech_energy.push_back(mech);
                run.input_work.push_back(-potential + work_forces);
            }
            if (o.record_nodes) run.nodes.push_back(x);
            if (o.record_render) run.render.push_back(std::move(render0));
            xprev = x;
        }
        run.steps = static_cast<int>(run.step_ms.size());
        run.median_step_ms = median(run.step_ms);
        run.median_recon_ms = median(run.recon_ms);
        std::vector<double> frame(run.step_ms.size());
        for (size_t i = 0; i < frame.size(); ++i) frame[i] = run.step_ms[i] + run.recon_ms[i];
        run.median_frame_ms = median(frame);
        if (record) {
            best = std::move(run);
            best_median = best.median_frame_ms;
        } else if (run.median_frame_ms < best_median && run.finite) {
            best_median = run.median_frame_ms;
            best.step_ms = std::move(run.step_ms);
            best.recon_ms = std::move(run.recon_ms);
            best.median_step_ms = run.median_step_ms;
            best.median_recon_ms = run.median_recon_ms;
            best.median_frame_ms = run.median_frame_ms;
        }
        if (!best.finite) break;
    }
    return best;
}

namespace {

// After a reference step: false (out.failure set) when its positions are not finite, else the
// frame recorded. Shared by the one-body and several-body runs.
bool record_reference_step(const reference::CorotationalFem& ref, int s, ReferenceRun& out) {
    if (!ref.positions().allFinite()) {
        out.finite = false;
        out.failure = "step " + std::to_string(s) + ": non-finite positions";
        return false;
    }
    out.nodes.push_back(ref.node_positions());
    return true;
}

void finish_reference_run(ReferenceRun& out) {
    out.steps = static_cast<int>(out.nodes.size());
    out.median_step_ms = median(out.step_ms);
}

// Lumped-mass centre of the mesh's nodes.
Eigen::Vector3d lumped_centre(const reference::CorotationalFem& ref, const std::vector<Eigen::Vector3d>& X, size_t first,
                              size_t count) {
    double mass = 0;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    for (size_t i = first; i < first + count; ++i) mass += ref.lumped_mass()[i], com += ref.lumped_mass()[i] * X[i];
    return com / mass;
}

// Several instances: one reference on the disjoint union of one copy of the mesh per instance
// (CorotationalFem::ContactDesc::bodies; body-body contact, docs/CONTACT.md "Reference"), each
// copy placed and moving as its instance says (the rest shape of each copy is the model's, so
// the free body's placement is a rigid motion of it). The actions drive body 0, as in the
// reduced run (docs/SCENE.md); hard drags and orient actions of body 0 are not supported here
// (an error), forces and soft drags are. Anchors hold each copy's own anchored nodes at the
// model's rest position, so anchored bodies of several instances are refused.
Result<ReferenceRun> run_reference_bodies(const SceneCase& c, const SceneDesc& scene, const reference::CorotationalFem::Desc& d1,
                                          const ReferenceOptions& o) {
    const size_t nb = scene.instances.size();
    const int n = static_cast<int>(c.mesh.nodes.size());
    for (auto a : d1.anchored)
        if (a)
            return Status::error("run_reference: " + (scene.path.empty() ? std::string("scene") : scene.path) +
                                 ": instances: several anchored bodies are not supported by the reference comparison");
    for (const auto& act : scene.actions)
        if (act.type == ActionDesc::Type::Orient || (act.type == ActionDesc::Type::Drag && !act.soft))
            return Status::error("run_reference: " + (scene.path.empty() ? std::string("scene") : scene.path) +
                                 ": actions: with several instances the reference comparison takes force actions and "
                                 "soft drags only");
    const reference::BodyUnion u = reference::make_body_union(std::vector<TetMesh>(nb, c.mesh));
    reference::CorotationalFem::Desc d;
    auto cat = [nb](const auto& v) {
        std::remove_cvref_t<decltype(v)> out;
        for (size_t b = 0; b < nb; ++b) out.insert(out.end(), v.begin(), v.end());
        return out;
    };
    d = d1;
    d.E = cat(d1.E);
    d.nu = cat(d1.nu);
    d.rho = cat(d1.rho);
    d.rigid = cat(d1.rigid);
    d.anchored = cat(d1.anchored);
    d.contact.bodies = u.body;
    const ContactSettings world_contact;  // run_reduced's world keeps the default contact settings
    d.contact.body_friction = world_contact.body_friction;
    d.contact.body_restitution = world_contact.body_restitution;
    reference::CorotationalFem ref(u.mesh, d);
    if (!ref.status()) return ref.status();
    const int N = static_cast<int>(u.mesh.nodes.size());
    const double dt = scene.simulation.dt * o.dt_scale;
    const int steps = std::max(1, static_cast<int>(std::lround(o.frames / o.dt_scale)));
    ReferenceRun out;
    out.dt = dt;
    Eigen::VectorXd x(3 * N), v(3 * N);
    for (size_t b = 0; b < nb; ++b) {
        const size_t off = static_cast<size_t>(u.node_offset[b]);
        const Eigen::Vector3d com = lumped_centre(ref, u.mesh.nodes, off, static_cast<size_t>(n));
        const auto& in = scene.instances[b];
        const double angle = in.rotation.norm();
        const Eigen::Matrix3d R =
            angle > 0 ? Eigen::AngleAxisd(angle, in.rotation / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
        const Eigen::Vector3d p = in.position ? *in.position : com;
        for (int i = 0; i < n; ++i) {
            const Eigen::Vector3d xi = p + R * (u.mesh.nodes[off + i] - com);
            x.segment<3>(3 * (off + i)) = xi;
            v.segment<3>(3 * (off + i)) = in.velocity + in.angular_velocity.cross(xi - p);
        }
    }
    ref.set_state(x, v);
    std::vector<std::pair<const ActionDesc*, std::vector<int>>> forces;
    std::vector<std::pair<const ActionDesc*, size_t>> soft;
    for (const auto& act : scene.actions) {
        if (act.type == ActionDesc::Type::Force) {
            std::vector<int> nodes;
            for (int i = 0; i < n; ++i)
                if (act.box.contains(c.mesh.nodes[i])) nodes.push_back(i);
            forces.emplace_back(&act, std::move(nodes));
        } else {
            auto id = ref.add_soft_constraint(nearest_node(c.mesh.nodes, act.near), eval_keys(act.keys, 0.0),
                                              soft_drag_stiffness(act));
            if (!id) return Status::error("run_reference: soft drag: " + id.message());
            soft.emplace_back(&act, *id);
        }
    }
    out.soft_drags = static_cast<int>(soft.size());
    Eigen::VectorXd fg(3 * N);
    for (int i = 0; i < N; ++i) fg.segment<3>(3 * i) = ref.lumped_mass()[i] * scene.simulation.gravity;
    for (int s = 1; s <= steps; ++s) {
        const double t0 = (s - 1) * dt, t1 = s * dt;
        Eigen::VectorXd f = fg;
        for (const auto& [a, nodes] : forces)
            if (t0 >= a->start && t0 < a->end)
                for (int i : nodes) f.segment<3>(3 * i) += a->force;
        if (o.extra_force) o.extra_force(s, t0, f);
        for (const auto& [a, id] : soft)
            if (auto st = ref.set_soft_target(id, eval_keys(a->keys, t1)); !st) return st;
        const auto c0 = Clock::now();
        const Status st = ref.step(dt, f);
        out.step_ms.push_back(ms_since(c0));
        if (!st) {
            out.finite = false;
            out.failure = "step " + std::to_string(s) + ": " + st.message();
            break;
        }
        if (o.post_step) o.post_step(ref, s, t1);
        if (!record_reference_step(ref, s, out)) break;
    }
    finish_reference_run(out);
    return out;
}

}  // namespace

Result<ReferenceRun> run_reference(const SceneCase& c, const std::vector<int32_t>& tet_region, const ReferenceOptions& o) {
    SceneDesc scene = c.scene;
    if (o.lumped) scene.lumped_mass = *o.lumped;
    auto desc = reference::CorotationalFem::from_scene(c.mesh, scene, tet_region);
    if (!desc) return desc.status();
    // Contact: the scene's colliders, tested at the tet-boundary nodes (the runtime's default
    // samples; with "contact_samples": "render_surface" the reduced run tests other points).
    auto colliders = scene_colliders(scene, "run_reference");
    if (!colliders) return colliders.status();
    desc->contact.colliders = std::move(colliders.value());
    const size_t nbodies = std::max<size_t>(1, scene.instances.size());
    if (nbodies > 1) return run_reference_bodies(c, scene, *desc, o);
    reference::CorotationalFem ref(c.mesh, *desc);
    if (!ref.status()) return ref.status();
    const int n = static_cast<int>(c.mesh.nodes.size());
    const double dt = scene.simulation.dt * o.dt_scale;
    const int steps = std::max(1, static_cast<int>(std::lround(o.frames / o.dt_scale)));
    ReferenceRun out;
    out.dt = dt;

    // Initial state of a free body (no anchored node): placed and moving like the reduced body.
    bool any_anchor = false;
    for (auto a : ref.anchored()) any_anchor = any_anchor || a;
    if (!any_anchor) {
        double mass = 0;
        Eigen::Vector3d com = Eigen::Vector3d::Zero();
        for (int i = 0; i < n; ++i) mass += ref.lumped_mass()[i], com += ref.lumped_mass()[i] * c.mesh.nodes[i];
        com /= mass;
        const auto& in = scene_initial(scene);
        const double angle = in.rotation.norm();
        const Eigen::Matrix3d R =
            angle > 0 ? Eigen::AngleAxisd(angle, in.rotation / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
        const Eigen::Vector3d p = in.position ? *in.position : com;
        Eigen::VectorXd x(3 * n), v(3 * n);
        for (int i = 0; i < n; ++i) {
            const Eigen::Vector3d xi = p + R * (c.mesh.nodes[i] - com);
            x.segment<3>(3 * i) = xi;
            v.segment<3>(3 * i) = in.velocity + in.angular_velocity.cross(xi - p);
        }
        ref.set_state(x, v);
    }

    struct Drag {
        std::function<Eigen::Vector3d(double)> target;  ///< where the node ends a step ending at t1 [m]
        int node;
    };
    std::vector<std::pair<const ActionDesc*, std::vector<int>>> forces;
    std::vector<Drag> drags;
    std::vector<std::pair<const ActionDesc*, size_t>> soft;  // soft drags: springs of the reference
    for (const auto& act : scene.actions) {
        if (act.type == ActionDesc::Type::Force) {
            std::vector<int> nodes;
            for (int i = 0; i < n; ++i)
                if (act.box.contains(c.mesh.nodes[i])) nodes.push_back(i);
            forces.emplace_back(&act, std::move(nodes));
        } else if (act.type == ActionDesc::Type::Drag) {
            const int node = nearest_node(c.mesh.nodes, act.near);
            if (!act.soft) {
                const ActionDesc* a = &act;
                drags.push_back({[a](double t) { return eval_keys(a->keys, t); }, node});
                continue;
            }
            // A soft drag is the reduced run's spring here too (same node, stiffness [N/m] and
            // target at the end of each step), not a hard constraint (reference.hpp).
            auto id = ref.add_soft_constraint(node, eval_keys(act.keys, 0.0), soft_drag_stiffness(act));
            if (!id) return Status::error("run_reference: soft drag: " + id.message());
            soft.emplace_back(&act, *id);
        }
    }
    // Orient actions on rigid regions: driven rigidly with free translation (reference_drive.hpp).
    std::vector<RigidDrive> orients = rigid_drives(scene, c.mesh, tet_region, ref, out.orients_skipped_actions);
    out.orients_skipped = static_cast<int>(out.orients_skipped_actions.size());
    for (auto& d : orients)
        for (const auto& dr : drags)
            if (std::find(d.nodes.begin(), d.nodes.end(), dr.node) != d.nodes.end()) d.pivot = dr.node;
    out.orients_driven = static_cast<int>(orients.size());
    out.drags = static_cast<int>(drags.size());
    // Prescribed nodes: hard constraints inside the step, solved as the drags are.
    for (const auto& [node, path] : o.prescribed) {
        if (node < 0 || node >= n || !path) return Status::error("run_reference: prescribed node " + std::to_string(node) + " out of range");
        drags.push_back({path, node});
    }
    out.soft_drags = static_cast<int>(soft.size());
    Eigen::VectorXd fg(3 * n);
    for (int i = 0; i < n; ++i) fg.segment<3>(3 * i) = ref.lumped_mass()[i] * scene.simulation.gravity;

    const int nd = 3 * static_cast<int>(drags.size());
    Eigen::MatrixXd Cinv;                      // inverse compliance of the dragged DOFs
    bool refresh_compliance = true;
    const double diag = metrics::bbox_diagonal(c.mesh.nodes);
    Eigen::VectorXd F = Eigen::VectorXd::Zero(nd);  // drag forces (kept from step to step)
    auto dragged = [&](const Eigen::VectorXd& x) {
        Eigen::VectorXd d(nd);
        for (size_t j = 0; j < drags.size(); ++j) d.segment<3>(3 * j) = x.segment<3>(3 * drags[j].node);
        return d;
    };
    auto add_drag = [&](Eigen::VectorXd& f, const Eigen::VectorXd& Fd) {
        for (size_t j = 0; j < drags.size(); ++j) f.segment<3>(3 * drags[j].node) += Fd.segment<3>(3 * j);
    };

    for (int s = 1; s <= steps; ++s) {
        const double t0 = (s - 1) * dt, t1 = s * dt;
        Eigen::VectorXd f = fg;
        for (const auto& [a, nodes] : forces)
            if (t0 >= a->start && t0 < a->end)
                for (int i : nodes) f.segment<3>(3 * i) += a->force;
        if (o.extra_force) o.extra_force(s, t0, f);
        for (const auto& [a, id] : soft)
            if (auto st = ref.set_soft_target(id, eval_keys(a->keys, t1)); !st) return st;
        const auto c0 = Clock::now();
        if (nd > 0) {
            // Newton on the drag force F: x_p(F) is affine in F within one linearly implicit step, with
            // the compliance C = d x_p / d F. C is measured (3 extra trial solves per dragged node)
            // at the first step and again whenever a step's update missed by more than half the
            // trial miss (the compliance turns with the body: a stale C makes the update diverge).
            const Eigen::VectorXd x0 = ref.positions(), v0 = ref.velocity();
            Eigen::VectorXd target(nd);
            for (size_t j = 0; j < drags.size(); ++j) target.segment<3>(3 * j) = drags[j].target(t1);
            Eigen::VectorXd ft = f;
            add_drag(ft, F);
            if (auto st = ref.step(dt, ft); !st) {
                out.finite = false;
                out.failure = "step " + std::to_string(s) + ": " + st.message();
                break;
            }
            const Eigen::VectorXd trial = dragged(ref.positions());
            // Prescribed nodes (turned far, every step) measure it every step: within the step
            // x_p(F) is affine, so the update is then exact.
            if (refresh_compliance || !o.prescribed.empty()) {
                Eigen::MatrixXd C(nd, nd);
                for (int j = 0; j < nd; ++j) {
                    ref.set_state(x0, v0);
                    Eigen::VectorXd fj = ft;
                    Eigen::VectorXd e = Eigen::VectorXd::Zero(nd);
                    e[j] = 1.0;
                    add_drag(fj, e);
                    if (auto st = ref.step(dt, fj); !st) return st;
                    C.col(j) = dragged(ref.positions()) - trial;
                }
                Cinv = C.completeOrthogonalDecomposition().pseudoInverse();
                refresh_compliance = false;
                ++out.compliance_updates;
            }
            const Eigen::VectorXd miss = target - trial;
            F += Cinv * miss;
            ref.set_state(x0, v0);
            add_drag(f, F);
            const Status st2 = ref.step(dt, f);
            out.step_ms.push_back(ms_since(c0));
            if (!st2) {
                out.finite = false;
                out.failure = "step " + std::to_string(s) + ": " + st2.message();
                break;
            }
            const double after = (target - dragged(ref.positions())).norm();
            if (after > 0.5 * miss.norm() && miss.norm() > 1e-9 * diag) refresh_compliance = true;
            out.max_drag_miss = std::max(out.max_drag_miss, after / diag);
        } else {
            const Status st = ref.step(dt, f);
            out.step_ms.push_back(ms_since(c0));
            if (!st) {
                out.finite = false;
                out.failure = "step " + std::to_string(s) + ": " + st.message();
                break;
            }
        }
        apply_rigid_drives(ref, orients, t0, t1);
        if (o.post_step) o.post_step(ref, s, t1);
        if (!record_reference_step(ref, s, out)) break;
    }
    finish_reference_run(out);
    return out;
}

Result<Comparison> compare(const Model& m, const ReducedRun& a, const ReferenceRun& r, int tip) {
    Comparison c;
    c.steps = static_cast<int>(std::min(a.nodes.size(), r.nodes.size()));
    if (c.steps == 0) return Result<Comparison>::failure("compare: no common steps");
    const double diag = m.bbox_diagonal;
    const metrics::Trajectory A(a.nodes.begin(), a.nodes.begin() + c.steps);
    const metrics::Trajectory B(r.nodes.begin(), r.nodes.begin() + c.steps);
    auto e = metrics::trajectory_error(A, B, diag);
    if (!e) return e.status();
    c.rms_mean = e->mean_rms;
    c.rms_max = e->max_rms;
    c.max_node = e->max_max;
    c.tip = tip;
    if (tip >= 0) {
        auto te = metrics::node_error(A, B, tip, diag);
        if (!te) return te.status();
        c.tip_max = te->max;
    }
    const size_t n = m.rest_positions.size();  // several bodies: n nodes each, in instance order
    for (const auto& fr : B)
        for (size_t off = 0; n > 0 && off + n <= fr.size(); off += n) {
            const std::vector<Eigen::Vector3d> body(fr.begin() + static_cast<std::ptrdiff_t>(off),
                                                    fr.begin() + static_cast<std::ptrdiff_t>(off + n));
            c.ref_max_abs_volume_change =
                std::max(c.ref_max_abs_volume_change, std::abs(metrics::volume_change(m.rest_positions, body, m.tets)));
        }
    if (!a.render.empty()) {
        const auto& emb = m.render.embedding;
        double sum = 0;
        const int steps = std::min(c.steps, static_cast<int>(a.render.size()));
        for (int s = 0; s < steps; ++s) {
            double se = 0;
            for (size_t vtx = 0; vtx < emb.size(); ++vtx) {
                Eigen::Vector3d x = Eigen::Vector3d::Zero();
                for (int j = 0; j < 4; ++j) {
                    if (emb[vtx].weight[j] == 0) continue;
                    const int cp = emb[vtx].copy[j];
                    const int node = m.regions[m.copy_region[cp]].nodes[m.copy_local[cp]];
                    x += emb[vtx].weight[j] * B[s][node];
                }
                const Eigen::Vector3d y(a.render[s][3 * vtx], a.render[s][3 * vtx + 1], a.render[s][3 * vtx + 2]);
                se += (x - y).squaredNorm();
            }
            sum += std::sqrt(se / static_cast<double>(std::max<size_t>(1, emb.size()))) / diag;
        }
        c.render_rms_mean = sum / steps;
    }
    return c;
}

}  // namespace hm::eval

namespace hm::eval {

Evaluator::Evaluator(const SceneCase& c, int frames, int timing_reps) : c_(c), frames_(frames), reps_(timing_reps) {
    for (const auto& a : c.scene.actions) orient_ = orient_ || a.type == ActionDesc::Type::Orient;
}

Status Evaluator::init() {
    auto m = bake_case(c_, Knobs{}, nullptr);
    if (!m) return m.status();
    base_ = *m;
    models_[Knobs{}.bake_key()] = base_;
    return Status::ok();
}

Result<const ReferenceRun*> Evaluator::reference(double dt_scale) {
    auto it = refs_.find(dt_scale);
    if (it != refs_.end()) return &it->second;
    if (log_) log_("reference: dt x " + std::to_string(dt_scale) + " ...");
    ReferenceOptions ro;
    ro.frames = frames_;
    ro.dt_scale = dt_scale;
    auto r = run_reference(c_, base_->tet_region, ro);
    if (!r) return r.status();
    if (log_) {
        std::ostringstream s;
        s << "reference: dt x " << dt_scale << ": " << r->steps << " steps, " << median(r->step_ms) << " ms/step"
          << (r->finite ? "" : " (stopped: " + r->failure + ")");
        log_(s.str());
    }
    return &refs_.emplace(dt_scale, std::move(r.value())).first->second;
}

Measured Evaluator::measure(const Knobs& k, bool record_render) {
    Measured out;
    out.knobs = k;
    ModelPtr model;
    const std::string key = k.bake_key();
    if (auto it = models_.find(key); it != models_.end()) {
        model = it->second;
    } else {
        auto m = bake_case(c_, k, base_.get());
        if (!m) {
            out.error = "bake: " + m.message();
            return out;
        }
        model = *m;
        models_[key] = model;
    }
    out.model = model;
    out.modes = model->total_modes;
    for (const auto& R : model->regions)
        if (R.kind == RegionKind::Deformable) out.deformable_modes += R.modes();
    out.free_dofs = model->free_dofs();
    auto ref = reference(k.dt_scale);
    if (!ref) {
        out.error = "reference: " + ref.message();
        return out;
    }
    // Orient actions the reference drives (rigid regions of an anchored body) are compared as
    // they are; when it had to leave some out, the error is measured on a reduced run without
    // those (the ones it drives stay in).
    const bool skip_orient = orient_ && (*ref)->orients_skipped > 0;
    RunOptions o;
    o.frames = frames_;
    o.timing_reps = reps_;
    o.record_render = record_render && !skip_orient;
    auto run = run_reduced(c_, model, k, o);
    if (!run) {
        out.error = "run: " + run.message();
        return out;
    }
    out.run = std::move(run.value());
    const ReducedRun* for_error = &out.run;
    ReducedRun skipped;
    if (skip_orient) {
        RunOptions o2 = o;
        o2.timing_reps = 1;
        o2.skip_orient_actions = (*ref)->orients_skipped_actions;  // the ones it drives still run
        o2.record_render = record_render;
        auto r2 = run_reduced(c_, model, k, o2);
        if (!r2) {
            out.error = "run: " + r2.message();
            return out;
        }
        skipped = std::move(r2.value());
        for_error = &skipped;
    }
    out.step_ms = out.run.median_step_ms;
    out.recon_ms = out.run.median_recon_ms;
    out.ms_per_step = out.run.median_frame_ms;
    out.ms_per_frame = out.ms_per_step / k.dt_scale;
    auto cmp = compare(*model, *for_error, **ref, tip_node(*model));
    if (!cmp) {
        out.error = "compare: " + cmp.message();
        return out;
    }
    out.cmp = *cmp;
    if (fine_scale_ > 0 && fine_scale_ < k.dt_scale) {
        auto fine = reference(fine_scale_);
        const double ratio = k.dt_scale / fine_scale_;
        const int step = static_cast<int>(std::lround(ratio));
        if (fine && std::abs(ratio - step) < 1e-9) {
            metrics::Trajectory A, B;
            for (size_t s = 0; s < for_error->nodes.size(); ++s) {
                const size_t fs = (s + 1) * step - 1;
                if (fs >= (*fine)->nodes.size()) break;
                A.push_back(for_error->nodes[s]);
                B.push_back((*fine)->nodes[fs]);
            }
            if (!A.empty())
                if (auto e = metrics::trajectory_error(A, B, model->bbox_diagonal)) out.rms_vs_fine = e->mean_rms;
        }
    } else if (fine_scale_ > 0 && fine_scale_ == k.dt_scale) {
        out.rms_vs_fine = out.cmp.rms_mean;
    }
    out.ok = for_error->finite && out.run.finite;
    if (!out.ok) out.error = for_error->finite ? out.run.failure : for_error->failure;
    return out;
}

}  // namespace hm::eval
