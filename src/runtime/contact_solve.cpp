// Contact solve (see contact_solve.hpp and docs/CONTACT.md).
//
// Per contact point: a world frame B = [n t1 t2] (n from the other side towards the body),
// the predicted end-of-step gap phi1 and relative velocity (n, t) from the planned step, and
// the rows G (3 x D) of the point's end-of-step velocity per unit change of the body's
// velocities. Z = P G^T is the body's response that keeps its bilateral rows; W = G Z (plus
// the other body's part for body-body contacts) the 3 x 3 block of the Delassus operator.
// Normal: lambda_n >= 0 with v_n >= target, target = v_n* - (phi1 + slop) / h (the gap closes
// to -slop at most), and on impact (v_n* < -threshold, phi1 < 0) at least -e v_n*.
// Friction: |lambda_t| <= mu lambda_n, driving the tangential velocity to zero (implicit, so
// static friction holds). Impulses only remove relative velocity: contact adds no energy.
#include "runtime/contact_solve.hpp"
#include "runtime/contact_broadphase.hpp"

#include "contact/triangle_geometry.hpp"
#include "hybridmodal/cpu_backend.hpp"

#include <Eigen/Dense>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>

namespace hm::rt {
namespace {

using Copies = SampleCopies;

struct Contact {
    int a = -1, b = -1;         ///< bodies (b = -1: a collider or the engine's side)
    Copies pa, pb;              ///< the point on each body
    Eigen::Matrix3d B;          ///< columns n, t1, t2 (world)
    Eigen::Vector3d v0;         ///< predicted relative velocity in B (end of step) [m/s]
    double phi1 = 0;            ///< predicted gap at the end of the step [m]
    double mu = 0.5, e = 0, target = 0;
    double tol = 0;             ///< velocity tolerance of the sweeps [m/s]
    int ca = -1, cb = -1;       ///< first row of this contact in its bodies' row blocks
    int sample = -1;            ///< pa is this contact sample of body a (its gathered rows), or -1
    std::pair<const void*, int> key{nullptr, -1};  ///< (other side, sample) for the warm start
    Eigen::Matrix3d W = Eigen::Matrix3d::Zero();
    Eigen::Vector3d lambda = Eigen::Vector3d::Zero();
    Eigen::Vector3d applied = Eigen::Vector3d::Zero();  ///< part of lambda already in the planned velocities
};

Eigen::Matrix3d frame_of(const Eigen::Vector3d& n) {
    const Eigen::Vector3d a = std::abs(n.x()) < 0.8 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d t1 = n.cross(a).normalized(), t2 = n.cross(t1);
    Eigen::Matrix3d B;
    B.col(0) = n, B.col(1) = t1, B.col(2) = t2;
    return B;
}

Eigen::Vector3d barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c);

// The tet-mesh boundary of a body at the end of the step, as a surface (vertex i = node nodes[i]).
struct Hull {
    SurfaceMesh mesh;
    std::vector<int> nodes;
    Eigen::AlignedBox3d box;
    std::vector<Eigen::Vector3d> start;              ///< the vertices at the start of the step [m]
    std::vector<std::vector<int>> vertex_triangles;  ///< per vertex: the triangles using it
    double orientation = 1;                          ///< +1: triangles wind outwards, -1: inwards
};

// A point's contact face on a hull: the closest point's barycentric weights, the face's unit
// outward normal and the point's signed distance along it [m], and its distance to the face.
struct FaceHit {
    int triangle = -1;
    Eigen::Vector3d w = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    double dist = std::numeric_limits<double>::infinity(), phi = std::numeric_limits<double>::infinity();
};
FaceHit face_hit(const std::vector<Eigen::Vector3d>& verts, const std::array<int32_t, 3>& tri, double orientation,
                 int t, const Eigen::Vector3d& x) {
    FaceHit f;
    const Eigen::Vector3d &a = verts[tri[0]], &b = verts[tri[1]], &c = verts[tri[2]];
    const Eigen::Vector3d nn = orientation * (b - a).cross(c - a);
    if (!(nn.norm() > 0)) return f;
    const Eigen::Vector3d p = contact::closest_on_triangle(x, a, b, c).point;
    f.triangle = t;
    f.w = barycentric(p, a, b, c);
    f.n = nn.normalized();
    f.dist = (x - p).norm();
    f.phi = f.n.dot(x - p);
    return f;
}
// The face a point is measured against, chosen where both bodies were at the START of the step
// (x0 against the hull's start positions; the planned end can lie far inside, nearer a side
// face than the face it came through): among the triangles around `nearest` (the one nearest
// the planned end) and the face it pressed on last step, the nearest; at a tie (a point over an
// edge or a corner) the one whose plane the point is furthest outside, so a point over a box's
// top edge is measured along the top face, not along the side face whose plane it lies in. Then
// persistence: last step's face stays while it is within `keep` of the nearest (a corner node
// that has sunk to the slop is nearer the side face's plane it lies in than the top face it came
// through). The chosen face is returned as it is at the end of the step, measured from x1.
FaceHit contact_face(const Hull& h, int nearest, const Eigen::Vector3d& x0, const Eigen::Vector3d& x1, int last,
                     double tie, double keep) {
    const auto& tris = h.mesh.triangles;
    if (last >= 0 && static_cast<size_t>(last) >= tris.size()) last = -1;
    auto at_start = [&](int t) { return face_hit(h.start, tris[static_cast<size_t>(t)], h.orientation, t, x0); };
    FaceHit best;
    for (int v : tris[static_cast<size_t>(nearest)])
        for (int t : h.vertex_triangles[static_cast<size_t>(v)]) {
            const FaceHit f = at_start(t);
            if (f.triangle < 0) continue;
            if (f.dist < best.dist - tie || (f.dist <= best.dist + tie && f.phi > best.phi)) {
                const double d = std::min(f.dist, best.dist);
                best = f;
                best.dist = d;
            }
        }
    if (last >= 0 && last != best.triangle) {
        const FaceHit kept = at_start(last);
        if (kept.triangle >= 0 && kept.dist <= best.dist + keep) best = kept;
    }
    if (best.triangle < 0) return best;
    return face_hit(h.mesh.vertices, tris[static_cast<size_t>(best.triangle)], h.orientation, best.triangle, x1);
}

Hull hull_of(const Body& b, const StepWork& w) {
    const Model& m = *b.model;
    Hull h;
    std::map<int, int> index;
    for (const auto& t : m.boundary_triangles) {
        std::array<int32_t, 3> tri{};
        for (int k = 0; k < 3; ++k) {
            auto [it, added] = index.emplace(t[k], static_cast<int>(h.nodes.size()));
            if (added) h.nodes.push_back(t[k]);
            tri[k] = it->second;
        }
        h.mesh.triangles.push_back(tri);
    }
    for (int v : h.nodes) {
        h.mesh.vertices.push_back(point_end(b, w, copies_of(m.node_embedding[v])));
        h.start.push_back(point_start(b, copies_of(m.node_embedding[v])));
        h.box.extend(h.mesh.vertices.back());
    }
    h.mesh.source = "body surface";
    h.vertex_triangles.resize(h.nodes.size());
    double volume6 = 0;
    for (size_t t = 0; t < h.mesh.triangles.size(); ++t) {
        const auto& tri = h.mesh.triangles[t];
        for (int k = 0; k < 3; ++k) h.vertex_triangles[static_cast<size_t>(tri[k])].push_back(static_cast<int>(t));
        volume6 += h.mesh.vertices[tri[0]].dot(h.mesh.vertices[tri[1]].cross(h.mesh.vertices[tri[2]]));
    }
    h.orientation = volume6 < 0 ? -1.0 : 1.0;
    return h;
}

Eigen::Vector3d barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c) {
    const Eigen::Vector3d v0 = b - a, v1 = c - a, v2 = p - a;
    const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
    const double den = d00 * d11 - d01 * d01;
    if (!(std::abs(den) > 0)) return Eigen::Vector3d(1, 0, 0);
    const double v = (d11 * d20 - d01 * d21) / den, u = (d00 * d21 - d01 * d20) / den;
    return Eigen::Vector3d(1 - v - u, v, u);
}


