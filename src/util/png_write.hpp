// hybridmodal tools — PNG files: the one copy of stb_image_write (Debian libstb-dev)
// that the renderer (render::write_png) and the CLI's plots (cli::plot::write_png)
// share. Static library hybridmodal_png, built with the tools; not part of the runtime
// library. Without libstb-dev the image is written as an uncompressed (stored-deflate)
// PNG.
#pragma once
#include <cstdint>
#include <string>

namespace hm::png {

/// Writes `pixels` (width x height, `channels` 8-bit samples per pixel: 3 = RGB,
/// 4 = RGBA; rows top to bottom, no padding) to `path` as PNG, zlib
/// `compression_level` 1..9 (stb's). false when the arguments are inconsistent or the
/// file cannot be written. Safe to call from several threads.
bool write_file(const std::string& path, int width, int height, int channels, const uint8_t* pixels,
                int compression_level);

}  // namespace hm::png
