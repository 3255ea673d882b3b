// Checks one scripted `hybridmodal view` run (tests/viewer/run_viewer_test.sh):
//   check_viewer_run SUMMARY.json STDERR.txt MIN_FRAMES MIN_DISPLACEMENT_M BEFORE.png DURING.png [MORE.png ...]
// Fails (exit 1, one line per failed check) unless: the summary is one JSON line with
// frames >= MIN_FRAMES, clean_shutdown, validation on with 0 messages (and no
// validation output on stderr), a drag constraint created and the dragged node moved
// >= MIN_DISPLACEMENT_M, a twist and a rebake; every screenshot is not blank (several
// distinct colours, the body's tint present), the last one has the final window size,
// and BEFORE and DURING differ clearly.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wshadow"
#endif
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace {

int failures = 0;
void check(bool ok, const std::string& what) {
    std::cout << (ok ? "ok:   " : "FAIL: ") << what << "\n";
    if (!ok) ++failures;
}

struct Png {
    int w = 0, h = 0;
    std::vector<unsigned char> px;  // rgba
};

bool load(const std::string& path, Png& out) {
    int n = 0;
    unsigned char* d = stbi_load(path.c_str(), &out.w, &out.h, &n, 4);
    if (!d) return false;
    out.px.assign(d, d + size_t(out.w) * size_t(out.h) * 4);
    stbi_image_free(d);
    return true;
}

// Distinct colours (quantised to 5 bits) and the fraction of "warm clay" body pixels
// (red clearly above blue: the deformable tint; the background and ground are greyish-blue).
void describe(const Png& p, size_t& colours, double& warm) {
    std::set<uint32_t> c;
    size_t nwarm = 0;
    for (size_t i = 0; i < p.px.size(); i += 4) {
        const int r = p.px[i], g = p.px[i + 1], b = p.px[i + 2];
        c.insert(uint32_t(r >> 3) | (uint32_t(g >> 3) << 5) | (uint32_t(b >> 3) << 10));
        if (r > b + 40 && r > 60) ++nwarm;
    }
    colours = c.size();
    warm = double(nwarm) / double(p.px.size() / 4);
}

double changed_fraction(const Png& a, const Png& b) {
    if (a.w != b.w || a.h != b.h) return 1.0;
    size_t n = 0;
    for (size_t i = 0; i < a.px.size(); i += 4) {
        const int d = std::abs(a.px[i] - b.px[i]) + std::abs(a.px[i + 1] - b.px[i + 1]) + std::abs(a.px[i + 2] - b.px[i + 2]);
        if (d > 30) ++n;
    }
    return double(n) / double(a.px.size() / 4);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 7) {
        std::cerr << "usage: check_viewer_run SUMMARY.json STDERR.txt MIN_FRAMES MIN_DISPLACEMENT_M BEFORE.png DURING.png [AFTER.png]\n";
        return 2;
    }
    const std::string summary_path = argv[1], stderr_path = argv[2];
    const int min_frames = std::atoi(argv[3]);
    const double min_disp = std::atof(argv[4]);
    std::ifstream f(summary_path);
    std::string line, last;
    int lines = 0;
    while (std::getline(f, line))
        if (!line.empty()) last = line, ++lines;
    check(lines == 1, "stdout is one JSON line (" + std::to_string(lines) + " lines)");
    nlohmann::json j = nlohmann::json::parse(last, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
        check(false, "the summary parses as a JSON object: " + last);
        return 1;
    }
    std::cout << "summary: " << j.dump() << "\n";
    check(j.value("frames", 0) >= min_frames, "frames drawn >= " + std::to_string(min_frames));
    check(j.value("clean_shutdown", false), "clean shutdown");
    check(j.value("validation", false), "validation layers were on");
    check(j.value("validation_messages", -1) == 0, "0 validation messages");
    check(j.value("constraints_created", 0) >= 1 && j.value("drags", 0) >= 1, "the scripted drag created a constraint");
    const double disp = j.value("max_dragged_node_displacement", 0.0);
    check(disp >= min_disp, "the dragged node moved " + std::to_string(disp) + " m (>= " + std::to_string(min_disp) + ")");
    const double twist = j.value("max_twist_angle", 0.0);
    check(j.value("twists", 0) >= 1 && twist > 0.3,
          "the scripted right-drag twisted the rigid part by " + std::to_string(twist) + " rad (> 0.3)");
    check(j.value("rebakes", 0) >= 1, "the '+' key rebaked the model (" + std::to_string(j.value("modes", 0)) + " modes)");
    check(j.value("step_error", std::string("x")).empty(), "no step failed");

    std::ifstream ef(stderr_path);
    std::stringstream es;
    es << ef.rdbuf();
    check(es.str().find("[hybridmodal render vulkan") == std::string::npos && es.str().find("Validation") == std::string::npos,
          "no validation output on stderr");

    const auto win = j.value("window", std::vector<int>{0, 0});
    std::vector<Png> shots;
    for (int i = 5; i < argc; ++i) {
        Png p;
        const bool ok = load(argv[i], p);
        check(ok, std::string("screenshot ") + argv[i] + " is a PNG");
        if (!ok) return 1;
        if (i + 1 == argc)  // the last one: after the resize, the final window size
            check(p.w == win[0] && p.h == win[1], std::string(argv[i]) + " has the final window's size " +
                                                      std::to_string(p.w) + "x" + std::to_string(p.h));
        size_t colours = 0;
        double warm = 0;
        describe(p, colours, warm);
        check(colours >= 50, std::string(argv[i]) + " is not blank (" + std::to_string(colours) + " colours)");
        check(warm > 0.01, std::string(argv[i]) + " shows the body (" + std::to_string(100 * warm) + " % body pixels)");
        shots.push_back(std::move(p));
    }
    const double changed = changed_fraction(shots[0], shots[1]);
    check(changed > 0.01, "the drag changed " + std::to_string(100 * changed) + " % of the pixels (> 1 %)");
    std::cout << (failures ? "viewer test FAILED\n" : "viewer test passed\n");
    return failures ? 1 : 0;
}
