// Model::finalize — derived data (offsets, node copies, embeddings, the fortified
// boundary-constraint matrix G) and consistency checks of stored data.
#include <Eigen/Dense>
#include <Eigen/SVD>
#include <atomic>
#include <cmath>

#include "hybridmodal/mesh.hpp"
#include "hybridmodal/fem.hpp"
#include "hybridmodal/model.hpp"

namespace hm {

int Model::region_of_node(int node) const {
    if (node < 0 || node >= static_cast<int>(node_copies.size()) || node_copies[node].empty()) return -1;
    return node_copies[node].front().first;
}

int Model::local_index(int region, int node) const {
    if (node < 0 || node >= static_cast<int>(node_copies.size())) return -1;
    for (const auto& [r, l] : node_copies[node])
        if (r == region) return l;
    return -1;
}

namespace {
bool finite(const Eigen::MatrixXd& m) { return m.allFinite(); }
}  // namespace

Eigen::Matrix3d Model::frame_inertia_at(const Eigen::VectorXd& q) const {
    Eigen::Matrix3d I = frame_inertia;
    if (frame_inertia_modes.cols() != q.size() || q.size() == 0) return I;
    const Eigen::Matrix<double, 6, 1> d = frame_inertia_modes * q;
    I(0, 0) += d[0], I(1, 1) += d[1], I(2, 2) += d[2];
    I(0, 1) += d[3], I(1, 0) += d[3];
    I(0, 2) += d[4], I(2, 0) += d[4];
    I(1, 2) += d[5], I(2, 1) += d[5];
    return I;
}

Status Model::finalize() {
    const int n = static_cast<int>(rest_positions.size());
    if (n == 0 || tets.empty() || regions.empty()) return Status::error("model: empty (no nodes, tets or regions)");
    if (tet_region.size() != tets.size()) return Status::error("model: tet_region size mismatch");
    for (const auto& p : rest_positions)
        if (!p.allFinite()) return Status::error("model: non-finite rest position");
    for (size_t e = 0; e < tets.size(); ++e) {
        for (int a = 0; a < 4; ++a)
            if (tets[e][a] < 0 || tets[e][a] >= n) return Status::error("model: tet " + std::to_string(e) + " node index out of range");
        if (tet_region[e] < 0 || tet_region[e] >= static_cast<int>(regions.size()))
            return Status::error("model: tet " + std::to_string(e) + " region index out of range");
    }
    node_copies.assign(n, {});
    copy_region.clear();
    copy_local.clear();
    int off = 0, coff = 0;
    for (size_t r = 0; r < regions.size(); ++r) {
        auto& R = regions[r];
        const int nl = R.local_nodes();
        const int k = R.modes();
        const std::string where = "model: region " + std::to_string(r) + " '" + R.name + "': ";
        if (R.phi.rows() != 3 * nl || R.psi.rows() != 3 * nl || R.phi.cols() != k || R.psi.cols() != k)
            return Status::error(where + "basis size mismatch");
        if (static_cast<int>(R.anchored.size()) != nl || R.node_mass.size() != nl)
            return Status::error(where + "per-node data size mismatch");
        if (!finite(R.phi) || !finite(R.psi) || !R.eigenvalues.allFinite() || !R.node_mass.allFinite())
            return Status::error(where + "non-finite basis data");
        if (R.rigid_modes < 0 || R.rigid_modes > k) return Status::error(where + "bad rigid mode count");
        for (int i = 0; i < nl; ++i) {
            const int g = R.nodes[i];
            if (g < 0 || g >= n) return Status::error(where + "node index out of range");
            if (!node_copies[g].empty() && node_copies[g].back().first == static_cast<int>(r))
                return Status::error(where + "duplicate node");
            node_copies[g].emplace_back(static_cast<int>(r), i);
            copy_region.push_back(static_cast<int>(r));
            copy_local.push_back(i);
        }
        for (int t : R.tets)
            if (t < 0 || t >= static_cast<int>(tets.size())) return Status::error(where + "tet index out of range");
        R.basis_stride = (k + 15) / 16 * 16;
        R.basis_f.assign(static_cast<size_t>(6) * R.basis_stride * nl, 0.0f);
        for (int i = 0; i < nl; ++i)  // k = 0: a fully anchored rigid block (no data)
            for (int c = 0; c < 3; ++c) {
                float* row = R.basis_f.data() + static_cast<size_t>(R.basis_stride) * (6 * i + c);
                for (int j = 0; j < k; ++j) {
                    row[j] = static_cast<float>(R.phi(3 * i + c, j));
                    row[3 * R.basis_stride + j] = static_cast<float>(R.psi(3 * i + c, j));
                }
            }
        R.mass_phi.setZero(k, 3);
        for (int i = 0; i < nl && k > 0; ++i) R.mass_phi += R.node_mass[i] * R.phi.middleRows(3 * i, 3).transpose();
        R.offset = off;
        R.copy_offset = coff;
        off += k;
        coff += nl;
    }
    total_modes = off;
    total_copies = coff;
    for (int i = 0; i < n; ++i)
        if (node_copies[i].empty()) return Status::error("model: node " + std::to_string(i) + " belongs to no region");
    // The nonlinear tier's elements (deformable regions): rest shape gradients, volume, Lame.
    for (size_t r = 0; r < regions.size(); ++r) {
        RegionModel& R = regions[r];
        R.elements.clear();
        if (R.kind != RegionKind::Deformable) continue;
        const auto [lambda, mu] = fem::lame(R.material.E, R.material.nu);
        R.elements.reserve(R.tets.size());
        for (int t : R.tets) {
            TetElement e;
            std::array<Eigen::Vector3d, 4> x;
            for (int a = 0; a < 4; ++a) {
                const int g = tets[static_cast<size_t>(t)][a];
                if (g < 0 || g >= n) return Status::error("model: tet " + std::to_string(t) + " node index out of range");
                int local = -1;
                for (const auto& [cr, l] : node_copies[g])
                    if (cr == static_cast<int>(r)) local = l;
                if (local < 0)
                    return Status::error("model: region '" + R.name + "': tet " + std::to_string(t) + " has a node outside it");
                e.local[a] = local;
                x[a] = rest_positions[g];
            }
            e.volume = std::abs(fem::tet_volume(x));
            if (!(e.volume > 0)) return Status::error("model: region '" + R.name + "': tet " + std::to_string(t) + " is degenerate");
            e.g = fem::shape_gradients(x);
            e.lambda = lambda, e.mu = mu;
            if (!e.g.allFinite()) return Status::error("model: region '" + R.name + "': tet " + std::to_string(t) + " is degenerate");
            R.elements.push_back(e);
        }
    }

    node_embedding.assign(n, {});
    for (int i = 0; i < n; ++i) {
        auto& ev = node_embedding[i];
        const int c = std::min<int>(4, static_cast<int>(node_copies[i].size()));
        ev.region = node_copies[i][0].first;
        ev.tet = -1;
        for (int j = 0; j < 4; ++j) {
            const auto [r, l] = node_copies[i][std::min(j, c - 1)];
            ev.copy[j] = regions[r].copy_offset + l;
            ev.weight[j] = j < c ? 1.0 / c : 0.0;
        }
    }

    // interfaces
    for (size_t f = 0; f < interfaces.size(); ++f) {
        const auto& I = interfaces[f];
        const int nr = static_cast<int>(regions.size());
        const std::string where = "model: interface " + std::to_string(f) + ": ";
        if (I.region_a < 0 || I.region_a >= nr || I.region_b < 0 || I.region_b >= nr || I.region_a == I.region_b)
            return Status::error(where + "bad region index");
        if (I.local_a.size() != I.nodes.size() || I.local_b.size() != I.nodes.size())
            return Status::error(where + "size mismatch");
        for (size_t j = 0; j < I.nodes.size(); ++j) {
            if (I.local_a[j] < 0 || I.local_a[j] >= regions[I.region_a].local_nodes() || I.local_b[j] < 0 ||
                I.local_b[j] >= regions[I.region_b].local_nodes())
                return Status::error(where + "local index out of range");
            if (regions[I.region_a].nodes[I.local_a[j]] != I.nodes[j] || regions[I.region_b].nodes[I.local_b[j]] != I.nodes[j])
                return Status::error(where + "local index does not match node");
        }
        for (int c : I.constrained)
            if (c < 0 || c >= static_cast<int>(I.nodes.size())) return Status::error(where + "constrained index out of range");
    }
    // render embedding
    const int rv = static_cast<int>(render.rest.size());
    if (static_cast<int>(render.embedding.size()) != rv) return Status::error("model: render embedding size mismatch");
    if (!render.node_of_vertex.empty() && static_cast<int>(render.node_of_vertex.size()) != rv)
        return Status::error("model: render node map size mismatch");
    for (const auto& t : render.triangles)
        for (int a = 0; a < 3; ++a)
            if (t[a] < 0 || t[a] >= rv) return Status::error("model: render triangle index out of range");
    for (const auto& ev : render.embedding)
        for (int j = 0; j < 4; ++j)
            if (ev.copy[j] < 0 || ev.copy[j] >= total_copies || !std::isfinite(ev.weight[j]))
                return Status::error("model: render embedding copy out of range");

    // bounding box
    Eigen::Vector3d lo = rest_positions[0], hi = rest_positions[0];
    for (const auto& p : rest_positions) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    bbox_diagonal = (hi - lo).norm();

    // tet-mesh boundary for normals of the tet-node target
    TetMesh tm;
    tm.nodes = rest_positions;
    tm.tets = tets;
    boundary_triangles = boundary_faces(tm);

    // fortified boundary constraints
    int rows = 0;
    for (const auto& I : interfaces) rows += 6 * static_cast<int>(I.constrained.size());
    boundary_G_raw.setZero(rows, total_modes);
    const double L = bbox_diagonal > 0 ? bbox_diagonal : 1.0;  // rotation rows in metres for rank decisions
    int row = 0;
    for (const auto& I : interfaces) {
        const auto& A = regions[I.region_a];
        const auto& B = regions[I.region_b];
        for (int c : I.constrained) {
            const int la = I.local_a[c], lb = I.local_b[c];
            if (A.modes() > 0) {  // a fully anchored block has no columns (and no data)
                boundary_G_raw.block(row, A.offset, 3, A.modes()) = A.phi.middleRows(3 * la, 3);
                boundary_G_raw.block(row + 3, A.offset, 3, A.modes()) = L * A.psi.middleRows(3 * la, 3);
            }
            if (B.modes() > 0) {
                boundary_G_raw.block(row, B.offset, 3, B.modes()) = -B.phi.middleRows(3 * lb, 3);
                boundary_G_raw.block(row + 3, B.offset, 3, B.modes()) = -L * B.psi.middleRows(3 * lb, 3);
            }
            row += 6;
        }
    }
    // Frame mass properties (lumped) and, for a free model, the mean-axis rows.
    floating = true;
    for (const auto& R : regions)
        for (auto a : R.anchored) floating = floating && !a;
    frame_mass = 0;
    frame_com.setZero();
    for (const auto& R : regions)
        for (int i = 0; i < R.local_nodes(); ++i) {
            frame_mass += R.node_mass[i];
            frame_com += R.node_mass[i] * rest_positions[R.nodes[i]];
        }
    if (!(frame_mass > 0)) return Status::error("model: zero total mass");
    frame_com /= frame_mass;
    frame_inertia.setZero();
    for (const auto& R : regions)
        for (int i = 0; i < R.local_nodes(); ++i) {
            const Eigen::Vector3d r = rest_positions[R.nodes[i]] - frame_com;
            frame_inertia += R.node_mass[i] * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
        }
    floating_G.resize(0, total_modes);
    frame_inertia_modes.resize(6, 0);
    if (floating) {
        frame_inertia_modes.setZero(6, total_modes);
        for (const auto& R : regions)
            for (int i = 0; i < R.local_nodes() && R.modes() > 0; ++i) {
                const double mi = R.node_mass[i];
                const Eigen::Vector3d r = rest_positions[R.nodes[i]] - frame_com;
                for (int j = 0; j < R.modes(); ++j) {
                    const Eigen::Vector3d u = R.phi.block<3, 1>(3 * i, j);
                    const double ru = 2 * r.dot(u);
                    auto col = frame_inertia_modes.col(R.offset + j);
                    col[0] += mi * (ru - 2 * r.x() * u.x());
                    col[1] += mi * (ru - 2 * r.y() * u.y());
                    col[2] += mi * (ru - 2 * r.z() * u.z());
                    col[3] -= mi * (r.x() * u.y() + u.x() * r.y());
                    col[4] -= mi * (r.x() * u.z() + u.x() * r.z());
                    col[5] -= mi * (r.y() * u.z() + u.y() * r.z());
                }
            }
        floating_G.setZero(6, total_modes);
        for (const auto& R : regions)
            for (int i = 0; i < R.local_nodes() && R.modes() > 0; ++i) {
                const double mi = R.node_mass[i];
                const Eigen::Vector3d r = rest_positions[R.nodes[i]] - frame_com;
                Eigen::Matrix3d rx;
                rx << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
                const auto phi = R.phi.middleRows(3 * i, 3);
                floating_G.block(0, R.offset, 3, R.modes()) += mi * phi;
                floating_G.block(3, R.offset, 3, R.modes()) += (mi / L) * (rx * phi);
            }
        // scale to the boundary rows' magnitude for a balanced rank decision
        const double fs = floating_G.norm(), bs = boundary_G_raw.rows() ? boundary_G_raw.norm() : fs;
        if (fs > 0) floating_G *= bs / fs;
    }
    boundary_rank = 0;
    boundary_singular_values.resize(0);
    boundary_G.resize(0, total_modes);
    const Eigen::MatrixXd stacked = [&] {
        Eigen::MatrixXd st(boundary_G_raw.rows() + floating_G.rows(), total_modes);
        st << boundary_G_raw, floating_G;
        return st;
    }();
    if (stacked.rows() > 0 && total_modes > 0) {
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(stacked, Eigen::ComputeThinV);
        boundary_singular_values = svd.singularValues();
        const double smax = boundary_singular_values.size() ? boundary_singular_values[0] : 0.0;
        for (int i = 0; i < boundary_singular_values.size(); ++i)
            if (boundary_singular_values[i] > 1e-9 * smax && boundary_singular_values[i] > 0) ++boundary_rank;
        boundary_G = svd.matrixV().leftCols(boundary_rank).transpose();
    }
    static std::atomic<uint64_t> next_id{1};
    instance_id = next_id.fetch_add(1);
    return Status::ok();
}

}  // namespace hm
