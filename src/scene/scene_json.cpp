// hybridmodal — scene files (JSON): parse_scene, load_scene, eval_keys.
// The format is documented in docs/SCENE.md. Every error is one line:
//   "<source>: <json path>: <what is wrong>"  or
//   "<source>:<line>:<column>: JSON syntax error: <what>".
#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <system_error>

#include "hybridmodal/scene.hpp"
#include "json_util.hpp"
#include "scene/collider_json.hpp"

namespace hm {
namespace {

using namespace scene_json;
namespace fs = std::filesystem;

constexpr int kIntMax = std::numeric_limits<int>::max();
constexpr size_t kMaxSceneBytes = size_t{64} << 20;

Eigen::Vector3d vec3(const Value& v) {
    const auto n = numbers(v, 3, "[x, y, z]");
    return {n[0], n[1], n[2]};
}

Box box(const Value& v) {
    const char* what = "a box [[x0, y0, z0], [x1, y1, z1]]";
    if (!v->is_array()) wrong_type(v, what);
    if (v->size() != 2)
        fail(v.path, std::string("expected ") + what + ", got an array of " + std::to_string(v->size()));
    const auto corners = array(v);
    Box b{vec3(corners[0]), vec3(corners[1])};
    for (int k = 0; k < 3; ++k)
        if (b.lo[k] > b.hi[k])
            fail(v.path, std::string("box lo > hi in ") + "xyz"[k] + " (" + fmt(b.lo[k]) + " > " +
                             fmt(b.hi[k]) + ")");
    return b;
}

std::vector<std::array<double, 4>> keys(const Value& v, const char* key_form) {
    std::vector<std::array<double, 4>> out;
    for (const Value& k : array(v, 1, "an array of keys")) {
        const auto n = numbers(k, 4, key_form);
        if (!out.empty() && n[0] < out.back()[0])
            fail(k.path,
                 "key times must be non-decreasing (" + fmt(n[0]) + " after " + fmt(out.back()[0]) + ")");
        out.push_back({n[0], n[1], n[2], n[3]});
    }
    return out;
}

double positive(const Value& v) {
    const double d = number(v);
    if (!(d > 0)) fail(v.path, "must be > 0, got " + fmt(d));
    return d;
}

double nonnegative(const Value& v) {
    const double d = number(v);
    if (d < 0) fail(v.path, "must be >= 0, got " + fmt(d));
    return d;
}

/// One of `choices` (a string); returns its index.
size_t choice(const Value& v, std::initializer_list<const char*> choices) {
    const std::string& s = string(v);
    std::string list;
    size_t i = 0;
    for (const char* c : choices) {
        if (s == c) return i;
        list += (i++ ? " or \"" : "\"") + std::string(c) + "\"";
    }
    fail(v.path, "expected " + list + ", got " + squote(s));
}

std::string resolve(const std::string& p, const std::string& base_dir) {
    const fs::path path(p);
    const fs::path full = path.is_absolute() || base_dir.empty() ? path : fs::path(base_dir) / path;
    return full.lexically_normal().string();
}

struct MaterialInfo {
    Material m;
    bool elastic = false;  // gives both E and nu
};

std::map<std::string, MaterialInfo> parse_materials(const Value& v) {
    if (!v->is_object()) wrong_type(v, "an object of materials");
    if (v->empty()) fail(v.path, "must define at least one material");
    std::map<std::string, MaterialInfo> out;
    for (const auto& item : v->items()) {
        if (item.key().empty()) fail(v.path, "material name must not be empty");
        const Obj o({&item.value(), child_path(v.path, item.key())}, {"E", "nu", "rho"}, "a material");
        MaterialInfo info;
        const auto E = o.get("E");
        const auto nu = o.get("nu");
        if (E) info.m.E = positive(*E);
        if (nu) {
            info.m.nu = number(*nu);
            if (info.m.nu < 0 || info.m.nu >= 0.5)
                fail(nu->path, "must be in [0, 0.5), got " + fmt(info.m.nu));
        }
        info.m.rho = positive(o.need("rho"));
        info.elastic = E && nu;
        out.emplace(item.key(), info);
    }
    return out;
}

RegionSelect parse_select(const Value& v) {
    RegionSelect s;
    if (v->is_string()) {
        if (string(v) != "rest")
            fail(v.path, "expected \"rest\", {\"attribute\": N} or {\"box\": ...}, got " + squote(string(v)));
        return s;
    }
    if (!v->is_object()) wrong_type(v, "\"rest\", {\"attribute\": N} or {\"box\": ...}");
    const Obj o(v, {"attribute", "box"}, "a select");
    const auto attr = o.get("attribute");
    const auto b = o.get("box");
    if (attr && b) fail(v.path, "give either 'attribute' or 'box', not both");
    if (!attr && !b) fail(v.path, "expected 'attribute' or 'box'");
    if (attr) {
        s.type = RegionSelect::Type::Attribute;
        s.attribute = integer(*attr, std::numeric_limits<int>::min(), kIntMax);
    } else {
        s.type = RegionSelect::Type::Box;
        s.box = box(*b);
    }
    return s;
}

std::vector<RegionDesc> parse_regions(const Value& v, const std::map<std::string, MaterialInfo>& materials) {
    std::vector<RegionDesc> out;
    std::map<std::string, std::string> names;  // name -> path of the region that has it
    for (const Value& rv : array(v, 1)) {
        const Obj o(rv, {"name", "kind", "material", "modes", "modal_derivatives", "select"}, "a region");
        RegionDesc r;
        const Value name = o.need("name");
        r.name = nonempty_string(name);
        if (const auto [it, fresh] = names.emplace(r.name, rv.path); !fresh)
            fail(name.path, "duplicate region name " + squote(r.name) + " (also " + it->second + ")");
        r.kind =
            choice(o.need("kind"), {"deformable", "rigid"}) == 0 ? RegionKind::Deformable : RegionKind::Rigid;
        const Value mat = o.need("material");
        r.material = string(mat);
        const auto m = materials.find(r.material);
        if (m == materials.end()) fail(mat.path, "unknown material " + squote(r.material));
        if (r.kind == RegionKind::Deformable && !m->second.elastic)
            fail(mat.path, "material " + squote(r.material) + " needs E and nu for a deformable region");
        if (const auto modes = o.get("modes")) {
            if (r.kind == RegionKind::Rigid) fail(modes->path, "a rigid region has no modes");
            if ((*modes)->is_string()) {
                if (string(*modes) != "all")
                    fail(modes->path,
                         "expected a positive integer or \"all\", got " + squote(string(*modes)));
                r.all_modes = true;
            } else {
                if (!(*modes)->is_number()) wrong_type(*modes, "a positive integer or \"all\"");
                r.modes = integer(*modes, 1, kIntMax);
            }
        }
        if (const auto md = o.get("modal_derivatives")) {
            if (r.kind == RegionKind::Rigid) fail(md->path, "a rigid region has no modal derivatives");
            if (!(*md)->is_number()) wrong_type(*md, "an integer >= 0");
            r.modal_derivatives = integer(*md, 0, kIntMax);
        }
        if (const auto sel = o.get("select")) r.select = parse_select(*sel);
        out.push_back(std::move(r));
    }
    return out;
}

SimulationDesc parse_simulation(const Value& v) {
    const Obj o(v, {"dt", "integrator", "damping", "gravity", "warping", "deformation", "cubature", "rigid_kinematics",
                    "contact_samples", "force_projection"},
                "simulation settings");
    SimulationDesc s;
    if (const auto dt = o.get("dt")) s.dt = positive(*dt);
    if (const auto i = o.get("integrator"))
        s.integrator =
            choice(*i, {"backward_euler", "newmark"}) == 0 ? Integrator::BackwardEuler : Integrator::Newmark;
    if (const auto d = o.get("damping")) {
        const Obj od(*d, {"alpha", "beta"}, "damping");
        if (const auto a = od.get("alpha")) s.alpha = nonnegative(*a);
        if (const auto b = od.get("beta")) s.beta = nonnegative(*b);
    }
    if (const auto g = o.get("gravity")) s.gravity = vec3(*g);
    if (const auto w = o.get("warping")) s.warping = boolean(*w);
    // "deformation": "linear" | "warped" | "nonlinear" -> (warping, nonlinear); "warping" alone
    // keeps its meaning (false: linear). With "linear" or "warped" both given must agree; with
    // "nonlinear", "warping" picks its kinematics (false, the default: x = X + Phi q; true: the
    // rotation-aware warped kinematics, which rigid regions need).
    if (const auto d = o.get("deformation")) {
        const size_t tier = choice(*d, {"linear", "warped", "nonlinear"});
        const auto w = o.get("warping");
        if (tier == 2) {
            s.warping = w && s.warping;
        } else {
            const bool warp = tier == 1;
            if (w && s.warping != warp)
                fail(w->path, std::string("disagrees with ") + d->path + " = " + squote(string(*d)) + " (which means warping " +
                                  (warp ? "true" : "false") + "); give one of them");
            s.warping = warp;
        }
        s.nonlinear = tier == 2;
    }
    if (const auto c = o.get("cubature")) {
        s.cubature_tolerance = nonnegative(*c);
        if (!(s.cubature_tolerance < 1)) fail(c->path, "must be < 1 (a relative force error; 0 = every tet)");
    }
    if (const auto c = o.get("contact_samples"))
        s.contact_samples = choice(*c, {"tet_boundary", "render_surface"}) == 0 ? ContactSamples::TetBoundary
                                                                                 : ContactSamples::RenderSurface;
    if (const auto r = o.get("rigid_kinematics"))
        s.rigid_kinematics = choice(*r, {"exact", "warped"}) == 0 ? RigidKinematics::Exact : RigidKinematics::Warped;
    if (const auto f = o.get("force_projection"))
        s.force_projection =
            choice(*f, {"consistent", "rotated"}) == 0 ? ForceProjection::Consistent : ForceProjection::Rotated;
    return s;
}

ActionDesc parse_action(const Value& v, const std::vector<RegionDesc>& regions) {
    if (!v->is_object()) wrong_type(v, "an object (an action)");
    const auto t = v->find("type");
    if (t == v->end()) fail(v.path, "missing required key 'type'");
    ActionDesc a;
    switch (choice({&*t, child_path(v.path, "type")}, {"force", "drag", "orient"})) {
        case 0: {
            a.type = ActionDesc::Type::Force;
            const Obj o(v, {"type", "box", "force", "start", "end"}, "a force action");
            a.box = box(o.need("box"));
            a.force = vec3(o.need("force"));
            const auto start = o.get("start");
            const auto end = o.get("end");
            if (start) a.start = number(*start);
            if (end) a.end = number(*end);
            if (a.end < a.start)
                fail(end ? end->path : start->path,
                     end ? "must be >= start (" + fmt(a.end) + " < " + fmt(a.start) + ")"
                         : "must be <= end (" + fmt(a.end) + " when not given)");
            break;
        }
        case 1: {
            a.type = ActionDesc::Type::Drag;
            const Obj o(v, {"type", "near", "keys", "soft", "stiffness"}, "a drag action");
            a.near = vec3(o.need("near"));
            a.keys = keys(o.need("keys"), "a key [t, x, y, z]");
            if (const auto s = o.get("soft")) a.soft = boolean(*s);
            if (const auto k = o.get("stiffness")) a.stiffness = nonnegative(*k);
            break;
        }
        default: {
            a.type = ActionDesc::Type::Orient;
            const Obj o(v, {"type", "region", "keys"}, "an orient action");
            const Value r = o.need("region");
            a.region = string(r);
            if (std::none_of(regions.begin(), regions.end(),
                             [&](const RegionDesc& d) { return d.name == a.region; }))
                fail(r.path, "unknown region " + squote(a.region));
            a.keys = keys(o.need("keys"), "a key [t, rx, ry, rz]");
            break;
        }
    }
    return a;
}

InitialState parse_initial(const Value& v) {
    const Obj o(v, {"position", "rotation", "velocity", "angular_velocity"}, "an initial state");
    InitialState s;
    if (const auto p = o.get("position")) s.position = vec3(*p);
    if (const auto r = o.get("rotation")) s.rotation = vec3(*r);
    if (const auto w = o.get("velocity")) s.velocity = vec3(*w);
    if (const auto w = o.get("angular_velocity")) s.angular_velocity = vec3(*w);
    return s;
}

SceneDesc parse_document(const json& doc, const std::string& base_dir) {
    const Obj o({&doc, ""},
                {"mesh", "surface", "surface_weld", "materials", "mass", "regions", "anchors", "interface",
                 "simulation", "actions", "initial", "instances", "colliders"},
                "a scene");
    SceneDesc s;
    s.mesh = resolve(nonempty_string(o.need("mesh")), base_dir);
    if (const auto surf = o.get("surface")) s.surface = resolve(nonempty_string(*surf), base_dir);
    if (const auto weld = o.get("surface_weld")) s.surface_weld = boolean(*weld);
    const auto materials = parse_materials(o.need("materials"));
    for (const auto& [name, info] : materials) s.materials.emplace(name, info.m);
    if (const auto m = o.get("mass")) s.lumped_mass = choice(*m, {"consistent", "lumped"}) == 1;
    s.regions = parse_regions(o.need("regions"), materials);
    if (const auto anchors = o.get("anchors"))
        for (const Value& a : array(*anchors))
            s.anchors.push_back(box(Obj(a, {"box"}, "an anchor").need("box")));
    if (const auto iface = o.get("interface")) {
        const Obj oi(*iface, {"max_constrained_nodes", "attachment_modes"}, "interface settings");
        if (const auto n = oi.get("max_constrained_nodes")) s.max_constrained_nodes = integer(*n, 1, kIntMax);
        if (const auto a = oi.get("attachment_modes")) s.attachment_modes = boolean(*a);
    }
    if (const auto sim = o.get("simulation")) s.simulation = parse_simulation(*sim);
    if (const auto actions = o.get("actions"))
        for (const Value& a : array(*actions)) s.actions.push_back(parse_action(a, s.regions));
    if (const auto init = o.get("initial")) s.initial = parse_initial(*init);
    if (const auto inst = o.get("instances")) {
        if (o.get("initial")) fail(inst->path, "give either 'initial' or 'instances', not both");
        for (const Value& i : array(*inst, 1)) s.instances.push_back(parse_initial(i));
        s.initial = s.instances.front();
    }
    if (const auto c = o.get("colliders")) s.colliders = parse_colliders(*c, base_dir);
    if (s.simulation.contact_samples == ContactSamples::RenderSurface && s.surface.empty())
        fail("simulation.contact_samples", "\"render_surface\" needs a \"surface\" in the scene");
    return s;
}

}  // namespace

Result<SceneDesc> parse_scene(const std::string& json_text, const std::string& base_dir,
                              const std::string& source) {
    const std::string src = source.empty() ? std::string("<scene>") : printable(source);
    try {
        json doc;
        if (auto err = parse_json(json_text, src, doc)) return Result<SceneDesc>::failure(std::move(*err));
        SceneDesc s = parse_document(doc, base_dir);
        for (size_t i = 0; i < s.colliders.size(); ++i) s.colliders[i].where = src + ": " + item_path("colliders", i);
        return s;
    } catch (const Error& e) {
        return Result<SceneDesc>::failure(src + ": " + (e.path.empty() ? "" : e.path + ": ") + e.what);
    } catch (const std::exception& e) {
        return Result<SceneDesc>::failure(src + ": cannot parse scene: " + printable(e.what()));
    } catch (...) {
        return Result<SceneDesc>::failure(src + ": cannot parse scene: unknown error");
    }
}

Result<SceneDesc> load_scene(const std::string& path) {
    const std::string name = path.empty() ? std::string("<scene>") : printable(path);
    try {
        if (path.empty()) return Result<SceneDesc>::failure("load_scene: empty scene file path");
        const fs::path p(path);
        std::error_code ec;
        const fs::file_status st = fs::status(p, ec);
        if (st.type() == fs::file_type::not_found)
            return Result<SceneDesc>::failure(name + ": cannot open scene file: no such file");
        if (ec) return Result<SceneDesc>::failure(name + ": cannot open scene file: " + ec.message());
        if (fs::is_directory(st))
            return Result<SceneDesc>::failure(name + ": cannot open scene file: it is a directory");
        errno = 0;
        std::ifstream f(p, std::ios::binary);
        if (!f) {
            const int e = errno;
            return Result<SceneDesc>::failure(
                name + ": cannot open scene file: " +
                (e ? std::generic_category().message(e) : std::string("unreadable")));
        }
        std::string text;
        char buf[1 << 14];
        while (f.read(buf, sizeof buf) || f.gcount() > 0) {
            text.append(buf, static_cast<size_t>(f.gcount()));
            if (text.size() > kMaxSceneBytes)
                return Result<SceneDesc>::failure(name + ": scene file is larger than 64 MiB");
        }
        if (f.bad()) return Result<SceneDesc>::failure(name + ": cannot read scene file");
        auto r = parse_scene(text, p.parent_path().string(), path);
        if (r) r->path = path;
        return r;
    } catch (const std::exception& e) {
        return Result<SceneDesc>::failure(name + ": cannot load scene: " + printable(e.what()));
    } catch (...) {
        return Result<SceneDesc>::failure(name + ": cannot load scene: unknown error");
    }
}

Eigen::Vector3d eval_keys(const std::vector<std::array<double, 4>>& keys, double t) {
    if (keys.empty()) return Eigen::Vector3d::Zero();
    const auto value = [](const std::array<double, 4>& k) { return Eigen::Vector3d(k[1], k[2], k[3]); };
    size_t i = 0;  // first key later than t (a NaN t holds the last key)
    while (i < keys.size() && !(t < keys[i][0])) ++i;
    if (i == 0) return value(keys.front());
    if (i == keys.size()) return value(keys.back());
    const auto& a = keys[i - 1];
    const auto& b = keys[i];
    double s = (t - a[0]) / (b[0] - a[0]);  // b[0] > t >= a[0]
    if (!(s >= 0)) s = 0;
    if (s > 1) s = 1;
    return (1 - s) * value(a) + s * value(b);
}

}  // namespace hm
