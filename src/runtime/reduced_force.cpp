// Force projection into the reduced space (backend.hpp ForceProjection): warped deformable
// regions J^T f (consistent, default) or sum_i Phi_i^T R(w_i)^T f_i (rotated, the paper's).
#include <Eigen/Eigenvalues>

#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/warping.hpp"
#include "backend/cpu/modal_pass.hpp"
#include "runtime/body.hpp"

namespace hm::rt {

ForceField predicted_field(const Body& b, const Eigen::Vector3d& gravity_world) {
    const Model& m = *b.model;
    const Eigen::Matrix3d Rt = b.desc.transform.linear();
    ForceField F;
    F.center = m.frame_com;
    F.projection = b.desc.force_projection;
    if (b.floating) {
        F.omega = Rt.transpose() * b.frame.omega();  // gravity moves the frame, not the modes
    } else if (b.desc.gravity) {
        F.accel = Rt.transpose() * gravity_world;
    }
    return F;
}

namespace {

bool same(const ForceField& a, const ForceField& b) {
    return a.accel == b.accel && a.omega == b.omega && a.center == b.center && a.projection == b.projection;
}

}  // namespace

Eigen::VectorXd reduced_force(const Body& body, const ForceField& field, const PassContext& ctx, bool* reused) {
    if (reused) *reused = false;
    const Model& m = *body.model;
    Eigen::VectorXd f = Eigen::VectorXd::Zero(m.total_modes);
    const bool warping = body.desc.warping;
    const bool spin = field.omega.squaredNorm() > 0;
    if (field.accel.squaredNorm() > 0 || spin) {
        if (warping) {
            // One pass over the float basis (R(w) and the projection to ~1e-7 relative), or
            // the same pass's result from the reconstruction that preceded this step.
            const auto& P = body.fused;
            if (P.valid && same(P.field, field) && P.q.size() == body.q.size() && P.q == body.q) {
                f = P.f;
                if (reused) *reused = true;
            } else {
                cpu::PassBody pb;
                pb.q = body.q.data();
                pb.field = &field;
                pb.projection = f.data();
                cpu::modal_pass(m, &pb, 1, ctx.threads, ctx.pf);
            }
        } else {
            for (const auto& R : m.regions) {
                const int k = R.modes();
                if (k == 0) continue;
                if (!spin) {  // uniform acceleration without warping: precomputed projection (exact, double)
                    f.segment(R.offset, k) += R.mass_phi * field.accel;
                    continue;
                }
                Eigen::VectorXd fl(3 * R.local_nodes());
                for (int i = 0; i < R.local_nodes(); ++i)
                    fl.segment<3>(3 * i) =
                        R.node_mass[i] * (field.accel - field.omega.cross(field.omega.cross(m.rest_positions[R.nodes[i]] - field.center)));
                f.segment(R.offset, k) += R.phi.transpose() * fl;
            }
        }
    }
    // Point forces: per node, exact (double), rotated (Phi^T R(w)^T F) in the warped tier. Their
    // consistent form J^T F, taken at the start of the step like every load, is unstable there for
    // a large load on one node: its change over a step (the load stiffness) then dwarfs K, and a
    // 1e4 N tip force on the stability atlas's bar went from bounded (E_max / W_in 0.45) to an
    // energy gain (1.83) and 15 rad of rotation (docs/STABILITY.md). The distributed fields above
    // do not. The rotation-aware nonlinear tier (nonlinear + warping) takes its elastic forces
    // through the exact Jacobian J = W Phi + dW/dw(Phi q) Psi, and with the consistent projection
    // its point forces go the same way, J^T F = d(F.x)/dq: there the rotated form gained 61.9x the
    // work put in on that 1e4 N force, J^T F stays bounded (0.74) and is 8x more accurate
    // (docs/RUNTIME.md "Force projection").
    const bool point_jacobian = warping && body.desc.nonlinear && body.desc.force_projection == ForceProjection::Consistent;
    for (const auto& [c, F] : body.forces) {
        const auto& R = m.regions[m.copy_region[c]];
        const int k = R.modes(), l = m.copy_local[c];
        if (k == 0) continue;
        const Eigen::Map<const Eigen::VectorXd> qr(body.q.data() + R.offset, k);
        if (point_jacobian && R.kind == RegionKind::Deformable) {
            const auto phi = R.phi.middleRows<3>(3 * l);
            const auto psi = R.psi.middleRows<3>(3 * l);
            const Eigen::Vector3d w = psi * qr, uL = phi * qr;
            const Eigen::Vector3d Fw = warp::W<double>(w).transpose() * F;  // J^T F = Phi^T W^T F + Psi^T (dW/dw)^T F
            f.segment(R.offset, k) += phi.transpose() * Fw + psi.transpose() * (warp::dW_dw<double>(w, uL).transpose() * F);
            continue;
        }
        const Eigen::Vector3d Fl = warping ? warp::apply_RT<double>(R.psi.middleRows<3>(3 * l) * qr, F) : F;
        f.segment(R.offset, k) += R.phi.middleRows<3>(3 * l).transpose() * Fl;
    }
    return f;
}

void sync_transform(Body& b) {
    const Eigen::Matrix3d R = b.frame.R.toRotationMatrix();
    b.desc.transform.linear() = R;
    b.desc.transform.translation() = b.frame.p - R * b.model->frame_com;
}

void init_frame(Body& b, const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
    const Model& m = *b.model;
    Frame& F = b.frame;
    F.R = Eigen::Quaterniond(b.desc.transform.linear()).normalized();
    F.p = b.desc.transform * m.frame_com;
    F.V = v;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> rest(m.frame_inertia, Eigen::EigenvaluesOnly);
    F.I_floor = std::max(1e-300, 0.1 * rest.eigenvalues().minCoeff());
    set_frame_inertia(b);
    const Eigen::Matrix3d R = F.R.toRotationMatrix();
    F.L = R * F.inertia() * (R.transpose() * w);
    sync_transform(b);
}

void set_frame_inertia(Body& b) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(b.model->frame_inertia_at(b.q));
    Frame& F = b.frame;
    F.P = es.eigenvectors();
    if (F.P.determinant() < 0) F.P.col(2) *= -1;
    F.I = es.eigenvalues().cwiseMax(F.I_floor);
}

