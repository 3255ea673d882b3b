// A tiny entity-component loop of the kind an engine has, driving hybridmodal.
//
// Entities carry a Transform and a SpectralBody component that holds only a
// body handle (a plain uint64). A system steps the world once per frame and
// copies the results back; bodies are created and destroyed at runtime and
// all of them share one immutable model. The engine's own collision system (here: a
// ground plane at y = 0) hands hybridmodal its contacts every frame (hm::ExternalContact).
#include <algorithm>
#include <cstdio>
#include <hybridmodal/hybridmodal.hpp>
#include <unordered_map>
#include <vector>

namespace engine {
using Entity = uint32_t;
struct Transform {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};
struct SpectralBody {
    uint64_t body = 0;  ///< hm::BodyId::to_u64(); 0 = none
    std::vector<float> vertices;  ///< what the renderer uploads (or binds, with the Vulkan backend)
};
struct Registry {
    Entity next = 1;
    std::unordered_map<Entity, Transform> transforms;
    std::unordered_map<Entity, SpectralBody> bodies;
};
}  // namespace engine

// The physics system: owns the world, never the entities.
class SpectralSystem {
public:
    explicit SpectralSystem(hm::ModelPtr model) : model_(std::move(model)) {}
    bool spawn(engine::Registry& reg, engine::Entity e, const Eigen::Vector3d& at, const Eigen::Vector3d& v) {
        hm::BodyDesc d;
        d.transform.translation() = at;
        d.linear_velocity = v;
        auto id = world_.create_body(model_, d);
        if (!id) {
            std::fprintf(stderr, "spawn: %s\n", id.message().c_str());
            return false;
        }
        reg.bodies[e].body = id->to_u64();
        reg.transforms[e] = {};
        return true;
    }
    void despawn(engine::Registry& reg, engine::Entity e) {
        if (auto st = world_.destroy_body(hm::BodyId::from_u64(reg.bodies[e].body)); !st)
            std::fprintf(stderr, "despawn: %s\n", st.message().c_str());
        reg.bodies.erase(e);
        reg.transforms.erase(e);
    }
    // Every call can fail (a bad dt, a lost GPU backend): the engine decides what to do.
    hm::Status update(engine::Registry& reg, double dt) {
        // The engine's collision pass: every node less than 0.25 m (more than a frame's fall at
        // these speeds) above its ground (y = 0) is a contact for this step: depth > 0
        // overlapping, < 0 a gap the step may close but not cross (speculative).
        std::vector<Eigen::Vector3d> x;
        for (auto& [e, sb] : reg.bodies) {
            const auto id = hm::BodyId::from_u64(sb.body);
            if (auto st = world_.node_positions(id, x); !st) return st;
            for (int i = 0; i < static_cast<int>(x.size()); ++i) {
                if (x[i].y() > 0.25) continue;
                hm::ExternalContact c;
                c.node = i;
                c.normal = Eigen::Vector3d::UnitY();
                c.depth = -x[i].y();
                c.friction = 0.6;
                if (auto st = world_.add_contact(id, c); !st) return st;
            }
        }
        if (auto st = world_.step(dt); !st) return st;  // all bodies, in parallel; bodies also touch each other
        for (auto& [e, sb] : reg.bodies) {
            const auto id = hm::BodyId::from_u64(sb.body);
            if (auto f = world_.frame(id)) reg.transforms[e] = {f->position, f->orientation};
            hm::HostVertices hv;
            // CPU backend here; a Vulkan backend keeps them on the GPU
            if (auto st = world_.render_vertices(id, hv); !st) return st;
            sb.vertices = std::move(hv.positions);
        }
        return hm::Status::ok();
    }
    hm::World& world() { return world_; }

private:
    hm::ModelPtr model_;
    hm::World world_;
};

int main(int argc, char** argv) {
    const std::string mesh_path = argc > 1 ? argv[1] : "data/meshes/bar1.node";
    auto mesh = hm::read_tet_mesh(mesh_path);
    if (!mesh) {
        std::fprintf(stderr, "%s\n", mesh.message().c_str());
        return 1;
    }
    hm::SceneDesc scene;
    scene.materials["rubber"] = hm::Material{5e5, 0.45, 1100};
    hm::RegionDesc r;
    r.name = "body";
    r.material = "rubber";
    r.modes = 20;
    scene.regions.push_back(r);
    auto baked = hm::bake(*mesh, nullptr, scene);  // offline in a real game: hm::load_model
    if (!baked) {
        std::fprintf(stderr, "%s\n", baked.message().c_str());
        return 1;
    }
    auto model = std::make_shared<const hm::Model>(std::move(baked.value()));
    engine::Registry reg;
    SpectralSystem physics(model);
    for (int frame = 0; frame < 120; ++frame) {
        if (frame % 10 == 0) physics.spawn(reg, reg.next++, Eigen::Vector3d(frame * 0.1, 2, 0), Eigen::Vector3d(0, 3, 1));
        if (frame % 25 == 24 && !reg.bodies.empty()) physics.despawn(reg, reg.bodies.begin()->first);
        if (auto st = physics.update(reg, 1.0 / 60); !st) {
            std::fprintf(stderr, "ecs_sample: frame %d: %s\n", frame, st.message().c_str());
            return 1;
        }
    }
    double lowest = 1e300;
    std::vector<Eigen::Vector3d> x;
    for (auto& [e, sb] : reg.bodies)
        if (physics.world().node_positions(hm::BodyId::from_u64(sb.body), x))
            for (const auto& p : x) lowest = std::min(lowest, p.y());
    std::printf("ecs_sample: %zu live bodies sharing one model (use_count %ld), %zu floats per body, lowest node %.4f m (ground 0)\n",
                reg.bodies.size(), model.use_count(), reg.bodies.empty() ? 0 : reg.bodies.begin()->second.vertices.size(), lowest);
    if (lowest < -0.01) {
        std::fprintf(stderr, "ecs_sample: a body went through the engine's ground (%.4f m)\n", lowest);
        return 1;
    }
    return 0;
}
