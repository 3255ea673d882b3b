// libFuzzer target: the model-file loader must reject any byte string cleanly.
// Inputs get a valid header/checksum half of the time so the payload parser is reached.
#include <cstdint>
#include <cstring>
#include <vector>

#include "hybridmodal/model.hpp"

namespace {
uint64_t fnv1a(const uint8_t* d, size_t n) {
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; ++i) h = (h ^ d[i]) * 1099511628211ull;
    return h;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    (void)hm::deserialize_model(data, size, "fuzz.hmodel");
    if (size >= 1 && (data[0] & 1)) {
        // Re-wrap the rest as a payload with a correct header.
        std::vector<uint8_t> b(28 + size - 1);
        std::memcpy(b.data(), "HMODEL01", 8);
        const uint32_t v = hm::kModelFormatVersion;
        const uint64_t n = size - 1, h = fnv1a(data + 1, size - 1);
        std::memcpy(b.data() + 8, &v, 4);
        std::memcpy(b.data() + 12, &n, 8);
        std::memcpy(b.data() + 20, &h, 8);
        if (size > 1) std::memcpy(b.data() + 28, data + 1, size - 1);
        auto r = hm::deserialize_model(b.data(), b.size(), "fuzz.hmodel");
        (void)r;
    }
    return 0;
}
