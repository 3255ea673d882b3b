// hybridmodal — CPU reconstruction backend (the reference for every other backend).
#pragma once
#include <memory>
#include <string>

#include "hybridmodal/backend.hpp"

namespace hm {

/// Creates the CPU backend. `threads` > 1 splits large batches (and one large body's
/// nodes) across threads, through `parallel_for` when given. Positions are computed in
/// float from Model::basis_f (outputs are float anyway; ~1e-7 of the model size from the
/// double path), normals in double from them. It supports the fused force projection
/// (ReconstructBatch::fields): the basis streams once for reconstruction and projection.
std::unique_ptr<ReconstructionBackend> make_cpu_backend(int threads = 1, ParallelFor parallel_for = {});

/// The vector code the CPU basis pass runs on this machine: "avx512", "avx2" (with FMA) or
/// "baseline" (chosen at run time; the environment variable HM_SIMD=baseline|avx2 caps it).
std::string cpu_vector_path();

/// Double-precision reconstruction of one body's tet-node copies: for every
/// region r and local node i, x = X + W(w) Phi_i q (W = I when !warping), in
/// model space. `out` is resized to the total copy count (3 doubles each),
/// indexed by Model::copy_offset(r) + i.
void reconstruct_copies(const Model& model, const double* q, bool warping, std::vector<double>& out);

/// Float variant through Model's interleaved float basis (what the CPU backend renders
/// with). Writes the warped DISPLACEMENT u of each copy (not X + u): callers add the rest
/// position in double, so models far from the origin keep their precision.
void reconstruct_copies_f(const Model& model, const double* q, bool warping, std::vector<float>& out);

}  // namespace hm