// Per body: the cluster balls of this step and the samples' world points, reconstructed only
// for clusters, and then samples, that can touch something (contact_broadphase.hpp).
struct BodyPoints {
    const ContactSampling* sampling = nullptr;
    std::vector<ClusterBall> balls;
    Eigen::AlignedBox3d box;                 ///< holds every swept ball
    std::vector<Eigen::Vector3d>* x0 = nullptr;  ///< per sample (the body's cache: the start is the same in both passes)
    std::vector<uint8_t>* have0 = nullptr;
    std::vector<Eigen::Vector3d> x1;         ///< per sample (valid where `have`)
    std::vector<uint8_t> have;
    std::vector<double> n0, n1;              ///< |q_r| per region at the start and the end
    double stretch = 1;                      ///< of the end-of-step map (end_world)

    void ensure(const Body& b, const StepWork& w, int k) {
        const auto i = static_cast<size_t>(k);
        if (have[i]) return;
        const Model& m = *b.model;
        if (!(*have0)[i]) (*x0)[i] = b.desc.transform * sample_position(*sampling, m, k, b.q.data(), b.desc.warping), (*have0)[i] = 1;
        x1[i] = end_world(b, w, sample_position(*sampling, m, k, w.q1.data(), b.desc.warping));
        have[i] = 1;
    }
    /// Sample k's ball over the step from its rest point and bound (as a cluster's, for one member).
    [[nodiscard]] ClusterBall sample_ball(const Body& b, const StepWork& w, int k) const {
        const Eigen::Vector3d& X = sampling->rest[static_cast<size_t>(k)];
        ClusterBall ball;
        ball.c0 = b.desc.transform * X;
        ball.c1 = end_world(b, w, X);
        ball.r = std::max(sample_reach(*sampling, k, n0), sample_reach(*sampling, k, n1) * stretch);
        return ball;
    }
};

