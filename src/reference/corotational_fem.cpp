// Full-space co-rotational linear FEM, linearly implicit backward Euler
// (reference solver for accuracy measurements; see reference.hpp).
#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include "hybridmodal/fem.hpp"
#include "hybridmodal/reference.hpp"
#include "reference/polar.hpp"
#include "reference/reference_contact.hpp"

namespace hm::reference {

using Mat12 = Eigen::Matrix<double, 12, 12>;
using Vec12 = Eigen::Matrix<double, 12, 1>;

struct CorotationalFem::Impl {
    std::vector<std::array<int32_t, 4>> tets;
    std::vector<Mat12, Eigen::aligned_allocator<Mat12>> Ke;  // rest element stiffness
    std::vector<Eigen::Matrix3d> Dm_inv;                     // inverse rest edge matrix per tet
    double alpha = 0, beta = 0;
    int n = 0, nf = 0;
    std::vector<int> free_of_dof;   // 3n -> free index or -1
    std::vector<int> dof_of_free;   // nf -> dof
    Eigen::SparseMatrix<double> A;  // nf x nf system matrix (fixed pattern)
    std::vector<double> Mvals;      // M_ff in A's storage order
    std::vector<int> slot;          // per tet, 144 entries (row-major 12x12): index into A's values or -1
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
    // Contact (reference_contact.cpp).
    std::vector<Collider> colliders;
    std::vector<int32_t> contact_nodes;  // tested (free) nodes
    CorotationalFem::ContactDesc contact;
    double diag = 0;                     // rest bbox diagonal [m]
    std::vector<double> node_diag;       // per node: its body's rest bbox diagonal [m]
    std::vector<int32_t> body;           // per node: its body (bodies > 1 only)
    std::vector<std::vector<std::array<int32_t, 3>>> faces;  // per body: outward boundary triangles
    std::map<std::pair<int, int>, std::array<int32_t, 3>> last_face;  // body-body: last step's faces
    CorotationalFem::ContactStats last;
    std::map<std::pair<int, int>, Eigen::Vector3d> warm;  // last step's impulses (warm start)
    // Soft position constraints (springs to targets).
    struct Soft {
        int node;
        Eigen::Vector3d target;  // [m]
        double k;                // [N/m]
        std::array<int, 3> slot; // A's diagonal entries of the node's free DOFs (-1: anchored)
    };
    std::vector<Soft> soft;

