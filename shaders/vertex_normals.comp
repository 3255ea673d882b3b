#version 450
// hybridmodal — pass 3: unit world normals.
// Default (recompute): area-weighted vertex normals of the deformed triangles,
//   n = R normalize(sum_t (x_next - x) x (x_prev - x)),
// over the triangles around the vertex (CSR: adj_off / adj hold each incident
// triangle's other two corners in winding order), from the model-space
// positions of pass 2 (relative to the model centre: no world-translation
// rounding), rotated into the world by R. A vertex with no (or only
// degenerate) triangles gets (0, 0, 0), as in the CPU backend.
// HM_FLAG_ROTATE_NRM: n = R normalize(R(w_v) n_rest), w_v = sum_j b_j w(copy_j):
// cheaper but ignores stretching (kept for the measurement in docs/VULKAN.md).
// Dispatch: x = ceil(vertices / 64), y = bodies.
// HM_VARIANT_FP64: also built with HM_FP64=1 (double arithmetic, float storage).
#extension GL_GOOGLE_include_directive : require
#include "warp_common.glsl"
#include "hm_layout.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = HM_B_BODIES) readonly buffer BodyBuf { HmBody bodies[]; };
layout(std430, set = 0, binding = HM_B_COPY_OUT) readonly buffer CopyOut { vec4 copy_out[]; };
layout(std430, set = 0, binding = HM_B_EMBED) readonly buffer EmbedBuf { HmEmbed embed[]; };
layout(std430, set = 0, binding = HM_B_VMODEL) readonly buffer VModel { vec4 vmodel[]; };
layout(std430, set = 0, binding = HM_B_OUT_NRM) writeonly buffer OutNrm { float out_nrm[]; };
layout(std430, set = 0, binding = HM_B_ADJ_OFF) readonly buffer AdjOff { uint adj_off[]; };
layout(std430, set = 0, binding = HM_B_ADJ) readonly buffer Adj { ivec2 adj[]; };
layout(std430, set = 0, binding = HM_B_REST_NRM) readonly buffer RestNrm { vec4 rest_nrm[]; };

void main() {
    uint v = gl_GlobalInvocationID.x;
    uint b = hm_body();
    if (v >= pc.vertices || b >= pc.bodies) return;
    uint o = b * pc.vertices + v;
    real3 n = real3(0.0);
    if ((pc.flags & HM_FLAG_ROTATE_NRM) != 0u) {
        HmEmbed e = embed[v];
        uint wa = pc.bodies * pc.copies + b * pc.copies;
        real3 w = real(e.weight.x) * real3(copy_out[wa + uint(e.copy.x)].xyz) +
                  real(e.weight.y) * real3(copy_out[wa + uint(e.copy.y)].xyz) +
                  real(e.weight.z) * real3(copy_out[wa + uint(e.copy.z)].xyz) +
                  real(e.weight.w) * real3(copy_out[wa + uint(e.copy.w)].xyz);
        real3 r = real3(rest_nrm[v].xyz);
        n = bodies[b].misc.x != 0u ? hm_apply_R(w, r) : r;
    } else {
        uint vb = b * pc.vertices;
        real3 p = real3(vmodel[o].xyz);
        uint end = adj_off[v + 1u];
        for (uint k = adj_off[v]; k < end; ++k) {
            ivec2 t = adj[k];
            n += cross(real3(vmodel[vb + uint(t.x)].xyz) - p, real3(vmodel[vb + uint(t.y)].xyz) - p);
        }
    }
    // As the CPU backend: normalise in model space, then rotate by the world R.
    real len2 = dot(n, n);
    n = len2 > real(0.0) ? hm_rotate(bodies[b], n * inversesqrt(len2)) : real3(0.0);
    vec3 nf = vec3(n);
    out_nrm[3u * o] = nf.x;
    out_nrm[3u * o + 1u] = nf.y;
    out_nrm[3u * o + 2u] = nf.z;
}
