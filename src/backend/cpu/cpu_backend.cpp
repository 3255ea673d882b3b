// CPU reconstruction backend: the reference every other backend is tested against.
#include <Eigen/Dense>
#include <algorithm>
#include <functional>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "backend/cpu/modal_pass.hpp"
#include "backend/cpu/worker_pool.hpp"

namespace hm {

int target_vertex_count(const Model& model, ReconstructTarget target) {
    return target == ReconstructTarget::TetNodes ? static_cast<int>(model.rest_positions.size())
                                                 : static_cast<int>(model.render.rest.size());
}

void reconstruct_copies(const Model& model, const double* q, bool warping, std::vector<double>& out) {
    out.resize(3 * static_cast<size_t>(model.total_copies));
    for (const auto& R : model.regions) {
        const int k = R.modes();
        const Eigen::Map<const Eigen::VectorXd> qr(q + R.offset, k);
        // u_L = Phi q and w = Psi q for all nodes at once (two GEMVs).
        const Eigen::VectorXd uL = k ? Eigen::VectorXd(R.phi * qr) : Eigen::VectorXd::Zero(R.phi.rows());
        const Eigen::VectorXd w = (k && warping) ? Eigen::VectorXd(R.psi * qr) : Eigen::VectorXd::Zero(R.psi.rows());
        for (int i = 0; i < R.local_nodes(); ++i) {
            const Eigen::Vector3d u = warping ? warp::apply_W<double>(w.segment<3>(3 * i), uL.segment<3>(3 * i))
                                              : Eigen::Vector3d(uL.segment<3>(3 * i));
            const Eigen::Vector3d x = model.rest_positions[R.nodes[i]] + u;
            double* o = out.data() + 3 * static_cast<size_t>(R.copy_offset + i);
            o[0] = x.x();
            o[1] = x.y();
            o[2] = x.z();
        }
    }
}

void reconstruct_copies_f(const Model& model, const double* q, bool warping, std::vector<float>& out) {
    out.resize(3 * static_cast<size_t>(model.total_copies));
    cpu::PassBody b;
    b.q = q;
    b.warping = warping;
    b.displacement = out.data();
    cpu::modal_pass(model, &b, 1, 1, nullptr);
}

namespace {

// Direct path for one render vertex: interpolate w and u_L, then warp.
Eigen::Vector3d direct_vertex(const Model& model, const EmbeddedVertex& ev, const double* q, bool warping) {
    Eigen::Vector3d X = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero(), u = Eigen::Vector3d::Zero();
    for (int j = 0; j < 4; ++j) {
        if (ev.weight[j] == 0) continue;
        const int c = ev.copy[j];
        const auto& R = model.regions[model.copy_region[c]];
        const int l = model.copy_local[c];
        const Eigen::Map<const Eigen::VectorXd> qr(q + R.offset, R.modes());
        X += ev.weight[j] * model.rest_positions[R.nodes[l]];
        if (R.modes() == 0) continue;
        u += ev.weight[j] * (R.phi.middleRows<3>(3 * l) * qr);
        if (warping) w += ev.weight[j] * (R.psi.middleRows<3>(3 * l) * qr);
    }
    return X + (warping ? warp::apply_W<double>(w, u) : u);
}

class CpuBackend final : public ReconstructionBackend {
public:
    CpuBackend(int threads, ParallelFor pf) : threads_(std::clamp(threads, 1, cpu::WorkerPool::kMaxThreads)), pf_(std::move(pf)) {
        if (!pf_ && threads_ > 1) {  // no engine task system: a persistent pool (no thread start per frame)
            pool_ = std::make_unique<cpu::WorkerPool>(threads_);
            threads_ = pool_->threads();
            pf_ = pool_->as_parallel_for();
        }
    }
    [[nodiscard]] std::string name() const override { return "cpu"; }
    [[nodiscard]] bool supports_projection() const override { return true; }

