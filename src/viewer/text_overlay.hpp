// hybridmodal viewer — on-screen text: stb_easy_font quads turned into the
// renderer's 2D overlay triangles (pixels, origin top-left), on translucent panels.
#pragma once
#include <string>
#include <vector>

#include "render/scene_renderer.hpp"

namespace hm::viewer {

class TextOverlay {
public:
    /// scale: pixels per font unit (stb_easy_font glyphs are ~5x7 units).
    explicit TextOverlay(float scale = 1.f) : scale_(scale) {}
    void clear() { tris_.clear(); }
    void set_scale(float s) { scale_ = s; }
    [[nodiscard]] float scale() const { return scale_; }

    /// A block of lines (newline-separated) at pixel (x, y) on a dark panel.
    /// right_align: x is the block's right edge. Returns the block's height [px].
    float text_block(float x, float y, const std::string& text, uint32_t rgba = 0xffffffffu, bool right_align = false);
    /// A filled rectangle [x0, x1] x [y0, y1] in pixels.
    void rect(float x0, float y0, float x1, float y1, uint32_t rgba);

    [[nodiscard]] const std::vector<render::OverlayVertex>& triangles() const { return tris_; }

    /// Width / height of a text block in pixels at the current scale.
    [[nodiscard]] float text_width(const std::string& text) const;
    [[nodiscard]] float text_height(const std::string& text) const;

private:
    float scale_;
    std::vector<render::OverlayVertex> tris_;
};

/// RGBA8 with R in the low byte (stb_easy_font's order).
constexpr uint32_t rgba(uint8_t r, uint8_t g, uint8_t b, uint8_t a = 255) {
    return uint32_t(r) | (uint32_t(g) << 8) | (uint32_t(b) << 16) | (uint32_t(a) << 24);
}

}  // namespace hm::viewer
