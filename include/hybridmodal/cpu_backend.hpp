// hybridmodal — CPU reconstruction backend (the reference for every other backend).
#pragma once
#include <memory>

#include "hybridmodal/backend.hpp"

namespace hm {

/// Creates the CPU backend. `threads` > 1 splits large batches across threads.
/// Positions are computed in float from Model::basis_f (outputs are float anyway;
/// ~1e-7 of the model size from the double path), normals in double from them.
std::unique_ptr<ReconstructionBackend> make_cpu_backend(int threads = 1);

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
