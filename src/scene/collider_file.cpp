// hybridmodal — colliders built from files: Collider::mesh_file reads the mesh with
// read_surface (assimp for PLY, STL, ...), make_collider builds what a scene describes.
// In the bake library (hybridmodal::bake): the runtime builds colliders from shapes and
// triangles only (contact/collider.cpp) and never links a mesh reader.
#include "hybridmodal/colliders.hpp"
#include "hybridmodal/mesh.hpp"

namespace hm {

Result<Collider> Collider::mesh_file(const std::string& path, const ContactMaterial& material) {
    if (path.empty()) return Status::error("mesh collider: empty mesh file path");
    auto surface = read_surface(path);  // errors name the path
    if (!surface) return surface.status();
    return mesh(*surface, material);
}

Result<Collider> make_collider(const ColliderDesc& d) {
    const ContactMaterial m{d.friction, d.restitution};
    Result<Collider> c = Status::error("");
    switch (d.type) {
        case ColliderDesc::Type::Plane: c = Collider::plane(d.point, d.normal, m); break;
        case ColliderDesc::Type::Sphere: c = Collider::sphere(d.center, d.radius, m); break;
        case ColliderDesc::Type::Box: c = Collider::box(d.center, d.half_extents, d.rotation, m); break;
        case ColliderDesc::Type::Capsule: c = Collider::capsule(d.a, d.b, d.radius, m); break;
        case ColliderDesc::Type::Mesh: c = Collider::mesh_file(d.path, m); break;
    }
    if (!c && !d.where.empty()) return Status::error(d.where + ": " + c.message());
    return c;
}

}  // namespace hm