BodyPoints body_points(Body& b, const StepWork& w) {
    const Model& m = *b.model;
    if (!b.contact_sampling.built)
        b.contact_sampling = build_contact_sampling(m, b.desc.contact_samples == ContactSamples::RenderSurface);
    BodyPoints P;
    P.sampling = &b.contact_sampling;
    const size_t n = P.sampling->samples.size();
    if (b.contact_x0_have.size() != n) b.contact_x0.assign(n, Eigen::Vector3d::Zero()), b.contact_x0_have.assign(n, 0);
    P.x0 = &b.contact_x0, P.have0 = &b.contact_x0_have;
    P.x1.resize(n), P.have.assign(n, 0);
    // End-of-step map of a model point (end_world): affine, its linear part stretches by at
    // most sqrt(1 + h^2 |W1|^2) (the first-order frame rotation).
    if (b.floating) P.stretch = std::sqrt(1 + std::pow(w.h * w.u1.tail<3>().norm(), 2));
    const Eigen::VectorXd n0 = b.q.cwiseAbs(), n1 = w.q1.cwiseAbs();
    for (const auto& R : m.regions) {
        P.n0.push_back(R.modes() ? b.q.segment(R.offset, R.modes()).norm() : 0.0);
        P.n1.push_back(R.modes() ? w.q1.segment(R.offset, R.modes()).norm() : 0.0);
    }
    for (const auto& c : P.sampling->clusters) {
        ClusterBall ball;
        ball.c0 = b.desc.transform * c.center;
        ball.c1 = end_world(b, w, c.center);
        const double r0 = c.radius + cluster_reach(c, n0);
        const double r1 = (c.radius + cluster_reach(c, n1)) * P.stretch;
        ball.r = std::max(r0, r1);
        P.balls.push_back(ball);
        const double R = ball.swept_radius();
        P.box.extend(ball.mid() - Eigen::Vector3d::Constant(R));
        P.box.extend(ball.mid() + Eigen::Vector3d::Constant(R));
    }
    return P;
}

// A ball that moves from c0 to c1 over the step cannot come within `margin` of collider c: its
// swept ball relative to the collider (which moves by h v at the end, and turns) stays farther
// (signed distances are exact distances, so 1-Lipschitz).
bool far_from(const Collider& c, const ClusterBall& ball, double h, double margin) {
    const double spin = h * c.velocity().angular.norm();
    const Eigen::Vector3d c1r = ball.c1 - h * c.velocity_at(ball.c1);
    const double R = std::max(ball.r, ball.r * (1 + spin)) + 0.5 * (c1r - ball.c0).norm();
    const double phi = c.signed_distance(0.5 * (ball.c0 + c1r));
    return std::isfinite(phi) && phi > R + margin;
}

// Exact solve on the active set the sweeps found: an active-set (Newton) step on the contact
// LCP. Projected Gauss-Seidel converges slowly on a soft body with many contacts, and a sweep
// stopped early leaves impulses that push a little harder than their targets: on a free soft
// box relaxing on the ground that did positive work, about 2e-6 J per step on 18 J (with the
// sweeps run to 1e-9 of the slop instead, 2e-12 J: docs/CONTACT.md "Solve"). Here: contacts the
// sweeps left pressing and strictly inside the friction cone stick (v_n = target, v_t = 0),
// pressing ones on the cone slide (v_n = target, lambda_t = mu lambda_n d, d against the
// sliding velocity), the others are free; one dense solve for those impulses, then the
// classification is checked (lambda_n >= 0, inside the cone, free contacts at or above their
// target, sliding against their velocity) and updated, up to kPolishPasses times. Accepted
// only when consistent, else the sweeps' impulses stand. Cost: the Delassus blocks of every
// pair of contacts that share a body and a dense solve of the pressing ones, so only up to
// kPolishContacts pressing contacts (and kPolishCandidates in all).
constexpr int kPolishContacts = 24;     // pressing contacts (the solve's size)
constexpr int kPolishCandidates = 256;  // all contacts of the step (the Delassus blocks)
constexpr int kPolishPasses = 8;

