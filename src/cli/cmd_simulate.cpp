// `hybridmodal simulate SCENE.json`: bake (or load) the model, run the scene's
// actions for N frames, print one JSON object with timings and quality figures.
// The world holds the scene's colliders and one body per instance (instance order;
// without "instances" the single body of "initial"); the actions drive body 0, and the
// top-level figures and each --out frame's "positions" are body 0's, as before. Every
// body (0 included) is in the per-run "bodies" summary and in each frame's "bodies".
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/model_cache.hpp"
#include "cli/scene_actions.hpp"
#include "hybridmodal/bake.hpp"
#include "hybridmodal/world.hpp"
#ifdef HM_HAS_VULKAN
#include "hybridmodal/vulkan_backend.hpp"
#endif

namespace hm::cli {
namespace {

struct SimArgs {
    std::string scene, model, out, obj_dir, integrator, backend = "cpu", rigid_kinematics, force_projection, frame_stats = "recorded";
    int frames = 100, every = 0;
    double dt = 0;
    bool no_warp = false;
};

// Returns false when the file could not be written.
bool write_obj(const std::string& path, const HostVertices& hv, const Model& m) {
    std::ofstream f(path);
    if (!f) return false;
    for (int v = 0; v < hv.vertices; ++v)
        f << "v " << hv.positions[3 * v] << " " << hv.positions[3 * v + 1] << " " << hv.positions[3 * v + 2] << "\n";
    for (int v = 0; v < hv.vertices && !hv.normals.empty(); ++v)
        f << "vn " << hv.normals[3 * v] << " " << hv.normals[3 * v + 1] << " " << hv.normals[3 * v + 2] << "\n";
    for (const auto& t : m.render.triangles) f << "f " << t[0] + 1 << "//" << t[0] + 1 << " " << t[1] + 1 << "//" << t[1] + 1 << " " << t[2] + 1 << "//" << t[2] + 1 << "\n";
    f.flush();
    return static_cast<bool>(f);
}

int run_simulate(const SimArgs& a) {
    auto sc = load_scene(a.scene);
    if (!sc) {
        std::cerr << "hybridmodal simulate: " << sc.message() << "\n";
        return 1;
    }
    SceneDesc scene = std::move(sc.value());
    if (a.frames <= 0) {
        std::cerr << "hybridmodal simulate: --frames must be positive\n";
        return 1;
    }
    Result<Model> model = a.model.empty() ? bake_scene_cached(scene) : load_model(a.model);
    if (!model) {
        std::cerr << "hybridmodal simulate: " << model.message() << "\n";
        return 1;
    }
    if (auto st = check_model_matches(*model, scene); !st) {
        std::cerr << "hybridmodal simulate: " << a.model << " does not match " << a.scene << ": " << st.message() << "\n";
        return 1;
    }
    auto shared = std::make_shared<const Model>(std::move(model.value()));
    const Model& m = *shared;
    SimulationDesc sim = scene.simulation;
    if (a.dt > 0) sim.dt = a.dt;
    if (!a.integrator.empty()) {
        if (a.integrator == "backward_euler") sim.integrator = Integrator::BackwardEuler;
        else if (a.integrator == "newmark") sim.integrator = Integrator::Newmark;
        else {
            std::cerr << "hybridmodal simulate: --integrator must be backward_euler or newmark\n";
            return 1;
        }
    }
    if (a.no_warp) sim.warping = false, sim.nonlinear = false;  // the linear tier
    if (!a.rigid_kinematics.empty()) {
        if (a.rigid_kinematics != "exact" && a.rigid_kinematics != "warped") {
            std::cerr << "hybridmodal simulate: --rigid-kinematics must be exact or warped\n";
            return 2;
        }
        sim.rigid_kinematics = a.rigid_kinematics == "exact" ? RigidKinematics::Exact : RigidKinematics::Warped;
    }
    if (!a.force_projection.empty()) {
        if (a.force_projection != "consistent" && a.force_projection != "rotated") {
            std::cerr << "hybridmodal simulate: --force-projection must be consistent or rotated\n";
            return 2;
        }
        sim.force_projection = a.force_projection == "consistent" ? ForceProjection::Consistent : ForceProjection::Rotated;
    }
    WorldDesc wd;
    wd.gravity = sim.gravity;
    World world(wd);
    if (a.backend == "vulkan") {
#ifdef HM_HAS_VULKAN
        auto vk = make_vulkan_backend(VulkanBackendDesc{});
        if (!vk) {
            std::cerr << "hybridmodal simulate: --backend vulkan: " << vk.message() << "\n";
            return 1;
        }
        world.set_backend(std::move(vk.value()));
#else
        std::cerr << "hybridmodal simulate: --backend vulkan: this build has no Vulkan backend (HM_WITH_VULKAN=OFF)\n";
        return 1;
#endif
    } else if (a.backend != "cpu") {
        std::cerr << "hybridmodal simulate: --backend must be cpu or vulkan\n";
        return 1;
    }
    if (auto cs = add_scene_colliders(world, scene); !cs) {
        std::cerr << "hybridmodal simulate: " << cs.message() << "\n";
        return 1;
    }
    auto bodies = create_scene_bodies(world, shared, scene, sim, [](const std::string& w) {
        std::cerr << "hybridmodal simulate: warning: " << w << "\n";
    });
    if (!bodies) {
        std::cerr << "hybridmodal simulate: " << bodies.message() << "\n";
        return 1;
    }
    const std::vector<BodyId>& all = *bodies;
    const BodyId* body = &all[0];  // the actions' body; the single-body figures are its
    // Resolve actions.
    SceneActions actions;
    if (auto st = actions.attach(world, *body, m, scene,
                                 [](const std::string& w) { std::cerr << "hybridmodal simulate: warning: " << w << "\n"; });
        !st) {
        std::cerr << "hybridmodal simulate: " << st.message() << "\n";
        return 1;
    }
    if (!a.obj_dir.empty()) std::filesystem::create_directories(a.obj_dir);
    std::vector<double> step_ms, frame_ms;
    double max_dev = 0, max_distortion = 0, max_residual = 0, max_twist = 0;
    std::vector<double> max_pen(all.size(), 0.0);  // deepest contact penetration per body over the run [m]
    std::vector<int> max_contacts(all.size(), 0);  // most contact points of one step per body
    int warned_twist = 0;
    nlohmann::json traj;
    traj["nodes"] = m.rest_positions.size();
    traj["frames"] = nlohmann::json::array();
    std::vector<Eigen::Vector3d> pos;
    HostVertices hv;
    auto frame_json = [](const FrameState& fr) {
        return nlohmann::json{{"position", {fr.position.x(), fr.position.y(), fr.position.z()}},
                              {"orientation_wxyz", {fr.orientation.w(), fr.orientation.x(), fr.orientation.y(), fr.orientation.z()}},
                              {"velocity", {fr.velocity.x(), fr.velocity.y(), fr.velocity.z()}},
                              {"angular_velocity", {fr.angular_velocity.x(), fr.angular_velocity.y(), fr.angular_velocity.z()}}};
    };
    auto positions_json = [](const std::vector<Eigen::Vector3d>& x) {
        nlohmann::json P = nlohmann::json::array();
        for (const auto& p : x) P.push_back({p.x(), p.y(), p.z()});
        return P;
    };
    // Returns an error when the world cannot give a body's state (never expected).
    auto record = [&](int frame, double t) -> Status {
        nlohmann::json f;
        f["frame"] = frame;
        f["t"] = t;
        // Every body in instance order: world node positions [m] and floating frame.
        auto& B = f["bodies"];
        B = nlohmann::json::array();
        for (const BodyId b : all) {
            if (auto st = world.node_positions(b, pos); !st) return st;
            const auto fr = world.frame(b);
            if (!fr) return Status::error(fr.message());
            B.push_back({{"positions", positions_json(pos)}, {"frame", frame_json(*fr)}});
        }
        // Body 0 as before: "positions" and its floating frame "body_frame" ("frame" is the frame number).
        f["positions"] = B[0]["positions"];
        f["body_frame"] = B[0]["frame"];
        traj["frames"].push_back(std::move(f));
        return Status::ok();
    };
    auto write_frame_obj = [&](int frame) {
        char name[64];
        std::snprintf(name, sizeof name, "frame_%05d.obj", frame);
        const std::string path = (std::filesystem::path(a.obj_dir) / name).string();
        if (write_obj(path, hv, m)) return true;
        std::cerr << "hybridmodal simulate: cannot write " << path << "\n";
        return false;
    };
    const auto loop0 = std::chrono::steady_clock::now();
    for (int frame = 1; frame <= a.frames; ++frame) {
        const double t1 = frame * sim.dt;
        const bool recorded = !a.out.empty() && ((a.every > 0 && frame % a.every == 0) || frame == a.frames);
        if (auto st = actions.apply(world, *body, frame, sim.dt); !st) {
            std::cerr << "hybridmodal simulate: " << st.message() << "\n";
            return 1;
        }
        const auto c0 = std::chrono::steady_clock::now();
        if (auto st = world.step(sim.dt); !st) {
            std::cerr << "hybridmodal simulate: frame " << frame << ": " << st.message() << "\n";
            return 1;
        }
        const auto c1 = std::chrono::steady_clock::now();
        // A backend that fails here (e.g. a lost Vulkan device) would leave hv stale: --obj-dir
        // would write the previous frame's vertices under this frame's name.
        if (auto st = world.render_vertices(*body, hv); !st) {
            std::cerr << "hybridmodal simulate: frame " << frame << ": render vertices: " << st.message() << "\n";
            return 1;
        }
        const auto c2 = std::chrono::steady_clock::now();
        step_ms.push_back(std::chrono::duration<double, std::milli>(c1 - c0).count());
        frame_ms.push_back(std::chrono::duration<double, std::milli>(c2 - c0).count());
        // Per-frame figures: World::stats reconstructs every node in double, a pass of its own;
        // by default (--frame-stats recorded) only the recorded frames and the last one pay for it.
        if (a.frame_stats == "recorded" && !recorded && frame != a.frames) {
            if (!a.obj_dir.empty() && !write_frame_obj(frame)) return 1;
            continue;
        }
        const auto s = world.stats(*body);
        if (!s) {
            std::cerr << "hybridmodal simulate: frame " << frame << ": " << s.message() << "\n";
            return 1;
        }
        max_dev = std::max(max_dev, s->boundary_deviation);
        max_distortion = std::max(max_distortion, s->rigid_distortion);
        max_residual = std::max(max_residual, s->constraint_residual);
        max_twist = std::max(max_twist, s->max_modal_rotation);
        for (size_t i = 0; i < all.size(); ++i) {
            const auto si = i == 0 ? s : world.stats(all[i]);
            if (!si) {
                std::cerr << "hybridmodal simulate: frame " << frame << ": body " << i << ": " << si.message() << "\n";
                return 1;
            }
            max_pen[i] = std::max(max_pen[i], si->max_penetration);
            max_contacts[i] = std::max(max_contacts[i], si->contacts);
        }
        if (s->large_twist && !warned_twist++)
            std::cerr << "hybridmodal simulate: warning: frame " << frame << ": modal rotation " << s->max_modal_rotation
                      << " rad exceeds pi/2; modal warping is inaccurate for twists this large\n";
        if (recorded)
            if (auto st = record(frame, t1); !st) {
                std::cerr << "hybridmodal simulate: frame " << frame << ": " << st.message() << "\n";
                return 1;
            }
        if (!a.obj_dir.empty() && !write_frame_obj(frame)) return 1;
    }
    const double loop_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - loop0).count();
    auto summary = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        double mean = 0;
        for (double x : v) mean += x;
        mean /= static_cast<double>(v.size());
        const double p99 = v[std::min(v.size() - 1, static_cast<size_t>(0.99 * static_cast<double>(v.size())))];
        return nlohmann::json{{"mean", mean}, {"median", v[v.size() / 2]}, {"p99", p99}};
    };
    const auto st = world.stats(*body);
    const auto fr = world.frame(*body);
    if (!st || !fr) {
        std::cerr << "hybridmodal simulate: " << (!st ? st.message() : fr.message()) << "\n";
        return 1;
    }
    nlohmann::json out;
    out["frames"] = a.frames;
    out["dt"] = sim.dt;
    out["backend"] = world.backend().name();
    out["integrator"] = sim.integrator == Integrator::Newmark ? "newmark" : "backward_euler";
    out["warping"] = sim.warping;
    out["deformation"] = sim.nonlinear ? "nonlinear" : sim.warping ? "warped" : "linear";  // the tier that ran
    out["step_ms"] = summary(step_ms);
    out["frame_ms"] = summary(frame_ms);
    // What simulate's own bookkeeping adds to the engine frame (step + render): the loop's wall
    // time per frame against the mean frame (recording --out frames and OBJ files included).
    out["frame_stats"] = a.frame_stats;
    out["loop_ms_per_frame"] = loop_ms / a.frames;
    {
        double mean = 0;
        for (double x : frame_ms) mean += x;
        mean /= static_cast<double>(frame_ms.size());
        out["loop_overhead"] = mean > 0 ? loop_ms / a.frames / mean - 1.0 : 0.0;
    }
    out["max_boundary_deviation"] = m.bbox_diagonal > 0 ? max_dev / m.bbox_diagonal : max_dev;
    out["max_rigid_distortion"] = max_distortion;
    out["max_constraint_residual"] = max_residual;
    out["final_energy"] = {{"kinetic", st->kinetic_energy},
                           {"elastic", st->elastic_energy},
                           {"gravity", st->potential_energy},
                           {"total", st->kinetic_energy + st->elastic_energy + st->potential_energy}};
    out["free_dofs"] = st->free_dofs;
    out["max_modal_rotation"] = max_twist;
    // Contact of body 0: points of the last step, and the deepest penetration over the run [m].
    out["contacts"] = st->contacts;
    out["max_penetration"] = max_pen[0];
    out["colliders"] = scene.colliders.size();
    out["frame"] = {{"floating", fr->floating},
                    {"position", {fr->position.x(), fr->position.y(), fr->position.z()}},
                    {"orientation_wxyz", {fr->orientation.w(), fr->orientation.x(), fr->orientation.y(), fr->orientation.z()}},
                    {"velocity", {fr->velocity.x(), fr->velocity.y(), fr->velocity.z()}},
                    {"angular_velocity", {fr->angular_velocity.x(), fr->angular_velocity.y(), fr->angular_velocity.z()}},
                    {"angular_momentum", {fr->angular_momentum.x(), fr->angular_momentum.y(), fr->angular_momentum.z()}}};
    // Every body (instance order): final frame, contact points of the last step (and the most
    // of one step), deepest penetration over the run [m], lowest node height y [m] at the end.
    out["bodies"] = nlohmann::json::array();
    for (size_t i = 0; i < all.size(); ++i) {
        const auto si = world.stats(all[i]);
        const auto fi = world.frame(all[i]);
        if (!si || !fi || !world.node_positions(all[i], pos)) {
            std::cerr << "hybridmodal simulate: body " << i << ": cannot read its final state\n";
            return 1;
        }
        double lowest = pos.empty() ? 0.0 : pos[0].y();
        for (const auto& p : pos) lowest = std::min(lowest, p.y());
        nlohmann::json bj = frame_json(*fi);
        bj["contacts"] = si->contacts;
        bj["max_contacts"] = max_contacts[i];
        bj["max_penetration"] = max_pen[i];
        bj["lowest_y"] = lowest;
        bj["kinetic_energy"] = si->kinetic_energy;
        out["bodies"].push_back(std::move(bj));
    }
    std::cout << out.dump(2) << "\n";
    if (!a.out.empty()) {
        std::ofstream f(a.out);
        if (!f) {
            std::cerr << "hybridmodal simulate: cannot write " << a.out << "\n";
            return 1;
        }
        f << traj.dump() << "\n";
    }
    return 0;
}

}  // namespace