Eigen::Vector3d copy_position(const Body& b, int copy) { return copy_position(b, b.q, copy); }

Eigen::Vector3d copy_position(const Body& b, const Eigen::VectorXd& q, int copy) {
    const Model& m = *b.model;
    const auto& R = m.regions[m.copy_region[copy]];
    const int l = m.copy_local[copy];
    const Eigen::Vector3d X = m.rest_positions[R.nodes[l]];
    if (R.modes() == 0) return X;
    const Eigen::Map<const Eigen::VectorXd> qr(q.data() + R.offset, R.modes());
    const Eigen::Vector3d uL = R.phi.middleRows<3>(3 * l) * qr;
    return X + (b.desc.warping ? warp::apply_W<double>(Eigen::Vector3d(R.psi.middleRows<3>(3 * l) * qr), uL) : uL);
}

void copy_positions(const Body& body, std::vector<double>& out) {
    reconstruct_copies(*body.model, body.q.data(), body.desc.warping, out);
}

double gravity_potential(const Model& m, const std::vector<double>& copies, const Eigen::Vector3d& g) {
    double V = 0;
    for (const auto& R : m.regions)
        for (int i = 0; i < R.local_nodes(); ++i)
            V -= R.node_mass[i] * g.dot(Eigen::Map<const Eigen::Vector3d>(&copies[3 * static_cast<size_t>(R.copy_offset + i)]) -
                                        m.rest_positions[R.nodes[i]]);
    return V;
}

}  // namespace hm::rt
