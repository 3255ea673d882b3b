// The nonlinear tier on the Vulkan backend: its kinematics are the linear tier's, x = X + Phi q
// (the co-rotational forces only change q), so the shaders reconstruct it with warping off,
// and the step runs on the CPU whatever the backend: the same states, the same positions.
#include <doctest/doctest.h>

#include <cstdlib>

#include "test_util.hpp"
#include "vk/vk_test_util.hpp"

using hmtest::vulkan_or_skip;

TEST_CASE("vulkan: a free soft box in the nonlinear tier, thrown onto the ground: same as the CPU backend") {
    auto vk = vulkan_or_skip();
    if (!vk) return;
    auto scene = hmtest::one_region_scene(2e5, 0.3, 1000, 16);
    scene.lumped_mass = true;
    const auto model = hmtest::share(hm::bake(hmtest::box_mesh(3, 2, 3, 0.2, 0.1, 0.2), nullptr, scene));
    REQUIRE(model->floating);
    auto run = [&](std::unique_ptr<hm::ReconstructionBackend> backend, std::vector<std::vector<float>>& frames,
                   Eigen::VectorXd& q_end) {
        hm::World world(hm::WorldDesc{Eigen::Vector3d(0, -9.81, 0), nullptr, 1, {}});
        if (backend) world.set_backend(std::move(backend));
        auto ground = hm::Collider::plane(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), {0.6, 0.0});
        REQUIRE(ground.is_ok());
        REQUIRE(world.add_collider(*ground).is_ok());
        hm::BodyDesc bd;
        bd.warping = false;
        bd.nonlinear = true;
        bd.transform.translation() = Eigen::Vector3d(0, 0.2, 0);
        bd.angular_velocity = Eigen::Vector3d(0.5, 1.0, 2.0);
        auto body = world.create_body(model, bd);
        REQUIRE_MESSAGE(body.is_ok(), body.message());
        bool touched = false;
        for (int step = 1; step <= 200; ++step) {
            REQUIRE(world.step(0.005).is_ok());
            touched = touched || world.stats(*body)->contacts > 0;
            if (step % 40 == 0) {
                hm::HostVertices hv;
                REQUIRE(world.render_vertices(*body, hv).is_ok());
                frames.push_back(hv.positions);
            }
        }
        CHECK(touched);
        Eigen::VectorXd v;
        REQUIRE(world.get_state(*body, q_end, v).is_ok());
        // What the backend reconstructed (render vertices at tet nodes): the frame's motion of
        // X + Phi q, computed here in double.
        const auto F = world.frame(*body);
        REQUIRE(F.is_ok());
        const auto& R = model->regions[0];
        std::vector<int> local_of(model->rest_positions.size(), -1);
        for (int l = 0; l < R.local_nodes(); ++l) local_of[static_cast<size_t>(R.nodes[l])] = l;
        double off = 0;
        int checked = 0;
        const auto& nv = model->render.node_of_vertex;
        for (size_t vtx = 0; vtx < nv.size(); ++vtx) {
            if (nv[vtx] < 0) continue;
            const int l = local_of[static_cast<size_t>(nv[vtx])];
            const Eigen::Vector3d xl = model->rest_positions[static_cast<size_t>(nv[vtx])] + R.phi.middleRows(3 * l, 3) * q_end;
            const Eigen::Vector3d xw = F->position + F->orientation * (xl - model->frame_com);
            const Eigen::Vector3f xr(frames.back()[3 * vtx], frames.back()[3 * vtx + 1], frames.back()[3 * vtx + 2]);
            off = std::max(off, (xw - xr.cast<double>()).norm());
            ++checked;
        }
        REQUIRE(checked > 0);
        MESSAGE("reconstructed positions vs X + Phi q in the frame: " << off / model->bbox_diagonal << " of the diagonal");
        CHECK(off < 1e-5 * model->bbox_diagonal);
    };
    std::vector<std::vector<float>> cpu, gpu;
    Eigen::VectorXd q_cpu, q_gpu;
    run(nullptr, cpu, q_cpu);
    run(std::move(vk), gpu, q_gpu);
    REQUIRE(cpu.size() == gpu.size());
    CHECK((q_cpu - q_gpu).cwiseAbs().maxCoeff() == 0.0);  // the step is the CPU's: bit-identical
    double worst = 0;
    for (size_t f = 0; f < cpu.size(); ++f) {
        REQUIRE(cpu[f].size() == gpu[f].size());
        for (size_t i = 0; i < cpu[f].size(); ++i) worst = std::max(worst, double(std::abs(cpu[f][i] - gpu[f][i])));
    }
    MESSAGE("nonlinear tier, CPU vs Vulkan render positions: worst " << worst / model->bbox_diagonal << " of the diagonal");
    CHECK(worst < 2e-6 * model->bbox_diagonal);
}
