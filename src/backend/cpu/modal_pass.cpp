// The fused per-node pass (modal_pass.hpp). One node's block of the node-major float
// basis is 6 rows of `stride` floats (Phi_i x,y,z, then Psi_i x,y,z; k padded with
// zeros to a multiple of 16). Per node and body: the 6 dot products with q, then W(w) Phi_i q and R(w)^T f_i, then 3 axpys of the Phi
// rows into the body's float accumulator: all from the block while it is in L1, so
// the basis streams from memory once per pass, for every body of the batch together.
//
// The same source is compiled for the x86-64 baseline, AVX2+FMA and AVX-512 (function
// target attributes, chosen at run time). Lane-wise partial sums in vector registers
// (GCC/Clang vector extensions) keep the reductions explicit: no reassociation behind
// the compiler's back, a fixed summation order per path.
#include "backend/cpu/modal_pass.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include "hybridmodal/warping.hpp"

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define HM_X86_DISPATCH 1
#else
#define HM_X86_DISPATCH 0
#endif
#define HM_ALWAYS_INLINE inline __attribute__((always_inline))

namespace hm::cpu {
namespace {

constexpr int kChunk = 64;  // nodes per partial sum of the projection (fixed: results do not depend on threads)
constexpr int kGroupMin = 4;  // batches of this many bodies or more are vectorised across the bodies

struct ChunkArgs {
    const Model* m;
    const RegionModel* R;
    PassBody* bodies;
    const float* qf;   // count x stride: padded float q of each body (region part)
    float* acc;        // count x stride: projection accumulators (bodies with a field)
    int b0, b1;        // bodies
    int n0, n1;        // local nodes
};

#if defined(__GNUC__)
// GCC/Clang vector extensions: one V is L floats; the target attribute of the caller
// decides the registers (AVX-512: one zmm for 16, AVX2: one ymm for 8, SSE2: two xmm).
typedef float V8 __attribute__((vector_size(32)));
typedef float V16 __attribute__((vector_size(64)));
template <class V>
HM_ALWAYS_INLINE V loadv(const float* p) {
    V v;
    __builtin_memcpy(&v, p, sizeof(V));
    return v;
}
template <class V>
HM_ALWAYS_INLINE void storev(float* p, V v) {
    __builtin_memcpy(p, &v, sizeof(V));
}
template <class V>
HM_ALWAYS_INLINE float hsum(V v) {
    float t = 0.0f;
    for (int l = 0; l < static_cast<int>(sizeof(V) / sizeof(float)); ++l) t += v[l];
    return t;
}
#else
#error "modal_pass.cpp needs GCC or Clang vector extensions"
#endif

// One node, one body. Disp: also write the displacement. All 6 dot products are formed
// either way (the Phi rows are read for the projection anyway), so that w and therefore
// the projection are bit-identical whether or not the pass also reconstructs.
template <class V, bool Disp>
HM_ALWAYS_INLINE void node_body(const float* __restrict blk, int s, const float* __restrict q, bool warping,
                                bool consistent, const Eigen::Vector3d* fnode, float* __restrict acc,
                                float* __restrict disp) {
    constexpr int L = static_cast<int>(sizeof(V) / sizeof(float));
    V p0 = {}, p1 = {}, p2 = {}, p3 = {}, p4 = {}, p5 = {};
    for (int j = 0; j < s; j += L) {
        const V qv = loadv<V>(q + j);
        p0 += loadv<V>(blk + j) * qv;
        p1 += loadv<V>(blk + s + j) * qv;
        p2 += loadv<V>(blk + 2 * s + j) * qv;
        p3 += loadv<V>(blk + 3 * s + j) * qv;
        p4 += loadv<V>(blk + 4 * s + j) * qv;
        p5 += loadv<V>(blk + 5 * s + j) * qv;
    }
    const float y[6] = {hsum(p0), hsum(p1), hsum(p2), hsum(p3), hsum(p4), hsum(p5)};
    // W(w) uL = uL + a w x uL + b w x (w x uL),  R(w)^T f = f - c w x f + a w x (w x f):
    // the coefficients of t = |w| once per node, in float (warping.hpp's series and forms).
    const Eigen::Vector3f w(y[3], y[4], y[5]);
    float ca = 0, cb = 0, cc = 0, da = 0, db = 0;
    consistent = consistent && warping && fnode;
    if (warping) {
        const float t = w.norm();
        ca = warp::coef_a<float>(t);
        if (Disp || consistent) cb = warp::coef_b<float>(t);
        if (fnode && !consistent) cc = warp::coef_c<float>(t);
        if (consistent) da = warp::coef_da_over_t<float>(t), db = warp::coef_db_over_t<float>(t);
    }
    if constexpr (Disp) {
        const Eigen::Vector3f uL(y[0], y[1], y[2]);
        Eigen::Vector3f u = uL;
        if (warping) {
            const Eigen::Vector3f wu = w.cross(uL);
            u += ca * wu + cb * w.cross(wu);
        }
        disp[0] = u.x(), disp[1] = u.y(), disp[2] = u.z();
    }
    if (consistent) {
        // J^T f with J = W(w) Phi + D Psi (warping.hpp dW_dw): W^T f on the Phi rows, D^T f on the Psi rows.
        const Eigen::Vector3f f = fnode->cast<float>(), uL(y[0], y[1], y[2]);
        const Eigen::Vector3f wf = w.cross(f), wu = w.cross(uL);
        const Eigen::Vector3f g = f - ca * wf + cb * w.cross(wf);  // W^T f
        const Eigen::Vector3f h = ca * uL.cross(f) + (da * wu.dot(f) + db * w.cross(wu).dot(f)) * w +
                                  cb * (w.dot(uL) * f + w.dot(f) * uL - 2.0f * uL.dot(f) * w);  // D^T f
        const float g0 = g.x(), g1 = g.y(), g2 = g.z(), h0 = h.x(), h1 = h.y(), h2 = h.z();
        for (int j = 0; j < s; j += L)
            storev<V>(acc + j, loadv<V>(acc + j) + loadv<V>(blk + j) * g0 + loadv<V>(blk + s + j) * g1 +
                                   loadv<V>(blk + 2 * s + j) * g2 + loadv<V>(blk + 3 * s + j) * h0 +
                                   loadv<V>(blk + 4 * s + j) * h1 + loadv<V>(blk + 5 * s + j) * h2);
    } else if (fnode) {
        Eigen::Vector3f fl = fnode->cast<float>();
        if (warping) {
            const Eigen::Vector3f wf = w.cross(fl);
            fl += -cc * wf + ca * w.cross(wf);
        }
        const float f0 = fl.x(), f1 = fl.y(), f2 = fl.z();
        for (int j = 0; j < s; j += L)
            storev<V>(acc + j, loadv<V>(acc + j) + loadv<V>(blk + j) * f0 + loadv<V>(blk + s + j) * f1 +
                                   loadv<V>(blk + 2 * s + j) * f2);
    }
}

template <class V>
HM_ALWAYS_INLINE void chunk_impl(const ChunkArgs& a) {
    const RegionModel& R = *a.R;
    const int s = R.basis_stride;
    const bool deformable = R.kind == RegionKind::Deformable;  // rigid regions: R(w)^T f in both projections
    for (int i = a.n0; i < a.n1; ++i) {
        const float* blk = R.basis_f.data() + static_cast<size_t>(6) * s * i;
        const Eigen::Vector3d X = a.m->rest_positions[R.nodes[i]];
        for (int b = a.b0; b < a.b1; ++b) {
            const PassBody& pb = a.bodies[b];
            Eigen::Vector3d f;
            const Eigen::Vector3d* fp = nullptr;
            if (pb.field) {
                const ForceField& F = *pb.field;
                f = F.accel;
                if (F.omega.x() != 0 || F.omega.y() != 0 || F.omega.z() != 0) f -= F.omega.cross(F.omega.cross(X - F.center));
                f *= R.node_mass[i];
                fp = &f;
            }
            const float* q = a.qf + static_cast<size_t>(b) * s;
            float* acc = a.acc + static_cast<size_t>(b) * s;
            const bool cons = deformable && pb.field && pb.field->projection == ForceProjection::Consistent;
            if (pb.displacement)
                node_body<V, true>(blk, s, q, pb.warping, cons, fp, acc,
                                   pb.displacement + 3 * static_cast<size_t>(R.copy_offset + i));
            else if (fp)
                node_body<V, false>(blk, s, q, pb.warping, cons, fp, acc, nullptr);
        }
    }
}

// ---- batches: many bodies of one model, vectorised across the bodies --------------------
// A group is L bodies (one vector lane each). Per node: 6 dot products as k broadcast
// multiply-adds into 6 vectors of L bodies, the warping and the field for the L bodies at
// once, and the projection as k multiply-adds into the group's k x L accumulator. No
// horizontal sums, and the per-node overhead is shared by L bodies.
struct GroupArgs {
    const Model* m;
    const RegionModel* R;
    PassBody* bodies;
    int count;          // bodies in the batch
    const float* qt;    // groups x k x L: q_j of the group's bodies (zero for padding lanes)
    float* acc;         // groups x k x L projection accumulators
    int g0, g1;         // groups
    int n0, n1;         // local nodes
};

template <class V>
HM_ALWAYS_INLINE void group_impl(const GroupArgs& a) {
    constexpr int L = static_cast<int>(sizeof(V) / sizeof(float));
    const RegionModel& R = *a.R;
    const int s = R.basis_stride, k = R.modes();
    for (int g = a.g0; g < a.g1; ++g) {
        // Lane data of the group: warping mask, field, displacement targets.
        V wmask = {}, cmask = {}, ax = {}, ay = {}, az = {}, ox = {}, oy = {}, oz = {};
        double cx[L] = {}, cy[L] = {}, cz[L] = {};
        bool spin = false, any_field = false, any_consistent = false;
        float* disp[L];
        for (int l = 0; l < L; ++l) {
            const int b = g * L + l;
            disp[l] = nullptr;
            if (b >= a.count) continue;
            const PassBody& pb = a.bodies[b];
            wmask[l] = pb.warping ? 1.0f : 0.0f;
            disp[l] = pb.displacement;
            if (pb.field) {
                any_field = true;
                ax[l] = static_cast<float>(pb.field->accel.x()), ay[l] = static_cast<float>(pb.field->accel.y()),
                az[l] = static_cast<float>(pb.field->accel.z());
                ox[l] = static_cast<float>(pb.field->omega.x()), oy[l] = static_cast<float>(pb.field->omega.y()),
                oz[l] = static_cast<float>(pb.field->omega.z());
                cx[l] = pb.field->center.x(), cy[l] = pb.field->center.y(), cz[l] = pb.field->center.z();
                spin = spin || pb.field->omega.squaredNorm() > 0;
                if (pb.warping && R.kind == RegionKind::Deformable && pb.field->projection == ForceProjection::Consistent)
                    cmask[l] = 1.0f, any_consistent = true;
            }
        }
        const float* qt = a.qt + static_cast<size_t>(g) * k * L;
        float* acc = a.acc + static_cast<size_t>(g) * k * L;
        for (int i = a.n0; i < a.n1; ++i) {
            const float* blk = R.basis_f.data() + static_cast<size_t>(6) * s * i;
            V y0 = {}, y1 = {}, y2 = {}, y3 = {}, y4 = {}, y5 = {};
            for (int j = 0; j < k; ++j) {
                const V qj = loadv<V>(qt + static_cast<size_t>(j) * L);
                y0 += blk[j] * qj;
                y1 += blk[s + j] * qj;
                y2 += blk[2 * s + j] * qj;
                y3 += blk[3 * s + j] * qj;
                y4 += blk[4 * s + j] * qj;
                y5 += blk[5 * s + j] * qj;
            }
            // warping coefficients (warping.hpp): the series for every lane below the switch
            const V t2 = y3 * y3 + y4 * y4 + y5 * y5;
            V ca, cb, cc, da = {}, db = {};
            bool small = true;
            const float sw2 = warp::series_switch<float>() * warp::series_switch<float>();
            for (int l = 0; l < L; ++l) small = small && t2[l] < sw2;
            if (small) {
                ca = warp::series_a<float>(t2), cb = warp::series_b<float>(t2), cc = warp::series_c<float>(t2);
                if (any_consistent && any_field) da = warp::series_da<float>(t2), db = warp::series_db<float>(t2);
            } else {
                for (int l = 0; l < L; ++l) {
                    const float t = std::sqrt(t2[l]);
                    ca[l] = warp::coef_a<float>(t), cb[l] = warp::coef_b<float>(t), cc[l] = warp::coef_c<float>(t);
                    if (any_consistent && any_field)
                        da[l] = warp::coef_da_over_t<float>(t), db[l] = warp::coef_db_over_t<float>(t);
                }
            }
            ca *= wmask, cb *= wmask, cc *= wmask, da *= wmask, db *= wmask;
            bool want_disp = false;
            for (int l = 0; l < L; ++l) want_disp = want_disp || disp[l];
            if (want_disp) {
                const V wux = y4 * y2 - y5 * y1, wuy = y5 * y0 - y3 * y2, wuz = y3 * y1 - y4 * y0;  // w x uL
                const V ux = y0 + ca * wux + cb * (y4 * wuz - y5 * wuy);
                const V uy = y1 + ca * wuy + cb * (y5 * wux - y3 * wuz);
                const V uz = y2 + ca * wuz + cb * (y3 * wuy - y4 * wux);
                const size_t o = 3 * static_cast<size_t>(R.copy_offset + i);
                for (int l = 0; l < L; ++l)
                    if (disp[l]) disp[l][o] = ux[l], disp[l][o + 1] = uy[l], disp[l][o + 2] = uz[l];
            }
            if (!any_field) continue;
            const float mi = static_cast<float>(R.node_mass[i]);
            V fx = ax, fy = ay, fz = az;
            if (spin) {  // - omega x (omega x r), r = X - c per lane
                const Eigen::Vector3d X = a.m->rest_positions[R.nodes[i]];
                V rx, ry, rz;
                for (int l = 0; l < L; ++l)
                    rx[l] = static_cast<float>(X.x() - cx[l]), ry[l] = static_cast<float>(X.y() - cy[l]),
                    rz[l] = static_cast<float>(X.z() - cz[l]);
                const V px = oy * rz - oz * ry, py = oz * rx - ox * rz, pz = ox * ry - oy * rx;
                fx -= oy * pz - oz * py, fy -= oz * px - ox * pz, fz -= ox * py - oy * px;
            }
            fx *= mi, fy *= mi, fz *= mi;
            const V wfx = y4 * fz - y5 * fy, wfy = y5 * fx - y3 * fz, wfz = y3 * fy - y4 * fx;  // w x f
            const V wwfx = y4 * wfz - y5 * wfy, wwfy = y5 * wfx - y3 * wfz, wwfz = y3 * wfy - y4 * wfx;  // w x (w x f)
            // rotated lanes: R(w)^T f = f - c w x f + a w x (w x f) on the Phi rows, nothing on Psi;
            // consistent lanes: W(w)^T f = f - a w x f + b w x (w x f) on Phi, D^T f on Psi.
            const V rot = V{} + 1.0f - cmask;
            const V c1 = rot * cc + cmask * ca, c2 = rot * ca + cmask * cb;
            const V l0 = fx - c1 * wfx + c2 * wwfx;
            const V l1 = fy - c1 * wfy + c2 * wwfy;
            const V l2 = fz - c1 * wfz + c2 * wwfz;
            if (!any_consistent) {
                for (int j = 0; j < k; ++j) {
                    float* aj = acc + static_cast<size_t>(j) * L;
                    storev<V>(aj, loadv<V>(aj) + blk[j] * l0 + blk[s + j] * l1 + blk[2 * s + j] * l2);
                }
                continue;
            }
            // D^T f = a (uL x f) + w (a'/t (w x uL).f + b'/t (w x (w x uL)).f) + b ((w.uL) f + (w.f) uL - 2 (uL.f) w)
            const V wux = y4 * y2 - y5 * y1, wuy = y5 * y0 - y3 * y2, wuz = y3 * y1 - y4 * y0;  // w x uL
            const V wwux = y4 * wuz - y5 * wuy, wwuy = y5 * wux - y3 * wuz, wwuz = y3 * wuy - y4 * wux;
            const V ufx = y1 * fz - y2 * fy, ufy = y2 * fx - y0 * fz, ufz = y0 * fy - y1 * fx;  // uL x f
            const V s1 = da * (wux * fx + wuy * fy + wuz * fz) + db * (wwux * fx + wwuy * fy + wwuz * fz);
            const V wu = y3 * y0 + y4 * y1 + y5 * y2, wf = y3 * fx + y4 * fy + y5 * fz, uf = y0 * fx + y1 * fy + y2 * fz;
            const V h0 = cmask * (ca * ufx + s1 * y3 + cb * (wu * fx + wf * y0 - 2.0f * uf * y3));
            const V h1 = cmask * (ca * ufy + s1 * y4 + cb * (wu * fy + wf * y1 - 2.0f * uf * y4));
            const V h2 = cmask * (ca * ufz + s1 * y5 + cb * (wu * fz + wf * y2 - 2.0f * uf * y5));
            for (int j = 0; j < k; ++j) {
                float* aj = acc + static_cast<size_t>(j) * L;
                storev<V>(aj, loadv<V>(aj) + blk[j] * l0 + blk[s + j] * l1 + blk[2 * s + j] * l2 + blk[3 * s + j] * h0 +
                                  blk[4 * s + j] * h1 + blk[5 * s + j] * h2);
            }
        }
    }
}

void group_baseline(const GroupArgs& a) { group_impl<V8>(a); }
#if HM_X86_DISPATCH
__attribute__((target("avx2,fma"))) void group_avx2(const GroupArgs& a) { group_impl<V8>(a); }
__attribute__((target("avx512f,avx512vl,avx512bw,avx512dq,avx2,fma"))) void group_avx512(const GroupArgs& a) {
    group_impl<V16>(a);
}
#endif

void chunk_baseline(const ChunkArgs& a) { chunk_impl<V8>(a); }
#if HM_X86_DISPATCH
__attribute__((target("avx2,fma"))) void chunk_avx2(const ChunkArgs& a) { chunk_impl<V8>(a); }
__attribute__((target("avx512f,avx512vl,avx512bw,avx512dq,avx2,fma"))) void chunk_avx512(const ChunkArgs& a) {
    chunk_impl<V16>(a);
}
#endif

Simd best_supported() {
#if HM_X86_DISPATCH
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
        __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("fma"))
        return Simd::Avx512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return Simd::Avx2;
#endif
    return Simd::Baseline;
}

Simd initial_path() {
    Simd s = best_supported();
    if (const char* e = std::getenv("HM_SIMD")) {
        Simd cap = s;
        if (std::strcmp(e, "baseline") == 0) cap = Simd::Baseline;
        else if (std::strcmp(e, "avx2") == 0) cap = Simd::Avx2;
        else if (std::strcmp(e, "avx512") == 0) cap = Simd::Avx512;
        s = std::min(s, cap);
    }
    return s;
}

std::atomic<int>& path_slot() {
    static std::atomic<int> p{static_cast<int>(initial_path())};
    return p;
}

int group_lanes() { return static_cast<Simd>(path_slot().load(std::memory_order_relaxed)) == Simd::Avx512 ? 16 : 8; }

void run_group(const GroupArgs& a) {
    switch (static_cast<Simd>(path_slot().load(std::memory_order_relaxed))) {
#if HM_X86_DISPATCH
        case Simd::Avx512: group_avx512(a); return;
        case Simd::Avx2: group_avx2(a); return;
#endif
        default: group_baseline(a); return;
    }
}

void run_chunk(const ChunkArgs& a) {
    switch (static_cast<Simd>(path_slot().load(std::memory_order_relaxed))) {
#if HM_X86_DISPATCH
        case Simd::Avx512: chunk_avx512(a); return;
        case Simd::Avx2: chunk_avx2(a); return;
#endif
        default: chunk_baseline(a); return;
    }
}

// fn(begin, end) over [0, items) on up to `threads` workers (or the engine's parallel_for).
void parallel(int items, int threads, const ParallelFor* pf, const std::function<void(int, int)>& fn) {
    if (items <= 0) return;
    const int T = std::min(threads, items);
    if (T <= 1) return fn(0, items);
    if (pf && *pf) return (*pf)(items, fn);
    std::vector<std::thread> pool;
    const int per = (items + T - 1) / T;
    for (int t = 1; t < T; ++t) {
        const int a = t * per, b = std::min(items, a + per);
        if (a < b) pool.emplace_back(fn, a, b);
    }
    fn(0, std::min(items, per));
    for (auto& th : pool) th.join();
}

}  // namespace

