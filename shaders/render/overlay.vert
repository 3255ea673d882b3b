#version 450
// 2D overlay: pixel coordinates (origin top-left, y down) and an RGBA8 colour.
layout(location = 0) in vec2 in_pixel;
layout(location = 1) in vec4 in_color;
layout(push_constant) uniform Push {
    vec4 viewport;  // xy: size in pixels
    uvec4 misc;     // x: flags
} pc;
layout(location = 0) out vec4 v_color;
void main() {
    v_color = in_color;
    gl_Position = vec4(in_pixel / pc.viewport.xy * 2.0 - 1.0, 0.0, 1.0);
}
