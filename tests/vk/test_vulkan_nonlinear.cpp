// The nonlinear tier on the Vulkan backend. Its kinematics are the linear tier's, x = X + Phi q,
// or with warping on the warped tier's (rotation-aware, rigid regions allowed); the
// co-rotational forces only change q, so the shaders reconstruct it as those tiers, and the step
// runs on the CPU whatever the backend: the same states, the same positions.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdlib>

#include "test_util.hpp"
#include "vk/vk_test_util.hpp"

using hmtest::vulkan_or_skip;

using hmtest::cpu_vs_vulkan;
using hmtest::Frames;

TEST_CASE("vulkan: a free soft box in the nonlinear tier, thrown onto the ground: same as the CPU backend") {
    auto vk = vulkan_or_skip();
    if (!vk) return;
    auto scene = hmtest::one_region_scene(2e5, 0.3, 1000, 16);
    scene.lumped_mass = true;
    const auto model = hmtest::share(hm::bake(hmtest::box_mesh(3, 2, 3, 0.2, 0.1, 0.2), nullptr, scene));
    REQUIRE(model->floating);
    auto run = [&](std::unique_ptr<hm::ReconstructionBackend> backend, Frames& frames, Eigen::VectorXd& q_end) {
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
    Frames cpu;
    const double worst = cpu_vs_vulkan(run, std::move(vk), cpu);
    MESSAGE("nonlinear tier, CPU vs Vulkan render positions: worst " << worst / model->bbox_diagonal << " of the diagonal");
    CHECK(worst < 2e-6 * model->bbox_diagonal);
}

TEST_CASE("vulkan: the nonlinear tier with rotation-aware kinematics (a rigid block on soft flesh): same as the CPU backend") {
    // With warping on the shaders reconstruct the warped tier's positions, rigid parts with
    // their exact rigid kinematics; the nonlinear forces only change q (the CPU's step).
    auto vk = vulkan_or_skip();
    if (!vk) return;
    const auto mesh = hmtest::box_mesh(8, 2, 2, 1.0, 0.2, 0.2);
    const auto model = hmtest::share(hm::bake(mesh, nullptr, hmtest::hybrid_bar_scene(12, -1, 0.75, true)));
    auto run = [&](std::unique_ptr<hm::ReconstructionBackend> backend, Frames& frames, Eigen::VectorXd& q_end) {
        hm::World world(hm::WorldDesc{Eigen::Vector3d(0, -9.81, 0), nullptr, 1, {}});
        if (backend) world.set_backend(std::move(backend));
        hm::BodyDesc bd;
        bd.warping = true;
        bd.nonlinear = true;
        auto body = world.create_body(model, bd);
        REQUIRE_MESSAGE(body.is_ok(), body.message());
        // The block (region 1) turned about the bar's axis to 1 rad over 0.5 s, then held.
        auto turn = world.add_region_orientation_constraint(*body, 1, Eigen::Vector3d::Zero());
        REQUIRE_MESSAGE(turn.is_ok(), turn.message());
        for (int step = 1; step <= 100; ++step) {
            REQUIRE(world.set_constraint_target(*turn, Eigen::Vector3d(std::min(1.0, step * 0.01 / 0.5), 0, 0)).is_ok());
            REQUIRE(world.step(0.01).is_ok());
            if (step % 25 == 0) {
                hm::HostVertices hv;
                REQUIRE(world.render_vertices(*body, hv).is_ok());
                frames.push_back(hv.positions);
            }
        }
        Eigen::VectorXd v;
        REQUIRE(world.get_state(*body, q_end, v).is_ok());
    };
    Frames cpu;
    const double worst = cpu_vs_vulkan(run, std::move(vk), cpu);
    // It deformed (the flesh sags under the block), so agreement is not the rest shape's.
    double sag = 0;
    const auto& rest = model->render.rest;
    for (size_t i = 0; i < rest.size(); ++i)
        sag = std::max(sag, (Eigen::Vector3f(cpu.back()[3 * i], cpu.back()[3 * i + 1], cpu.back()[3 * i + 2]).cast<double>() - rest[i]).norm());
    MESSAGE("rotation-aware nonlinear tier: largest render displacement " << sag / model->bbox_diagonal
            << " of the diagonal; CPU vs Vulkan worst " << worst / model->bbox_diagonal);
    CHECK(sag > 1e-2 * model->bbox_diagonal);
    CHECK(worst < 2e-6 * model->bbox_diagonal);
}
