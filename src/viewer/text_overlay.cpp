#include "viewer/text_overlay.hpp"

#include <cstring>

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wshadow"
#endif
#include <stb/stb_easy_font.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace hm::viewer {

float TextOverlay::text_width(const std::string& text) const {
    std::string t = text;
    return static_cast<float>(stb_easy_font_width(t.data())) * scale_;
}

float TextOverlay::text_height(const std::string& text) const {
    std::string t = text;
    return static_cast<float>(stb_easy_font_height(t.data())) * scale_;
}

void TextOverlay::rect(float x0, float y0, float x1, float y1, uint32_t c) {
    const render::OverlayVertex a{x0, y0, c}, b{x1, y0, c}, d{x1, y1, c}, e{x0, y1, c};
    tris_.insert(tris_.end(), {a, b, d, a, d, e});
}

float TextOverlay::text_block(float x, float y, const std::string& text, uint32_t color, bool right_align) {
    if (text.empty()) return 0.f;
    const float pad = 3.f * scale_;
    const float w = text_width(text), h = text_height(text);
    const float left = right_align ? x - w - 2 * pad : x;
    rect(left, y, left + w + 2 * pad, y + h + 2 * pad, rgba(0, 0, 0, 150));
    // stb_easy_font writes quads: 4 vertices of 16 bytes (x, y, z floats + rgba bytes).
    std::string t = text;
    std::vector<char> buf(t.size() * 600 + 64);  // stb: ~270 bytes per character on average
    const int quads = stb_easy_font_print(0.f, 0.f, t.data(), nullptr, buf.data(), static_cast<int>(buf.size()));
    const float ox = left + pad, oy = y + pad;
    for (int q = 0; q < quads; ++q) {
        render::OverlayVertex v[4];
        for (int k = 0; k < 4; ++k) {
            float xyz[3];
            std::memcpy(xyz, buf.data() + (q * 4 + k) * 16, sizeof xyz);
            v[k] = {ox + xyz[0] * scale_, oy + xyz[1] * scale_, color};
        }
        tris_.insert(tris_.end(), {v[0], v[1], v[2], v[0], v[2], v[3]});
    }
    return h + 2 * pad;
}

}  // namespace hm::viewer
