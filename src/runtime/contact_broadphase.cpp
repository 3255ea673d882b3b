// Contact broadphase (see contact_broadphase.hpp).
#include "runtime/contact_broadphase.hpp"

#include "hybridmodal/warping.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <tuple>

namespace hm::rt {
namespace {

// Cells per bounding-box diagonal of the grid that groups samples: ~10^2 clusters on a surface.
constexpr double kCellsPerDiagonal = 12.0;

}  // namespace

SampleCopies copies_of(const EmbeddedVertex& e) {
    SampleCopies c;
    for (int j = 0; j < 4; ++j)
        if (e.weight[j] != 0) c.emplace_back(e.copy[j], e.weight[j]);
    return c;
}

ContactSampling build_contact_sampling(const Model& m, bool render_surface) {
    ContactSampling s;
    s.built = true;
    if (render_surface && !m.render.embedding.empty()) {
        for (const auto& e : m.render.embedding) s.samples.push_back(copies_of(e));
    } else {
        std::set<int> nodes;
        for (const auto& t : m.boundary_triangles)
            for (int v : t) nodes.insert(v);
        for (int v : nodes) s.samples.push_back(copies_of(m.node_embedding[v]));
    }
    // Rest point of every sample, and its copies' rows gathered.
    std::vector<Eigen::Vector3d> rest(s.samples.size(), Eigen::Vector3d::Zero());
    s.rows.resize(s.samples.size());
    s.gain.resize(s.samples.size());
    for (size_t i = 0; i < s.samples.size(); ++i)
        for (const auto& [copy, w] : s.samples[i]) {
            const int r = m.copy_region[copy], l = m.copy_local[copy];
            const auto& R = m.regions[static_cast<size_t>(r)];
            ContactSampling::CopyRows c;
            c.region = r;
            c.weight = w;
            c.rest = m.rest_positions[static_cast<size_t>(R.nodes[static_cast<size_t>(l)])];
            c.rows.resize(6, R.modes());
            if (R.modes()) c.rows.topRows(3) = R.phi.middleRows(3 * l, 3), c.rows.bottomRows(3) = R.psi.middleRows(3 * l, 3);
            rest[i] += w * c.rest;
            if (R.modes()) {
                const Eigen::Matrix3d gram = c.rows.topRows(3) * c.rows.topRows(3).transpose();
                const double sigma = std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(gram, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff()));
                auto& g = s.gain[i];
                auto it = std::find_if(g.begin(), g.end(), [&](const auto& e) { return e.first == r; });
                if (it == g.end()) g.emplace_back(r, 0.0), it = g.end() - 1;
                it->second += std::abs(w) * sigma;
            }
            s.rows[i].push_back(std::move(c));
        }
    s.rest = rest;
    const double diag = m.bbox_diagonal > 0 ? m.bbox_diagonal : 1.0;
    const double cell = diag / kCellsPerDiagonal;
    std::map<std::tuple<long, long, long>, int> index;
    for (size_t i = 0; i < rest.size(); ++i) {
        const auto key = std::make_tuple(static_cast<long>(std::floor(rest[i].x() / cell)),
                                         static_cast<long>(std::floor(rest[i].y() / cell)),
                                         static_cast<long>(std::floor(rest[i].z() / cell)));
        auto [it, added] = index.emplace(key, static_cast<int>(s.clusters.size()));
        if (added) s.clusters.emplace_back();
        s.clusters[static_cast<size_t>(it->second)].members.push_back(static_cast<int>(i));
    }
    for (auto& c : s.clusters) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (int i : c.members) sum += rest[static_cast<size_t>(i)];
        c.center = sum / static_cast<double>(c.members.size());
        c.reach = Eigen::VectorXd::Zero(m.total_modes);
        for (int i : c.members) {
            c.radius = std::max(c.radius, (rest[static_cast<size_t>(i)] - c.center).norm());
            Eigen::VectorXd own = Eigen::VectorXd::Zero(m.total_modes);
            for (const auto& cr : s.rows[static_cast<size_t>(i)]) {
                const auto& R = m.regions[static_cast<size_t>(cr.region)];
                if (R.modes()) own.segment(R.offset, R.modes()) += std::abs(cr.weight) * cr.rows.topRows(3).colwise().norm().transpose();
            }
            c.reach = c.reach.cwiseMax(own);
        }
    }
    return s;
}

double cluster_reach(const SampleCluster& c, const Eigen::VectorXd& abs_q) {
    // Rounding: the bound is rigorous in exact arithmetic; keep a relative safety of 1e-9.
    return c.reach.dot(abs_q) * (1 + 1e-9);
}

double sample_reach(const ContactSampling& s, int k, const std::vector<double>& region_norm) {
    double r = 0;
    for (const auto& [region, g] : s.gain[static_cast<size_t>(k)]) r += g * region_norm[static_cast<size_t>(region)];
    return r * (1 + 1e-9) + 1e-12 * s.rest[static_cast<size_t>(k)].norm();  // (rounding of the eigenvalue and the norms)
}

Eigen::Vector3d sample_position(const ContactSampling& s, const Model& m, int k, const double* q, bool warping) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (const auto& c : s.rows[static_cast<size_t>(k)]) {
        const auto& R = m.regions[static_cast<size_t>(c.region)];
        Eigen::Vector3d p = c.rest;
        if (R.modes()) {
            const Eigen::Map<const Eigen::VectorXd> qr(q + R.offset, R.modes());
            Eigen::Vector3d uL;  // (three dot products of contiguous rows: no general product for 3 x k)
            for (int d = 0; d < 3; ++d) uL[d] = c.rows.row(d).dot(qr);
            if (warping) {
                Eigen::Vector3d w;
                for (int d = 0; d < 3; ++d) w[d] = c.rows.row(3 + d).dot(qr);
                p += warp::apply_W<double>(w, uL);
            } else {
                p += uL;
            }
        }
        x += c.weight * p;
    }
    return x;
}

}  // namespace hm::rt