bool polish(std::vector<Contact>& contacts, const std::vector<Eigen::MatrixXd>& G, const std::vector<Eigen::MatrixXd>& Z,
            std::vector<Eigen::VectorXd>& du) {
    const int n = static_cast<int>(contacts.size());
    int pressing = 0;
    for (const auto& c : contacts) pressing += c.lambda[0] > 0 ? 1 : 0;
    if (n == 0 || n > kPolishCandidates || pressing > kPolishContacts) return false;
    // The Delassus operator's block columns, built only for the contacts that carry an impulse
    // (the pressing ones, and those a correction pass starts from): column d over every contact
    // c is the rows of c's bodies times d's responses.
    std::vector<Eigen::MatrixXd> Wc(n);  // 3n x 3 each, empty until used
    auto column = [&](int d) -> const Eigen::MatrixXd& {
        Eigen::MatrixXd& col = Wc[d];
        if (col.size()) return col;
        const Contact& k = contacts[d];
        const Eigen::MatrixXd ga = G[k.a] * Z[k.a].middleCols(k.ca, 3);
        Eigen::MatrixXd gb;
        if (k.b >= 0) gb = G[k.b] * Z[k.b].middleCols(k.cb, 3);
        col.setZero(3 * n, 3);
        for (int c = 0; c < n; ++c) {
            const Contact& e = contacts[c];
            auto blk = col.middleRows<3>(3 * c);
            if (e.a == k.a) blk += ga.middleRows<3>(e.ca);
            if (k.b >= 0 && e.a == k.b) blk -= gb.middleRows<3>(e.ca);
            if (e.b >= 0 && e.b == k.a) blk -= ga.middleRows<3>(e.cb);
            if (e.b >= 0 && k.b >= 0 && e.b == k.b) blk += gb.middleRows<3>(e.cb);
        }
        return col;
    };
    auto W_times = [&](const Eigen::VectorXd& l) {  // W l
        Eigen::VectorXd out = Eigen::VectorXd::Zero(3 * n);
        for (int d = 0; d < n; ++d)
            if (!l.segment<3>(3 * d).isZero()) out.noalias() += column(d) * l.segment<3>(3 * d);
        return out;
    };
    // v0: the velocities without any impulse (a correction pass's planned ones hold `applied`).
    Eigen::VectorXd v0(3 * n), lam(3 * n), applied(3 * n);
    for (int c = 0; c < n; ++c)
        v0.segment<3>(3 * c) = contacts[c].v0, lam.segment<3>(3 * c) = contacts[c].lambda, applied.segment<3>(3 * c) = contacts[c].applied;
    if (!applied.isZero()) v0 -= W_times(applied);
    enum State { Free, Stick, Slide };
    std::vector<State> st(n, Free);
    std::vector<Eigen::Vector2d> dir(n, Eigen::Vector2d::Zero());
    for (int c = 0; c < n; ++c) {
        const Contact& k = contacts[c];
        if (!(k.W(0, 0) > 0) || !(k.lambda[0] > 0)) continue;
        const double tn = k.lambda.tail<2>().norm();
        if (k.mu > 0 && tn < k.mu * k.lambda[0] * (1 - 1e-9)) {
            st[c] = Stick;
        } else {
            st[c] = Slide;
            dir[c] = tn > 0 ? Eigen::Vector2d(k.lambda.tail<2>() / tn) : Eigen::Vector2d::Zero();
        }
    }
    std::vector<std::vector<int>> seen;  // the classifications solved so far
    {
        std::vector<int> key(n);
        for (int c = 0; c < n; ++c) key[c] = static_cast<int>(st[c]);
        seen.push_back(std::move(key));
    }
    for (int pass = 0; pass < kPolishPasses; ++pass) {
        // Unknowns: 3 per sticking contact, 1 per sliding one; lambda_c = E_c x_c.
        std::vector<int> at(n, -1);
        int m = 0;
        for (int c = 0; c < n; ++c)
            if (st[c] != Free) at[c] = m, m += st[c] == Stick ? 3 : 1;
        Eigen::VectorXd x = Eigen::VectorXd::Zero(m);
        if (m > 0) {
            Eigen::MatrixXd A = Eigen::MatrixXd::Zero(m, m);
            Eigen::VectorXd r(m);
            auto E = [&](int d) {
                Eigen::MatrixXd e = Eigen::MatrixXd::Zero(3, st[d] == Stick ? 3 : 1);
                if (st[d] == Stick) e.setIdentity();
                else e(0, 0) = 1, e.block<2, 1>(1, 0) = contacts[d].mu * dir[d];
                return e;
            };
            std::vector<Eigen::MatrixXd> Es(n);
            for (int d = 0; d < n; ++d)
                if (st[d] != Free) Es[d] = E(d);
            for (int c = 0; c < n; ++c) {
                if (st[c] == Free) continue;
                const int rc = st[c] == Stick ? 3 : 1;
                const Eigen::Vector3d want(contacts[c].target, 0, 0);
                r.segment(at[c], rc) = (want - v0.segment<3>(3 * c)).head(rc);
                for (int d = 0; d < n; ++d)
                    if (st[d] != Free)
                        A.block(at[c], at[d], rc, Es[d].cols()) = (column(d).middleRows<3>(3 * c) * Es[d]).topRows(rc);
            }
            // More rows than the bodies' DOFs (a rigid part on four corners) make A singular and
            // the impulses not unique: of the solutions, the one nearest the sweeps' impulses.
            Eigen::VectorXd x0(m);
            for (int c = 0; c < n; ++c) {
                if (st[c] == Stick) x0.segment<3>(at[c]) = contacts[c].lambda;
                else if (st[c] == Slide) x0[at[c]] = contacts[c].lambda[0];
            }
            const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(A);
            x = x0 + cod.solve(r - A * x0);
            if (!x.allFinite()) return false;
            // Inconsistent rows (no exact solution on this set): keep the sweeps'.
            for (int c = 0; c < n; ++c)
                if (st[c] != Free && std::abs((A.row(at[c]) * x)(0) - r[at[c]]) > contacts[c].tol) return false;
            for (int c = 0; c < n; ++c) {
                if (st[c] == Free) lam.segment<3>(3 * c).setZero();
                else lam.segment<3>(3 * c) = Es[c] * x.segment(at[c], Es[c].cols());
            }
        } else {
            lam.setZero();
        }
        const Eigen::VectorXd v = v0 + W_times(lam);
        bool changed = false;
        for (int c = 0; c < n; ++c) {
            const Contact& k = contacts[c];
            const Eigen::Vector3d l = lam.segment<3>(3 * c), vc = v.segment<3>(3 * c);
            if (st[c] == Free) {
                if (k.W(0, 0) > 0 && vc[0] < k.target - k.tol) st[c] = k.mu > 0 ? Stick : Slide, changed = true;
            } else if (l[0] < 0) {
                st[c] = Free, changed = true;
            } else if (st[c] == Stick) {
                const double tn = l.tail<2>().norm();
                if (tn > k.mu * l[0]) st[c] = Slide, dir[c] = l.tail<2>() / tn, changed = true;
            } else if (k.mu > 0) {
                // Sliding: friction must oppose the sliding velocity. One that ends (to the
                // tolerance) at rest with its friction on the cone is impending slip, consistent
                // as it is (as sticking it needed friction outside the cone: the two states would
                // alternate).
                const Eigen::Vector2d vt = vc.tail<2>();
                if (vt.norm() > k.tol) {
                    const Eigen::Vector2d want = -vt.normalized();
                    // Moving the way its friction pushes: the friction overshot, less would do.
                    if (want.dot(dir[c]) < 0) st[c] = Stick, changed = true;
                    else if ((want - dir[c]).norm() > 1e-9) dir[c] = want, changed = true;
                }
            }
        }
        if (changed) {
            // A classification solved before (not only a sliding direction turned): it cycles and
            // will not settle; keep the sweeps' impulses.
            std::vector<int> key(n);
            for (int c = 0; c < n; ++c) key[c] = static_cast<int>(st[c]);
            if (key != seen.back() && std::find(seen.begin(), seen.end(), key) != seen.end()) return false;
            if (key != seen.back()) seen.push_back(std::move(key));
        }
        if (!changed) {
            for (int c = 0; c < n; ++c) contacts[c].lambda = lam.segment<3>(3 * c);
            for (auto& d : du)
                if (d.size()) d.setZero();
            for (const auto& c : contacts) {
                du[c.a] += Z[c.a].middleCols(c.ca, 3) * (c.lambda - c.applied);
                if (c.b >= 0) du[c.b] -= Z[c.b].middleCols(c.cb, 3) * (c.lambda - c.applied);
            }
            return true;
        }
    }
    return false;
}
}  // namespace

