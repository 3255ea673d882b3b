// The fused per-node pass over a model's float basis (Model's node-major basis_f):
// for every node copy it reads the node's 6 x k block once and, for any number of
// bodies of the model, computes the warped displacement u = W(w) Phi_i q (w = Psi_i q)
// and/or accumulates the exact warped force projection f += Phi_i^T R(w)^T f_i of a
// uniform body-force field. The CPU backend reconstructs through it (and hands the
// projection of the next step's field to the runtime), and the step projects with it
// when no reconstruction preceded. Internal (not installed).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "hybridmodal/backend.hpp"

namespace hm::cpu {

/// One body's batch entry.
struct PassBody {
    const double* q = nullptr;       ///< model.total_modes
    bool warping = true;             ///< W(w), R(w) applied (false: linear)
    /// Projection of the field f_i = m_i (a - omega x (omega x (X_i - center))) [N] at
    /// every node copy (model axes): `projection` (model.total_modes) is ADDED to.
    /// nullptr: no projection.
    const ForceField* field = nullptr;
    double* projection = nullptr;
    /// Model-space displacement of every copy (3 floats per copy, copy order). nullptr: none.
    float* displacement = nullptr;
};

/// Runs the pass for `count` bodies of `model`, splitting the work over `threads`
/// (through `pf` when given). The result does not depend on the thread count: the
/// projection is summed per fixed chunk of nodes (float) and the chunks in order (double).
void modal_pass(const Model& model, PassBody* bodies, int count, int threads, const ParallelFor* pf);

/// Which vector code the pass runs: chosen once from the CPU (AVX-512, AVX2+FMA, or the
/// x86-64/portable baseline); the environment variable HM_SIMD=baseline|avx2|avx512 caps it.
enum class Simd : uint8_t { Baseline = 0, Avx2 = 1, Avx512 = 2 };
[[nodiscard]] Simd simd_path();
[[nodiscard]] std::string simd_name(Simd s);
/// Forces a path (capped at what the CPU supports); returns the one now in use. For tests and benches.
Simd set_simd_path(Simd s);

}  // namespace hm::cpu
