// Node-level contact of the full-space reference: unilateral node constraints with Coulomb
// friction and restitution inside CorotationalFem's linearly implicit step, solved by
// projected Gauss-Seidel on the exact Delassus matrix of the step's own factorisation
// (reference.hpp, docs/CONTACT.md "Reference").
#include "reference/reference_contact.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <utility>

namespace hm::reference::detail {
namespace {

enum class State : uint8_t { Off, Stick, Slide };

struct NodeContact {
    int node = -1, collider = -1;                  // collider: colliders.size() + b for body b
    std::array<int, 3> tri{-1, -1, -1};            // body-body: the other body's triangle nodes
    Eigen::Vector3d w = Eigen::Vector3d::Zero();   // ... and the contact point's barycentric weights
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

// The contact point's velocity relative to what it touches (world): the node's minus the
// collider surface's, or minus the other body's point (its triangle nodes' velocities weighted).
Eigen::Vector3d relative(const NodeContact& c, const Eigen::VectorXd& v) {
    Eigen::Vector3d r = v.segment<3>(3 * c.node) - c.vc;
    for (int j = 0; j < 3; ++j)
        if (c.tri[j] >= 0) r -= c.w[j] * v.segment<3>(3 * c.tri[j]);
    return r;
}

// Closest point of triangle (a, b, c) to p, as barycentric weights (Ericson, Real-Time
// Collision Detection, 5.1.5).
Eigen::Vector3d closest_weights(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                const Eigen::Vector3d& c) {
    const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        const double t = d1 / (d1 - d3);
        return {1 - t, t, 0};
    }
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        const double t = d2 / (d2 - d6);
        return {1 - t, 0, t};
    }
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        const double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return {0, 1 - t, t};
    }
    const double den = 1.0 / (va + vb + vc);
    return {1 - (vb + vc) * den, vb * den, vc * den};
}

// The nearest boundary triangle of one body to point x (positions y): its nodes, the weights of
// the closest point, its outward normal and the signed distance along it. Among triangles at
// the same distance (a point over an edge or a corner) the one whose face normal points most
// towards x wins, so a node over the top face of a box is measured along the top face's normal.
struct SurfaceHit {
    bool found = false;
    std::array<int, 3> tri{-1, -1, -1};
    Eigen::Vector3d w = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero(), p = Eigen::Vector3d::Zero();
    double dist = 1e300, phi = 1e300;
};
SurfaceHit face_hit(const Eigen::Vector3d& x, const Eigen::VectorXd& y, const std::array<int32_t, 3>& f) {
    SurfaceHit h;
    const Eigen::Vector3d a = y.segment<3>(3 * f[0]), b = y.segment<3>(3 * f[1]), c = y.segment<3>(3 * f[2]);
    const Eigen::Vector3d nn = (b - a).cross(c - a);
    if (!(nn.norm() > 0)) return h;
    h.found = true;
    h.tri = {f[0], f[1], f[2]};
    h.w = closest_weights(x, a, b, c);
    h.p = h.w[0] * a + h.w[1] * b + h.w[2] * c;
    h.dist = (x - h.p).norm();
    h.n = nn.normalized();
    h.phi = h.n.dot(x - h.p);
    return h;
}
SurfaceHit nearest_face(const Eigen::Vector3d& x, const Eigen::VectorXd& y,
                        const std::vector<std::array<int32_t, 3>>& faces, double tie) {
    SurfaceHit best;
    for (const auto& f : faces) {
        const SurfaceHit h = face_hit(x, y, f);
        if (!h.found) continue;
        if (h.dist < best.dist - tie || (h.dist <= best.dist + tie && h.phi > best.phi)) {
            const double d = std::min(h.dist, best.dist);
            best = h;
            best.dist = d;
        }
    }
    return best;
}

