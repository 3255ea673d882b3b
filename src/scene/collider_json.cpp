// hybridmodal — scene "colliders" (see collider_json.hpp, docs/SCENE.md). Lengths in
// metres, rotations as rotation vectors in radians.
#include "scene/collider_json.hpp"

#include <filesystem>

namespace hm::scene_json {
namespace {

Eigen::Vector3d vec3(const Value& v) {
    const auto n = numbers(v, 3, "[x, y, z]");
    return {n[0], n[1], n[2]};
}

std::string vtext(const Eigen::Vector3d& v) { return "[" + fmt(v.x()) + ", " + fmt(v.y()) + ", " + fmt(v.z()) + "]"; }

double radius(const Value& v) {
    const double r = number(v);
    if (r < 0) fail(v.path, "must be >= 0, got " + fmt(r));
    return r;
}

// Same rule as the scene's other paths (scene_json.cpp).
std::string resolve(const std::string& p, const std::string& base_dir) {
    const std::filesystem::path path(p);
    const auto full = path.is_absolute() || base_dir.empty() ? path : std::filesystem::path(base_dir) / path;
    return full.lexically_normal().string();
}

ColliderDesc parse_collider(const Value& v, const std::string& base_dir) {
    if (!v->is_object()) wrong_type(v, "an object (a collider)");
    const auto t = v->find("type");
    if (t == v->end()) fail(v.path, "missing required key 'type'");
    const Value tv{&*t, child_path(v.path, "type")};
    const std::string& type = string(tv);
    ColliderDesc c;
    std::optional<Obj> o;
    if (type == "plane") {
        c.type = ColliderDesc::Type::Plane;
        o.emplace(v, std::initializer_list<std::string_view>{"type", "point", "normal", "friction", "restitution"},
                  "a plane collider");
        c.point = vec3(o->need("point"));
        const Value n = o->need("normal");
        c.normal = vec3(n);
        const double len = c.normal.norm();
        if (!(len > 0) || !std::isfinite(len)) fail(n.path, "must not be zero, got " + vtext(c.normal));
        c.normal /= len;
    } else if (type == "sphere") {
        c.type = ColliderDesc::Type::Sphere;
        o.emplace(v, std::initializer_list<std::string_view>{"type", "center", "radius", "friction", "restitution"},
                  "a sphere collider");
        c.center = vec3(o->need("center"));
        c.radius = radius(o->need("radius"));
    } else if (type == "box") {
        c.type = ColliderDesc::Type::Box;
        o.emplace(v,
                  std::initializer_list<std::string_view>{"type", "center", "half_extents", "rotation", "friction",
                                                          "restitution"},
                  "a box collider");
        c.center = vec3(o->need("center"));
        const Value h = o->need("half_extents");
        c.half_extents = vec3(h);
        if (!(c.half_extents.array() > 0).all()) fail(h.path, "must be > 0 on every axis, got " + vtext(c.half_extents));
        if (const auto r = o->get("rotation")) c.rotation = vec3(*r);
    } else if (type == "capsule") {
        c.type = ColliderDesc::Type::Capsule;
        o.emplace(v, std::initializer_list<std::string_view>{"type", "a", "b", "radius", "friction", "restitution"},
                  "a capsule collider");
        c.a = vec3(o->need("a"));
        c.b = vec3(o->need("b"));
        c.radius = radius(o->need("radius"));
    } else if (type == "mesh") {
        c.type = ColliderDesc::Type::Mesh;
        o.emplace(v, std::initializer_list<std::string_view>{"type", "path", "friction", "restitution"},
                  "a mesh collider");
        c.path = resolve(nonempty_string(o->need("path")), base_dir);
    } else {
        fail(tv.path, "expected \"plane\", \"sphere\", \"box\", \"capsule\" or \"mesh\", got " + squote(type));
    }
    if (const auto f = o->get("friction")) {
        c.friction = number(*f);
        if (c.friction < 0) fail(f->path, "must be >= 0, got " + fmt(c.friction));
    }
    if (const auto e = o->get("restitution")) {
        c.restitution = number(*e);
        if (c.restitution < 0 || c.restitution > 1) fail(e->path, "must be in [0, 1], got " + fmt(c.restitution));
    }
    return c;
}

}  // namespace

std::vector<ColliderDesc> parse_colliders(const Value& v, const std::string& base_dir) {
    std::vector<ColliderDesc> out;
    for (const Value& c : array(v)) out.push_back(parse_collider(c, base_dir));
    return out;
}

}  // namespace hm::scene_json
