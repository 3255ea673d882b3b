// CPU reconstruction backend: the reference every other backend is tested against.
#include <Eigen/Dense>
#include <algorithm>
#include <thread>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"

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
    for (const auto& R : model.regions) {
        const int k = R.modes();
        const Eigen::VectorXf qr = Eigen::Map<const Eigen::VectorXd>(q + R.offset, k).cast<float>();
        const Eigen::VectorXf y = k ? Eigen::VectorXf(R.basis_f * qr) : Eigen::VectorXf::Zero(6 * R.local_nodes());
        for (int i = 0; i < R.local_nodes(); ++i) {
            const Eigen::Vector3f uL = y.segment<3>(6 * i);
            const Eigen::Vector3f u = warping ? warp::apply_W<float>(y.segment<3>(6 * i + 3), uL) : uL;
            float* o = out.data() + 3 * static_cast<size_t>(R.copy_offset + i);
            o[0] = u.x(), o[1] = u.y(), o[2] = u.z();  // displacement: rest positions are added in double
        }
    }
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
    explicit CpuBackend(int threads) : threads_(std::max(1, threads)) {}
    [[nodiscard]] std::string name() const override { return "cpu"; }

    Status reconstruct(const ReconstructBatch& batch, HostVertices* out) override {
        if (!batch.model) return Status::error("cpu backend: batch has no model");
        if (batch.bodies < 0 || (batch.bodies > 0 && !batch.q)) return Status::error("cpu backend: bad batch");
        const Model& m = *batch.model;
        const int nv = target_vertex_count(m, batch.target);
        HostVertices local;
        HostVertices& o = out ? *out : local;
        o.bodies = batch.bodies;
        o.vertices = nv;
        o.positions.assign(3 * static_cast<size_t>(nv) * batch.bodies, 0.0f);
        o.normals.assign(batch.normals ? 3 * static_cast<size_t>(nv) * batch.bodies : 0, 0.0f);
        auto work = [&](int b0, int b1) {
            std::vector<float> copies;
            std::vector<double> pos;
            for (int b = b0; b < b1; ++b) body(m, batch, b, o, copies, pos);
        };
        if (threads_ > 1 && batch.bodies > 1) {
            std::vector<std::thread> pool;
            const int per = (batch.bodies + threads_ - 1) / threads_;
            for (int t = 0; t < threads_; ++t) {
                const int b0 = t * per, b1 = std::min(batch.bodies, b0 + per);
                if (b0 < b1) pool.emplace_back(work, b0, b1);
            }
            for (auto& th : pool) th.join();
        } else {
            work(0, batch.bodies);
        }
        return Status::ok();
    }

private:
    void body(const Model& m, const ReconstructBatch& batch, int b, HostVertices& o, std::vector<float>& copies,
                     std::vector<double>& pos) {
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
        if (render && batch.path == EmbeddingPath::Direct) {
            for (int v = 0; v < nv; ++v) {
                const Eigen::Vector3d x = direct_vertex(m, emb[v], q, warping);
                pos[3 * v] = x.x(), pos[3 * v + 1] = x.y(), pos[3 * v + 2] = x.z();
            }
        } else {
            // Reuse the node copies when the same state is reconstructed again (e.g. the tet
            // nodes and then the render mesh of one body in one frame).
            if (batch.bodies == 1 && cache_id == m.instance_id && cache_warping == warping &&
                cache_q.size() == static_cast<size_t>(m.total_modes) &&
                std::equal(cache_q.begin(), cache_q.end(), q)) {
                copies = cache_copies;
            } else {
                reconstruct_copies_f(m, q, warping, copies);
                if (batch.bodies == 1) {
                    cache_id = m.instance_id;
                    cache_warping = warping;
                    cache_q.assign(q, q + m.total_modes);
                    cache_copies = copies;
                }
            }
            for (int v = 0; v < nv; ++v) {
                Eigen::Vector3d x = Eigen::Vector3d::Zero();
                for (int j = 0; j < 4; ++j)
                    if (emb[v].weight[j] != 0)
                        x += emb[v].weight[j] *
                             (m.rest_positions[m.regions[m.copy_region[emb[v].copy[j]]].nodes[m.copy_local[emb[v].copy[j]]]] +
                              Eigen::Map<const Eigen::Vector3f>(&copies[3 * emb[v].copy[j]]).cast<double>());
                pos[3 * v] = x.x(), pos[3 * v + 1] = x.y(), pos[3 * v + 2] = x.z();
            }
        }
        float* P = o.positions.data() + 3 * static_cast<size_t>(nv) * b;
        for (int v = 0; v < nv; ++v) {
            const Eigen::Vector3d x = Rw * Eigen::Map<const Eigen::Vector3d>(&pos[3 * v]) + tw;
            P[3 * v] = static_cast<float>(x.x()), P[3 * v + 1] = static_cast<float>(x.y()), P[3 * v + 2] = static_cast<float>(x.z());
        }
        if (!batch.normals) return;
        // Area-weighted vertex normals from the deformed (model-space) triangles, then rotated.
        const auto& tris = render ? m.render.triangles : m.boundary_triangles;
        std::vector<Eigen::Vector3d> acc(nv, Eigen::Vector3d::Zero());
        for (const auto& t : tris) {
            const Eigen::Map<const Eigen::Vector3d> a(&pos[3 * t[0]]), bb(&pos[3 * t[1]]), c(&pos[3 * t[2]]);
            const Eigen::Vector3d n = (bb - a).cross(c - a);  // |n| = 2 area
            acc[t[0]] += n, acc[t[1]] += n, acc[t[2]] += n;
        }
        float* N = o.normals.data() + 3 * static_cast<size_t>(nv) * b;
        for (int v = 0; v < nv; ++v) {
            const double len = acc[v].norm();
            const Eigen::Vector3d n = len > 0 ? Eigen::Vector3d(Rw * (acc[v] / len)) : Eigen::Vector3d::Zero();
            N[3 * v] = static_cast<float>(n.x()), N[3 * v + 1] = static_cast<float>(n.y()), N[3 * v + 2] = static_cast<float>(n.z());
        }
    }
    int threads_;
    // single-body copy cache, keyed by the model's instance id and the state
    uint64_t cache_id = 0;
    bool cache_warping = true;
    std::vector<double> cache_q;
    std::vector<float> cache_copies;
};

}  // namespace

std::unique_ptr<ReconstructionBackend> make_cpu_backend(int threads) { return std::make_unique<CpuBackend>(threads); }

}  // namespace hm