    // Polar rotation of F = Ds Dm^-1 of tet e at positions x.
    void element(const Eigen::VectorXd& x, size_t e, Eigen::Matrix3d& R) const {
        const auto& t = tets[e];
        Eigen::Matrix3d Ds;
        for (int c = 0; c < 3; ++c) Ds.col(c) = x.segment<3>(3 * t[c + 1]) - x.segment<3>(3 * t[0]);
        R = polar_rotation(Ds * Dm_inv[e]);
    }
    // f_e = -R K_e (R^T x_e - X_e), accumulated into f (3n).
    void add_force(const Eigen::VectorXd& X, const Eigen::VectorXd& x, size_t e, const Eigen::Matrix3d& R,
                   Eigen::VectorXd& f) const {
        const auto& t = tets[e];
        Vec12 y;
        for (int a = 0; a < 4; ++a)
            y.segment<3>(3 * a) = R.transpose() * x.segment<3>(3 * t[a]) - X.segment<3>(3 * t[a]);
        const Vec12 k = Ke[e] * y;
        for (int a = 0; a < 4; ++a) f.segment<3>(3 * t[a]) -= R * k.segment<3>(3 * a);
    }
};

namespace {
Status validate(const TetMesh& mesh, const CorotationalFem::Desc& d) {
    const size_t nt = mesh.tets.size();
    const int n = static_cast<int>(mesh.nodes.size());
    auto fail = [](const std::string& m) { return Status::error("CorotationalFem: " + m); };
    if (d.E.size() != nt || d.nu.size() != nt || d.rho.size() != nt)
        return fail("E, nu, rho need one value per tet (" + std::to_string(nt) + ")");
    if (!d.rigid.empty() && d.rigid.size() != nt) return fail("rigid needs one flag per tet or none");
    if (!d.anchored.empty() && d.anchored.size() != static_cast<size_t>(n))
        return fail("anchored needs one flag per node or none");
    if (!(d.alpha >= 0) || !(d.beta >= 0) || !std::isfinite(d.alpha) || !std::isfinite(d.beta))
        return fail("alpha, beta must be finite and >= 0");
    if (!(d.rigid_factor > 0) || !std::isfinite(d.rigid_factor))
        return fail("rigid_factor must be finite and > 0");
    if (!(d.rigid_nu >= 0 && d.rigid_nu < 0.5)) return fail("rigid_nu must be in [0, 0.5)");
    for (const auto& t : mesh.tets)
        for (int a : t)
            if (a < 0 || a >= n) return fail("tet node index out of range");
    const auto& c = d.contact;
    if (!(c.margin >= 0) || !std::isfinite(c.margin)) return fail("contact.margin must be finite and >= 0");
    if (!(c.slop >= 0) || !std::isfinite(c.slop)) return fail("contact.slop must be finite and >= 0");
    if (!(c.restitution_speed >= 0) || !std::isfinite(c.restitution_speed))
        return fail("contact.restitution_speed must be finite and >= 0 [m/s]");
    if (c.max_iterations < 1) return fail("contact.max_iterations must be >= 1");
    if (!(c.tolerance > 0) || !std::isfinite(c.tolerance)) return fail("contact.tolerance must be finite and > 0");
    if (c.max_detection_passes < 1) return fail("contact.max_detection_passes must be >= 1");
    if (!c.bodies.empty()) {
        if (c.bodies.size() != static_cast<size_t>(n)) return fail("contact.bodies needs one body per node or none");
        for (size_t i = 0; i < c.bodies.size(); ++i)
            if (c.bodies[i] < 0 || c.bodies[i] >= n)
                return fail("contact.bodies[" + std::to_string(i) + "] = " + std::to_string(c.bodies[i]) +
                            " is not a body index (0 .. nodes - 1)");
        for (size_t e = 0; e < nt; ++e)
            for (int a : mesh.tets[e])
                if (c.bodies[a] != c.bodies[mesh.tets[e][0]])
                    return fail("contact.bodies: tet " + std::to_string(e) + " joins two bodies");
    }
    if (!(c.body_friction >= 0) || !std::isfinite(c.body_friction))
        return fail("contact.body_friction must be finite and >= 0");
    if (!(c.body_restitution >= 0 && c.body_restitution <= 1))
        return fail("contact.body_restitution must be in [0, 1]");
    for (size_t k = 0; k < c.nodes.size(); ++k)
        if (c.nodes[k] < 0 || c.nodes[k] >= n)
            return fail("contact.nodes[" + std::to_string(k) + "] = " + std::to_string(c.nodes[k]) +
                        " is not a node (the mesh has " + std::to_string(n) + ")");
    for (size_t e = 0; e < nt; ++e) {
        if (!(d.rho[e] > 0) || !std::isfinite(d.rho[e]))
            return fail("rho must be finite and > 0 (tet " + std::to_string(e) + ")");
        if (!d.rigid.empty() && d.rigid[e]) continue;
        if (!(d.E[e] > 0) || !std::isfinite(d.E[e]) || !(d.nu[e] >= 0 && d.nu[e] < 0.5))
            return fail("invalid E or nu at tet " + std::to_string(e));
    }
    return Status::ok();
}
}  // namespace

CorotationalFem::CorotationalFem(const TetMesh& mesh, const Desc& d) : impl_(std::make_unique<Impl>()) {
    auto& I = *impl_;
    const size_t nt = mesh.tets.size();
    const int n = static_cast<int>(mesh.nodes.size());
    I.n = n;
    status_ = validate(mesh, d);
    if (!status_) return;
    auto is_rigid = [&](size_t e) { return !d.rigid.empty() && d.rigid[e]; };
    double maxE = 0;
    bool any_rigid = false;
    for (size_t e = 0; e < nt; ++e) {
        if (is_rigid(e))
            any_rigid = true;
        else
            maxE = std::max(maxE, d.E[e]);
    }
    std::vector<double> E = d.E, nu = d.nu;
    if (any_rigid) {
        if (maxE == 0)  // only rigid tets: stiffen whatever E they were given
            for (size_t e = 0; e < nt; ++e)
                if (std::isfinite(d.E[e])) maxE = std::max(maxE, d.E[e]);
        if (!(maxE > 0)) {
            status_ = Status::error(
                "CorotationalFem: no deformable tet and no positive E to derive the rigid stiffness from");
            return;
        }
        rigid_E_ = d.rigid_factor * maxE;
        for (size_t e = 0; e < nt; ++e)
            if (is_rigid(e)) {
                E[e] = rigid_E_;
                nu[e] = d.rigid_nu;
            }
    }

    const auto asmb = fem::assemble(mesh.nodes, mesh.tets, E, nu, d.rho, d.lumped);
    K0_ = asmb.K;
    M_ = asmb.M;
    lumped_ = asmb.lumped;
    I.tets = mesh.tets;
    I.alpha = d.alpha;
    I.beta = d.beta;
    X_.resize(3 * n);
    for (int i = 0; i < n; ++i) X_.segment<3>(3 * i) = mesh.nodes[i];
    x_ = X_;
    v_ = Eigen::VectorXd::Zero(3 * n);
    anchored_ = d.anchored.empty() ? std::vector<uint8_t>(n, 0) : d.anchored;

    I.Ke.resize(nt);
    I.Dm_inv.resize(nt);
    for (size_t e = 0; e < nt; ++e) {
        const auto& t = mesh.tets[e];
        const std::array<Eigen::Vector3d, 4> x{mesh.nodes[t[0]], mesh.nodes[t[1]], mesh.nodes[t[2]],
                                               mesh.nodes[t[3]]};
        I.Ke[e] = fem::tet_stiffness(x, E[e], nu[e]);
        Eigen::Matrix3d Dm;
        for (int c = 0; c < 3; ++c) Dm.col(c) = x[c + 1] - x[0];
        I.Dm_inv[e] = Dm.inverse();
    }

    // Free DOFs and the fixed sparsity pattern of the system matrix.
    I.free_of_dof.assign(3 * n, -1);
    for (int i = 0; i < n; ++i)
        if (!anchored_[i])
            for (int c = 0; c < 3; ++c) {
                I.free_of_dof[3 * i + c] = static_cast<int>(I.dof_of_free.size());
                I.dof_of_free.push_back(3 * i + c);
            }
    I.nf = static_cast<int>(I.dof_of_free.size());
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(nt * 144 + M_.nonZeros());
    for (const auto& t : mesh.tets)
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b)
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) {
                        const int r = I.free_of_dof[3 * t[a] + i], c = I.free_of_dof[3 * t[b] + j];
                        if (r >= 0 && c >= 0) trip.emplace_back(r, c, 1.0);
                    }
    for (int k = 0; k < M_.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(M_, k); it; ++it) {
            const int r = I.free_of_dof[it.row()], c = I.free_of_dof[it.col()];
            if (r >= 0 && c >= 0) trip.emplace_back(r, c, 1.0);
        }
    I.A.resize(I.nf, I.nf);
    I.A.setFromTriplets(trip.begin(), trip.end());
    I.A.makeCompressed();
    const double* base = I.A.valuePtr();
    I.Mvals.assign(I.A.nonZeros(), 0.0);
    for (int k = 0; k < M_.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(M_, k); it; ++it) {
            const int r = I.free_of_dof[it.row()], c = I.free_of_dof[it.col()];
            if (r >= 0 && c >= 0) I.Mvals[&I.A.coeffRef(r, c) - base] += it.value();
        }
    I.slot.assign(nt * 144, -1);
    for (size_t e = 0; e < nt; ++e) {
        const auto& t = mesh.tets[e];
        for (int p = 0; p < 12; ++p)
            for (int q = 0; q < 12; ++q) {
                const int r = I.free_of_dof[3 * t[p / 3] + p % 3], c = I.free_of_dof[3 * t[q / 3] + q % 3];
                if (r >= 0 && c >= 0)
                    I.slot[e * 144 + p * 12 + q] = static_cast<int>(&I.A.coeffRef(r, c) - base);
            }
    }
    if (I.nf > 0) I.ldlt.analyzePattern(I.A);

    // Contact: the tested nodes (tet boundary by default), never anchored ones.
    I.colliders = d.contact.colliders;
    I.contact = d.contact;
    I.contact.colliders.clear();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (const auto& p : mesh.nodes) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    I.diag = n > 0 ? (hi - lo).norm() : 0.0;
    // Bodies: each one's diagonal (margin and slop scale with it) and boundary triangles.
    int nbodies = 1;
    for (int32_t b : d.contact.bodies) nbodies = std::max(nbodies, b + 1);
    const auto bfaces = boundary_faces(mesh);
    I.node_diag.assign(n, I.diag);
    if (nbodies > 1) {
        I.body = d.contact.bodies;
        std::vector<Eigen::Vector3d> blo(nbodies, Eigen::Vector3d::Constant(1e300)), bhi(nbodies, -blo[0]);
        for (int i = 0; i < n; ++i) {
            blo[I.body[i]] = blo[I.body[i]].cwiseMin(mesh.nodes[i]);
            bhi[I.body[i]] = bhi[I.body[i]].cwiseMax(mesh.nodes[i]);
        }
        for (int i = 0; i < n; ++i) I.node_diag[i] = (bhi[I.body[i]] - blo[I.body[i]]).norm();
        I.faces.resize(nbodies);
        for (const auto& f : bfaces) I.faces[I.body[f[0]]].push_back(f);
    }
    std::vector<uint8_t> tested(n, 0);
    if (d.contact.nodes.empty()) {
        for (const auto& f : bfaces)
            for (int32_t a : f) tested[a] = 1;
    } else {
        for (int32_t a : d.contact.nodes) tested[a] = 1;
    }
    for (int i = 0; i < n; ++i)
        if (tested[i] && !anchored_[i]) I.contact_nodes.push_back(i);
}

