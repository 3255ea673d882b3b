// Make-style dependency files of `hybridmodal bake --depfile` (see depfile.hpp).
#include "cli/depfile.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <system_error>

namespace hm::cli {
namespace {

std::string absolute_path(const std::string& p) {
    std::error_code ec;
    const auto a = std::filesystem::absolute(p, ec);
    return (ec ? std::filesystem::path(p) : a).lexically_normal().string();
}

void add(std::vector<std::string>& out, const std::string& p) {
    if (p.empty()) return;
    const std::string a = absolute_path(p);
    if (std::find(out.begin(), out.end(), a) == out.end()) out.push_back(a);
}

}  // namespace

std::vector<std::string> scene_input_files(const SceneDesc& scene) {
    std::vector<std::string> out;
    add(out, scene.path);
    add(out, scene.mesh);
    // read_tet_mesh reads a TetGen pair: the .ele beside a .node and the .node beside an .ele.
    const std::string ext = std::filesystem::path(scene.mesh).extension().string();
    if (ext == ".node") add(out, std::filesystem::path(scene.mesh).replace_extension(".ele").string());
    if (ext == ".ele") add(out, std::filesystem::path(scene.mesh).replace_extension(".node").string());
    add(out, scene.surface);
    for (const auto& c : scene.colliders)
        if (c.type == ColliderDesc::Type::Mesh) add(out, c.path);
    return out;
}

std::string depfile_escape(const std::string& path) {
    std::string s;
    s.reserve(path.size());
    for (const char ch : path) {
        if (ch == ' ' || ch == '#') s += '\\';
        if (ch == '$') s += '$';
        s += ch;
    }
    return s;
}

Status write_depfile(const std::string& path, const std::string& target, const std::vector<std::string>& inputs) {
    std::string text = depfile_escape(target) + ":";
    for (const auto& in : inputs) text += " \\\n  " + depfile_escape(in);
    text += "\n";
    const std::string tmp = path + ".tmp";
    {
        std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
        if (!f) return Status::error(path + ": cannot write the depfile");
        f << text;
        if (!f.flush()) {
            f.close();
            std::error_code ec;
            std::filesystem::remove(tmp, ec);
            return Status::error(path + ": cannot write the depfile");
        }
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) {
        std::filesystem::remove(tmp, ec);
        return Status::error(path + ": cannot write the depfile (" + ec.message() + ")");
    }
    return Status::ok();
}

}  // namespace hm::cli
