// Cost of contact (docs/CONTACT.md, "Cost"): one body of a scene resting on a ground plane
// through its lowest rest node, stepped with contact on and, for comparison, off (the same
// body falling freely). Median step time over the last half of the run, same binary, same run.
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
    std::vector<std::string> scenes;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--steps") == 0 && i + 1 < argc) steps = std::max(2, std::atoi(argv[++i]));
        else scenes.push_back(argv[i]);
    }
    if (scenes.empty()) {
        std::fprintf(stderr, "usage: bench_contact SCENE.json... [--steps N]\n");
        return 2;
    }
    std::printf("| scene | reduced coordinates | contact off [us] | contact on [us] | ratio | active contacts |\n|---|---|---|---|---|---|\n");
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
        double median[2] = {0, 0};
        int contacts = 0;
        for (int on = 0; on < 2; ++on) {
            hm::WorldDesc wd;
            wd.threads = 1;
            wd.contact.enabled = on != 0;
            hm::World world(wd);
            auto plane = hm::Collider::plane(Eigen::Vector3d(0, lowest, 0), Eigen::Vector3d::UnitY());
            if (!plane || !world.add_collider(*plane)) return 1;
            hm::BodyDesc bd;
            bd.alpha = 2;
            auto body = world.create_body(model, bd);
            if (!body) {
                std::fprintf(stderr, "%s: %s\n", path.c_str(), body.message().c_str());
                return 1;
            }
            std::vector<double> t;
            for (int s = 0; s < steps; ++s) {
                const auto t0 = std::chrono::steady_clock::now();
                if (auto st = world.step(0.01); !st) {
                    std::fprintf(stderr, "%s: %s\n", path.c_str(), st.message().c_str());
                    return 1;
                }
                if (s >= steps / 2) t.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
            }
            std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
            median[on] = t[t.size() / 2];
            if (on) contacts = world.stats(*body)->contacts;
        }
        std::printf("| %s | %d | %.1f | %.1f | %.0fx | %d |\n", path.c_str(), model->total_modes, median[0], median[1],
                    median[1] / std::max(median[0], 1e-9), contacts);
    }
    return 0;
}