CorotationalFem::~CorotationalFem() = default;
CorotationalFem::CorotationalFem(CorotationalFem&&) noexcept = default;
CorotationalFem& CorotationalFem::operator=(CorotationalFem&&) noexcept = default;

Result<CorotationalFem> CorotationalFem::create(const TetMesh& mesh, const Desc& desc) {
    CorotationalFem f(mesh, desc);
    if (!f.status()) return f.status();
    return f;
}

Result<size_t> CorotationalFem::add_soft_constraint(int node, const Eigen::Vector3d& target, double stiffness) {
    using R = Result<size_t>;
    if (!status_) return status_;
    auto& I = *impl_;
    if (node < 0 || node >= I.n)
        return R::failure("CorotationalFem::add_soft_constraint: node " + std::to_string(node) +
                          " is not a node (the mesh has " + std::to_string(I.n) + ")");
    if (!(stiffness > 0) || !std::isfinite(stiffness))
        return R::failure("CorotationalFem::add_soft_constraint: stiffness must be finite and > 0 [N/m]");
    if (!target.allFinite()) return R::failure("CorotationalFem::add_soft_constraint: target must be finite");
    Impl::Soft c{node, target, stiffness, {-1, -1, -1}};
    for (int d = 0; d < 3; ++d) {
        const int r = I.free_of_dof[3 * node + d];
        if (r < 0) continue;
        for (Eigen::SparseMatrix<double>::InnerIterator it(I.A, r); it; ++it)
            if (it.row() == r) c.slot[d] = static_cast<int>(&it.valueRef() - I.A.valuePtr());
        if (c.slot[d] < 0)  // a free node in no tet: no diagonal entry in the pattern
            return R::failure("CorotationalFem::add_soft_constraint: node " + std::to_string(node) +
                              " belongs to no tet");
    }
    I.soft.push_back(c);
    return I.soft.size() - 1;
}

