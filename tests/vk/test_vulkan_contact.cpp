// Contact and exact rigid kinematics on the Vulkan backend: both run on the CPU reduced state,
// so the trajectories are the same; the shaders reconstruct the exact rigid motion from the
// equivalent coordinates (docs/RUNTIME.md) as the CPU backend does.
#include <doctest/doctest.h>

#include <cstdlib>

#include "test_util.hpp"
#include "vk/vk_test_util.hpp"

using hmtest::cpu_vs_vulkan;
using hmtest::Frames;
using hmtest::vulkan_or_skip;

TEST_CASE("vulkan: a soft body with a rigid core dropped on the ground, its core turned: same as the CPU backend") {
    auto vk = vulkan_or_skip();
    if (!vk) return;
    const auto model = hmtest::soft_box_with_core();
    int rigid = -1;
    for (size_t r = 0; r < model->regions.size(); ++r)
        if (model->regions[r].kind == hm::RegionKind::Rigid) rigid = static_cast<int>(r);
    REQUIRE(rigid >= 0);
    auto run = [&](std::unique_ptr<hm::ReconstructionBackend> backend, Frames& frames, Eigen::VectorXd& q_end) {
        hm::World world(hm::WorldDesc{Eigen::Vector3d(0, -9.81, 0), nullptr, 1, {}});
        if (backend) world.set_backend(std::move(backend));
        auto ground = hm::Collider::plane(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), {0.6, 0.2});
        REQUIRE(ground.is_ok());
        REQUIRE(world.add_collider(*ground).is_ok());
        hm::BodyDesc bd;
        bd.transform.translation() = Eigen::Vector3d(0, 0.2, 0);
        bd.angular_velocity = Eigen::Vector3d(0.5, 1.0, 2.0);
        auto body = world.create_body(model, bd);
        REQUIRE(body.is_ok());
        for (int step = 1; step <= 240; ++step) {
            REQUIRE(world.step(0.005).is_ok());
            if (step % 40 == 0) {
                hm::HostVertices hv;
                REQUIRE(world.render_vertices(*body, hv).is_ok());
                frames.push_back(hv.positions);
            }
        }
        Eigen::VectorXd v;
        REQUIRE(world.get_state(*body, q_end, v).is_ok());
        CHECK(world.stats(*body)->contacts > 0);
    };
    Frames cpu;
    const double worst = cpu_vs_vulkan(run, std::move(vk), cpu);  // also: bit-identical states
    MESSAGE("contact + exact rigid core, CPU vs Vulkan render positions: worst " << worst / model->bbox_diagonal << " of the diagonal");
    CHECK(worst < 2e-6 * model->bbox_diagonal);
}
