// hybridmodal renderer — PNG output (the tools' one stb_image_write copy: util/png_write).
#include "render/scene_renderer.hpp"
#include "util/png_write.hpp"

namespace hm::render {

Status write_png(const std::string& path, const Image& image) {
    if (image.width <= 0 || image.height <= 0 ||
        image.rgba.size() != size_t(image.width) * size_t(image.height) * 4)
        return Status::error("render: write_png: " + path + ": empty or inconsistent image");
    if (!png::write_file(path, image.width, image.height, 4, image.rgba.data(), 6))
        return Status::error("render: cannot write " + path);
    return Status::ok();
}

}  // namespace hm::render
