// Reduced co-rotational elastic forces of the nonlinear tier (nonlinear_force.hpp).
//
// Per element, with y_a = R^T x_a - X_a and H = sum_a y_a g_a^T = R^T F - I, the rest element
// stiffness acts as (K_e y)_a = V sigma(H) g_a, sigma(H) = mu (H + H^T) + lambda tr(H) I (the
// linear tet of fem::tet_stiffness written without its 12 x 12 matrix). So the force on node a
// is -V R sigma(H) g_a, and the tangent's columns are the same map applied to R^T Phi_b.
//
// With warped kinematics (rotation-aware: x_a = X_a + W(Psi_a q) Phi_a q, the backends' maths)
// Phi_a becomes the node's exact Jacobian J_a = dx_a/dq = W Phi_a + dW/dw(w, Phi_a q) Psi_a, so
// the force is still -dE/dq (conservative) and the tangent is its Gauss-Newton form J^T K J.
#include "runtime/nonlinear_force.hpp"

#include <Eigen/Dense>

#include "hybridmodal/warping.hpp"
#include "model/polar.hpp"

namespace hm::rt {

namespace {

// F, its polar rotation, H = R^T F - I and the stress sigma(H) of element e at q.
struct ElementState {
    Eigen::Matrix3d F, R, sigma;
    double energy = 0;  // V (mu |sym H|^2 + lambda/2 tr(H)^2) [J]
};

using NodeRows = Eigen::Matrix<double, 3, Eigen::Dynamic>;

// Node l's position, and with warping its rows of dx/dq (3 x k into J): the exact Jacobian of
// X + W(Psi_l q) Phi_l q. Without warping the rows are Phi_l (read in place by the callers).
Eigen::Vector3d node_state(const Model& m, const RegionModel& R, int l, const Eigen::Ref<const Eigen::VectorXd>& q, bool warped,
                           Eigen::Ref<NodeRows> J) {
    const Eigen::Vector3d X = m.rest_positions[R.nodes[l]];
    const auto phi = R.phi.middleRows(3 * l, 3);
    const Eigen::Vector3d uL = phi * q;
    if (!warped) return X + uL;
    const auto psi = R.psi.middleRows(3 * l, 3);
    const Eigen::Vector3d w = psi * q;
    J.noalias() = warp::W<double>(w) * phi;
    J.noalias() += warp::dW_dw<double>(w, uL) * psi;
    return X + warp::apply_W<double>(w, uL);
}

// node_state of every node the sampled elements touch, each computed once per call (a node is
// shared by several tets).
struct NodeStates {
    const RegionModel& Rg;
    bool warped;
    std::vector<int> slot;  // local node -> its column of x and rows of J; -1: not touched
    Eigen::Matrix3Xd x;
    Eigen::MatrixXd J;      // warped only