Status CorotationalFem::set_soft_target(size_t i, const Eigen::Vector3d& target) {
    auto& soft = impl_->soft;
    if (i >= soft.size())
        return Status::error("CorotationalFem::set_soft_target: no soft constraint " + std::to_string(i) +
                             " (there are " + std::to_string(soft.size()) + ")");
    if (!target.allFinite()) return Status::error("CorotationalFem::set_soft_target: target must be finite");
    soft[i].target = target;
    return Status::ok();
}

Eigen::Vector3d CorotationalFem::soft_force(size_t i) const {
    const auto& soft = impl_->soft;
    if (i >= soft.size()) return Eigen::Vector3d::Zero();
    return -soft[i].k * (x_.segment<3>(3 * soft[i].node) - soft[i].target);
}

size_t CorotationalFem::soft_constraints() const { return impl_->soft.size(); }

Status CorotationalFem::set_collider_pose(size_t i, const ColliderPose& pose, const ColliderVelocity& velocity) {
    auto& cols = impl_->colliders;
    if (i >= cols.size())
        return Status::error("CorotationalFem::set_collider_pose: no collider " + std::to_string(i) + " (there are " +
                             std::to_string(cols.size()) + ")");
    Collider c = cols[i];
    if (auto st = c.set_pose(pose); !st) return Status::error("CorotationalFem::set_collider_pose: " + st.message());
    if (auto st = c.set_velocity(velocity); !st)
        return Status::error("CorotationalFem::set_collider_pose: " + st.message());
    cols[i] = std::move(c);
    return Status::ok();
}