    Status reconstruct(const ReconstructBatch& batch, HostVertices* out) override {
        if (!batch.model) return Status::error("cpu backend: batch has no model");
        if (batch.bodies < 0 || (batch.bodies > 0 && !batch.q)) return Status::error("cpu backend: bad batch");
        const Model& m = *batch.model;
        const int nb = batch.bodies;
        const int nv = target_vertex_count(m, batch.target);
        HostVertices local;
        HostVertices& o = out ? *out : local;
        o.bodies = nb;
        o.vertices = nv;
        o.positions.assign(3 * static_cast<size_t>(nv) * nb, 0.0f);
        o.normals.assign(batch.normals ? 3 * static_cast<size_t>(nv) * nb : 0, 0.0f);
        const bool direct = batch.target == ReconstructTarget::Render && batch.path == EmbeddingPath::Direct;
        const bool project = batch.fields && batch.projections;
        const size_t nc = 3 * static_cast<size_t>(m.total_copies);
        // 1. One fused pass over the basis for the whole batch: every body's node copies
        //    (unless the direct path reconstructs per vertex) and the requested projections.
        const bool reuse = !direct && !project && nb == 1 && cache_id == m.instance_id &&
                           cache_warping == (!batch.warping || batch.warping[0] != 0) &&
                           cache_q.size() == static_cast<size_t>(m.total_modes) &&
                           std::equal(cache_q.begin(), cache_q.end(), batch.q);
        if (!reuse && (!direct || project)) {
            copies_.resize(direct ? 0 : nc * nb);
            std::vector<cpu::PassBody> pb(nb);
            for (int b = 0; b < nb; ++b) {
                pb[b].q = batch.q + static_cast<size_t>(b) * m.total_modes;
                pb[b].warping = batch.warping ? batch.warping[b] != 0 : true;
                pb[b].displacement = direct ? nullptr : copies_.data() + nc * b;
                if (project) {
                    double* P = batch.projections + static_cast<size_t>(b) * m.total_modes;
                    std::fill_n(P, m.total_modes, 0.0);
                    pb[b].field = batch.fields[b];
                    pb[b].projection = batch.fields[b] ? P : nullptr;
                }
            }
            cpu::modal_pass(m, pb.data(), nb, threads_, pf_ ? &pf_ : nullptr);
            if (nb == 1 && !direct) {
                cache_id = m.instance_id;
                cache_warping = pb[0].warping;
                cache_q.assign(batch.q, batch.q + m.total_modes);
            } else {
                cache_id = 0;
            }
        }
        // 2. Per body: gather the vertices, transform, normals (bodies split over the threads).
        const bool render = batch.target == ReconstructTarget::Render;
        const Adjacency& adj = adjacency(m, render);
        // One large body: its vertices (and triangles) are split over the threads as well.
        const int inner = (nb == 1 && nv >= 12000) ? threads_ : 1;  // measured: below, the wake-ups cost more than they save
        auto work = [&](int b0, int b1) {
            std::vector<double> pos, face;
            for (int b = b0; b < b1; ++b)
                body(m, batch, b, o, direct ? nullptr : copies_.data() + nc * b, adj, inner, pos, face);
        };
        // pf_ is the engine's parallel_for or the backend's pool whenever threads_ > 1
        if (pf_ && nb > 1) {
            pf_(nb, work);
        } else {
            work(0, nb);
        }
        return Status::ok();
    }

private:
    // Each render (or tet-boundary) vertex's triangles, ascending: the normals sum them in the
    // order a serial loop over the triangles would, for any split over threads.
    struct Adjacency {
        std::vector<int32_t> off, tri;
    };
    const Adjacency& adjacency(const Model& m, bool render) {
        const uint64_t key = (m.instance_id << 1) | (render ? 1u : 0u);
        for (const auto& [k, a] : adj_)
            if (k == key) return a;
        const auto& tris = render ? m.render.triangles : m.boundary_triangles;
        const size_t nv = render ? m.render.embedding.size() : m.node_embedding.size();
        Adjacency a;
        a.off.assign(nv + 1, 0);
        for (const auto& t : tris)
            for (int c = 0; c < 3; ++c) ++a.off[t[c] + 1];
        for (size_t v = 0; v < nv; ++v) a.off[v + 1] += a.off[v];
        a.tri.resize(a.off[nv]);
        std::vector<int32_t> cur(a.off.begin(), a.off.end() - 1);
        for (size_t t = 0; t < tris.size(); ++t)
            for (int c = 0; c < 3; ++c) a.tri[cur[tris[t][c]]++] = static_cast<int32_t>(t);
        if (adj_.size() >= 8) adj_.erase(adj_.begin());  // a few models at a time
        adj_.emplace_back(key, std::move(a));
        return adj_.back().second;
    }

    // fn(begin, end) over [0, count): on the workers of pf_ when threads > 1, else serially.
    void split(int count, int threads, const std::function<void(int, int)>& fn) {
        if (threads <= 1 || count < 2 || !pf_) return fn(0, count);
        pf_(count, fn);
    }