void add_devices(CLI::App& app, int& rc) {
    auto* c = app.add_subcommand("devices", "list Vulkan devices and which one the Vulkan backend would use");
    c->callback([&rc] {
#ifdef HM_HAS_VULKAN
        auto list = list_vulkan_devices();
        if (!list) {
            std::cerr << "hybridmodal devices: " << list.message() << "\n";
            rc = 1;
            return;
        }
        if (list->empty()) std::cout << "no Vulkan devices\n";
        for (size_t i = 0; i < list->size(); ++i) {
            const auto& d = (*list)[i];
            std::cout << (d.selected ? "* " : "  ") << i << ": " << d.name << (d.discrete ? " (discrete)" : "")
                      << ", Vulkan " << (d.api_version >> 22) << "." << ((d.api_version >> 12) & 0x3ff)
                      << (d.has_compute ? "" : ", no usable compute queue") << "\n";
        }
        rc = 0;
#else
        std::cerr << "hybridmodal devices: this build has no Vulkan backend (HM_WITH_VULKAN=OFF)\n";
        rc = 1;
#endif
    });
}

void add_simulate(CLI::App& app, int& rc) {
    auto a = std::make_shared<SimArgs>();
    auto* c = app.add_subcommand("simulate", "run a scene's simulation and actions");
    c->add_option("scene", a->scene, "SCENE.json")->required();
    c->add_option("--model", a->model, "pre-baked MODEL.hmodel (default: bake the scene)");
    c->add_option("--frames", a->frames, "frames to simulate")->required();
    c->add_option("--dt", a->dt, "time step [s] (default: the scene's)");
    c->add_option("--integrator", a->integrator, "backward_euler | newmark");
    c->add_flag("--no-warp", a->no_warp, "pure linear modal dynamics (the linear tier, whatever the scene's deformation)");
    c->add_option("--rigid-kinematics", a->rigid_kinematics, "exact (default) | warped (the paper's warped rigid modes)");
    c->add_option("--force-projection", a->force_projection,
                  "consistent (default: J^T f, the gradient of the load's work) | rotated (the paper's Phi^T R^T f)");
    c->add_option("--out", a->out, "trajectory JSON (world positions of the input nodes)");
    c->add_option("--every", a->every, "also record every Nth frame in --out");
    c->add_option("--obj-dir", a->obj_dir, "write the render mesh per frame as OBJ");
    c->add_option("--backend", a->backend, "reconstruction backend: cpu | vulkan");
    c->add_option("--frame-stats", a->frame_stats,
                  "recorded (default: the run's maxima over the --every frames and the last; the loop costs what "
                  "the engine frame costs) | every (maxima over every frame: World::stats each frame, a double "
                  "reconstruction of its own)")
        ->check(CLI::IsMember({"every", "recorded"}));
    c->callback([a, &rc] { rc = run_simulate(*a); });
}

}  // namespace hm::cli