const std::vector<Collider>& CorotationalFem::colliders() const { return impl_->colliders; }
const std::vector<int32_t>& CorotationalFem::contact_nodes() const { return impl_->contact_nodes; }
const CorotationalFem::ContactStats& CorotationalFem::last_contact() const { return impl_->last; }

std::vector<Eigen::Vector3d> CorotationalFem::node_positions() const {
    std::vector<Eigen::Vector3d> p(x_.size() / 3);
    for (size_t i = 0; i < p.size(); ++i) p[i] = x_.segment<3>(3 * i);
    return p;
}

void CorotationalFem::set_state(const Eigen::VectorXd& x, const Eigen::VectorXd& v) {
    if (x.size() == x_.size()) x_ = x;
    if (v.size() == v_.size()) v_ = v;
}

std::vector<Eigen::Matrix3d> CorotationalFem::rotations(const Eigen::VectorXd& x) const {
    std::vector<Eigen::Matrix3d> R(impl_->tets.size());
    if (x.size() != X_.size()) return R;
    for (size_t e = 0; e < R.size(); ++e) impl_->element(x, e, R[e]);
    return R;
}

Eigen::VectorXd CorotationalFem::elastic_force(const Eigen::VectorXd& x) const {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(X_.size());
    if (x.size() != X_.size() || !status_) return f;
    Eigen::Matrix3d R;
    for (size_t e = 0; e < impl_->tets.size(); ++e) {
        impl_->element(x, e, R);
        impl_->add_force(X_, x, e, R, f);
    }
    return f;
}

