#version 450
// Mesh: world-space positions + normals straight from the reconstruction output
// (binding 0 / 1, 12-byte stride) and a per-vertex tint (binding 2).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec3 in_tint;

layout(push_constant) uniform Push {
    mat4 view_proj;
    vec4 eye;        // xyz: camera position
    vec4 light_dir;  // xyz: towards the key light (unit)
    uvec4 misc;      // x: flags, y: shading (0 smooth, 1 flat)
} pc;

layout(location = 0) out vec3 v_world;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec3 v_tint;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_tint = in_tint;
    gl_Position = pc.view_proj * vec4(in_position, 1.0);
}