void solve_contacts(const std::vector<Body*>& bodies, std::vector<StepWork>& works,
                    const std::vector<const Collider*>& colliders, const ContactSettings& s,
                    const Eigen::Vector3d& gravity, const std::function<bool(int)>& wake, bool correction) {
    const int nb = static_cast<int>(bodies.size());
    std::vector<Contact> contacts;
    std::vector<BodyPoints> pts(nb);
    const bool need_points = !colliders.empty() || (s.body_body && nb > 1);
    auto start_body = [&](int i) {
        Body& b = *bodies[i];
        if (!correction) b.contact_bounce.clear(), b.external_contacts = 0, b.external_penetration = 0;
        b.last_contacts = b.external_contacts;
        b.last_penetration = b.external_penetration;
        if (need_points) {
            pts[i] = body_points(b, works[i]);
            b.contact_box = pts[i].box;
        }
    };
    if (!correction)  // a new step: the cached start positions are stale (a body woken later in this step too)
        for (Body* b : bodies) b->contact_x0_have.clear();
    for (int i = 0; i < nb; ++i) {
        Body& b = *bodies[i];
        if (!b.desc.collide) {
            b.external.clear();
            b.contact_warm.clear();
            b.contact_face.clear();
            b.last_contacts = 0;
            b.last_penetration = 0;
            continue;
        }
        if (!b.asleep) start_body(i);
    }
    // Sleeping bodies within reach of an awake one wake up (and may wake others in turn).
    if (s.body_body && nb > 1)
        for (bool changed = true; changed;) {
            changed = false;
            for (int j = 0; j < nb; ++j) {
                if (!bodies[j]->asleep || !bodies[j]->desc.collide) continue;
                for (int i = 0; i < nb; ++i) {
                    if (i == j || bodies[i]->asleep || !pts[i].sampling) continue;
                    const double margin = s.margin * std::max(bodies[i]->model->bbox_diagonal, 1e-300);
                    Eigen::AlignedBox3d bi = pts[i].box;
                    bi.min().array() -= margin, bi.max().array() += margin;
                    if (!bi.intersects(bodies[j]->contact_box)) continue;
                    if (wake(j)) {
                        start_body(j);
                        changed = true;
                    }
                    break;
                }
            }
        }
    for (int i = 0; i < nb; ++i) {
        Body& b = *bodies[i];
        if (!b.desc.collide || b.asleep) continue;
        const StepWork& w = works[i];
        const double diag = b.model->bbox_diagonal > 0 ? b.model->bbox_diagonal : 1.0;
        const double margin = s.margin * diag;
        for (const Collider* c : colliders) {
            for (size_t ci = 0; ci < pts[i].balls.size(); ++ci) {
                if (far_from(*c, pts[i].balls[ci], w.h, margin)) continue;
                const auto& members = pts[i].sampling->clusters[ci].members;
                for (int k : members) {
                    // The member's own bound (a cluster near a collider may hold members far from it).
                    if (members.size() > 1 && far_from(*c, pts[i].sample_ball(b, w, k), w.h, margin)) continue;
                    pts[i].ensure(b, w, k);
                    const Eigen::Vector3d& x0 = (*pts[i].x0)[static_cast<size_t>(k)];
                    const Eigen::Vector3d& x1 = pts[i].x1[static_cast<size_t>(k)];
                    // Relative motion: the collider moves by h v over the step (its velocity at the point).
                    const Eigen::Vector3d xr = x1 - w.h * c->velocity_at(x1);
                    const SweepQuery sq = c->sweep(x0, xr, margin);
                    if (!sq.contact) continue;
                    // The surface to keep the point out of: where the segment enters it; the one the point
                    // starts in (it may be thin: the end can lie beyond it); else the end's nearest.
                    const ContactQuery q0 = c->query(x0);
                    const bool inside = !sq.crosses && q0.phi < 0;
                    const ContactQuery q = sq.crosses ? sq.at : inside ? q0 : c->query(xr);
                    if (!std::isfinite(q.phi) || !q.normal.allFinite()) continue;
                    Contact ct;
                    ct.a = i;
                    ct.sample = k;
                    ct.pa = pts[i].sampling->samples[static_cast<size_t>(k)];
                    ct.key = {c, k};
                    ct.B = frame_of(q.normal.normalized());
                    ct.phi1 = sq.crosses || inside ? q.normal.dot(xr - q.point) : q.phi;
                    ct.v0 = ct.B.transpose() * ((x1 - x0) / w.h - c->velocity_at(q.point));
                    ct.mu = c->material().friction;
                    ct.e = c->material().restitution;
                    contacts.push_back(std::move(ct));
                }
            }
        }
        for (const ExternalContact& e : b.external) {
            Contact ct;
            ct.a = i;
            ct.pa = e.node >= 0 ? copies_of(b.model->node_embedding[e.node]) : copies_of(b.model->render.embedding[e.render_vertex]);
            const Eigen::Vector3d n = e.normal.normalized();
            const Eigen::Vector3d p0 = point_start(b, ct.pa), p1 = point_end(b, w, ct.pa);
            ct.B = frame_of(n);
            ct.phi1 = -e.depth + n.dot(p1 - p0 - w.h * e.other_velocity);
            ct.v0 = ct.B.transpose() * ((p1 - p0) / w.h - e.other_velocity);
            ct.mu = e.friction;
            ct.e = e.restitution;
            contacts.push_back(std::move(ct));
        }
        b.external.clear();
    }
    // Body-body: the samples of one body against the other's end-of-step boundary, both ways,
    // for pairs whose swept bounds overlap (the boundary surface and its distance structure are
    // built only for bodies in such a pair).
    if (s.body_body && nb > 1) {
        std::vector<std::optional<Hull>> hulls(nb);
        std::vector<std::optional<TriangleMeshSdf>> sdf(nb);
        std::vector<std::map<std::pair<const void*, int>, int>> faces(nb);  // this pass's contact faces
        auto usable = [&](int i) {
            return bodies[i]->desc.collide && !bodies[i]->asleep && pts[i].sampling && !bodies[i]->model->boundary_triangles.empty();
        };
        auto grown = [&](int i, double margin) {
            Eigen::AlignedBox3d bx = pts[i].box;
            bx.min().array() -= margin, bx.max().array() += margin;
            return bx;
        };
        for (int i = 0; i < nb; ++i)
            for (int j = 0; j < nb; ++j) {
                if (i == j || !usable(i) || !usable(j)) continue;
                const double margin = s.margin * std::max(bodies[i]->model->bbox_diagonal, 1e-300);
                const Eigen::AlignedBox3d bj = grown(j, margin);
                if (!bj.intersects(pts[i].box)) continue;
                if (!hulls[j]) {
                    hulls[j] = hull_of(*bodies[j], works[j]);
                    auto built = TriangleMeshSdf::build(hulls[j]->mesh);
                    if (built) sdf[j] = std::move(*built);
                }
                if (!sdf[j]) continue;
                Eigen::AlignedBox3d hj = hulls[j]->box;
                hj.min().array() -= margin, hj.max().array() += margin;
                for (size_t ci = 0; ci < pts[i].balls.size(); ++ci) {
                    const ClusterBall& ball = pts[i].balls[ci];
                    const double R = ball.swept_radius();
                    const Eigen::AlignedBox3d cb(ball.mid() - Eigen::Vector3d::Constant(R), ball.mid() + Eigen::Vector3d::Constant(R));
                    if (!cb.intersects(hj)) continue;
                    for (int k : pts[i].sampling->clusters[ci].members) {
                        if (!pts[i].have[static_cast<size_t>(k)]) {
                            // The member's own bound, before reconstructing it.
                            const ClusterBall sb = pts[i].sample_ball(*bodies[i], works[i], k);
                            const double sr = sb.r + (sb.c1 - sb.c0).norm();  // holds the end point
                            if (!Eigen::AlignedBox3d(sb.c1 - Eigen::Vector3d::Constant(sr), sb.c1 + Eigen::Vector3d::Constant(sr)).intersects(hj))
                                continue;
                        }
                        pts[i].ensure(*bodies[i], works[i], k);
                        const Eigen::Vector3d& x0 = (*pts[i].x0)[static_cast<size_t>(k)];
                        const Eigen::Vector3d& x1 = pts[i].x1[static_cast<size_t>(k)];
                        if (!hj.contains(x1)) continue;
                        const ContactQuery q = sdf[j]->signed_distance(x1);
                        if (!(q.phi < margin) || !q.normal.allFinite()) continue;
                        const MeshClosest cl = sdf[j]->closest(x1);
                        if (cl.triangle < 0) continue;
                        const std::pair<const void*, int> key{bodies[j], k};
                        const auto last = bodies[i]->contact_face.find(key);
                        const double diag = std::max(bodies[i]->model->bbox_diagonal, 1e-300);
                        const FaceHit f = contact_face(*hulls[j], cl.triangle, x0, x1,
                                                       last != bodies[i]->contact_face.end() ? last->second : -1,
                                                       1e-9 * diag, (s.slop + s.margin) * diag);
                        if (f.triangle < 0) continue;
                        faces[i][key] = f.triangle;
                        const auto& tri = hulls[j]->mesh.triangles[f.triangle];
                        Contact ct;
                        ct.a = i;
                        ct.b = j;
                        ct.sample = k;
                        ct.pa = pts[i].sampling->samples[static_cast<size_t>(k)];
                        ct.key = key;
                        for (int t = 0; t < 3; ++t)
                            for (const auto& [copy, wt] : copies_of(bodies[j]->model->node_embedding[hulls[j]->nodes[tri[t]]]))
                                ct.pb.emplace_back(copy, wt * f.w[t]);
                        ct.B = frame_of(f.n);
                        ct.phi1 = f.phi;
                        const Eigen::Vector3d vb = (point_end(*bodies[j], works[j], ct.pb) - point_start(*bodies[j], ct.pb)) / works[i].h;
                        ct.v0 = ct.B.transpose() * ((x1 - x0) / works[i].h - vb);
                        ct.mu = s.body_friction;
                        ct.e = s.body_restitution;
                        contacts.push_back(std::move(ct));
                    }
                }
            }
        for (int i = 0; i < nb; ++i)
            if (usable(i)) bodies[i]->contact_face = std::move(faces[i]);
    }
    if (contacts.empty()) {
        for (Body* b : bodies)
            if (!b->asleep) b->contact_warm.clear();
        return;
    }

    // Rows per body, responses, Delassus blocks.
    std::vector<int> count(nb, 0);
    for (auto& c : contacts) {
        c.ca = 3 * count[c.a]++;
        if (c.b >= 0) c.cb = 3 * count[c.b]++;
    }
    std::vector<Eigen::MatrixXd> G(nb), Z(nb);
    for (int i = 0; i < nb; ++i)
        if (count[i] > 0) G[i].resize(3 * count[i], works[i].D);
    for (auto& c : contacts) {
        if (c.sample >= 0)
            sample_velocity_rows(*bodies[c.a], works[c.a], bodies[c.a]->contact_sampling, c.sample, c.B, G[c.a].middleRows(c.ca, 3));
        else
            G[c.a].middleRows(c.ca, 3).noalias() = c.B.transpose() * point_velocity_rows(*bodies[c.a], works[c.a], c.pa);
        if (c.b >= 0) G[c.b].middleRows(c.cb, 3).noalias() = c.B.transpose() * point_velocity_rows(*bodies[c.b], works[c.b], c.pb);
    }
    for (int i = 0; i < nb; ++i)
        if (count[i] > 0) Z[i] = constrained_response(*bodies[i], works[i], G[i]);
    const double gmag = gravity.norm();
    for (auto& c : contacts) {
        c.W = G[c.a].middleRows(c.ca, 3).lazyProduct(Z[c.a].middleCols(c.ca, 3));
        if (c.b >= 0) c.W += G[c.b].middleRows(c.cb, 3).lazyProduct(Z[c.b].middleCols(c.cb, 3));
        const double h = works[c.a].h;
        const double diag = bodies[c.a]->model->bbox_diagonal > 0 ? bodies[c.a]->model->bbox_diagonal : 1.0;
        c.target = c.v0[0] - (c.phi1 + s.slop * diag) / h;
        // Velocity tolerance of the sweeps: a miss of tol over the step moves the point by
        // 1e-3 of the slop (1e-7 of the diagonal with the default slop).
        c.tol = std::max(1e-3 * s.slop, 1e-9) * diag / h;
        const double threshold = std::max(2 * gmag * h, 1e-4);
        if (correction) {
            const auto& bounce = bodies[c.a]->contact_bounce;
            const auto it = c.key.first ? bounce.find(c.key) : bounce.end();
            if (it != bounce.end()) c.target = std::max(c.target, it->second);
        } else if (c.e > 0 && c.v0[0] < -threshold && c.phi1 < 0) {
            c.target = std::max(c.target, -c.e * c.v0[0]);
            if (c.key.first) bodies[c.a]->contact_bounce[c.key] = -c.e * c.v0[0];
        }
    }
    // Projected Gauss-Seidel on the impulses.
    std::vector<Eigen::VectorXd> du(nb);
    for (int i = 0; i < nb; ++i)
        if (count[i] > 0) du[i] = Eigen::VectorXd::Zero(works[i].D);
    // (3 x D and D x 3 blocks: coefficient-wise products, not the general matrix-vector kernel.)
    auto velocity = [&](const Contact& c) {
        Eigen::Vector3d v = c.v0 + G[c.a].middleRows(c.ca, 3).lazyProduct(du[c.a]);
        if (c.b >= 0) v -= G[c.b].middleRows(c.cb, 3).lazyProduct(du[c.b]);
        return v;
    };
    auto apply = [&](const Contact& c, const Eigen::Vector3d& dl) {
        du[c.a].noalias() += Z[c.a].middleCols(c.ca, 3).lazyProduct(dl);
        if (c.b >= 0) du[c.b].noalias() -= Z[c.b].middleCols(c.cb, 3).lazyProduct(dl);
    };
    // Warm start: last step's impulses of the same (other side, sample) pairs, as world forces
    // (so that a changed step size or contact frame carries over), projected onto this step's
    // cone. Only an initial guess: the sweeps below converge to the same impulses. In a
    // correction pass the first pass's impulses of this step are already in the planned
    // velocities: they start the sweeps as they are (not applied again), and may only shrink
    // to zero, not below.
    for (auto& c : contacts) {
        if (!c.key.first || !(c.W(0, 0) > 0)) continue;
        const auto& warm = bodies[c.a]->contact_warm;
        const auto it = warm.find(c.key);
        if (it == warm.end()) continue;
        Eigen::Vector3d l = c.B.transpose() * (works[c.a].h * it->second);
        l[0] = std::max(0.0, l[0]);
        const double tn = l.tail<2>().norm(), limit = c.mu * l[0];
        if (tn > limit) l.tail<2>() *= tn > 0 ? limit / tn : 0.0;
        c.lambda = l;
        if (correction) c.applied = l;
        else apply(c, l);
    }
    for (int it = 0; it < std::max(1, s.iterations); ++it) {
        double change = 0;
        for (auto& c : contacts) {
            if (!(c.W(0, 0) > 0)) continue;
            Eigen::Vector3d v = velocity(c);
            const double ln = std::max(0.0, c.lambda[0] + (c.target - v[0]) / c.W(0, 0));
            Eigen::Vector3d dl(ln - c.lambda[0], 0, 0);
            v += c.W.col(0) * dl[0];
            // Friction: a step towards stopping the sliding, then onto the cone. The step uses the
            // largest eigenvalue of the tangential block (an isotropic metric), so that where the
            // cone limits it, the impulse opposes the sliding velocity (maximal dissipation);
            // the block's own inverse would bend it towards stiff directions and could spin the body.
            const Eigen::Matrix2d Wt = c.W.block<2, 2>(1, 1);
            const double tr = Wt.trace(), det = Wt.determinant();
            const double wmax = 0.5 * tr + std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
            Eigen::Vector2d lt = c.lambda.tail<2>();
            if (wmax > 0) lt -= v.tail<2>() / wmax;
            const double limit = c.mu * ln;
            if (lt.norm() > limit) lt *= limit / lt.norm();
            dl.tail<2>() = lt - c.lambda.tail<2>();
            c.lambda[0] = ln;
            c.lambda.tail<2>() = lt;
            apply(c, dl);
            // The velocity change this update made at its own contact [fraction of the tolerance].
            change = std::max(change, std::max(std::abs(c.W(0, 0) * dl[0]), wmax * dl.tail<2>().norm()) / c.tol);
        }
        // Converged: no update changed its contact's velocity by more than its tolerance (the
        // velocities then meet their targets to that tolerance).
        if (!(change > 1)) break;
    }
    polish(contacts, G, Z, du);  // exact on the sweeps' active set where it is consistent
    for (int i = 0; i < nb; ++i) {
        if (count[i] > 0) apply_velocity_change(*bodies[i], works[i], du[i]);
        if (!bodies[i]->asleep) bodies[i]->contact_warm.clear();
    }
    for (const auto& c : contacts)
        if (c.key.first && c.lambda[0] > 0) bodies[c.a]->contact_warm[c.key] = c.B * c.lambda / works[c.a].h;
    for (auto& c : contacts) {
        const Eigen::Vector3d v = velocity(c);
        const double phi = c.phi1 + works[c.a].h * (v[0] - c.v0[0]);
        Body& b = *bodies[c.a];
        if (c.lambda[0] > 0 || phi < 0) b.last_contacts++;
        b.last_penetration = std::max(b.last_penetration, -phi);
        if (!c.key.first && c.b < 0) {  // an engine contact (the only kind without a key)
            if (c.lambda[0] > 0 || phi < 0) b.external_contacts++;
            b.external_penetration = std::max(b.external_penetration, -phi);
        }
        if (c.b >= 0 && (c.lambda[0] > 0 || phi < 0)) bodies[c.b]->last_contacts++;
    }
}

Status validate_contact_settings(const ContactSettings& s, const std::string& where) {
    auto bad = [&](const std::string& what) { return Status::error(where + ": contact." + what); };
    if (s.iterations < 1) return bad("iterations must be >= 1 (got " + std::to_string(s.iterations) + ")");
    if (!std::isfinite(s.margin) || s.margin < 0) return bad("margin must be finite and >= 0");
    if (!std::isfinite(s.slop) || s.slop < 0) return bad("slop must be finite and >= 0");
    const bool material_ok = std::isfinite(s.body_friction) && s.body_friction >= 0 && s.body_restitution >= 0 && s.body_restitution <= 1;
    if (!material_ok) return validate_contact_material({s.body_friction, s.body_restitution}, where + ": contact.body_*");
    if (!std::isfinite(s.sleep_speed) || s.sleep_speed < 0) return bad("sleep_speed must be finite and >= 0");
    if (!std::isfinite(s.sleep_time) || !(s.sleep_time > 0)) return bad("sleep_time must be finite and > 0");
    return Status::ok();
}

}  // namespace hm::rt
