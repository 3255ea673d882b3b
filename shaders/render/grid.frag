#version 450
#extension GL_GOOGLE_include_directive : require
// mode 0: vertical background gradient. mode 1: the ground plane y = h: a
// procedural grid (minor + major lines, antialiased with derivatives) fading out
// with distance, a soft blob shadow, alpha blended over what is drawn, depth from
// the plane point (tested against the meshes).
#include "common.glsl"

layout(push_constant) uniform Push {
    mat4 view_proj;
    vec4 eye_height;
    vec4 grid;
    vec4 shadow;
    uvec4 misc;
} pc;

layout(location = 0) noperspective in vec4 v_near;
layout(location = 1) noperspective in vec4 v_far;
layout(location = 2) noperspective in vec2 v_uv;
layout(location = 0) out vec4 out_color;

float grid_lines(vec2 coord, float width) {
    vec2 d = fwidth(coord);
    vec2 g = abs(fract(coord - 0.5) - 0.5) / max(d, vec2(1e-6));
    float line = min(g.x, g.y);
    // fade lines that get thinner than a pixel apart (moire)
    float fade = 1.0 - smoothstep(0.25, 0.6, max(d.x, d.y));
    return (1.0 - clamp(line / width, 0.0, 1.0)) * fade;
}

void main() {
    uint flags = pc.misc.x & 0xffu;
    if ((pc.misc.x >> 8) == 0u) {
        vec3 top = hm_unpack_rgb(pc.misc.z), bottom = hm_unpack_rgb(pc.misc.w);
        float t = smoothstep(0.0, 1.0, v_uv.y);
        out_color = vec4(hm_output_color(mix(top, bottom, t), flags), 1.0);
        return;
    }
    vec3 a = v_near.xyz / v_near.w, b = v_far.xyz / v_far.w;
    vec3 dir = b - a;
    float h = pc.eye_height.w;
    if (abs(dir.y) < 1e-9) discard;
    float t = (h - a.y) / dir.y;
    if (t <= 0.0 || t > 1.0) discard;
    vec3 p = a + t * dir;
    vec2 xz = p.xz;
    float dist = length(xz - pc.grid.zw);
    float fade = 1.0 - smoothstep(0.35 * pc.grid.y, pc.grid.y, dist);
    if (fade <= 0.0) discard;
    float minor = grid_lines(xz / pc.grid.x, 1.0);
    float major = grid_lines(xz / (pc.grid.x * 10.0), 1.5);
    vec3 base = vec3(0.86, 0.86, 0.84);
    vec3 c = mix(base, vec3(0.62, 0.63, 0.66), minor * 0.55);
    c = mix(c, vec3(0.45, 0.47, 0.52), major * 0.8);
    // blob shadow: an ellipse of half-axes shadow.zw around shadow.xy, soft edge
    if (pc.shadow.z > 0.0 && pc.shadow.w > 0.0) {
        float d = length((xz - pc.shadow.xy) / pc.shadow.zw);
        float s = uintBitsToFloat(pc.misc.y) * (1.0 - smoothstep(0.25, 1.0, d));
        c *= 1.0 - s;
    }
    vec4 clip = pc.view_proj * vec4(p, 1.0);
    gl_FragDepth = clamp(clip.z / clip.w, 0.0, 1.0);
    out_color = vec4(hm_output_color(c, flags), 0.92 * fade);
}
