#version 450
// hybridmodal — pass 1: every node copy of every body of one model.
//   w = Psi_i q_r,  uL = Phi_i q_r,  x = X + (warping ? W(w) uL : uL)   (model space, centred)
// Dispatch: x = ceil(copies / 64), y = bodies (relative to body_base).
//
// Basis layout: the address of (copy, mode j) is info.x + j * info.w, so the
// shader serves both layouts; the host picks one when it uploads the model:
//   vertex-major  (per copy, per mode, 6 floats)  info.w = 6
//   mode-major    (per region, per mode, per copy) info.w = 6 * region copies
// Measured on lavapipe (docs/VULKAN.md): vertex-major is faster there; the host
// uses mode-major on discrete GPUs, where neighbouring invocations then read
// neighbouring addresses.
// HM_VARIANT_FP64: also built with HM_FP64=1 (double arithmetic, float storage).
#extension GL_GOOGLE_include_directive : require
#include "warp_common.glsl"
#include "hm_layout.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = HM_B_Q) readonly buffer QBuf { float q[]; };
layout(std430, set = 0, binding = HM_B_BODIES) readonly buffer BodyBuf { HmBody bodies[]; };
layout(std430, set = 0, binding = HM_B_COPIES) readonly buffer CopyBuf { HmCopy copies[]; };
layout(std430, set = 0, binding = HM_B_BASIS) readonly buffer BasisBuf { float basis[]; };
layout(std430, set = 0, binding = HM_B_COPY_OUT) writeonly buffer CopyOut { vec4 copy_out[]; };

void main() {
    uint c = gl_GlobalInvocationID.x;
    uint b = hm_body();
    if (c >= pc.copies || b >= pc.bodies) return;
    HmCopy ci = copies[c];
    uint qa = b * pc.modes + ci.info.z;
    uint a = ci.info.x;
    real3 u = real3(0.0);
    real3 w = real3(0.0);
    for (uint j = 0u; j < ci.info.y; ++j) {
        real qj = real(q[qa + j]);
        u += qj * real3(vec3(basis[a], basis[a + 1u], basis[a + 2u]));
        w += qj * real3(vec3(basis[a + 3u], basis[a + 4u], basis[a + 5u]));
        a += ci.info.w;
    }
    bool warping = bodies[b].misc.x != 0u;
    uint o = b * pc.copies + c;
    copy_out[o] = vec4(vec3(real3(ci.rest.xyz) + (warping ? hm_apply_W(w, u) : u)), 0.0);
    if ((pc.flags & HM_FLAG_WRITE_WU) != 0u) {
        uint plane = pc.bodies * pc.copies;
        copy_out[plane + o] = vec4(vec3(w), 0.0);
        copy_out[2u * plane + o] = vec4(vec3(u), 0.0);
    }
}