Status CorotationalFem::step(double h, const Eigen::VectorXd& f_ext) {
    if (!status_) return status_;
    if (!(h > 0) || !std::isfinite(h))
        return Status::error("CorotationalFem::step: h must be finite and > 0");
    if (f_ext.size() != x_.size())
        return Status::error("CorotationalFem::step: f_ext needs " + std::to_string(x_.size()) + " entries");
    auto& I = *impl_;
    if (I.nf == 0) return Status::ok();
    // System values: (1 + h alpha) M + (h beta + h^2) K(x0); elastic force at x0.
    double* val = I.A.valuePtr();
    const double cm = 1.0 + h * I.alpha, ck = h * I.beta + h * h;
    for (size_t k = 0; k < I.Mvals.size(); ++k) val[k] = cm * I.Mvals[k];
    Eigen::VectorXd fel = Eigen::VectorXd::Zero(x_.size());
    Eigen::Matrix3d R;
    for (size_t e = 0; e < I.tets.size(); ++e) {
        I.element(x_, e, R);
        I.add_force(X_, x_, e, R, fel);
        const int* s = &I.slot[e * 144];
        const Mat12& K = I.Ke[e];
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) {
                const Eigen::Matrix3d blk = R * K.block<3, 3>(3 * a, 3 * b) * R.transpose();
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) {
                        const int sl = s[(3 * a + i) * 12 + 3 * b + j];
                        if (sl >= 0) val[sl] += ck * blk(i, j);
                    }
            }
    }
    // Soft constraints: h^2 k on the node's diagonal, the spring force at x0 on the right.
    for (const auto& c : I.soft) {
        for (int d = 0; d < 3; ++d)
            if (c.slot[d] >= 0) val[c.slot[d]] += h * h * c.k;
        fel.segment<3>(3 * c.node) -= c.k * (x_.segment<3>(3 * c.node) - c.target);
    }
    I.ldlt.factorize(I.A);
    if (I.ldlt.info() != Eigen::Success)
        return Status::error("CorotationalFem::step: sparse LDLT factorisation failed; state left unchanged");
    const Eigen::VectorXd rhs_full = M_ * v_ + h * (f_ext + fel);
    Eigen::VectorXd rhs(I.nf);
    for (int k = 0; k < I.nf; ++k) rhs[k] = rhs_full[I.dof_of_free[k]];
    const Eigen::VectorXd vf = I.ldlt.solve(rhs);
    if (!vf.allFinite())
        return Status::error(
            "CorotationalFem::step: the solve produced non-finite values; state left unchanged");
    Eigen::VectorXd v = Eigen::VectorXd::Zero(x_.size());
    for (int k = 0; k < I.nf; ++k) v[I.dof_of_free[k]] = vf[k];
    ContactStats cstats;
    if ((!I.colliders.empty() || I.faces.size() > 1) && !I.contact_nodes.empty()) {
        detail::ContactStep cs;
        cs.h = h;
        cs.margin = I.contact.margin;
        cs.slop = I.contact.slop;
        cs.node_diag = &I.node_diag;
        if (I.faces.size() > 1) {
            cs.body_of_node = &I.body;
            cs.faces = &I.faces;
            cs.body_friction = I.contact.body_friction;
            cs.body_restitution = I.contact.body_restitution;
            cs.last_face = &I.last_face;
        }
        cs.restitution_speed = I.contact.restitution_speed;
        cs.velocity_tol = I.contact.tolerance * std::max(I.diag, 1e-12) / h;
        cs.max_iterations = I.contact.max_iterations;
        cs.warm = &I.warm;
        cs.max_passes = I.contact.max_detection_passes;
        cs.x0 = &x_;
        cs.f_ext = &f_ext;
        cs.lumped = &lumped_;
        cs.free_of_dof = &I.free_of_dof;
        cs.nf = I.nf;
        cs.solve = [&I](const Eigen::MatrixXd& X) -> Eigen::MatrixXd { return I.ldlt.solve(X); };
        detail::solve_node_contacts(cs, I.contact_nodes, I.colliders, v, cstats);
        if (!v.allFinite())
            return Status::error(
                "CorotationalFem::step: the contact solve produced non-finite values; state left unchanged");
    }
    I.last = cstats;
    v_ = std::move(v);
    x_ += h * v_;
    return Status::ok();
}

