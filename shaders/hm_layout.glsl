// hybridmodal — the one descriptor-set layout and push-constant block shared by
// every reconstruction pipeline (src/backend/vulkan/vk_pipelines.cpp mirrors it).
// Each shader declares only the bindings it uses; all live in set 0.
//
// Data layout (one "slot" = one model x one target, `bodies` bodies):
//   q        float[bodies * modes]             reduced coordinates, body-major
//   bodies   HmBody[bodies]                    model-centred -> world [R | t'], flags
//   copies   HmCopy[copies]                    rest (centred), basis address, modes, q offset, stride
//   basis    float[]                           6 floats per (copy, mode): phi xyz, psi xyz;
//                                              element (copy, j) at info.x + j * info.w
//   copy_out vec4[3 * bodies * copies]         warped x | w | uL planes (w, uL only for the direct path)
//   embed    HmEmbed[vertices]                 4 (copy, weight) pairs + centre correction per vertex
//   vmodel   vec4[bodies * vertices]           model-space positions (normals input)
//   out_pos  float[bodies * vertices * 3]      world positions (vertex buffer, 12-byte stride)
//   out_nrm  float[bodies * vertices * 3]      world unit normals
//   adj_off  uint[vertices + 1]                CSR of the triangles around each vertex
//   adj      ivec2[]                           (next, prev) vertex of each incident triangle
//   rest_nrm vec4[vertices]                    rest normals (only the "rotate" normals mode)
#ifndef HM_LAYOUT_GLSL
#define HM_LAYOUT_GLSL

#define HM_FLAG_WRITE_WU 1u     // copies pass also writes w and uL
#define HM_FLAG_DIRECT 2u       // gather: x = sum b X + W(sum b w) sum b uL
#define HM_FLAG_WRITE_MODEL 4u  // gather: also write model-space positions (for normals)
#define HM_FLAG_ROTATE_NRM 8u   // normals: R(w) * rest normal instead of recomputing

#define HM_B_Q 0
#define HM_B_BODIES 1
#define HM_B_COPIES 2
#define HM_B_BASIS 3
#define HM_B_COPY_OUT 4
#define HM_B_EMBED 5
#define HM_B_VMODEL 6
#define HM_B_OUT_POS 7
#define HM_B_OUT_NRM 8
#define HM_B_ADJ_OFF 9
#define HM_B_ADJ 10
#define HM_B_REST_NRM 11

struct HmBody {
    vec4 row0;  // R row 0 | t'.x   (t' = R c + t: the model centre c folded in)
    vec4 row1;
    vec4 row2;
    uvec4 misc;  // x: warping on (1) / off (0)
};

struct HmCopy {
    vec4 rest;   // rest position minus the model centre c
    uvec4 info;  // x: basis float address of mode 0, y: modes, z: q offset, w: float stride between modes
};

struct HmEmbed {
    ivec4 copy;
    vec4 weight;
    vec4 offset;  // xyz: (sum of the double weights - 1) * c, computed on the host in double
};

layout(push_constant) uniform HmPush {
    uint copies;     // node copies per body
    uint vertices;   // output vertices per body
    uint modes;      // q stride per body (Model::total_modes)
    uint body_base;  // first body of this dispatch (dispatch y is relative)
    uint bodies;     // bodies in the batch (plane size of the scratch buffers)
    uint flags;      // HM_FLAG_*
    uint pad0;
    uint pad1;
} pc;

uint hm_body() { return pc.body_base + gl_GlobalInvocationID.y; }

// (real / real3 come from warp_common.glsl: include it first.)
real3 hm_to_world(HmBody b, real3 x) {
    return real3(dot(real3(b.row0.xyz), x) + real(b.row0.w), dot(real3(b.row1.xyz), x) + real(b.row1.w),
                 dot(real3(b.row2.xyz), x) + real(b.row2.w));
}

real3 hm_rotate(HmBody b, real3 n) {
    return real3(dot(real3(b.row0.xyz), n), dot(real3(b.row1.xyz), n), dot(real3(b.row2.xyz), n));
}

#endif  // HM_LAYOUT_GLSL
