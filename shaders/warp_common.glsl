// hybridmodal — modal-warping coefficients on the GPU, mirroring
// include/hybridmodal/warping.hpp term for term (same switch point t = 0.5,
// same Taylor terms, same cancellation-free closed forms).
//
//   W(w) = I + a(t) [w]x + b(t) [w]x^2,  R(w) = I + c(t) [w]x + a(t) [w]x^2,  t = |w|
//   a(t) = (1 - cos t) / t^2 = 2 sin^2(t/2) / t^2,  b(t) = (t - sin t) / t^3,  c(t) = sin t / t
//
// Arithmetic type `real`: float, or double when the module is compiled with
// HM_FP64=1 (the *_fp64 variants, used where the device has shaderFloat64;
// storage stays float either way). Float arithmetic keeps positions within
// ~1e-6 of the bbox but its rounding (coefficients, mode sums, the warp) puts
// up to ~4e-5 of noise into normals of fine meshes under rotations near pi;
// double arithmetic on the float data keeps normals within ~1e-6 of the CPU's
// (docs/VULKAN.md has the measurements).
//
// hm_sin is our own in both precisions: Vulkan only guarantees 2^-11 absolute
// error for the built-in sin (and has no double sin at all), which would ruin
// b(t) = (t - sin t) / t^3 just above the switch (t - sin t ~ 0.02 at t = 0.5).
// float: Cody-Waite reduction by pi/2 (three-part constant) + Cephes sinf/cosf
// polynomials; double: two-part reduction + the fdlibm kernels. Both ~1 ulp for
// the angles that occur (|t| < 1e4), identical on every device.
#ifndef HM_WARP_COMMON_GLSL
#define HM_WARP_COMMON_GLSL

#ifndef HM_FP64
#define HM_FP64 0
#endif
#if HM_FP64
#define real double
#define real3 dvec3
#else
#define real float
#define real3 vec3
#endif
// Exact constants only (integers below 2^24 times a power of 2, halves): the
// same value in both precisions. 14! and 15! are formed as 13! * 14 and 13! * 210.
#define HM_C(x) real(x)

const real HM_SERIES_SWITCH = HM_C(0.5);

#if HM_FP64
real hm_sin(real x) {
    real j = floor(x * 0.636619772367581343076LF + HM_C(0.5));  // nearest multiple of pi/2
    // pi/2 = pio2_1 + pio2_1t, pio2_1 with 33 significant bits (j * pio2_1 exact for |j| < 2^20)
    precise real r = (x - j * 1.57079632673412561417e+00LF) - j * 6.07710050650619224932e-11LF;
    real z = r * r;
    real s = r + r * z *
                     (-1.66666666666666324348e-01LF +
                      z * (8.33333333332248946124e-03LF +
                           z * (-1.98412698298579493134e-04LF +
                                z * (2.75573137070700676789e-06LF +
                                     z * (-2.50507602534068634195e-08LF + z * 1.58969099521155010221e-10LF)))));
    real c = HM_C(1.0) - HM_C(0.5) * z +
             z * z *
                 (4.16666666666666019037e-02LF +
                  z * (-1.38888888888741095749e-03LF +
                       z * (2.48015872894767294178e-05LF +
                            z * (-2.75573143513906633035e-07LF +
                                 z * (2.08757232129817482790e-09LF + z * -1.13596475577881948265e-11LF)))));
    int quadrant = int(j) & 3;
    return quadrant == 0 ? s : (quadrant == 1 ? c : (quadrant == 2 ? -s : -c));
}
#else
real hm_sin(real x) {
    real j = floor(x * 0.63661977236758134 + 0.5);  // nearest multiple of pi/2
    precise real r = ((x - j * 1.5703125) - j * 4.837512969970703125e-4) - j * 7.54978995489188216e-8;
    real z = r * r;
    real s = r + r * z * (-1.6666654611e-1 + z * (8.3321608736e-3 + z * -1.9515295891e-4));
    real c = 1.0 - 0.5 * z + z * z * (4.166664568298827e-2 + z * (-1.388731625493765e-3 + z * 2.443315711809948e-5));
    int quadrant = int(j) & 3;
    return quadrant == 0 ? s : (quadrant == 1 ? c : (quadrant == 2 ? -s : -c));
}
#endif

/// a(t) = (1 - cos t) / t^2
real hm_coef_a(real t) {
    real t2 = t * t;
    if (t < HM_SERIES_SWITCH) {
        return HM_C(1.0) / HM_C(2.0) -
               t2 * (HM_C(1.0) / HM_C(24.0) -
                     t2 * (HM_C(1.0) / HM_C(720.0) -
                           t2 * (HM_C(1.0) / HM_C(40320.0) -
                                 t2 * (HM_C(1.0) / HM_C(3628800.0) -
                                       t2 * (HM_C(1.0) / HM_C(479001600.0) - t2 / (HM_C(6227020800.0) * HM_C(14.0)))))));
    }
    real s = hm_sin(t / HM_C(2.0));
    return HM_C(2.0) * s * s / t2;
}

/// b(t) = (t - sin t) / t^3
real hm_coef_b(real t) {
    real t2 = t * t;
    if (t < HM_SERIES_SWITCH) {
        return HM_C(1.0) / HM_C(6.0) -
               t2 * (HM_C(1.0) / HM_C(120.0) -
                     t2 * (HM_C(1.0) / HM_C(5040.0) -
                           t2 * (HM_C(1.0) / HM_C(362880.0) -
                                 t2 * (HM_C(1.0) / HM_C(39916800.0) -
                                       t2 * (HM_C(1.0) / HM_C(6227020800.0) - t2 / (HM_C(6227020800.0) * HM_C(210.0)))))));
    }
    return (t - hm_sin(t)) / (t2 * t);
}

/// c(t) = sin t / t
real hm_coef_c(real t) {
    real t2 = t * t;
    if (t < HM_SERIES_SWITCH) {
        return HM_C(1.0) -
               t2 * (HM_C(1.0) / HM_C(6.0) -
                     t2 * (HM_C(1.0) / HM_C(120.0) -
                           t2 * (HM_C(1.0) / HM_C(5040.0) -
                                 t2 * (HM_C(1.0) / HM_C(362880.0) -
                                       t2 * (HM_C(1.0) / HM_C(39916800.0) - t2 / HM_C(6227020800.0))))));
    }
    return hm_sin(t) / t;
}

/// W(w) uL = uL + a (w x uL) + b (w x (w x uL))
real3 hm_apply_W(real3 w, real3 uL) {
    real t = length(w);
    real3 wx = cross(w, uL);
    return uL + hm_coef_a(t) * wx + hm_coef_b(t) * cross(w, wx);
}

/// R(w) v = v + c (w x v) + a (w x (w x v))
real3 hm_apply_R(real3 w, real3 v) {
    real t = length(w);
    real3 wv = cross(w, v);
    return v + hm_coef_c(t) * wv + hm_coef_a(t) * cross(w, wv);
}

#endif  // HM_WARP_COMMON_GLSL
