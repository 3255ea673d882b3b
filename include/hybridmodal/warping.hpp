// hybridmodal — modal warping (Choi & Ko): the rotation-aware map from a node's
// local linear displacement u_L and modal rotation vector w to its displacement
//     u = W(w) u_L,   W(w) = I + a(t) [w]x + b(t) [w]x^2,   t = |w|,
//     a(t) = (1 - cos t) / t^2,  b(t) = (t - sin t) / t^3.
// R(w) = exp([w]x) = I + (sin t / t) [w]x + a(t) [w]x^2 rotates forces.
// Near t = 0 the coefficients use their Taylor series; the switch point is
// chosen so the two branches agree to rounding (tests/test_warping.cpp).
// Header-only and templated so the CPU backend, the runtime and the tests use
// one definition; shaders/warp_common.glsl mirrors it for the GPU.
#pragma once
#include <cmath>

#include <Eigen/Core>

namespace hm::warp {

/// Below this angle [rad] the Taylor branch is used. The closed form of b(t)
/// loses ~6 eps / t^2 (relative) to cancellation in t - sin t; at t = 0.5 that
/// is ~5e-15 and the series (terms through t^12) truncates at ~1e-16, so the
/// two branches agree to rounding at the switch. a(t) and c(t) use the
/// cancellation-free forms 2 sin^2(t/2) / t^2 and sin t / t above the switch.
template <class S>
constexpr S series_switch() {
    return S(0.5);
}

/// The Taylor branches of a, b, c below as polynomials in t2 = t^2, with coefficients of
/// precision S; T may be S or a vector of S (the CPU batch pass evaluates many nodes at once;
/// always inlined there, so a vector argument never crosses a function compiled for another ISA).
#if defined(__GNUC__)
#define HM_WARP_SERIES inline __attribute__((always_inline))
#else
#define HM_WARP_SERIES inline
#endif
template <class S, class T>
HM_WARP_SERIES T series_a(T t2) {  // sum_n (-1)^n t^(2n) / (2n+2)!
    return S(1) / S(2) -
           t2 * (S(1) / S(24) -
                 t2 * (S(1) / S(720) -
                       t2 * (S(1) / S(40320) -
                             t2 * (S(1) / S(3628800) - t2 * (S(1) / S(479001600) - t2 / S(87178291200.0))))));
}
template <class S, class T>
HM_WARP_SERIES T series_b(T t2) {  // sum_n (-1)^n t^(2n) / (2n+3)!
    return S(1) / S(6) -
           t2 * (S(1) / S(120) -
                 t2 * (S(1) / S(5040) -
                       t2 * (S(1) / S(362880) -
                             t2 * (S(1) / S(39916800) - t2 * (S(1) / S(6227020800.0) - t2 / S(1307674368000.0))))));
}
template <class S, class T>
HM_WARP_SERIES T series_c(T t2) {  // sum_n (-1)^n t^(2n) / (2n+1)!
    return S(1) -
           t2 * (S(1) / S(6) -
                 t2 * (S(1) / S(120) -
                       t2 * (S(1) / S(5040) -
                             t2 * (S(1) / S(362880) - t2 * (S(1) / S(39916800) - t2 / S(6227020800.0))))));
}

template <class S, class T>
HM_WARP_SERIES T series_da(T t2) {  // a'(t)/t = sum_{n>=1} (-1)^n 2n t^(2n-2) / (2n+2)!
    return -(S(1) / S(12) -
             t2 * (S(1) / S(180) -
                   t2 * (S(1) / S(6720) -
                         t2 * (S(1) / S(453600) -
                               t2 * (S(1) / S(47900160) - t2 * (S(1) / S(7264857600.0) - t2 / S(1494484992000.0)))))));
}
template <class S, class T>
HM_WARP_SERIES T series_db(T t2) {  // b'(t)/t = sum_{n>=1} (-1)^n 2n t^(2n-2) / (2n+3)!
    return -(S(1) / S(60) -
             t2 * (S(1) / S(1260) -
                   t2 * (S(1) / S(60480) -
                         t2 * (S(1) / S(4989600) -
                               t2 * (S(1) / S(622702080) - t2 * (S(1) / S(108972864000.0) - t2 / S(25406244864000.0)))))));
}

/// a(t) = (1 - cos t) / t^2
template <class S>
S coef_a(S t) {
    const S t2 = t * t;
    if (t < series_switch<S>()) return series_a<S>(t2);
    const S s = std::sin(t / S(2));
    return S(2) * s * s / t2;
}

/// b(t) = (t - sin t) / t^3
template <class S>
S coef_b(S t) {
    const S t2 = t * t;
    if (t < series_switch<S>()) return series_b<S>(t2);
    return (t - std::sin(t)) / (t2 * t);
}

/// c(t) = sin t / t
template <class S>
S coef_c(S t) {
    const S t2 = t * t;
    if (t < series_switch<S>()) return series_c<S>(t2);
    return std::sin(t) / t;
}

/// a'(t) / t = (t sin t - 2 (1 - cos t)) / t^4 (derivative of a, for the Jacobian of W(w) uL).
template <class S>
S coef_da_over_t(S t) {
    const S t2 = t * t;
    if (t < series_switch<S>()) return series_da<S>(t2);
    const S s = std::sin(t / S(2));
    return (t * std::sin(t) - S(4) * s * s) / (t2 * t2);
}

/// b'(t) / t = (t (1 - cos t) - 3 (t - sin t)) / t^5.
template <class S>
S coef_db_over_t(S t) {
    const S t2 = t * t;
    if (t < series_switch<S>()) return series_db<S>(t2);
    const S s = std::sin(t / S(2));
    return (S(2) * t * s * s - S(3) * (t - std::sin(t))) / (t2 * t2 * t);
}

/// u = W(w) uL without forming the matrix: uL + a (w x uL) + b (w x (w x uL)).
template <class S>
Eigen::Matrix<S, 3, 1> apply_W(const Eigen::Matrix<S, 3, 1>& w, const Eigen::Matrix<S, 3, 1>& uL) {
    const S t = w.norm();
    const Eigen::Matrix<S, 3, 1> wx = w.cross(uL);
    return uL + coef_a(t) * wx + coef_b(t) * w.cross(wx);
}

template <class S>
Eigen::Matrix<S, 3, 3> skew(const Eigen::Matrix<S, 3, 1>& w) {
    Eigen::Matrix<S, 3, 3> m;
    m << S(0), -w.z(), w.y(), w.z(), S(0), -w.x(), -w.y(), w.x(), S(0);
    return m;
}

/// The warping matrix W(w).
template <class S>
Eigen::Matrix<S, 3, 3> W(const Eigen::Matrix<S, 3, 1>& w) {
    const S t = w.norm();
    const Eigen::Matrix<S, 3, 3> k = skew(w);
    return Eigen::Matrix<S, 3, 3>::Identity() + coef_a(t) * k + coef_b(t) * k * k;
}

/// d(W(w) uL)/dw (3 x 3): how the warped displacement of a node changes with its
/// rotation vector at fixed uL. With D = this, the Jacobian of u = W(Psi q) Phi q is
/// W Phi + D Psi (used to linearise hard position constraints, src/runtime/step.cpp).
///   D = -a [uL]x + (a'/t) (w x uL) w^T + b ((w.uL) I + w uL^T - 2 uL w^T) + (b'/t) (w x (w x uL)) w^T
template <class S>
Eigen::Matrix<S, 3, 3> dW_dw(const Eigen::Matrix<S, 3, 1>& w, const Eigen::Matrix<S, 3, 1>& uL) {
    const S t = w.norm();
    const Eigen::Matrix<S, 3, 1> wu = w.cross(uL), wwu = w.cross(wu);
    return -coef_a(t) * skew(uL) + coef_da_over_t(t) * wu * w.transpose() +
           coef_b(t) * (w.dot(uL) * Eigen::Matrix<S, 3, 3>::Identity() + w * uL.transpose() - S(2) * uL * w.transpose()) +
           coef_db_over_t(t) * wwu * w.transpose();
}

/// The rotation R(w) = exp([w]x) (Rodrigues).
template <class S>
Eigen::Matrix<S, 3, 3> R(const Eigen::Matrix<S, 3, 1>& w) {
    const S t = w.norm();
    const Eigen::Matrix<S, 3, 3> k = skew(w);
    return Eigen::Matrix<S, 3, 3>::Identity() + coef_c(t) * k + coef_a(t) * k * k;
}

/// R(w)^T f = f - c (w x f) + a (w x (w x f)).
template <class S>
Eigen::Matrix<S, 3, 1> apply_RT(const Eigen::Matrix<S, 3, 1>& w, const Eigen::Matrix<S, 3, 1>& f) {
    const S t = w.norm();
    const Eigen::Matrix<S, 3, 1> wf = w.cross(f);
    return f - coef_c(t) * wf + coef_a(t) * w.cross(wf);
}

/// R(w) v
template <class S>
Eigen::Matrix<S, 3, 1> apply_R(const Eigen::Matrix<S, 3, 1>& w, const Eigen::Matrix<S, 3, 1>& v) {
    const S t = w.norm();
    const Eigen::Matrix<S, 3, 1> wv = w.cross(v);
    return v + coef_c(t) * wv + coef_a(t) * w.cross(wv);
}

}  // namespace hm::warp
