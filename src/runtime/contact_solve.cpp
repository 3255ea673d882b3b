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

#include "hybridmodal/cpu_backend.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>

namespace hm::rt {
namespace {

using Copies = std::vector<std::pair<int, double>>;

struct Contact {
    int a = -1, b = -1;         ///< bodies (b = -1: a collider or the engine's side)
    Copies pa, pb;              ///< the point on each body
    Eigen::Matrix3d B;          ///< columns n, t1, t2 (world)
    Eigen::Vector3d v0;         ///< predicted relative velocity in B (end of step) [m/s]
    double phi1 = 0;            ///< predicted gap at the end of the step [m]
    double mu = 0.5, e = 0, target = 0;
    int ca = -1, cb = -1;       ///< first row of this contact in its bodies' row blocks
    Eigen::Matrix3d W = Eigen::Matrix3d::Zero();
    Eigen::Vector3d lambda = Eigen::Vector3d::Zero();
};

Eigen::Matrix3d frame_of(const Eigen::Vector3d& n) {
    const Eigen::Vector3d a = std::abs(n.x()) < 0.8 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d t1 = n.cross(a).normalized(), t2 = n.cross(t1);
    Eigen::Matrix3d B;
    B.col(0) = n, B.col(1) = t1, B.col(2) = t2;
    return B;
}

Copies copies_of(const EmbeddedVertex& e) {
    Copies c;
    for (int j = 0; j < 4; ++j)
        if (e.weight[j] != 0) c.emplace_back(e.copy[j], e.weight[j]);
    return c;
}

// The body's contact sample points (node copies with weights).
std::vector<Copies> samples(const Body& b) {
    const Model& m = *b.model;
    std::vector<Copies> out;
    if (b.desc.contact_samples == ContactSamples::RenderSurface && !m.render.embedding.empty()) {
        for (const auto& e : m.render.embedding) out.push_back(copies_of(e));
        return out;
    }
    std::set<int> nodes;
    for (const auto& t : m.boundary_triangles)
        for (int v : t) nodes.insert(v);
    for (int v : nodes) out.push_back(copies_of(m.node_embedding[v]));
    return out;
}

// The tet-mesh boundary of a body at the end of the step, as a surface (vertex i = node nodes[i]).
struct Hull {
    SurfaceMesh mesh;
    std::vector<int> nodes;
    Eigen::AlignedBox3d box;
};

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
        h.box.extend(h.mesh.vertices.back());
    }
    h.mesh.source = "body surface";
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

}  // namespace

