#version 450
// The overlay colours are sRGB-encoded (as a UI is specified); on an SRGB target
// they are decoded so that they come out as given. Alpha blended.
layout(push_constant) uniform Push {
    vec4 viewport;
    uvec4 misc;
} pc;
layout(location = 0) in vec4 v_color;
layout(location = 0) out vec4 out_color;
void main() {
    vec3 c = v_color.rgb;
    if ((pc.misc.x & 1u) == 0u) c = pow(c, vec3(2.2));
    out_color = vec4(c, v_color.a);
}
