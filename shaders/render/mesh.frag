#version 450
#extension GL_GOOGLE_include_directive : require
// Soft two-sided lighting: hemisphere ambient + a wrapped key light + a little
// specular and rim. Back faces are lit as if facing the viewer.
#include "common.glsl"

layout(push_constant) uniform Push {
    mat4 view_proj;
    vec4 eye;
    vec4 light_dir;
    uvec4 misc;
} pc;

layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec3 v_tint;
layout(location = 0) out vec4 out_color;

void main() {
    vec3 V = normalize(pc.eye.xyz - v_world);
    // Face normal from derivatives (oriented towards the viewer: two-sided lighting).
    vec3 nf = cross(dFdx(v_world), dFdy(v_world));
    float lf = length(nf);
    nf = lf > 1e-20 ? nf / lf : V;
    if (dot(nf, V) < 0.0) nf = -nf;
    // The interpolated vertex normal, on the same side. Where it deviates strongly from
    // the face (a crease such as a box edge, averaged across 90 degrees) use the face
    // normal: smooth surfaces stay smooth, sharp edges stay crisp.
    vec3 n = v_normal;
    float len = length(n);
    if (len > 1e-6 && pc.misc.y == 0u) {
        n /= len;
        if (dot(n, nf) < 0.0) n = -n;
        n = normalize(mix(nf, n, smoothstep(0.86, 0.96, dot(n, nf))));
    } else {
        n = nf;
    }
    vec3 L = normalize(pc.light_dir.xyz);
    const vec3 sky = vec3(0.80, 0.87, 1.00);
    const vec3 ground = vec3(0.42, 0.38, 0.34);
    vec3 ambient = mix(ground, sky, 0.5 + 0.5 * n.y) * 0.36;
    float wrap = 0.15;
    float diffuse = max((dot(n, L) + wrap) / (1.0 + wrap), 0.0);
    vec3 H = normalize(L + V);
    float spec = pow(max(dot(n, H), 0.0), 48.0) * 0.16;
    float rim = pow(1.0 - max(dot(n, V), 0.0), 3.0) * 0.20;
    vec3 c = v_tint * (ambient + 0.85 * diffuse * vec3(1.0, 0.96, 0.90)) + vec3(spec) + rim * sky * 0.55;
    out_color = vec4(hm_output_color(c, pc.misc.x), 1.0);
}