    template <class ElementAt>
    NodeStates(const Model& m, const RegionModel& R, const Eigen::Ref<const Eigen::VectorXd>& q, bool w, size_t n, ElementAt&& at)
        : Rg(R), warped(w), slot(static_cast<size_t>(R.local_nodes()), -1) {
        int used = 0;
        for (size_t i = 0; i < n; ++i)
            for (int l : at(i).local)
                if (slot[static_cast<size_t>(l)] < 0) slot[static_cast<size_t>(l)] = used++;
        x.resize(3, used);
        J.resize(warped ? 3 * static_cast<Eigen::Index>(used) : 0, R.modes());
        NodeRows none(3, 0);
        for (int l = 0; l < R.local_nodes(); ++l)
            if (const int c = slot[static_cast<size_t>(l)]; c >= 0)
                x.col(c) = warped ? node_state(m, R, l, q, true, J.middleRows(3 * static_cast<Eigen::Index>(c), 3))
                                  : node_state(m, R, l, q, false, none);
    }
    [[nodiscard]] auto pos(int l) const { return x.col(slot[static_cast<size_t>(l)]); }
    [[nodiscard]] Eigen::Block<const Eigen::MatrixXd> rows(int l) const {
        return warped ? J.middleRows(3 * static_cast<Eigen::Index>(slot[static_cast<size_t>(l)]), 3) : Rg.phi.middleRows(3 * l, 3);
    }
};

// The element's deformation, rotation, stress and energy from its nodes' positions x[a].
ElementState element_state(const TetElement& e, const Eigen::Vector3d (&x)[4]) {
    ElementState s;
    s.F.setZero();
    for (int a = 0; a < 4; ++a) s.F += x[a] * e.g.row(a);
    s.R = fem::polar_rotation(s.F);
    const Eigen::Matrix3d H = s.R.transpose() * s.F - Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d Hs = 0.5 * (H + H.transpose());
    const double tr = H.trace();
    s.sigma = 2 * e.mu * Hs + e.lambda * tr * Eigen::Matrix3d::Identity();
    s.energy = e.volume * (e.mu * Hs.squaredNorm() + 0.5 * e.lambda * tr * tr);
    return s;
}

}  // namespace

void add_element_force(const Model& m, const RegionModel& R, const TetElement& e, const Eigen::Ref<const Eigen::VectorXd>& q,
                       double w, Eigen::Ref<Eigen::VectorXd> f, bool warped) {
    NodeRows J[4];
    Eigen::Vector3d x[4];
    for (int a = 0; a < 4; ++a) {
        J[a].resize(3, warped ? R.modes() : 0);
        x[a] = node_state(m, R, e.local[a], q, warped, J[a]);
    }
    const ElementState s = element_state(e, x);
    const Eigen::Matrix3d RS = w * e.volume * s.R * s.sigma;
    for (int a = 0; a < 4; ++a) {
        const Eigen::Vector3d fa = RS * e.g.row(a).transpose();
        if (warped) f.noalias() -= J[a].transpose() * fa;
        else f.noalias() -= R.phi.middleRows(3 * e.local[a], 3).transpose() * fa;
    }
}

double corotational_region(const Model& m, const RegionModel& R, const Eigen::Ref<const Eigen::VectorXd>& q,
                           Eigen::Ref<Eigen::VectorXd> f, Eigen::MatrixXd* K, const ElementSamples* samples, bool warped) {
    const int k = R.modes();
    f.setZero();
    if (K) K->setZero(k, k);
    double energy = 0;
    if (k == 0) return 0;
    const size_t n = samples ? samples->size() : R.elements.size();
    // The tangent as one symmetric product K = S^T S. Per element, y^T (R K_e R^T) y = 2 V (mu
    // eps:eps + lambda/2 tr(eps)^2) with eps = sym(sum_b (R^T y_b) g_b^T): a sum of six squares
    // of linear forms in eps (the deviatoric diagonal in an orthonormal pair, the trace, the
    // three shears), so each element adds 6 rows of sqrt(w) times those forms applied to the
    // columns of Phi (half the rows of R^T Phi_a, a quarter of the flops of P^T K_e P).
    Eigen::MatrixXd S;
    if (K) S.resize(6 * static_cast<Eigen::Index>(n), k);
    const double r2 = std::sqrt(0.5), r6 = std::sqrt(1.0 / 6.0), r3 = std::sqrt(1.0 / 3.0);
    NodeRows P[4];
    for (auto& p : P) p.resize(3, k);
    auto element = [&](size_t i) -> const TetElement& { return R.elements[samples ? static_cast<size_t>((*samples)[i].first) : i]; };
    const NodeStates nodes(m, R, q, warped, n, element);
    for (size_t i = 0; i < n; ++i) {
        const TetElement& e = element(i);
        const double w = samples ? (*samples)[i].second : 1.0;
        const Eigen::Vector3d x[4] = {nodes.pos(e.local[0]), nodes.pos(e.local[1]), nodes.pos(e.local[2]), nodes.pos(e.local[3])};
        const ElementState st = element_state(e, x);
        energy += w * st.energy;
        const Eigen::Matrix3d RS = w * e.volume * st.R * st.sigma;
        for (int a = 0; a < 4; ++a) f.noalias() -= nodes.rows(e.local[a]).transpose() * (RS * e.g.row(a).transpose());
        if (!K) continue;
        for (int a = 0; a < 4; ++a) P[a].noalias() = st.R.transpose() * nodes.rows(e.local[a]);
        const double c = std::sqrt(2 * w * e.volume);
        const double sd = c * std::sqrt(e.mu), st3 = c * std::sqrt(e.mu + 1.5 * e.lambda), ss = c * std::sqrt(2 * e.mu);
        const auto r0 = 6 * static_cast<Eigen::Index>(i);
        for (int j = 0; j < k; ++j) {
            Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
            for (int b = 0; b < 4; ++b) H.noalias() += P[b].col(j) * e.g.row(b);
            const double xx = H(0, 0), yy = H(1, 1), zz = H(2, 2);
            S(r0, j) = sd * r2 * (xx - yy);
            S(r0 + 1, j) = sd * r6 * (xx + yy - 2 * zz);
            S(r0 + 2, j) = st3 * r3 * (xx + yy + zz);
            S(r0 + 3, j) = ss * 0.5 * (H(0, 1) + H(1, 0));
            S(r0 + 4, j) = ss * 0.5 * (H(1, 2) + H(2, 1));
            S(r0 + 5, j) = ss * 0.5 * (H(0, 2) + H(2, 0));
        }
    }
    if (K && n > 0) {  // (K stays zero without samples; an empty product is UB in Eigen)
        K->setZero(k, k);
        K->selfadjointView<Eigen::Lower>().rankUpdate(S.transpose());
        *K = K->selfadjointView<Eigen::Lower>();
    }
    return energy;
}

}  // namespace hm::rt
