// The scene's bodies, colliders and actions in a World, shared by `simulate`,
// `render` and `view` (one definition of how a scene drives a world):
//  * the scene's colliders, added in order (errors name the collider's JSON path);
//  * one body per instance ("instances", in order; without it the one body of
//    `initial`): the BodyDesc from the simulation settings (contact_samples
//    included) and the instance's state (rotation about the centre of mass,
//    position, initial velocities of a free body);
//  * the actions drive body 0 (the first instance) only;
//  * force actions: the force on every node whose rest position is in the box,
//    on the frames whose start time t0 = (frame - 1) dt lies in [start, end);
//  * drag actions: a position constraint (hard, or soft with `stiffness`) on the
//    node nearest `near`, its target keyed at the end time t1 = frame * dt;
//  * orient actions: a region orientation constraint keyed at t1.
// (scene_runner.cpp has its own variant for the reference comparison.)
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "hybridmodal/hybridmodal.hpp"

namespace hm::cli {

/// The model's regions match the scene's (count and names), else an error saying which.
Status check_model_matches(const Model& m, const SceneDesc& s);

/// BodyDesc of the scene's body (hm::body_desc, scene.hpp). `warning` (may be null) gets a
/// message when the scene gives initial velocities to an anchored body (they are ignored).
BodyDesc scene_body_desc(const SceneDesc& scene, const SimulationDesc& sim, const Model& m, std::string* warning);
/// The same for one initial state (an element of scene.instances).
BodyDesc scene_body_desc(const InitialState& in, const SimulationDesc& sim, const Model& m, std::string* warning);

/// Initial states of the scene's bodies: `instances` in order, or the single `initial`.
std::vector<InitialState> scene_instances(const SceneDesc& scene);

/// Adds the scene's colliders to `world` in order (make_collider reads mesh files).
/// Errors start with the scene and the collider's JSON path ("scene.json: colliders[2]: ...").
Result<std::vector<ColliderId>> add_scene_colliders(World& world, const SceneDesc& scene);

/// Creates one body of `model` per scene instance (scene_instances order). Warnings (initial
/// velocities of an anchored body) go to `warn` if given, naming the instance.
Result<std::vector<BodyId>> create_scene_bodies(World& world, const ModelPtr& model, const SceneDesc& scene,
                                                const SimulationDesc& sim,
                                                const std::function<void(const std::string&)>& warn = {});

class SceneActions {
public:
    /// Resolves the scene's actions on `body` and adds their constraints (targets at t = 0).
    /// Warnings (a force box without nodes) go to `warn` if given.
    Status attach(World& world, BodyId body, const Model& m, const SceneDesc& scene,
                  const std::function<void(const std::string&)>& warn = {});
    /// Call before stepping from frame - 1 to frame (frame >= 1) with step dt. An error (the
    /// world refused a force or a target, e.g. a non-finite one) names the action.
    Status apply(World& world, BodyId body, int frame, double dt) const;
    /// The input nodes the actions move directly (sorted, unique): every node of a region an
    /// orient action turns and the node a drag action holds. Force actions only load the body.
    [[nodiscard]] std::vector<int> driven_nodes(const Model& m) const;

private:
    struct Live {
        ActionDesc action;
        std::vector<int> nodes;
        ConstraintId c;
        int region = -1;
    };
    std::vector<Live> live_;
};

}  // namespace hm::cli