void solve_contacts(const std::vector<Body*>& bodies, std::vector<StepWork>& works,
                    const std::vector<const Collider*>& colliders, const ContactSettings& s,
                    const Eigen::Vector3d& gravity) {
    const int nb = static_cast<int>(bodies.size());
    std::vector<Contact> contacts;
    const std::vector<Copies> none;
    std::vector<const std::vector<Copies>*> sample(nb, &none);  // each body's cached samples
    std::vector<std::vector<Eigen::Vector3d>> x0(nb), x1(nb);
    for (int i = 0; i < nb; ++i) {
        Body& b = *bodies[i];
        b.last_contacts = 0;
        b.last_penetration = 0;
        if (!b.desc.collide) {
            b.external.clear();
            continue;
        }
        const StepWork& w = works[i];
        const double diag = b.model->bbox_diagonal > 0 ? b.model->bbox_diagonal : 1.0;
        const double margin = s.margin * diag;
        if (!colliders.empty() || (s.body_body && nb > 1)) {
            if (b.contact_samples.empty()) b.contact_samples = samples(b);
            sample[i] = &b.contact_samples;
            // Every node copy at the start and at the planned end in one pass each (the backends'
            // maths), then the samples' weighted sums in the world.
            std::vector<double> c0, c1;
            reconstruct_copies(*b.model, b.q.data(), b.desc.warping, c0);
            reconstruct_copies(*b.model, w.q1.data(), b.desc.warping, c1);
            for (const auto& p : *sample[i]) {
                Eigen::Vector3d a = Eigen::Vector3d::Zero(), e = Eigen::Vector3d::Zero();
                for (const auto& [copy, wt] : p) a += wt * Eigen::Map<const Eigen::Vector3d>(&c0[3 * copy]), e += wt * Eigen::Map<const Eigen::Vector3d>(&c1[3 * copy]);
                x0[i].push_back(b.desc.transform * a);
                x1[i].push_back(end_world(b, w, e));
            }
        }
        for (const Collider* c : colliders)
            for (size_t k = 0; k < sample[i]->size(); ++k) {
                // Relative motion: the collider moves by h v over the step (its velocity at the point).
                const Eigen::Vector3d xr = x1[i][k] - w.h * c->velocity_at(x1[i][k]);
                const SweepQuery sq = c->sweep(x0[i][k], xr, margin);
                if (!sq.contact) continue;
                // The surface to keep the point out of: where the segment enters it; the one the point
                // starts in (it may be thin: the end can lie beyond it); else the end's nearest.
                const ContactQuery q0 = c->query(x0[i][k]);
                const bool inside = !sq.crosses && q0.phi < 0;
                const ContactQuery q = sq.crosses ? sq.at : inside ? q0 : c->query(xr);
                if (!std::isfinite(q.phi) || !q.normal.allFinite()) continue;
                Contact ct;
                ct.a = i;
                ct.pa = (*sample[i])[k];
                ct.B = frame_of(q.normal.normalized());
                ct.phi1 = sq.crosses || inside ? q.normal.dot(xr - q.point) : q.phi;
                ct.v0 = ct.B.transpose() * ((x1[i][k] - x0[i][k]) / w.h - c->velocity_at(q.point));
                ct.mu = c->material().friction;
                ct.e = c->material().restitution;
                contacts.push_back(std::move(ct));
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
    // Body-body: the samples of one body against the other's end-of-step boundary, both ways.
    if (s.body_body && nb > 1) {
        std::vector<std::optional<Hull>> hulls(nb);
        std::vector<std::optional<TriangleMeshSdf>> sdf(nb);
        for (int i = 0; i < nb; ++i)
            if (bodies[i]->desc.collide && !bodies[i]->model->boundary_triangles.empty()) {
                hulls[i] = hull_of(*bodies[i], works[i]);
                auto built = TriangleMeshSdf::build(hulls[i]->mesh);
                if (built) sdf[i] = std::move(*built);
            }
        for (int i = 0; i < nb; ++i)
            for (int j = 0; j < nb; ++j) {
                if (i == j || !sdf[j] || !hulls[i] || sample[i]->empty()) continue;
                const double margin = s.margin * std::max(bodies[i]->model->bbox_diagonal, 1e-300);
                Eigen::AlignedBox3d bj = hulls[j]->box;
                bj.min().array() -= margin, bj.max().array() += margin;
                if (!bj.intersects(hulls[i]->box)) continue;
                for (size_t k = 0; k < sample[i]->size(); ++k) {
                    if (!bj.contains(x1[i][k])) continue;
                    const ContactQuery q = sdf[j]->signed_distance(x1[i][k]);
                    if (!(q.phi < margin) || !q.normal.allFinite()) continue;
                    const MeshClosest cl = sdf[j]->closest(x1[i][k]);
                    if (cl.triangle < 0) continue;
                    const auto& tri = hulls[j]->mesh.triangles[cl.triangle];
                    const Eigen::Vector3d bc = barycentric(cl.point, hulls[j]->mesh.vertices[tri[0]],
                                                           hulls[j]->mesh.vertices[tri[1]], hulls[j]->mesh.vertices[tri[2]]);
                    Contact ct;
                    ct.a = i;
                    ct.b = j;
                    ct.pa = (*sample[i])[k];
                    for (int t = 0; t < 3; ++t)
                        for (const auto& [copy, wt] : copies_of(bodies[j]->model->node_embedding[hulls[j]->nodes[tri[t]]]))
                            ct.pb.emplace_back(copy, wt * bc[t]);
                    ct.B = frame_of(q.normal.normalized());
                    ct.phi1 = q.phi;
                    const Eigen::Vector3d vb = (point_end(*bodies[j], works[j], ct.pb) - point_start(*bodies[j], ct.pb)) / works[i].h;
                    ct.v0 = ct.B.transpose() * ((x1[i][k] - x0[i][k]) / works[i].h - vb);
                    ct.mu = s.body_friction;
                    ct.e = s.body_restitution;
                    contacts.push_back(std::move(ct));
                }
            }
    }
    if (contacts.empty()) return;

    // Rows per body, responses, Delassus blocks.
    std::vector<std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>>> rows(nb);
    std::vector<Eigen::MatrixXd> G(nb), Z(nb);
    auto add_rows = [&](int body, const Copies& p, const Eigen::Matrix3d& B) {
        rows[body].push_back(B.transpose() * point_velocity_rows(*bodies[body], works[body], p));
        return 3 * (static_cast<int>(rows[body].size()) - 1);
    };
    for (auto& c : contacts) {
        c.ca = add_rows(c.a, c.pa, c.B);
        if (c.b >= 0) c.cb = add_rows(c.b, c.pb, c.B);
    }
    for (int i = 0; i < nb; ++i) {
        if (rows[i].empty()) continue;
        G[i].resize(3 * static_cast<int>(rows[i].size()), works[i].D);
        for (size_t r = 0; r < rows[i].size(); ++r) G[i].middleRows(3 * static_cast<int>(r), 3) = rows[i][r];
        Z[i] = constrained_response(*bodies[i], works[i], G[i]);
    }
    const double gmag = gravity.norm();
    for (auto& c : contacts) {
        c.W = G[c.a].middleRows(c.ca, 3) * Z[c.a].middleCols(c.ca, 3);
        if (c.b >= 0) c.W += G[c.b].middleRows(c.cb, 3) * Z[c.b].middleCols(c.cb, 3);
        const double h = works[c.a].h;
        const double diag = bodies[c.a]->model->bbox_diagonal > 0 ? bodies[c.a]->model->bbox_diagonal : 1.0;
        c.target = c.v0[0] - (c.phi1 + s.slop * diag) / h;
        const double threshold = std::max(2 * gmag * h, 1e-4);
        if (c.e > 0 && c.v0[0] < -threshold && c.phi1 < 0) c.target = std::max(c.target, -c.e * c.v0[0]);
    }
    // Projected Gauss-Seidel on the impulses.
    std::vector<Eigen::VectorXd> du(nb);
    for (int i = 0; i < nb; ++i)
        if (!rows[i].empty()) du[i] = Eigen::VectorXd::Zero(works[i].D);
    auto velocity = [&](const Contact& c) {
        Eigen::Vector3d v = c.v0 + G[c.a].middleRows(c.ca, 3) * du[c.a];
        if (c.b >= 0) v -= G[c.b].middleRows(c.cb, 3) * du[c.b];
        return v;
    };
    auto apply = [&](const Contact& c, const Eigen::Vector3d& dl) {
        du[c.a] += Z[c.a].middleCols(c.ca, 3) * dl;
        if (c.b >= 0) du[c.b] -= Z[c.b].middleCols(c.cb, 3) * dl;
    };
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
            change = std::max(change, dl.cwiseAbs().maxCoeff());
        }
        // Converged: no impulse moved by more than 1e-9 of the largest (the velocities it leaves
        // are below 1e-9 of the contact velocities).
        double largest = 0;
        for (const auto& c : contacts) largest = std::max(largest, c.lambda.cwiseAbs().maxCoeff());
        if (!(change > 1e-9 * largest)) break;
    }
    for (int i = 0; i < nb; ++i)
        if (!rows[i].empty()) apply_velocity_change(*bodies[i], works[i], du[i]);
    for (auto& c : contacts) {
        const Eigen::Vector3d v = velocity(c);
        const double phi = c.phi1 + works[c.a].h * (v[0] - c.v0[0]);
        Body& b = *bodies[c.a];
        if (c.lambda[0] > 0 || phi < 0) b.last_contacts++;
        b.last_penetration = std::max(b.last_penetration, -phi);
        if (c.b >= 0 && (c.lambda[0] > 0 || phi < 0)) bodies[c.b]->last_contacts++;
    }
}

}  // namespace hm::rt
