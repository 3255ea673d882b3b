// Scene initial state + actions on a World body (see scene_actions.hpp).
#include "cli/scene_actions.hpp"

#include <algorithm>

namespace hm::cli {

Status check_model_matches(const Model& m, const SceneDesc& s) {
    if (m.regions.size() != s.regions.size())
        return Status::error("model has " + std::to_string(m.regions.size()) + " regions, the scene " +
                             std::to_string(s.regions.size()));
    for (size_t r = 0; r < s.regions.size(); ++r)
        if (m.regions[r].name != s.regions[r].name)
            return Status::error("model region " + std::to_string(r) + " is '" + m.regions[r].name +
                                 "', the scene's is '" + s.regions[r].name + "'");
    return Status::ok();
}

BodyDesc scene_body_desc(const SceneDesc& scene, const SimulationDesc& sim, const Model& m, std::string* warning) {
    return scene_body_desc(scene.initial, sim, m, warning);
}

BodyDesc scene_body_desc(const InitialState& in, const SimulationDesc& sim, const Model& m, std::string* warning) {
    if (warning && !m.floating && (in.velocity.norm() > 0 || in.angular_velocity.norm() > 0))
        *warning = "initial velocities ignored: the body is anchored";
    return body_desc(sim, in, m);
}

std::vector<InitialState> scene_instances(const SceneDesc& scene) {
    if (!scene.instances.empty()) return scene.instances;
    return {scene.initial};
}

Result<std::vector<ColliderId>> add_scene_colliders(World& world, const SceneDesc& scene) {
    std::vector<ColliderId> ids;
    ids.reserve(scene.colliders.size());
    for (size_t i = 0; i < scene.colliders.size(); ++i) {
        const ColliderDesc& d = scene.colliders[i];
        // make_collider prefixes its errors with d.where ("<scene>: colliders[i]") when set.
        const std::string where = d.where.empty() ? "colliders[" + std::to_string(i) + "]" : d.where;
        auto c = make_collider(d);
        if (!c) return Status::error(d.where.empty() ? where + ": " + c.message() : c.message());
        auto id = world.add_collider(*c);
        if (!id) return Status::error(where + ": " + id.message());
        ids.push_back(*id);
    }
    return ids;
}

Result<std::vector<BodyId>> create_scene_bodies(World& world, const ModelPtr& model, const SceneDesc& scene,
                                                const SimulationDesc& sim,
                                                const std::function<void(const std::string&)>& warn) {
    if (!model) return Status::error("create_scene_bodies: no model");
    const std::vector<InitialState> inst = scene_instances(scene);
    std::vector<BodyId> bodies;
    bodies.reserve(inst.size());
    for (size_t i = 0; i < inst.size(); ++i) {
        // instances[i] in messages when the scene has "instances", else the single body.
        const std::string what = scene.instances.empty() ? std::string() : "instances[" + std::to_string(i) + "]: ";
        std::string warning;
        const BodyDesc bd = scene_body_desc(inst[i], sim, *model, &warning);
        if (!warning.empty() && warn) warn(what + warning);
        auto b = world.create_body(model, bd);
        if (!b) return Status::error(what + b.message());
        bodies.push_back(*b);
    }
    return bodies;
}

Status SceneActions::attach(World& world, BodyId body, const Model& m, const SceneDesc& scene,
                            const std::function<void(const std::string&)>& warn) {
    live_.clear();
    for (const auto& act : scene.actions) {
        Live l{act, {}, {}, -1};
        if (act.type == ActionDesc::Type::Force) {
            for (size_t i = 0; i < m.rest_positions.size(); ++i)
                if (act.box.contains(m.rest_positions[i])) l.nodes.push_back(static_cast<int>(i));
            if (l.nodes.empty() && warn) warn("a force action's box holds no nodes");
        } else if (act.type == ActionDesc::Type::Drag) {
            int best = 0;
            for (size_t i = 0; i < m.rest_positions.size(); ++i)
                if ((m.rest_positions[i] - act.near).norm() < (m.rest_positions[best] - act.near).norm())
                    best = static_cast<int>(i);
            l.nodes.push_back(best);
            const double k = act.soft ? (act.stiffness > 0 ? act.stiffness : 1e3) : 0.0;
            auto c = world.add_position_constraint(body, best, eval_keys(act.keys, 0.0), k);
            if (!c) return c.status();
            l.c = *c;
        } else {
            for (size_t r = 0; r < m.regions.size(); ++r)
                if (m.regions[r].name == act.region) l.region = static_cast<int>(r);
            if (l.region < 0) return Status::error("orient action: no region '" + act.region + "'");
            auto c = world.add_region_orientation_constraint(body, l.region, eval_keys(act.keys, 0.0));
            if (!c) return c.status();
            l.c = *c;
        }
        live_.push_back(std::move(l));
    }
    return Status::ok();
}

Status SceneActions::apply(World& world, BodyId body, int frame, double dt) const {
    const double t0 = (frame - 1) * dt, t1 = frame * dt;
    for (size_t i = 0; i < live_.size(); ++i) {
        const auto& l = live_[i];
        Status st;
        if (l.action.type == ActionDesc::Type::Force) {
            if (t0 >= l.action.start && t0 < l.action.end)
                for (int n : l.nodes)
                    if (st = world.add_node_force(body, n, l.action.force); !st) break;
        } else {
            st = world.set_constraint_target(l.c, eval_keys(l.action.keys, t1));
        }
        if (!st) return Status::error("action " + std::to_string(i) + " at frame " + std::to_string(frame) + ": " + st.message());
    }
    return Status::ok();
}

std::vector<int> SceneActions::driven_nodes(const Model& m) const {
    std::vector<int> out;
    for (const auto& l : live_) {
        if (l.action.type == ActionDesc::Type::Drag) out.insert(out.end(), l.nodes.begin(), l.nodes.end());
        if (l.action.type == ActionDesc::Type::Orient && l.region >= 0)
            out.insert(out.end(), m.regions[size_t(l.region)].nodes.begin(), m.regions[size_t(l.region)].nodes.end());
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
}

}  // namespace hm::cli