Simd simd_path() { return static_cast<Simd>(path_slot().load()); }

std::string simd_name(Simd s) {
    switch (s) {
        case Simd::Avx512: return "avx512";
        case Simd::Avx2: return "avx2";
        default: return "baseline";
    }
}

Simd set_simd_path(Simd s) {
    const Simd use = std::min(s, best_supported());
    path_slot().store(static_cast<int>(use));
    return use;
}

namespace {

// A batch of count >= kGroupMin bodies: groups of L bodies, the groups split over the workers;
// the node loop is outermost within a worker so the basis streams once per worker.
void batch_region(const Model& m, const RegionModel& R, PassBody* bodies, int count, int threads, const ParallelFor* pf) {
    const int k = R.modes(), n = R.local_nodes();
    const int L = group_lanes();
    const int groups = (count + L - 1) / L;
    std::vector<float> qt(static_cast<size_t>(groups) * k * L, 0.0f), acc(qt.size(), 0.0f);
    for (int b = 0; b < count; ++b)
        for (int j = 0; j < k; ++j)
            qt[(static_cast<size_t>(b / L) * k + j) * L + b % L] = static_cast<float>(bodies[b].q[R.offset + j]);
    const int chunks = (n + kChunk - 1) / kChunk;
    parallel(groups, threads, pf, [&](int g0, int g1) {
        for (int c = 0; c < chunks; ++c) {
            std::fill(acc.begin() + static_cast<ptrdiff_t>(g0) * k * L, acc.begin() + static_cast<ptrdiff_t>(g1) * k * L, 0.0f);
            for (int g = g0; g < g1; ++g)  // one group at a time: its k x L accumulator stays in L1
                run_group({&m, &R, bodies, count, qt.data(), acc.data(), g, g + 1, c * kChunk, std::min(n, (c + 1) * kChunk)});
            for (int b = g0 * L; b < std::min(count, g1 * L); ++b) {  // proj += (double) acc, in chunk order
                if (!bodies[b].field || !bodies[b].projection) continue;
                double* p = bodies[b].projection + R.offset;
                const float* ab = acc.data() + static_cast<size_t>(b / L) * k * L + b % L;
                for (int j = 0; j < k; ++j) p[j] += static_cast<double>(ab[static_cast<size_t>(j) * L]);
            }
        }
    });
}

}  // namespace