BodyUnion make_body_union(const std::vector<TetMesh>& meshes) {
    BodyUnion u;
    u.node_offset.push_back(0);
    u.tet_offset.push_back(0);
    for (size_t k = 0; k < meshes.size(); ++k) {
        const TetMesh& m = meshes[k];
        const int32_t off = u.node_offset.back();
        u.mesh.nodes.insert(u.mesh.nodes.end(), m.nodes.begin(), m.nodes.end());
        for (const auto& t : m.tets) u.mesh.tets.push_back({t[0] + off, t[1] + off, t[2] + off, t[3] + off});
        for (size_t e = 0; e < m.tets.size(); ++e)
            u.mesh.tet_attribute.push_back(e < m.tet_attribute.size() ? m.tet_attribute[e] : 0);
        u.body.insert(u.body.end(), m.nodes.size(), static_cast<int32_t>(k));
        u.node_offset.push_back(off + static_cast<int32_t>(m.nodes.size()));
        u.tet_offset.push_back(u.tet_offset.back() + static_cast<int32_t>(m.tets.size()));
    }
    u.mesh.source = "union of " + std::to_string(meshes.size()) + " meshes";
    return u;
}

Result<CorotationalFem::Desc> CorotationalFem::from_scene(const TetMesh& mesh, const SceneDesc& scene,
                                                          const std::vector<int32_t>& tet_region) {
    using R = Result<Desc>;
    const size_t nt = mesh.tets.size();
    if (tet_region.size() != nt)
        return R::failure("CorotationalFem::from_scene: tet_region has " + std::to_string(tet_region.size()) +
                          " entries, the mesh " + std::to_string(nt) + " tets");
    Desc d;
    d.E.resize(nt);
    d.nu.resize(nt);
    d.rho.resize(nt);
    d.rigid.assign(nt, 0);
    double maxE = 0;
    std::vector<const Material*> mat(scene.regions.size(), nullptr);
    for (size_t r = 0; r < scene.regions.size(); ++r) {
        const auto it = scene.materials.find(scene.regions[r].material);
        if (it == scene.materials.end())
            return R::failure("CorotationalFem::from_scene: region '" + scene.regions[r].name +
                              "': unknown material '" + scene.regions[r].material + "'");
        mat[r] = &it->second;
    }
    for (size_t e = 0; e < nt; ++e) {
        const int r = tet_region[e];
        if (r < 0 || r >= static_cast<int>(scene.regions.size()))
            return R::failure("CorotationalFem::from_scene: tet " + std::to_string(e) + " has region " +
                              std::to_string(r) + ", the scene " + std::to_string(scene.regions.size()) +
                              " regions");
        const Material& m = *mat[r];
        d.rho[e] = m.rho;
        if (scene.regions[r].kind == RegionKind::Rigid) {
            d.rigid[e] = 1;
        } else {
            d.E[e] = m.E;
            d.nu[e] = m.nu;
            maxE = std::max(maxE, m.E);
        }
    }
    for (size_t e = 0; e < nt; ++e)
        if (d.rigid[e]) {
            d.E[e] = d.rigid_factor * maxE;  // what the constructor uses with the default factor
            d.nu[e] = d.rigid_nu;
        }
    d.anchored.assign(mesh.nodes.size(), 0);
    for (const auto& b : scene.anchors)
        for (size_t i = 0; i < mesh.nodes.size(); ++i)
            if (b.contains(mesh.nodes[i])) d.anchored[i] = 1;
    d.lumped = scene.lumped_mass;
    d.alpha = scene.simulation.alpha;
    d.beta = scene.simulation.beta;
    return d;
}

}  // namespace hm::reference
