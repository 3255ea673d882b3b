// Links hybridmodal::runtime alone: loads the .hmodel that hybridmodal_bake() baked at build
// time (bar_small.json: a bar anchored at x = -0.5 m with a rigid handle at its free end),
// steps it under gravity with the CPU backend and checks that the free end sagged.
#include <hybridmodal/cpu_backend.hpp>
#include <hybridmodal/model.hpp>
#include <hybridmodal/world.hpp>

#include <cmath>
#include <iostream>
#include <memory>

int main(int argc, char** argv) {
    const std::string path = argc > 1 ? argv[1] : HM_CONSUMER_MODEL;
    auto model = hm::load_model(path);
    if (!model) {
        std::cerr << "consumer: " << model.message() << "\n";
        return 1;
    }
    const auto m = std::make_shared<const hm::Model>(std::move(model.value()));
    hm::World world;
    world.set_backend(hm::make_cpu_backend());
    auto body = world.create_body(m);
    if (!body) {
        std::cerr << "consumer: " << body.message() << "\n";
        return 1;
    }
    for (int i = 0; i < 30; ++i) {
        if (auto st = world.step(0.01); !st) {
            std::cerr << "consumer: step " << i << ": " << st.message() << "\n";
            return 1;
        }
    }
    std::vector<Eigen::Vector3d> x;
    hm::HostVertices rv;
    if (!world.node_positions(*body, x) || !world.render_vertices(*body, rv)) return 1;
    // The free end (x > 0.45 m) is pulled down by gravity; the anchored end (x < -0.49 m) stays.
    double sag = 0, anchor_move = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
        const Eigen::Vector3d& x0 = m->rest_positions[i];
        if (!x[i].allFinite()) return 1;
        if (x0.x() > 0.45) sag = std::max(sag, x0.y() - x[i].y());
        if (x0.x() < -0.49) anchor_move = std::max(anchor_move, (x[i] - x0).norm());
    }
    std::cout << "consumer ok: " << path << ": " << x.size() << " nodes, " << rv.vertices
              << " render vertices, free end sagged " << sag << " m after 0.3 s, anchor moved " << anchor_move << " m\n";
    if (!(sag > 1e-3) || !(anchor_move < 1e-6) || rv.vertices <= 0) {
        std::cerr << "consumer: the body did not move as expected\n";
        return 1;
    }
    return 0;
}