// Body-body detection: every tested node against every other body's boundary triangles. The
// face is the one nearest the node at the START of the step (both bodies at x0; ties at an edge
// or a corner to the face whose normal points most towards the node), so a node resting on a
// top corner is measured along the top face, not along the side face whose plane it sits in;
// the gap is then linear in v along that face's normal through the closest point's weights,
// and the node becomes a contact when the planned step (v) brings that gap below the margin.
// A node already deeper inside than a quarter of the other body's diagonal is left alone (it
// is past the body's middle; the nearest face is not the one it came through).
int detect_bodies(const ContactStep& s, const std::vector<int32_t>& nodes, int ncol, const Eigen::VectorXd& v,
                  std::set<std::pair<int, int>>& paired, std::vector<NodeContact>& out) {
    if (!s.body_of_node || !s.faces || s.faces->size() < 2) return 0;
    const Eigen::VectorXd& x0 = *s.x0;
    const Eigen::VectorXd y = x0 + s.h * v;
    const auto& body = *s.body_of_node;
    const auto& faces = *s.faces;
    const int nb = static_cast<int>(faces.size());
    // Per body: the box of its surface over the step (start and planned end) and its diagonal.
    std::vector<Eigen::Vector3d> lo(nb, Eigen::Vector3d::Constant(1e300)), hi(nb, Eigen::Vector3d::Constant(-1e300));
    std::vector<double> bdiag(nb, 0.0);
    for (int b = 0; b < nb; ++b)
        for (const auto& f : faces[b])
            for (int a : f) {
                lo[b] = lo[b].cwiseMin(x0.segment<3>(3 * a)).cwiseMin(y.segment<3>(3 * a));
                hi[b] = hi[b].cwiseMax(x0.segment<3>(3 * a)).cwiseMax(y.segment<3>(3 * a));
                bdiag[b] = (*s.node_diag)[a];
            }
    int added = 0;
    for (int32_t i : nodes) {
        const int a = body[i];
        const Eigen::Vector3d xs = x0.segment<3>(3 * i), xe = y.segment<3>(3 * i);
        const Eigen::Vector3d nlo = xs.cwiseMin(xe), nhi = xs.cwiseMax(xe);
        const double margin = s.margin * (*s.node_diag)[i];
        for (int b = 0; b < nb; ++b) {
            if (b == a || faces[b].empty() || paired.count({i, ncol + b})) continue;
            if ((nhi.array() < lo[b].array() - margin).any() || (nlo.array() > hi[b].array() + margin).any()) continue;
            SurfaceHit hit = nearest_face(xs, x0, faces[b], 1e-9 * bdiag[b]);
            if (!hit.found) continue;
            // Persistence: the face this node pressed on last step, while it is within slop + margin
            // of the nearest (a node resting at -slop on a top corner is nearer the side face's
            // plane, which it sits in, than the top face it came through).
            if (s.last_face)
                if (const auto it = s.last_face->find({i, ncol + b}); it != s.last_face->end() && it->second != hit.tri) {
                    const SurfaceHit kept = face_hit(xs, x0, it->second);
                    if (kept.found && kept.dist <= hit.dist + (s.slop + s.margin) * (*s.node_diag)[i]) hit = kept;
                }
            if (hit.phi < -0.25 * bdiag[b]) continue;
            NodeContact c;
            c.tri = hit.tri;
            c.w = hit.w;
            const Eigen::Vector3d n = hit.n;
            Eigen::Vector3d vq = Eigen::Vector3d::Zero();
            for (int k = 0; k < 3; ++k) vq += c.w[k] * v.segment<3>(3 * c.tri[k]);
            const double phi0 = hit.phi;                 // linear gap at the start [m]
            const double un = n.dot(v.segment<3>(3 * i) - vq);
            if (!(phi0 + s.h * un < margin)) continue;   // the planned step stays clear
            c.node = i;
            c.collider = ncol + b;
            c.B = contact_frame(n);
            c.mu = s.body_friction;
            const double slop = s.slop * (*s.node_diag)[i];
            c.target = -(phi0 + slop) / s.h;
            if (s.body_restitution > 0) {
                const double m = (*s.lumped)[i];
                const double fext = s.f_ext->segment<3>(3 * i).norm();
                const double threshold = std::max(s.restitution_speed, m > 0 ? 2.0 * s.h * fext / m : 0.0);
                if (un < -threshold && phi0 + s.h * un < 0) c.target = std::max(c.target, -s.body_restitution * un);
            }
            paired.insert({i, ncol + b});
            out.push_back(c);
            ++added;
        }
    }
    return added;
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
            const SweepQuery sw = col.sweep(xi, x1, s.margin * (*s.node_diag)[i]);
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
            c.target = -(phi0 + s.slop * (*s.node_diag)[i]) / s.h;  // end gap >= -slop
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
    const bool bodies = s.body_of_node && s.faces && s.faces->size() > 1;
    if ((colliders.empty() && !bodies) || nodes.empty() || s.nf == 0) return;
    const int ncol = static_cast<int>(colliders.size());
    const std::vector<int>& fod = *s.free_of_dof;
    const Eigen::VectorXd v_star = v;  // the unconstrained step
    std::vector<NodeContact> cs;
    std::set<std::pair<int, int>> paired;
    Eigen::VectorXd lambda;  // 3m contact-frame impulses [N s]
    for (int pass = 0; pass < s.max_passes; ++pass) {
        const int found = detect(s, nodes, colliders, v, paired, cs) + detect_bodies(s, nodes, ncol, v, paired, cs);
        if (found == 0 && pass > 0) break;
        ++stats.passes;
        const int m = static_cast<int>(cs.size());
        if (m == 0) break;
        // J^T (nf x 3m): column 3c + k is direction B_c.col(k) on node c's free DOFs, and (body-body)
        // minus it times w_j on the other body's triangle nodes (equal and opposite impulses).
        Eigen::MatrixXd JT = Eigen::MatrixXd::Zero(s.nf, 3 * m);
        for (int c = 0; c < m; ++c)
            for (int k = 0; k < 3; ++k)
                for (int d = 0; d < 3; ++d) {
                    const int f = fod[3 * cs[c].node + d];
                    if (f >= 0) JT(f, 3 * c + k) = cs[c].B(d, k);
                    for (int j = 0; j < 3; ++j) {
                        if (cs[c].tri[j] < 0) continue;
                        const int g = fod[3 * cs[c].tri[j] + d];
                        if (g >= 0) JT(g, 3 * c + k) -= cs[c].w[j] * cs[c].B(d, k);
                    }
                }
        const Eigen::MatrixXd Y = s.solve(JT);  // A^-1 J^T: velocity change per unit impulse
        Eigen::MatrixXd W(3 * m, 3 * m);        // Delassus J A^-1 J^T [m/s per N s]
        for (int c = 0; c < m; ++c) {
            Eigen::Matrix3Xd rows = Eigen::Matrix3Xd::Zero(3, 3 * m);  // relative velocity per unit impulse
            for (int d = 0; d < 3; ++d) {
                const int f = fod[3 * cs[c].node + d];
                if (f >= 0) rows.row(d) = Y.row(f);
                for (int j = 0; j < 3; ++j) {
                    if (cs[c].tri[j] < 0) continue;
                    const int g = fod[3 * cs[c].tri[j] + d];
                    if (g >= 0) rows.row(d) -= cs[c].w[j] * Y.row(g);
                }
            }
            W.middleRows<3>(3 * c) = cs[c].B.transpose() * rows;
        }
        W = 0.5 * (W + W.transpose()).eval();
        const double reg = 1e-12 * std::max(W.diagonal().cwiseAbs().maxCoeff(), 1e-300);
        Eigen::VectorXd u0(3 * m);  // relative contact-frame velocities of v*
        for (int c = 0; c < m; ++c) u0.segment<3>(3 * c) = cs[c].B.transpose() * relative(cs[c], v_star);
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
    if (s.last_face) {  // the faces of this step's pressing body-body contacts (persistence)
        s.last_face->clear();
        for (size_t c = 0; c < cs.size() && lambda.size() > 0; ++c)
            if (cs[c].collider >= ncol && lambda[3 * c] > 0)
                (*s.last_face)[{cs[c].node, cs[c].collider}] = {cs[c].tri[0], cs[c].tri[1], cs[c].tri[2]};
    }
    if (s.warm) {  // this step's impulses (world) for the next step's warm start
        s.warm->clear();
        for (size_t c = 0; c < cs.size() && lambda.size() > 0; ++c)
            if (lambda[3 * c] > 0) (*s.warm)[{cs[c].node, cs[c].collider}] = cs[c].B * lambda.segment<3>(3 * c);
    }
    for (size_t c = 0; c < cs.size(); ++c) {
        if (cs[c].state == State::Off || !(lambda.size() > 0) || !(lambda[3 * c] > 0)) continue;
        ++stats.active;
        if (cs[c].collider >= ncol) ++stats.body_active;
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
    for (const auto& c : cs)  // body-body contacts: the end gap along their own face
        if (c.collider >= ncol)
            stats.max_body_penetration =
                std::max(stats.max_body_penetration, -c.B.col(0).dot(relative(c, x0) + s.h * relative(c, v)));
    if (bodies) {  // and every tested node against the nearest face at the end (a missed contact shows here)
        const Eigen::VectorXd y = x0 + s.h * v;
        const auto& faces = *s.faces;
        for (int32_t i : nodes)
            for (int b = 0; b < static_cast<int>(faces.size()); ++b) {
                if (b == (*s.body_of_node)[i] || faces[b].empty()) continue;
                const double bd = (*s.node_diag)[faces[b][0][0]];
                const SurfaceHit hit = nearest_face(y.segment<3>(3 * i), y, faces[b], 1e-9 * bd);
                if (hit.found && hit.phi < 0 && hit.phi >= -0.25 * bd)
                    stats.max_body_penetration = std::max(stats.max_body_penetration, -hit.phi);
            }
    }
}

}  // namespace hm::reference::detail
