// libFuzzer target for the scene parser: parse_scene must never crash, hang or
// throw, and every failure must be a non-empty one-line message.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "hybridmodal/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    const auto r = hm::parse_scene(text, "/fuzz", "fuzz.json");
    if (!r.is_ok()) {
        const std::string& m = r.message();
        if (m.empty() || m.find('\n') != std::string::npos || m.rfind("fuzz.json", 0) != 0) std::abort();
    } else {
        (void)hm::eval_keys(r->actions.empty() ? std::vector<std::array<double, 4>>{} : r->actions[0].keys,
                            0.5);
    }
    return 0;
}
