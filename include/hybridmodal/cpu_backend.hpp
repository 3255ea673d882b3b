// hybridmodal — CPU reconstruction backend (the reference for every other backend).
#pragma once
#include <memory>

#include "hybridmodal/backend.hpp"

namespace hm {

/// Creates the CPU backend. `threads` > 1 splits large batches across threads.
std::unique_ptr<ReconstructionBackend> make_cpu_backend(int threads = 1);

/// Double-precision reconstruction of one body's tet-node copies: for every
/// region r and local node i, x = X + W(w) Phi_i q (W = I when !warping), in
/// model space. `out` is resized to the total copy count (3 doubles each),
/// indexed by Model::copy_offset(r) + i.
void reconstruct_copies(const Model& model, const double* q, bool warping, std::vector<double>& out);

}  // namespace hm
