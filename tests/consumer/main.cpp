// Links against the installed hybridmodal and runs a tiny world.
#include <hybridmodal/hybridmodal.hpp>
#include <iostream>

int main() {
    hm::TetMesh mesh;
    mesh.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
    mesh.tets = {{0, 1, 2, 3}, {1, 2, 3, 4}};
    mesh.tet_attribute = {0, 0};
    hm::SceneDesc scene;
    scene.materials["m"] = hm::Material{1e5, 0.3, 1000};
    hm::RegionDesc r;
    r.name = "body";
    r.material = "m";
    r.modes = 8;
    scene.regions.push_back(r);
    auto model = hm::bake(mesh, nullptr, scene);
    if (!model) {
        std::cerr << model.message() << "\n";
        return 1;
    }
    hm::World world;
    auto body = world.create_body(std::make_shared<const hm::Model>(std::move(model.value())));
    if (!body || !world.step(0.01)) return 1;
    std::cout << "consumer ok: " << world.body_count() << " body\n";
    return 0;
}
