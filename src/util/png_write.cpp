// PNG files (see png_write.hpp).
#include "util/png_write.hpp"

#include <algorithm>
#include <cstdio>
#include <mutex>
#include <vector>

#if __has_include(<stb/stb_image_write.h>)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wunused-but-set-variable"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop
#define HM_HAVE_STB 1
#else
#define HM_HAVE_STB 0
#endif

namespace hm::png {
namespace {
#if !HM_HAVE_STB
// Fallback without libstb-dev: an uncompressed (stored-deflate) PNG.
uint32_t crc32(const uint8_t* d, size_t n, uint32_t c = 0xffffffffu) {
    for (size_t i = 0; i < n; ++i) {
        c ^= d[i];
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c;
}
void be32(std::vector<uint8_t>& o, uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) o.push_back(static_cast<uint8_t>(v >> s));
}
void chunk(std::vector<uint8_t>& o, const char* type, const std::vector<uint8_t>& data) {
    be32(o, static_cast<uint32_t>(data.size()));
    std::vector<uint8_t> td(type, type + 4);
    td.insert(td.end(), data.begin(), data.end());
    o.insert(o.end(), td.begin(), td.end());
    be32(o, crc32(td.data(), td.size()) ^ 0xffffffffu);
}
bool write_stored_png(const char* path, int w, int h, int channels, const uint8_t* px) {
    const size_t row = static_cast<size_t>(channels) * static_cast<size_t>(w);
    std::vector<uint8_t> raw;
    for (int y = 0; y < h; ++y) {
        raw.push_back(0);
        raw.insert(raw.end(), px + row * static_cast<size_t>(y), px + row * static_cast<size_t>(y + 1));
    }
    std::vector<uint8_t> z{0x78, 0x01};
    uint32_t a = 1, b = 0;
    for (uint8_t v : raw) a = (a + v) % 65521, b = (b + a) % 65521;
    for (size_t i = 0; i < raw.size(); i += 65535) {
        const size_t n = std::min<size_t>(65535, raw.size() - i);
        z.push_back(i + n == raw.size() ? 1 : 0);
        z.push_back(static_cast<uint8_t>(n)), z.push_back(static_cast<uint8_t>(n >> 8));
        z.push_back(static_cast<uint8_t>(~n)), z.push_back(static_cast<uint8_t>((~n) >> 8));
        z.insert(z.end(), raw.begin() + static_cast<long>(i), raw.begin() + static_cast<long>(i + n));
    }
    be32(z, (b << 16) | a);
    std::vector<uint8_t> o{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    std::vector<uint8_t> ihdr;
    be32(ihdr, static_cast<uint32_t>(w));
    be32(ihdr, static_cast<uint32_t>(h));
    const uint8_t colour_type = channels == 4 ? 6 : 2;  // RGBA : RGB
    ihdr.insert(ihdr.end(), {8, colour_type, 0, 0, 0});
    chunk(o, "IHDR", ihdr);
    chunk(o, "IDAT", z);
    chunk(o, "IEND", {});
    FILE* f = std::fopen(path, "wb");
    if (!f) return false;
    const bool ok = std::fwrite(o.data(), 1, o.size(), f) == o.size();
    return std::fclose(f) == 0 && ok;
}
#endif
}  // namespace

bool write_file(const std::string& path, int width, int height, int channels, const uint8_t* pixels,
                int compression_level) {
    if (width <= 0 || height <= 0 || (channels != 3 && channels != 4) || !pixels) return false;
#if HM_HAVE_STB
    // stb reads its compression level from a global: one writer at a time sets and uses it.
    static std::mutex level_mutex;
    std::lock_guard<std::mutex> lock(level_mutex);
    stbi_write_png_compression_level = compression_level;
    return stbi_write_png(path.c_str(), width, height, channels, pixels, width * channels) != 0;
#else
    (void)compression_level;
    return write_stored_png(path.c_str(), width, height, channels, pixels);
#endif
}

}  // namespace hm::png
