#version 450
// hybridmodal — pass 2: output vertices from the node copies, then model -> world.
//   through nodes: x = sum_j b_j x(copy_j)
//   direct:        x = sum_j b_j X_j + W(sum_j b_j w_j) sum_j b_j uL_j   (W = I when warping is off)
// Rest positions are relative to the model centre c; a weight sum s != 1 adds
// (s - 1) c (embed.offset, formed in double on the host: summing the float
// weights here would turn their rounding into (1e-7 |c|)-sized noise), so x is
// exact for any weights. World: R x + t' (t' = R c + t).
// Dispatch: x = ceil(vertices / 64), y = bodies.
// HM_VARIANT_FP64: also built with HM_FP64=1 (double arithmetic, float storage).
#extension GL_GOOGLE_include_directive : require
#include "warp_common.glsl"
#include "hm_layout.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = HM_B_BODIES) readonly buffer BodyBuf { HmBody bodies[]; };
layout(std430, set = 0, binding = HM_B_COPIES) readonly buffer CopyBuf { HmCopy copies[]; };
layout(std430, set = 0, binding = HM_B_COPY_OUT) readonly buffer CopyOut { vec4 copy_out[]; };
layout(std430, set = 0, binding = HM_B_EMBED) readonly buffer EmbedBuf { HmEmbed embed[]; };
layout(std430, set = 0, binding = HM_B_VMODEL) writeonly buffer VModel { vec4 vmodel[]; };
layout(std430, set = 0, binding = HM_B_OUT_POS) writeonly buffer OutPos { float out_pos[]; };

void main() {
    uint v = gl_GlobalInvocationID.x;
    uint b = hm_body();
    if (v >= pc.vertices || b >= pc.bodies) return;
    HmEmbed e = embed[v];
    HmBody body = bodies[b];
    uint base = b * pc.copies;
    real3 x;
    if ((pc.flags & HM_FLAG_DIRECT) != 0u) {
        uint plane = pc.bodies * pc.copies;
        real3 X = real3(0.0), w = real3(0.0), u = real3(0.0);
        for (int j = 0; j < 4; ++j) {
            uint c = uint(e.copy[j]);
            real bj = real(e.weight[j]);
            X += bj * real3(copies[c].rest.xyz);
            w += bj * real3(copy_out[plane + base + c].xyz);
            u += bj * real3(copy_out[2u * plane + base + c].xyz);
        }
        x = X + (body.misc.x != 0u ? hm_apply_W(w, u) : u);
    } else {
        x = real(e.weight.x) * real3(copy_out[base + uint(e.copy.x)].xyz) +
            real(e.weight.y) * real3(copy_out[base + uint(e.copy.y)].xyz) +
            real(e.weight.z) * real3(copy_out[base + uint(e.copy.z)].xyz) +
            real(e.weight.w) * real3(copy_out[base + uint(e.copy.w)].xyz);
    }
    x += real3(e.offset.xyz);
    uint o = b * pc.vertices + v;
    if ((pc.flags & HM_FLAG_WRITE_MODEL) != 0u) vmodel[o] = vec4(vec3(x), 0.0);
    vec3 y = vec3(hm_to_world(body, x));
    out_pos[3u * o] = y.x;
    out_pos[3u * o + 1u] = y.y;
    out_pos[3u * o + 2u] = y.z;
}
