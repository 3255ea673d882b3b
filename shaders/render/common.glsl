// hybridmodal renderer — shared helpers (included by the render shaders).
// flags bit 0: the target is UNORM, encode sRGB in the shader (SRGB targets encode in hardware).
vec3 hm_output_color(vec3 linear_rgb, uint flags) {
    if ((flags & 1u) != 0u) return pow(clamp(linear_rgb, 0.0, 1.0), vec3(1.0 / 2.2));
    return linear_rgb;
}
vec3 hm_unpack_rgb(uint c) {
    return vec3(float(c & 0xffu), float((c >> 8) & 0xffu), float((c >> 16) & 0xffu)) / 255.0;
}
