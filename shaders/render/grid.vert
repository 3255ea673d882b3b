#version 450
// Full-screen triangle for the background gradient (mode 0) and the ground plane
// (mode 1). Passes the homogeneous world points of the pixel's near and far ends
// (linear in screen space, so interpolated without perspective).
layout(push_constant) uniform Push {
    mat4 view_proj;
    vec4 eye_height;   // xyz eye, w ground height
    vec4 grid;         // x spacing, y fade extent, zw grid centre (xz)
    vec4 shadow;       // xy centre (xz), zw half-axes (x, z)
    uvec4 misc;        // x flags | mode << 8, y shadow strength (float bits), z background top rgba8, w bottom
} pc;

layout(location = 0) noperspective out vec4 v_near;
layout(location = 1) noperspective out vec4 v_far;
layout(location = 2) noperspective out vec2 v_uv;

void main() {
    vec2 p = vec2(float((gl_VertexIndex << 1) & 2), float(gl_VertexIndex & 2));  // (0,0) (2,0) (0,2)
    vec2 ndc = p * 2.0 - 1.0;
    v_uv = p;
    if ((pc.misc.x >> 8) == 1u) {
        mat4 inv = inverse(pc.view_proj);
        v_near = inv * vec4(ndc, 0.0, 1.0);
        v_far = inv * vec4(ndc, 1.0, 1.0);
    } else {
        v_near = vec4(0.0);
        v_far = vec4(0.0);
    }
    gl_Position = vec4(ndc, 0.0, 1.0);
}
