// Cost of contact (docs/CONTACT.md, "Cost"): one body of a scene resting on a ground plane
// through its lowest rest node, stepped with contact on (sleeping off: the awake solve at rest;
// and sleeping on: once it sleeps) and, for comparison, off: the same body in the same state
// (reduced state and frame copied before each timed step) stepped once in a world without
// contact. Median step time over the last half of the run, same binary, same run.
// For scenes with a separate render surface it also runs with `contact_samples: render_surface`
// (the surface's vertices tested through their embedding) and reports, for both, how deep the
// render surface (what a user sees) ends below the ground: the cost and the effect of the knob.
// usage: bench_contact SCENE.json... [--steps N]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "hybridmodal/hybridmodal.hpp"

int main(int argc, char** argv) {
    int steps = 600;
    bool correction_pass = true;  // ContactSettings::correction_pass (warped bodies)
    std::vector<std::string> scenes;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--steps") == 0 && i + 1 < argc) steps = std::max(2, std::atoi(argv[++i]));
        else if (std::strcmp(argv[i], "--no-correction-pass") == 0) correction_pass = false;
        else scenes.push_back(argv[i]);
    }
    if (scenes.empty()) {
        std::fprintf(stderr, "usage: bench_contact SCENE.json... [--steps N] [--no-correction-pass]\n");
        return 2;
    }
    std::printf("| scene | samples | reduced coordinates | contact off [us] | contact on, awake [us] | ratio | active contacts | "
                "render surface below the ground at rest [%% of diagonal] | asleep after [s] | contact on, asleep [us] | ratio |\n"
                "|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const auto& path : scenes) {
        auto scene = hm::load_scene(path);
        if (!scene) {
            std::fprintf(stderr, "%s\n", scene.message().c_str());
            return 1;
        }
        auto baked = hm::bake_scene(*scene);
        if (!baked) {
            std::fprintf(stderr, "%s\n", baked.message().c_str());
            return 1;
        }
        const auto model = std::make_shared<const hm::Model>(std::move(*baked));
        double lowest = 1e300;
        for (const auto& x : model->rest_positions) lowest = std::min(lowest, x.y());
        for (int render = 0; render < (model->render.from_tet_boundary ? 1 : 2); ++render) {
        double median[3] = {0, 0, 0}, slept = -1, sunk = 0;
        int contacts = 0;
        // Contact off: the same body in the same state, stepped once without contact (a world
        // without colliders), before each timed step with contact: same states, same run.
        hm::WorldDesc off_desc;
        off_desc.threads = 1;
        off_desc.contact.enabled = false;
        hm::World off(off_desc);
        hm::BodyDesc bd;
        bd.alpha = 2;
        bd.contact_samples = render ? hm::ContactSamples::RenderSurface : hm::ContactSamples::TetBoundary;
        auto off_body = off.create_body(model, bd);
        if (!off_body) {
            std::fprintf(stderr, "%s: %s\n", path.c_str(), off_body.message().c_str());
            return 1;
        }
        std::vector<double> t_off;
        for (int on = 1; on < 3; ++on) {  // on and awake, on with sleeping
            hm::WorldDesc wd;
            wd.threads = 1;
            wd.contact.sleep = on == 2;
            wd.contact.correction_pass = correction_pass;
            hm::World world(wd);
            auto plane = hm::Collider::plane(Eigen::Vector3d(0, lowest, 0), Eigen::Vector3d::UnitY());
            if (!plane || !world.add_collider(*plane)) return 1;
            auto body = world.create_body(model, bd);
            if (!body) {
                std::fprintf(stderr, "%s: %s\n", path.c_str(), body.message().c_str());
                return 1;
            }
            std::vector<double> t;
            for (int s = 0; s < steps; ++s) {
                const bool timed = s >= steps / 2;
                if (timed && on == 1) {
                    Eigen::VectorXd q, v;
                    const auto f = world.frame(*body);
                    if (!world.get_state(*body, q, v) || !off.set_state(*off_body, q, v) || !f) return 1;
                    if (f->floating) {
                        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
                        T.linear() = f->orientation.toRotationMatrix();
                        T.translation() = f->position - T.linear() * model->frame_com;
                        if (!off.set_transform(*off_body, T) || !off.set_frame_velocity(*off_body, f->velocity, f->angular_velocity)) return 1;
                    }
                    const auto t0 = std::chrono::steady_clock::now();
                    if (!off.step(0.01)) return 1;
                    t_off.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
                }
                const auto t0 = std::chrono::steady_clock::now();
                if (auto st = world.step(0.01); !st) {
                    std::fprintf(stderr, "%s: %s\n", path.c_str(), st.message().c_str());
                    return 1;
                }
                if (timed) t.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
                if (on == 2 && slept < 0 && world.stats(*body)->asleep) slept = 0.01 * (s + 1);
            }
            std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
            median[on] = t[t.size() / 2];
            if (on == 1) {
                contacts = world.stats(*body)->contacts;
                hm::HostVertices rv;
                if (!world.render_vertices(*body, rv)) return 1;
                for (int i = 0; i < rv.vertices; ++i) sunk = std::max(sunk, lowest - double(rv.positions[3 * i + 1]));
            }
        }
        std::nth_element(t_off.begin(), t_off.begin() + t_off.size() / 2, t_off.end());
        median[0] = t_off[t_off.size() / 2];
        std::printf("| %s | %s | %d | %.1f | %.1f | %.1fx | %d | %.3f | %s | %.2f | %.2fx |\n", path.c_str(),
                    render ? "render surface" : "tet boundary", model->total_modes, median[0], median[1],
                    median[1] / std::max(median[0], 1e-9), contacts, 100 * sunk / model->bbox_diagonal,
                    slept < 0 ? "never" : std::to_string(slept).substr(0, 4).c_str(), median[2],
                    median[2] / std::max(median[0], 1e-9));
        }
    }
    return 0;
}