    void body(const Model& m, const ReconstructBatch& batch, int b, HostVertices& o, const float* copies,
              const Adjacency& adj, int inner, std::vector<double>& pos, std::vector<double>& face) {
        const double* q = batch.q + static_cast<size_t>(b) * m.total_modes;
        const bool warping = batch.warping ? batch.warping[b] != 0 : true;
        Eigen::Matrix3d Rw = Eigen::Matrix3d::Identity();
        Eigen::Vector3d tw = Eigen::Vector3d::Zero();
        if (batch.transforms) {
            const double* T = batch.transforms + 12 * static_cast<size_t>(b);
            Rw << T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10];
            tw << T[3], T[7], T[11];
        }
        const bool render = batch.target == ReconstructTarget::Render;
        const auto& emb = render ? m.render.embedding : m.node_embedding;
        const int nv = static_cast<int>(emb.size());
        pos.resize(3 * static_cast<size_t>(nv));
        float* P = o.positions.data() + 3 * static_cast<size_t>(nv) * b;
        // Model-space positions (kept for the normals), then world space into the output.
        split(nv, inner, [&](int v0, int v1) {
            for (int v = v0; v < v1; ++v) {
                Eigen::Vector3d x = Eigen::Vector3d::Zero();
                if (!copies) {
                    x = direct_vertex(m, emb[v], q, warping);
                } else {
                    for (int j = 0; j < 4; ++j)
                        if (emb[v].weight[j] != 0)
                            x += emb[v].weight[j] *
                                 (m.rest_positions[m.regions[m.copy_region[emb[v].copy[j]]].nodes[m.copy_local[emb[v].copy[j]]]] +
                                  Eigen::Map<const Eigen::Vector3f>(&copies[3 * emb[v].copy[j]]).cast<double>());
                }
                pos[3 * v] = x.x(), pos[3 * v + 1] = x.y(), pos[3 * v + 2] = x.z();
                const Eigen::Vector3d y = Rw * x + tw;
                P[3 * v] = static_cast<float>(y.x()), P[3 * v + 1] = static_cast<float>(y.y()), P[3 * v + 2] = static_cast<float>(y.z());
            }
        });
        if (!batch.normals) return;
        // Area-weighted vertex normals from the deformed (model-space) triangles, then rotated.
        const auto& tris = render ? m.render.triangles : m.boundary_triangles;
        const int nt = static_cast<int>(tris.size());
        face.resize(3 * static_cast<size_t>(nt));
        split(nt, inner, [&](int t0, int t1) {
            for (int t = t0; t < t1; ++t) {
                const auto& T = tris[t];
                const Eigen::Map<const Eigen::Vector3d> a(&pos[3 * T[0]]), bb(&pos[3 * T[1]]), c(&pos[3 * T[2]]);
                Eigen::Map<Eigen::Vector3d> f(&face[3 * static_cast<size_t>(t)]);
                f = (bb - a).cross(c - a);  // |n| = 2 area
            }
        });
        float* N = o.normals.data() + 3 * static_cast<size_t>(nv) * b;
        split(nv, inner, [&](int v0, int v1) {
            for (int v = v0; v < v1; ++v) {
                Eigen::Vector3d acc = Eigen::Vector3d::Zero();
                for (int32_t e = adj.off[v]; e < adj.off[v + 1]; ++e) acc += Eigen::Map<const Eigen::Vector3d>(&face[3 * static_cast<size_t>(adj.tri[e])]);
                const double len = acc.norm();
                const Eigen::Vector3d n = len > 0 ? Eigen::Vector3d(Rw * (acc / len)) : Eigen::Vector3d::Zero();
                N[3 * v] = static_cast<float>(n.x()), N[3 * v + 1] = static_cast<float>(n.y()), N[3 * v + 2] = static_cast<float>(n.z());
            }
        });
    }
    int threads_;
    std::unique_ptr<cpu::WorkerPool> pool_;  // before pf_'s users; pf_ may point into it
    ParallelFor pf_;
    std::vector<std::pair<uint64_t, Adjacency>> adj_;
    std::vector<float> copies_;  // the last pass's node-copy displacements, bodies x 3 x total_copies
    // which single-body state copies_ holds (keyed by the model's instance id and q)
    uint64_t cache_id = 0;
    bool cache_warping = true;
    std::vector<double> cache_q;
};

}  // namespace

std::string cpu_vector_path() { return cpu::simd_name(cpu::simd_path()); }

std::unique_ptr<ReconstructionBackend> make_cpu_backend(int threads, ParallelFor parallel_for) {
    return std::make_unique<CpuBackend>(threads, std::move(parallel_for));
}

}  // namespace hm
