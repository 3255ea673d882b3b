// Node-level contact of the full-space reference: unilateral node constraints with Coulomb
// friction and restitution inside CorotationalFem's linearly implicit step, solved by
// projected Gauss-Seidel on the exact Delassus matrix of the step's own factorisation
// (reference.hpp, docs/CONTACT.md "Reference").
#include "reference/reference_contact.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

namespace hm::reference::detail {
namespace {

enum class State : uint8_t { Off, Stick, Slide };

struct NodeContact {
    int node = -1, collider = -1;
    Eigen::Matrix3d B;                             // columns n, t1, t2 (world)
    Eigen::Vector3d vc = Eigen::Vector3d::Zero();  // collider surface velocity [m/s]
    double target = 0;                             // lower bound on the relative normal velocity [m/s]
    double mu = 0;
    State state = State::Off;
};

Eigen::Matrix3d contact_frame(const Eigen::Vector3d& n) {
    int k = 0;  // the axis least aligned with n
    for (int i = 1; i < 3; ++i)
        if (std::abs(n[i]) < std::abs(n[k])) k = i;
    const Eigen::Vector3d t1 = n.cross(Eigen::Vector3d::Unit(k)).normalized();
    Eigen::Matrix3d B;
    B.col(0) = n;
    B.col(1) = t1;
    B.col(2) = n.cross(t1);
    return B;
}

// Swept test of every tested node against every collider not yet paired with it; new
// contacts are appended. v: the velocity the step would end with (3n).
int detect(const ContactStep& s, const std::vector<int32_t>& nodes, const std::vector<Collider>& colliders,
           const Eigen::VectorXd& v, std::set<std::pair<int, int>>& paired, std::vector<NodeContact>& out) {
    const Eigen::VectorXd& x0 = *s.x0;
    int added = 0;
    for (int32_t i : nodes) {
        const Eigen::Vector3d xi = x0.segment<3>(3 * i), vi = v.segment<3>(3 * i);
        for (size_t k = 0; k < colliders.size(); ++k) {
            if (paired.count({i, static_cast<int>(k)})) continue;
            const Collider& col = colliders[k];
            // Relative motion: the collider held at its pose, the node moving by h (v - v_c).
            const Eigen::Vector3d x1 = xi + s.h * (vi - col.velocity_at(xi));
            const SweepQuery sw = col.sweep(xi, x1, s.margin);
            if (!sw.contact || !std::isfinite(sw.at.phi) || !sw.at.normal.allFinite()) continue;
            NodeContact c;
            c.node = i;
            c.collider = static_cast<int>(k);
            c.B = contact_frame(sw.at.normal.normalized());
            c.vc = sw.at.velocity;
            c.mu = col.material().friction;
            const Eigen::Vector3d n = c.B.col(0);
            const double phi0 = n.dot(xi - sw.at.point);  // linear gap at the start [m]
            const double un = n.dot(vi - c.vc);            // approach (< 0) of the step as planned
            c.target = -(phi0 + s.slop) / s.h;             // end gap >= -slop
            const double e = col.material().restitution;
            if (e > 0) {
                const double m = (*s.lumped)[i];
                const double fext = s.f_ext->segment<3>(3 * i).norm();
                const double threshold = std::max(s.restitution_speed, m > 0 ? 2.0 * s.h * fext / m : 0.0);
                if (un < -threshold && phi0 + s.h * un < 0) c.target = std::max(c.target, -e * un);
            }
            paired.insert({i, static_cast<int>(k)});
            out.push_back(c);
            ++added;
        }
    }
    return added;
}

}  // namespace

void solve_node_contacts(const ContactStep& s, const std::vector<int32_t>& nodes,
                         const std::vector<Collider>& colliders, Eigen::VectorXd& v,
                         CorotationalFem::ContactStats& stats) {
    stats = {};
    if (colliders.empty() || nodes.empty() || s.nf == 0) return;
    const std::vector<int>& fod = *s.free_of_dof;
    const Eigen::VectorXd v_star = v;  // the unconstrained step
    std::vector<NodeContact> cs;
    std::set<std::pair<int, int>> paired;
    Eigen::VectorXd lambda;  // 3m contact-frame impulses [N s]
    for (int pass = 0; pass < s.max_passes; ++pass) {
        if (detect(s, nodes, colliders, v, paired, cs) == 0 && pass > 0) break;
        ++stats.passes;
        const int m = static_cast<int>(cs.size());
        if (m == 0) break;
        // J^T (nf x 3m): column 3c + k is direction B_c.col(k) on node c's free DOFs.
        Eigen::MatrixXd JT = Eigen::MatrixXd::Zero(s.nf, 3 * m);
        for (int c = 0; c < m; ++c)
            for (int k = 0; k < 3; ++k)
                for (int d = 0; d < 3; ++d) {
                    const int f = fod[3 * cs[c].node + d];
                    if (f >= 0) JT(f, 3 * c + k) = cs[c].B(d, k);
                }
        const Eigen::MatrixXd Y = s.solve(JT);  // A^-1 J^T: velocity change per unit impulse
        Eigen::MatrixXd W(3 * m, 3 * m);        // Delassus J A^-1 J^T [m/s per N s]
        for (int c = 0; c < m; ++c) {
            Eigen::Matrix3Xd rows = Eigen::Matrix3Xd::Zero(3, 3 * m);
            for (int d = 0; d < 3; ++d) {
                const int f = fod[3 * cs[c].node + d];
                if (f >= 0) rows.row(d) = Y.row(f);
            }
            W.middleRows<3>(3 * c) = cs[c].B.transpose() * rows;
        }
        W = 0.5 * (W + W.transpose()).eval();
        const double reg = 1e-12 * std::max(W.diagonal().cwiseAbs().maxCoeff(), 1e-300);
        Eigen::VectorXd u0(3 * m);  // relative contact-frame velocities of v*
        for (int c = 0; c < m; ++c) u0.segment<3>(3 * c) = cs[c].B.transpose() * (v_star.segment<3>(3 * cs[c].node) - cs[c].vc);
        lambda = Eigen::VectorXd::Zero(3 * m);
        for (int c = 0; c < m; ++c) {
            if (!s.warm) break;
            const auto it = s.warm->find({cs[c].node, cs[c].collider});
            if (it != s.warm->end()) {
                const Eigen::Vector3d w = cs[c].B.transpose() * it->second;  // world impulse -> this frame
                lambda.segment<3>(3 * c) = Eigen::Vector3d(std::max(0.0, w[0]), w[1], w[2]);
                const double lim = cs[c].mu * lambda[3 * c];
                if (lambda.segment<2>(3 * c + 1).norm() > lim)
                    lambda.segment<2>(3 * c + 1) *= lim / lambda.segment<2>(3 * c + 1).norm();
            }
        }
        Eigen::VectorXd u = u0 + W * lambda;
        std::vector<double> tdiag(m);
        for (int c = 0; c < m; ++c) {
            const Eigen::Matrix2d Wt = W.block<2, 2>(3 * c + 1, 3 * c + 1);
            tdiag[c] = std::max(Wt.selfadjointView<Eigen::Lower>().eigenvalues().maxCoeff(), reg);
        }
        bool settled = false;
        for (int it = 0; it < s.max_iterations; ++it) {
            ++stats.iterations;
            double change = 0;  // largest velocity change of a sweep [m/s]
            for (int c = 0; c < m; ++c) {
                const NodeContact& k = cs[c];
                const Eigen::Vector3d old = lambda.segment<3>(3 * c);
                Eigen::Vector3d l = old;
                l[0] = std::max(0.0, old[0] + (k.target - u[3 * c]) / std::max(W(3 * c, 3 * c), reg));
                // u_t after the normal change, then the friction step and the cone.
                const Eigen::Vector2d ut = u.segment<2>(3 * c + 1) + W.block<2, 1>(3 * c + 1, 3 * c) * (l[0] - old[0]);
                Eigen::Vector2d lt = old.tail<2>() - ut / tdiag[c];
                const double lim = k.mu * l[0];
                if (lt.norm() > lim) lt *= lim / lt.norm();
                l.tail<2>() = lt;
                const Eigen::Vector3d d = l - old;
                if (d.squaredNorm() == 0) continue;
                lambda.segment<3>(3 * c) = l;
                u.noalias() += W.middleCols<3>(3 * c) * d;
                change = std::max(change, (W.block<3, 3>(3 * c, 3 * c) * d).cwiseAbs().maxCoeff());
            }
            if (change <= s.velocity_tol) {
                settled = true;
                break;
            }
        }
        for (int c = 0; c < m; ++c) {
            NodeContact& k = cs[c];
            const bool on = lambda[3 * c] > 0;
            const bool slips = u.segment<2>(3 * c + 1).norm() > 1e3 * s.velocity_tol;
            k.state = !on ? State::Off : (slips ? State::Slide : State::Stick);
        }
        stats.converged = stats.converged && settled;
        // v = v* + A^-1 J^T lambda.
        const Eigen::VectorXd dv = Y * lambda;
        v = v_star;
        for (size_t d = 0; d < fod.size(); ++d)
            if (fod[d] >= 0) v[d] += dv[fod[d]];
    }
    stats.candidates = static_cast<int>(cs.size());
    if (s.warm) {  // this step's impulses (world) for the next step's warm start
        s.warm->clear();
        for (size_t c = 0; c < cs.size() && lambda.size() > 0; ++c)
            if (lambda[3 * c] > 0) (*s.warm)[{cs[c].node, cs[c].collider}] = cs[c].B * lambda.segment<3>(3 * c);
    }
    for (size_t c = 0; c < cs.size(); ++c) {
        if (cs[c].state == State::Off || !(lambda.size() > 0) || !(lambda[3 * c] > 0)) continue;
        ++stats.active;
        ++(cs[c].state == State::Stick ? stats.sticking : stats.sliding);
        stats.normal_impulse += lambda[3 * c];
    }
    const Eigen::VectorXd& x0 = *s.x0;
    for (int32_t i : nodes) {
        const Eigen::Vector3d x1 = x0.segment<3>(3 * i) + s.h * v.segment<3>(3 * i);
        for (const auto& col : colliders) {
            const double phi = col.signed_distance(x1);
            if (std::isfinite(phi)) stats.max_penetration = std::max(stats.max_penetration, -phi);
        }
    }
}

}  // namespace hm::reference::detail