void modal_pass(const Model& m, PassBody* bodies, int count, int threads, const ParallelFor* pf) {
    if (count <= 0) return;
    threads = std::max(1, threads);
    for (const auto& R : m.regions) {
        const int k = R.modes(), s = R.basis_stride, n = R.local_nodes();
        if (k == 0 || n == 0) {  // a fully anchored block: no motion, no projection
            for (int b = 0; b < count; ++b)
                if (bodies[b].displacement)
                    std::fill_n(bodies[b].displacement + 3 * static_cast<size_t>(R.copy_offset), 3 * static_cast<size_t>(n), 0.0f);
            continue;
        }
        if (count >= kGroupMin) {
            batch_region(m, R, bodies, count, threads, pf);
            continue;
        }
        std::vector<float> qf(static_cast<size_t>(count) * s, 0.0f);
        for (int b = 0; b < count; ++b)
            for (int j = 0; j < k; ++j) qf[static_cast<size_t>(b) * s + j] = static_cast<float>(bodies[b].q[R.offset + j]);
        const int chunks = (n + kChunk - 1) / kChunk;
        // Parallel work only when it pays for waking the workers (~1e5 multiply-adds).
        const double work = static_cast<double>(count) * n * s * 9.0;
        const int T = (work < 2e5) ? 1 : threads;
        auto add_chunk = [&](const float* acc, int b) {  // proj += (double) acc, in chunk order
            if (!bodies[b].field || !bodies[b].projection) return;
            double* p = bodies[b].projection + R.offset;
            for (int j = 0; j < k; ++j) p[j] += static_cast<double>(acc[j]);
        };
        if (count >= T) {
            // Bodies split over the workers; each streams the basis once for its bodies.
            parallel(count, T, pf, [&](int b0, int b1) {
                std::vector<float> acc(static_cast<size_t>(count) * s);
                for (int c = 0; c < chunks; ++c) {
                    std::fill(acc.begin() + static_cast<ptrdiff_t>(b0) * s, acc.begin() + static_cast<ptrdiff_t>(b1) * s, 0.0f);
                    run_chunk({&m, &R, bodies, qf.data(), acc.data(), b0, b1, c * kChunk, std::min(n, (c + 1) * kChunk)});
                    for (int b = b0; b < b1; ++b) add_chunk(acc.data() + static_cast<size_t>(b) * s, b);
                }
            });
        } else {
            // Few bodies: node chunks split over the workers, partial sums kept per chunk.
            std::vector<float> part(static_cast<size_t>(chunks) * count * s, 0.0f);
            parallel(chunks, T, pf, [&](int c0, int c1) {
                for (int c = c0; c < c1; ++c)
                    run_chunk({&m, &R, bodies, qf.data(), part.data() + static_cast<size_t>(c) * count * s, 0, count,
                               c * kChunk, std::min(n, (c + 1) * kChunk)});
            });
            for (int c = 0; c < chunks; ++c)
                for (int b = 0; b < count; ++b) add_chunk(part.data() + (static_cast<size_t>(c) * count + b) * s, b);
        }
    }
}

}  // namespace hm::cpu
