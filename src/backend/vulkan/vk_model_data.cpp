// hybridmodal — host-side packing of a Model into the GPU layouts of
// shaders/hm_layout.glsl: node copies + basis (vertex- or mode-major),
// per-target embeddings, triangle adjacency (CSR) and rest normals.
#include "backend/vulkan/vk_model_data.hpp"

#include <Eigen/Geometry>

namespace hm::vk {

Eigen::Vector3d model_centre(const Model& m) {
    if (m.rest_positions.empty()) return Eigen::Vector3d::Zero();
    Eigen::Vector3d lo = m.rest_positions[0], hi = m.rest_positions[0];
    for (const auto& p : m.rest_positions) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    return 0.5 * (lo + hi);
}

Status pack_copies(const Model& m, bool mode_major, const Eigen::Vector3d& centre, std::vector<GpuCopy>& copies,
                   std::vector<float>& basis) {
    copies.assign(static_cast<size_t>(m.total_copies), GpuCopy{});
    size_t floats = 0;
    for (const auto& R : m.regions) floats += 6ull * static_cast<size_t>(R.local_nodes()) * R.modes();
    if (floats >= (1ull << 32)) return Status::error("vulkan backend: basis too large for 32-bit addressing");
    basis.assign(floats, 0.0f);
    size_t base = 0;
    for (const auto& R : m.regions) {
        const int n = R.local_nodes(), k = R.modes();
        for (int i = 0; i < n; ++i) {
            const int c = R.copy_offset + i;
            if (c < 0 || c >= m.total_copies) return Status::error("vulkan backend: copy index out of range (model not finalized?)");
            GpuCopy& g = copies[c];
            const Eigen::Vector3d X = m.rest_positions[R.nodes[i]] - centre;
            g.rest[0] = static_cast<float>(X.x());
            g.rest[1] = static_cast<float>(X.y());
            g.rest[2] = static_cast<float>(X.z());
            g.rest[3] = 0.0f;
            const size_t addr = mode_major ? base + 6ull * i : base + 6ull * i * k;
            g.info[0] = static_cast<uint32_t>(addr);
            g.info[1] = static_cast<uint32_t>(k);
            g.info[2] = static_cast<uint32_t>(R.offset);
            g.info[3] = static_cast<uint32_t>(mode_major ? 6ull * n : 6ull);
            for (int j = 0; j < k; ++j) {
                float* dst = basis.data() + addr + static_cast<size_t>(j) * g.info[3];
                for (int a = 0; a < 3; ++a) {
                    dst[a] = static_cast<float>(R.phi(3 * i + a, j));
                    dst[3 + a] = static_cast<float>(R.psi(3 * i + a, j));
                }
            }
        }
        base += 6ull * static_cast<size_t>(n) * k;
    }
    return Status::ok();
}

const std::vector<EmbeddedVertex>& target_embedding(const Model& m, ReconstructTarget t) {
    return t == ReconstructTarget::Render ? m.render.embedding : m.node_embedding;
}

const std::vector<std::array<int32_t, 3>>& target_triangles(const Model& m, ReconstructTarget t) {
    return t == ReconstructTarget::Render ? m.render.triangles : m.boundary_triangles;
}

Status pack_target(const Model& m, ReconstructTarget t, const Eigen::Vector3d& centre, TargetData& out) {
    const auto& emb = target_embedding(m, t);
    const auto& tris = target_triangles(m, t);
    const int nv = static_cast<int>(emb.size());
    out.embed.assign(static_cast<size_t>(nv), GpuEmbed{});
    for (int v = 0; v < nv; ++v) {
        double sum = 0;
        for (int j = 0; j < 4; ++j) {
            const int c = emb[v].copy[j];
            if (c < 0 || c >= m.total_copies) return Status::error("vulkan backend: embedding copy out of range");
            out.embed[v].copy[j] = c;
            out.embed[v].weight[j] = static_cast<float>(emb[v].weight[j]);
            sum += emb[v].weight[j];
        }
        const Eigen::Vector3d off = (sum - 1.0) * centre;
        for (int a = 0; a < 3; ++a) out.embed[v].offset[a] = static_cast<float>(off[a]);
        out.embed[v].offset[3] = 0.0f;
    }
    // CSR of the triangles around each vertex: (next, prev) corners in winding order,
    // so (x_next - x) x (x_prev - x) is the triangle's (b - a) x (c - a) for any corner.
    out.adj_off.assign(static_cast<size_t>(nv) + 1, 0u);
    for (const auto& tr : tris)
        for (int a = 0; a < 3; ++a) {
            if (tr[a] < 0 || tr[a] >= nv) return Status::error("vulkan backend: triangle index out of range");
            ++out.adj_off[tr[a] + 1];
        }
    for (int v = 0; v < nv; ++v) out.adj_off[v + 1] += out.adj_off[v];
    out.adj.assign(2ull * out.adj_off[nv], 0);
    std::vector<uint32_t> fill(out.adj_off.begin(), out.adj_off.end() - 1);
    for (const auto& tr : tris)
        for (int a = 0; a < 3; ++a) {
            const uint32_t k = fill[tr[a]]++;
            out.adj[2 * k] = tr[(a + 1) % 3];
            out.adj[2 * k + 1] = tr[(a + 2) % 3];
        }
    // rest normals (for the rotate-rest-normals mode): area-weighted at q = 0
    std::vector<Eigen::Vector3d> x0(static_cast<size_t>(nv), Eigen::Vector3d::Zero());
    for (int v = 0; v < nv; ++v)
        for (int j = 0; j < 4; ++j) {
            const int c = emb[v].copy[j];
            const auto& R = m.regions[m.copy_region[c]];
            x0[v] += emb[v].weight[j] * (m.rest_positions[R.nodes[m.copy_local[c]]] - centre);
        }
    std::vector<Eigen::Vector3d> acc(static_cast<size_t>(nv), Eigen::Vector3d::Zero());
    for (const auto& tr : tris) {
        const Eigen::Vector3d n = (x0[tr[1]] - x0[tr[0]]).cross(x0[tr[2]] - x0[tr[0]]);
        for (int a = 0; a < 3; ++a) acc[tr[a]] += n;
    }
    out.rest_normals.assign(4ull * nv, 0.0f);
    for (int v = 0; v < nv; ++v) {
        const double len = acc[v].norm();
        if (len > 0)
            for (int a = 0; a < 3; ++a) out.rest_normals[4 * v + a] = static_cast<float>(acc[v][a] / len);
    }
    out.vertices = nv;
    return Status::ok();
}

void pack_bodies(const ReconstructBatch& batch, const Eigen::Vector3d& centre, std::vector<GpuBody>& bodies) {
    bodies.resize(static_cast<size_t>(batch.bodies));
    for (int b = 0; b < batch.bodies; ++b) {
        Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
        Eigen::Vector3d t = Eigen::Vector3d::Zero();
        if (batch.transforms) {
            const double* T = batch.transforms + 12 * static_cast<size_t>(b);
            R << T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10];
            t << T[3], T[7], T[11];
        }
        const Eigen::Vector3d tc = R * centre + t;  // world = R (x' + c) + t = R x' + (R c + t)
        GpuBody& g = bodies[b];
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) g.rows[r][c] = static_cast<float>(R(r, c));
            g.rows[r][3] = static_cast<float>(tc[r]);
        }
        g.misc[0] = batch.warping ? (batch.warping[b] != 0 ? 1u : 0u) : 1u;
        g.misc[1] = g.misc[2] = g.misc[3] = 0u;
    }
}

}  // namespace hm::vk
