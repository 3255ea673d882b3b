// hybridmodal — modal-warping coefficients in float, mirroring
// include/hybridmodal/warping.hpp term for term (same switch point t = 0.5,
// same Taylor terms, same cancellation-free closed forms).
//
//   W(w) = I + a(t) [w]x + b(t) [w]x^2,  R(w) = I + c(t) [w]x + a(t) [w]x^2,  t = |w|
//   a(t) = (1 - cos t) / t^2 = 2 sin^2(t/2) / t^2,  b(t) = (t - sin t) / t^3,  c(t) = sin t / t
//
// sin() is our own (hm_sin): Vulkan only guarantees 2^-11 absolute error for the
// built-in sin in [-pi, pi], which would ruin b(t) = (t - sin t) / t^3 just above
// the switch (t - sin t ~ 0.02 at t = 0.5). hm_sin is Cody-Waite reduction by
// pi/2 (three-part constant, exact products for |x| < 2^16 pi/2) and the Cephes
// sinf/cosf minimax polynomials on [-pi/4, pi/4]: ~1 ulp, identical on every
// device.
#ifndef HM_WARP_COMMON_GLSL
#define HM_WARP_COMMON_GLSL

const float HM_SERIES_SWITCH = 0.5;

float hm_sin(float x) {
    float j = floor(x * 0.63661977236758134 + 0.5);  // nearest multiple of pi/2
    precise float r = ((x - j * 1.5703125) - j * 4.837512969970703125e-4) - j * 7.54978995489188216e-8;
    float z = r * r;
    float s = r + r * z * (-1.6666654611e-1 + z * (8.3321608736e-3 + z * -1.9515295891e-4));
    float c = 1.0 - 0.5 * z + z * z * (4.166664568298827e-2 + z * (-1.388731625493765e-3 + z * 2.443315711809948e-5));
    int quadrant = int(j) & 3;
    return quadrant == 0 ? s : (quadrant == 1 ? c : (quadrant == 2 ? -s : -c));
}

/// a(t) = (1 - cos t) / t^2
float hm_coef_a(float t) {
    float t2 = t * t;
    if (t < HM_SERIES_SWITCH) {
        return 1.0 / 2.0 -
               t2 * (1.0 / 24.0 -
                     t2 * (1.0 / 720.0 -
                           t2 * (1.0 / 40320.0 -
                                 t2 * (1.0 / 3628800.0 - t2 * (1.0 / 479001600.0 - t2 / 87178291200.0)))));
    }
    float s = hm_sin(t / 2.0);
    return 2.0 * s * s / t2;
}

/// b(t) = (t - sin t) / t^3
float hm_coef_b(float t) {
    float t2 = t * t;
    if (t < HM_SERIES_SWITCH) {
        return 1.0 / 6.0 -
               t2 * (1.0 / 120.0 -
                     t2 * (1.0 / 5040.0 -
                           t2 * (1.0 / 362880.0 -
                                 t2 * (1.0 / 39916800.0 - t2 * (1.0 / 6227020800.0 - t2 / 1307674368000.0)))));
    }
    return (t - hm_sin(t)) / (t2 * t);
}

/// c(t) = sin t / t
float hm_coef_c(float t) {
    float t2 = t * t;
    if (t < HM_SERIES_SWITCH) {
        return 1.0 -
               t2 * (1.0 / 6.0 -
                     t2 * (1.0 / 120.0 -
                           t2 * (1.0 / 5040.0 -
                                 t2 * (1.0 / 362880.0 - t2 * (1.0 / 39916800.0 - t2 / 6227020800.0)))));
    }
    return hm_sin(t) / t;
}

/// W(w) uL = uL + a (w x uL) + b (w x (w x uL))
vec3 hm_apply_W(vec3 w, vec3 uL) {
    float t = length(w);
    vec3 wx = cross(w, uL);
    return uL + hm_coef_a(t) * wx + hm_coef_b(t) * cross(w, wx);
}

/// R(w) v = v + c (w x v) + a (w x (w x v))
vec3 hm_apply_R(vec3 w, vec3 v) {
    float t = length(w);
    vec3 wv = cross(w, v);
    return v + hm_coef_c(t) * wv + hm_coef_a(t) * cross(w, wv);
}

#endif  // HM_WARP_COMMON_GLSL
