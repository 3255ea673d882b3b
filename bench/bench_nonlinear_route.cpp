// Route study for a "nonlinear" deformation tier (issue 13; docs/ACCURACY.md, "Nonlinear tier:
// route study"). A MEASUREMENT PROGRAM, not the tier: it runs, against the full-space
// co-rotational reference hm::reference::CorotationalFem, on a few anchored soft bodies
// sagging under gravity and then pushed sideways,
//
//  * route A, "reduced co-rotational FEM in the linear modal subspace": x = X + Phi q with Phi
//    the first k modes of the bake (the same basis the runtime uses, M-orthonormal); the
//    co-rotational elastic force and tangent of every tet exactly as the reference computes
//    them (polar rotation of F, f_e = -R K_e (R^T x_e - X_e), K(x) = sum R K_e R^T), projected,
//    f_r = Phi^T f(x), K_r = Phi^T K(x) Phi, and the reference's own linearly implicit step in
//    reduced form:
//        (M_r + h (alpha M_r + beta K_r) + h^2 K_r) qd1 = M_r qd0 + h Phi^T (f_ext + f_el(x0)),
//        q1 = q0 + h qd1,   M_r = Phi^T M Phi (= I up to round-off);
//    with k = every free DOF it is the reference itself (to round-off: checked and printed);
//  * the runtime's `warped` and `linear` tiers at the same k (the library's evaluation harness,
//    hm::eval::Evaluator: the same scene, the same reference run);
//  * route A in a richer LINEAR subspace: m modes and their m (m + 1) / 2 modal derivatives
//    (Barbic and James 2005, from the exact co-rotational force; RouteA::modal_derivatives);
//  * the best ANY linear k-subspace of these bases can do: the reference trajectory projected
//    (mass-weighted least squares, q = M_r^-1 Phi^T M (x - X)) onto the first k modes (and onto
//    modes + derivatives).
//
// Scenes (built here, none of the shipped meshes): "bar", a soft cantilever 1.0 x 0.1 x 0.1 m,
// clamped at x = 0, gravity from t = 0 and a sideways (+z) push on its free end from t = 0.6 s;
// "creature", a box body on four box legs (one lattice of Kuhn cubes, the cells outside the
// body and legs dropped), feet anchored, gravity and a sideways push on the back from 0.6 s;
// "bigsag", a softer bar with a dead load on its tip (the tip's weight without its inertia)
// that sags by more than half its length, then a sideways push; "twist", the bar with its
// free end face turned by pi about the axis (a kinematic drive of the reference only: rows are
// projections). Errors: node RMS over the nodes, relative to the rest bbox diagonal, mean over
// frames; worst node over the run.
//
//   bench_nonlinear_route [--frames N] [--modes 5,10,20,50,100,200,0] [--md 5,9,13]
//                         [--case bar,creature,bigsag,twist] [--load-scale S] [--no-runtime]
//   (0 in --modes = every free DOF, "all"; --md: base mode counts m of the modal-derivative
//   route; --load-scale multiplies gravity and every push, e.g. 0.01 for the small-deformation
//   check that route A then agrees with the linear tier)
//
// Timings: median wall time per step on one thread (route A: force + tangent + projection +
// dense solve + reconstruction of every node; runtime: World::step + node positions; reference:
// CorotationalFem::step).
#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/SVD>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "hybridmodal/evaluation.hpp"
#include "hybridmodal/fem.hpp"
#include "hybridmodal/hybridmodal.hpp"
#include "hybridmodal/metrics.hpp"
#include "hybridmodal/reference.hpp"

using namespace hm;
using Clock = std::chrono::steady_clock;
using Mat12 = Eigen::Matrix<double, 12, 12>;
using Vec12 = Eigen::Matrix<double, 12, 1>;

namespace {

double ms_since(Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Copy of src/reference/polar.hpp (library-internal header): R = U V^T of the SVD of F with
// the reflection fix (det R = +1), exactly as the reference computes its tet rotations.
Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& F) {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d U = svd.matrixU();
    const Eigen::Matrix3d V = svd.matrixV();
    if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);
    return U * V.transpose();
}

struct Case {
    std::string name;
    eval::SceneCase sc;
    double L = 1;  // characteristic length for the sag figure [m] (bar length / leg height)
};


ActionDesc force_action(const Box& box, const Eigen::Vector3d& per_node, double start) {
    ActionDesc a;
    a.type = ActionDesc::Type::Force;
    a.box = box;
    a.force = per_node;  // [N] on EACH node in the box
    a.start = start;     // [s]
    return a;
}

SceneDesc one_region(double E, double nu, double rho, double alpha, double beta) {
    SceneDesc s;
    s.materials["soft"] = Material{E, nu, rho};
    RegionDesc r;
    r.name = "body";
    r.material = "soft";
    r.modes = 20;  // the base bake; the k sweep overrides it (eval::Knobs::modes)
    s.regions.push_back(r);
    s.simulation.dt = 0.01;  // [s]
    s.simulation.alpha = alpha;
    s.simulation.beta = beta;
    return s;
}

int count_in(const TetMesh& m, const Box& b) {
    int c = 0;
    for (const auto& p : m.nodes) c += b.contains(p) ? 1 : 0;
    return c;
}

// Cantilever along x, clamped at x = 0: gravity -y; `tip_load` [N, total, -y] on the end face
// from t = 0 (0: none); `push` [N, total, +z] on the end face from t = 0.6 s.
Case make_bar(const std::string& name, double E, double tip_load, double push, double alpha, double load_scale) {
    const double L = 1.0, W = 0.1, tol = 1e-6;
    auto m = make_box_tet_mesh(20, 2, 2, Eigen::Vector3d(L, W, W));
    if (!m) {
        std::fprintf(stderr, "%s\n", m.message().c_str());
        std::exit(1);
    }
    SceneDesc s = one_region(E, 0.35, 1000, alpha, 0.0);
    s.simulation.gravity *= load_scale;
    tip_load *= load_scale;
    push *= load_scale;
    s.anchors.push_back({Eigen::Vector3d(-tol, -1, -1), Eigen::Vector3d(tol, 1, 1)});
    const Box tip{Eigen::Vector3d(L - tol, -1, -1), Eigen::Vector3d(L + tol, 1, 1)};
    const int nt = count_in(*m, tip);
    if (tip_load != 0) s.actions.push_back(force_action(tip, Eigen::Vector3d(0, -tip_load / nt, 0), 0.0));
    if (push != 0) s.actions.push_back(force_action(tip, Eigen::Vector3d(0, 0, push / nt), 0.6));
    Case c{name, eval::SceneCase::from_memory(s, std::move(m.value()), name), L};
    return c;
}

// A creature: body 0.64 x 0.15 x 0.40 m (x, y, z) on four legs 0.16 x 0.30 x 0.16 m at its
// corners, one lattice of 8 x 6 x 5 Kuhn cubes (0.08 x 0.075 x 0.08 m) with the cells outside
// the body and legs dropped and the unused nodes removed. Feet (y = 0) anchored. Gravity -y;
// `push` [N, total, +z] spread over the body's top nodes from t = 0.6 s.
Case make_creature(double E, double push, double alpha, double beta, double load_scale) {
    const int nx = 8, ny = 6, nz = 5;
    const Eigen::Vector3d size(0.64, 0.45, 0.40), cell(size.x() / nx, size.y() / ny, size.z() / nz);
    auto lat = make_box_tet_mesh(nx, ny, nz, size);
    if (!lat) {
        std::fprintf(stderr, "%s\n", lat.message().c_str());
        std::exit(1);
    }
    auto keep_cell = [&](int i, int j, int k) {
        if (j >= 4) return true;                    // body: the top two cell layers
        const bool li = i <= 1 || i >= nx - 2;      // legs: 2 x 2 cells at each corner
        const bool lk = k <= 1 || k >= nz - 2;
        return li && lk;
    };
    TetMesh m;
    std::vector<int32_t> remap(lat->nodes.size(), -1);
    for (size_t e = 0; e < lat->tets.size(); ++e) {
        const auto& t = lat->tets[e];
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int a : t) c += 0.25 * lat->nodes[a];
        const int i = static_cast<int>(c.x() / cell.x()), j = static_cast<int>(c.y() / cell.y()),
                  k = static_cast<int>(c.z() / cell.z());
        if (!keep_cell(i, j, k)) continue;
        std::array<int32_t, 4> nt{};
        for (int a = 0; a < 4; ++a) {
            if (remap[t[a]] < 0) {
                remap[t[a]] = static_cast<int32_t>(m.nodes.size());
                m.nodes.push_back(lat->nodes[t[a]]);
            }
            nt[a] = remap[t[a]];
        }
        m.tets.push_back(nt);
        m.tet_attribute.push_back(0);
    }
    m.source = "creature (bench_nonlinear_route)";
    if (auto st = validate_tet_mesh(m); !st) {
        std::fprintf(stderr, "creature mesh: %s\n", st.message().c_str());
        std::exit(1);
    }
    const double tol = 1e-6;
    SceneDesc s = one_region(E, 0.35, 1000, alpha, beta);
    s.simulation.gravity *= load_scale;
    push *= load_scale;
    s.anchors.push_back({Eigen::Vector3d(-1, -tol, -1), Eigen::Vector3d(1, tol, 1)});
    const Box top{Eigen::Vector3d(-1, size.y() - tol, -1), Eigen::Vector3d(1, size.y() + tol, 1)};
    const int ntop = count_in(m, top);
    s.actions.push_back(force_action(top, Eigen::Vector3d(0, 0, push / ntop), 0.6));
    Case c{"creature", eval::SceneCase::from_memory(s, std::move(m), "creature"), 0.3};
    return c;
}

// Route A: the reference's co-rotational forces at every tet, the reference's integrator, in
// the span of Phi (3n x k, zero rows at anchored nodes).
struct RouteA {
    const TetMesh& mesh;
    const SceneDesc& scene;
    reference::CorotationalFem::Desc d;
    std::vector<Mat12, Eigen::aligned_allocator<Mat12>> Ke;
    std::vector<Eigen::Matrix3d> Dm_inv;
    Eigen::SparseMatrix<double> M;  // 3n x 3n [kg]
    Eigen::SparseMatrix<double> K0; // 3n x 3n rest stiffness [N/m]
    Eigen::VectorXd lumped, X;      // n [kg], 3n [m]

    RouteA(const TetMesh& m, const SceneDesc& s, const std::vector<int32_t>& tet_region) : mesh(m), scene(s) {
        auto desc = reference::CorotationalFem::from_scene(mesh, scene, tet_region);
        if (!desc) {
            std::fprintf(stderr, "%s\n", desc.message().c_str());
            std::exit(1);
        }
        d = std::move(desc.value());
        const auto asmb = fem::assemble(mesh.nodes, mesh.tets, d.E, d.nu, d.rho, d.lumped);
        M = asmb.M;
        K0 = asmb.K;
        lumped = asmb.lumped;
        const size_t nt = mesh.tets.size();
        Ke.resize(nt);
        Dm_inv.resize(nt);
        for (size_t e = 0; e < nt; ++e) {
            const auto& t = mesh.tets[e];
            const std::array<Eigen::Vector3d, 4> x{mesh.nodes[t[0]], mesh.nodes[t[1]], mesh.nodes[t[2]],
                                                   mesh.nodes[t[3]]};
            Ke[e] = fem::tet_stiffness(x, d.E[e], d.nu[e]);
            Eigen::Matrix3d Dm;
            for (int c = 0; c < 3; ++c) Dm.col(c) = x[c + 1] - x[0];
            Dm_inv[e] = Dm.inverse();
        }
        X.resize(3 * static_cast<Eigen::Index>(mesh.nodes.size()));
        for (size_t i = 0; i < mesh.nodes.size(); ++i) X.segment<3>(3 * static_cast<Eigen::Index>(i)) = mesh.nodes[i];
    }

    // External forces of step s as the harness's reference run applies them: lumped-mass
    // gravity plus each force action's per-node force while start <= t0 < end.
    Eigen::VectorXd external(double t0) const {
        const Eigen::Index n = static_cast<Eigen::Index>(mesh.nodes.size());
        Eigen::VectorXd f(3 * n);
        for (Eigen::Index i = 0; i < n; ++i) f.segment<3>(3 * i) = lumped[i] * scene.simulation.gravity;
        for (const auto& a : scene.actions)
            if (a.type == ActionDesc::Type::Force && t0 >= a.start && t0 < a.end)
                for (Eigen::Index i = 0; i < n; ++i)
                    if (a.box.contains(mesh.nodes[static_cast<size_t>(i)])) f.segment<3>(3 * i) += a.force;
        return f;
    }

    // Co-rotational elastic force of every tet at positions x (3n, [N]), as the reference's.
    Eigen::VectorXd elastic(const Eigen::VectorXd& x) const {
        Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
        for (size_t e = 0; e < mesh.tets.size(); ++e) {
            const auto& t = mesh.tets[e];
            Eigen::Matrix3d Ds;
            for (int c = 0; c < 3; ++c) Ds.col(c) = x.segment<3>(3 * t[c + 1]) - x.segment<3>(3 * t[0]);
            const Eigen::Matrix3d R = polar_rotation(Ds * Dm_inv[e]);
            Vec12 y;
            for (int a = 0; a < 4; ++a) y.segment<3>(3 * a) = R.transpose() * x.segment<3>(3 * t[a]) - X.segment<3>(3 * t[a]);
            const Vec12 ky = Ke[e] * y;
            for (int a = 0; a < 4; ++a) f.segment<3>(3 * t[a]) -= R * ky.segment<3>(3 * a);
        }
        return f;
    }

    // The first m columns of Phi and their modal derivatives (Barbic and James 2005):
    // Psi_ij = K0^-1 d^2 f_el / dq_i dq_j at rest (central differences of the exact co-rotational
    // force, step 1e-3 of the diagonal at the largest node), on the free DOFs; the whole set
    // M-orthonormalised (Gram-Schmidt twice, columns that fall below 1e-8 of their norm dropped).
    // Still a LINEAR subspace x = X + U q, but one that holds the quadratic terms of rotation.
    Eigen::MatrixXd modal_derivatives(const Eigen::MatrixXd& Phi, int m, double diag) const {
        const Eigen::Index n3 = X.size();
        std::vector<int> free_dofs;
        for (Eigen::Index i = 0; i < n3 / 3; ++i)
            if (d.anchored.empty() || !d.anchored[static_cast<size_t>(i)])
                for (int c = 0; c < 3; ++c) free_dofs.push_back(static_cast<int>(3 * i + c));
        const Eigen::Index nf = static_cast<Eigen::Index>(free_dofs.size());
        std::vector<Eigen::Triplet<double>> sel;
        for (Eigen::Index j = 0; j < nf; ++j) sel.emplace_back(free_dofs[static_cast<size_t>(j)], j, 1.0);
        Eigen::SparseMatrix<double> S(n3, nf);
        S.setFromTriplets(sel.begin(), sel.end());
        const Eigen::SparseMatrix<double> Kf = S.transpose() * K0 * S;
        const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(Kf);
        std::vector<Eigen::VectorXd> cols;
        std::vector<double> eps(static_cast<size_t>(m));
        for (int i = 0; i < m; ++i) {
            double big = 0;
            for (Eigen::Index a = 0; a < n3 / 3; ++a) big = std::max(big, Phi.col(i).segment<3>(3 * a).norm());
            eps[static_cast<size_t>(i)] = 1e-3 * diag / big;
            cols.push_back(Phi.col(i));
        }
        for (int i = 0; i < m; ++i)
            for (int j = i; j < m; ++j) {
                const Eigen::VectorXd a = eps[static_cast<size_t>(i)] * Phi.col(i), b = eps[static_cast<size_t>(j)] * Phi.col(j);
                const Eigen::VectorXd g = (elastic(X + a + b) - elastic(X + a - b) - elastic(X - a + b) + elastic(X - a - b)) /
                                          (4 * eps[static_cast<size_t>(i)] * eps[static_cast<size_t>(j)]);
                const Eigen::VectorXd gf = S.transpose() * g;
                cols.push_back(S * ldlt.solve(gf));
            }
        Eigen::MatrixXd U(n3, static_cast<Eigen::Index>(cols.size()));
        Eigen::Index k = 0;
        for (auto& v : cols) {
            const double before = std::sqrt(v.dot(M * v));
            for (int pass = 0; pass < 2; ++pass)
                for (Eigen::Index c = 0; c < k; ++c) v -= U.col(c).dot(M * v) * U.col(c);
            const double after = std::sqrt(v.dot(M * v));
            if (!(after > 1e-8 * before)) continue;
            U.col(k++) = v / after;
        }
        return U.leftCols(k);
    }

    struct Run {
        metrics::Trajectory nodes;
        std::vector<double> step_ms;
        bool finite = true;
    };

    Run run(const Eigen::MatrixXd& Phi, int frames) const {
        Run out;
        const Eigen::Index k = Phi.cols(), n3 = X.size();
        const double h = scene.simulation.dt;
        const Eigen::MatrixXd Mr = Phi.transpose() * (M * Phi);
        Eigen::VectorXd q = Eigen::VectorXd::Zero(k), qd = Eigen::VectorXd::Zero(k);
        Eigen::VectorXd x = X, fel(n3);
        Eigen::MatrixXd KPhi(n3, k), Ar(k, k);
        Eigen::Matrix<double, 12, Eigen::Dynamic> Pe(12, k);
        const double cm = 1.0 + h * d.alpha, ck = h * d.beta + h * h;
        for (int s = 1; s <= frames; ++s) {
            const double t0 = (s - 1) * h;
            const Eigen::VectorXd fext = external(t0);  // not timed (the runtime's force setup is not either)
            const auto c0 = Clock::now();
            fel.setZero();
            KPhi.setZero();
            for (size_t e = 0; e < mesh.tets.size(); ++e) {
                const auto& t = mesh.tets[e];
                Eigen::Matrix3d Ds;
                for (int c = 0; c < 3; ++c) Ds.col(c) = x.segment<3>(3 * t[c + 1]) - x.segment<3>(3 * t[0]);
                const Eigen::Matrix3d R = polar_rotation(Ds * Dm_inv[e]);
                Vec12 y;
                for (int a = 0; a < 4; ++a) y.segment<3>(3 * a) = R.transpose() * x.segment<3>(3 * t[a]) - X.segment<3>(3 * t[a]);
                const Vec12 ky = Ke[e] * y;
                for (int a = 0; a < 4; ++a) fel.segment<3>(3 * t[a]) -= R * ky.segment<3>(3 * a);
                Mat12 KR;  // R K_e R^T (block-diagonal R)
                for (int a = 0; a < 4; ++a)
                    for (int b = 0; b < 4; ++b)
                        KR.block<3, 3>(3 * a, 3 * b) = R * Ke[e].block<3, 3>(3 * a, 3 * b) * R.transpose();
                for (int a = 0; a < 4; ++a) Pe.middleRows<3>(3 * a) = Phi.middleRows<3>(3 * t[a]);
                const Eigen::Matrix<double, 12, Eigen::Dynamic> KP = KR * Pe;
                for (int a = 0; a < 4; ++a) KPhi.middleRows<3>(3 * t[a]) += KP.middleRows<3>(3 * a);
            }
            const Eigen::VectorXd fr = Phi.transpose() * (fext + fel);
            Ar.noalias() = Phi.transpose() * KPhi;  // K_r = Phi^T K(x0) Phi
            Ar *= ck;
            Ar += cm * Mr;
            const Eigen::VectorXd rhs = Mr * qd + h * fr;
            qd = Ar.llt().solve(rhs);
            q += h * qd;
            x.noalias() = X + Phi * q;
            out.step_ms.push_back(ms_since(c0));
            if (!x.allFinite()) {
                out.finite = false;
                break;
            }
            metrics::Frame fr_nodes(mesh.nodes.size());
            for (size_t i = 0; i < fr_nodes.size(); ++i) fr_nodes[i] = x.segment<3>(3 * static_cast<Eigen::Index>(i));
            out.nodes.push_back(std::move(fr_nodes));
        }
        return out;
    }

    // Best M-weighted least-squares fit of every reference frame in span(Phi).
    metrics::Trajectory project(const Eigen::MatrixXd& Phi, const metrics::Trajectory& ref) const {
        const Eigen::MatrixXd Mr = Phi.transpose() * (M * Phi);
        const Eigen::LLT<Eigen::MatrixXd> llt(Mr);
        metrics::Trajectory out;
        Eigen::VectorXd u(X.size());
        for (const auto& fr : ref) {
            for (size_t i = 0; i < fr.size(); ++i) u.segment<3>(3 * static_cast<Eigen::Index>(i)) = fr[i];
            u -= X;
            const Eigen::VectorXd q = llt.solve(Phi.transpose() * (M * u));
            const Eigen::VectorXd x = X + Phi * q;
            metrics::Frame f(fr.size());
            for (size_t i = 0; i < f.size(); ++i) f[i] = x.segment<3>(3 * static_cast<Eigen::Index>(i));
            out.push_back(std::move(f));
        }
        return out;
    }
};

// The model's basis (one deformable region) as 3n x k over the mesh's nodes.
Eigen::MatrixXd global_basis(const Model& m, size_t n) {
    const RegionModel& R = m.regions[0];
    Eigen::MatrixXd Phi = Eigen::MatrixXd::Zero(3 * static_cast<Eigen::Index>(n), R.phi.cols());
    for (int l = 0; l < R.local_nodes(); ++l) Phi.middleRows<3>(3 * R.nodes[l]) = R.phi.middleRows<3>(3 * l);
    return Phi;
}

// Largest tet rotation angle [rad] of a trajectory (every `stride`-th frame).
double max_tet_rotation(const TetMesh& mesh, const metrics::Trajectory& tr, int stride) {
    double best = 0;
    for (size_t f = 0; f < tr.size(); f += static_cast<size_t>(stride))
        for (const auto& t : mesh.tets) {
            Eigen::Matrix3d Ds, Dm;
            for (int c = 0; c < 3; ++c) {
                Ds.col(c) = tr[f][t[c + 1]] - tr[f][t[0]];
                Dm.col(c) = mesh.nodes[t[c + 1]] - mesh.nodes[t[0]];
            }
            const Eigen::Matrix3d R = polar_rotation(Ds * Dm.inverse());
            best = std::max(best, std::acos(std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0)));
        }
    return best;
}

struct Row {
    std::string mesh, tier;
    std::string k;
    double rms = 0, worst = 0, ms = -1;
};

std::string pct(double v) {
    char b[32];
    if (v != 0 && v < 1e-4)
        std::snprintf(b, sizeof b, "%.1e %%", 100 * v);
    else
        std::snprintf(b, sizeof b, "%.3f %%", 100 * v);
    return b;
}

// "twist": the bar of "bar" (gravity, no push) whose free end face is turned by pi about the
// bar's axis, a kinematic drive of the reference (the face's nodes put on c + R(theta) (X - c)
// after every step, theta ramped linearly from 0 to pi over the first second, then held).
// Only the reference runs (neither the runtime nor route A has this drive); the rows are the
// best projections of its trajectory onto the first k modes and onto modes + derivatives.
bool run_twist(int frames, const std::vector<int>& modes, const std::vector<int>& md_modes, double load_scale,
               std::vector<Row>& rows, std::vector<std::string>& notes) {
    Case c = make_bar("twist", 5e6, 0.0, 0.0, 1.0, load_scale);
    const size_t n = c.sc.mesh.nodes.size();
    auto b = eval::bake_case(c.sc, eval::Knobs{}, nullptr);
    if (!b) {
        std::fprintf(stderr, "twist: bake: %s\n", b.message().c_str());
        return false;
    }
    const Model& base = **b;
    const int nf = eval::region_free_dofs(base, 0);
    const double L = c.L, W = 0.1, ramp = 1.0;  // [m], [m], [s]
    const Eigen::Vector3d centre(L, 0.5 * W, 0.5 * W), axis = Eigen::Vector3d::UnitX();
    std::vector<int> face;
    for (size_t i = 0; i < n; ++i)
        if (c.sc.mesh.nodes[i].x() > L - 1e-6) face.push_back(static_cast<int>(i));
    eval::ReferenceOptions ro;
    ro.frames = frames;
    ro.post_step = [&](reference::CorotationalFem& f, int, double t1) {
        Eigen::VectorXd x = f.positions(), v = f.velocity();
        const double th = std::numbers::pi * std::min(1.0, t1 / ramp);
        const double om = t1 < ramp ? std::numbers::pi / ramp : 0.0;  // [rad/s]
        const Eigen::Matrix3d Rt = Eigen::AngleAxisd(th, axis).toRotationMatrix();
        for (int i : face) {
            const Eigen::Vector3d r = Rt * (c.sc.mesh.nodes[static_cast<size_t>(i)] - centre);
            x.segment<3>(3 * i) = centre + r;
            v.segment<3>(3 * i) = om * axis.cross(r);
        }
        f.set_state(x, v);
    };
    auto ref = eval::run_reference(c.sc, base.tet_region, ro);
    if (!ref || !ref->finite) {
        std::fprintf(stderr, "twist: reference: %s\n", ref ? ref->failure.c_str() : ref.message().c_str());
        return false;
    }
    const double diag = base.bbox_diagonal;
    const RouteA route(c.sc.mesh, c.sc.scene, base.tet_region);
    {
        char buf[300];
        std::snprintf(buf, sizeof buf,
                      "twist: the bar's mesh, gravity, end face turned by pi about the axis over %.1f s then held "
                      "(reference only, kinematic drive); %d frames; largest tet rotation %.0f deg",
                      ramp, frames, max_tet_rotation(c.sc.mesh, ref->nodes, 5) * 180 / std::numbers::pi);
        notes.emplace_back(buf);
        std::fprintf(stderr, "%s\n", buf);
    }
    rows.push_back({"twist", "reference (full co-rotational FEM, driven)", std::to_string(nf), 0, 0, ref->median_step_ms});
    auto last_frame = [&](const metrics::Trajectory& p) {
        const metrics::Trajectory a{p.back()}, r{ref->nodes.back()};
        auto e = metrics::trajectory_error(a, r, diag);
        return e ? e->mean_rms : NAN;
    };
    for (int k0 : modes) {
        const int k = k0 <= 0 ? nf : k0;
        if (k > nf) continue;
        eval::Knobs kn;
        kn.modes = k;
        auto m = eval::bake_case(c.sc, kn, &base);
        if (!m) return false;
        const auto proj = route.project(global_basis(**m, n), ref->nodes);
        auto ep = metrics::trajectory_error(proj, ref->nodes, diag);
        const std::string klabel = k0 <= 0 ? "all (" + std::to_string(nf) + ")" : std::to_string(k);
        if (ep) rows.push_back({"twist", "best projection onto the k modes", klabel, ep->mean_rms, ep->max_max, -1});
        char buf[200];
        std::snprintf(buf, sizeof buf, "twist, k = %s: best projection of the last frame (pi turned, held) %.3f %% rms",
                      klabel.c_str(), 100 * last_frame(proj));
        notes.emplace_back(buf);
    }
    for (int m0 : md_modes) {
        if (m0 <= 0 || m0 > nf) continue;
        eval::Knobs kn;
        kn.modes = m0;
        auto m = eval::bake_case(c.sc, kn, &base);
        if (!m) return false;
        const Eigen::MatrixXd U = route.modal_derivatives(global_basis(**m, n), m0, diag);
        const auto proj = route.project(U, ref->nodes);
        auto ep = metrics::trajectory_error(proj, ref->nodes, diag);
        const std::string klabel = std::to_string(U.cols()) + " (" + std::to_string(m0) + " modes + MD)";
        if (ep) rows.push_back({"twist", "best projection onto modes + MD", klabel, ep->mean_rms, ep->max_max, -1});
        char buf[200];
        std::snprintf(buf, sizeof buf, "twist, %s: best projection of the last frame %.3f %% rms", klabel.c_str(),
                      100 * last_frame(proj));
        notes.emplace_back(buf);
    }
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    int frames = 150;
    std::vector<int> modes{5, 10, 20, 50, 100, 200, 0};
    std::vector<std::string> cases{"bar", "creature", "bigsag", "twist"};
    bool runtime = true;
    double load_scale = 1.0;
    std::vector<int> md_modes{5, 9, 13};
    for (int i = 1; i < argc; ++i) {
        auto next = [&]() -> const char* {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "missing value after %s\n", argv[i]);
                std::exit(2);
            }
            return argv[++i];
        };
        auto list = [](const char* s) {
            std::vector<std::string> v;
            std::stringstream ss(s);
            std::string tok;
            while (std::getline(ss, tok, ',')) v.push_back(tok);
            return v;
        };
        if (!std::strcmp(argv[i], "--frames")) {
            frames = std::max(1, std::atoi(next()));
        } else if (!std::strcmp(argv[i], "--modes")) {
            modes.clear();
            for (const auto& t : list(next())) modes.push_back(std::atoi(t.c_str()));
        } else if (!std::strcmp(argv[i], "--case")) {
            cases = list(next());
        } else if (!std::strcmp(argv[i], "--load-scale")) {
            load_scale = std::atof(next());
        } else if (!std::strcmp(argv[i], "--md")) {
            md_modes.clear();
            for (const auto& t : list(next())) md_modes.push_back(std::atoi(t.c_str()));
        } else if (!std::strcmp(argv[i], "--no-runtime")) {
            runtime = false;
        } else {
            std::fprintf(stderr,
                         "usage: %s [--frames N] [--modes 5,10,...,0] [--md 5,9,13] [--case bar,creature,bigsag,twist]\n"
                         "          [--load-scale S] [--no-runtime]\n"
                         "  (0 in --modes: every free DOF)\n",
                         argv[0]);
            return 2;
        }
    }
    const auto t_all = Clock::now();
    std::vector<Row> rows;
    std::vector<std::string> notes;
    for (const auto& name : cases) {
        if (name == "twist") {
            if (!run_twist(frames, modes, md_modes, load_scale, rows, notes)) return 1;
            continue;
        }
        Case c;
        // Materials [Pa, -, kg/m^3], damping alpha [1/s], loads [N, total].
        if (name == "bar")
            c = make_bar("bar", 5e6, 0.0, 20.0, 1.0, load_scale);
        else if (name == "bigsag")
            c = make_bar("bigsag", 1.5e6, 10.0, 10.0, 4.0, load_scale);
        else if (name == "creature")
            c = make_creature(5e4, 80.0, 1.0, 0.0, load_scale);
        else {
            std::fprintf(stderr, "unknown case '%s'\n", name.c_str());
            return 2;
        }
        const size_t n = c.sc.mesh.nodes.size();
        eval::Evaluator ev(c.sc, frames, 1);
        if (auto st = ev.init(); !st) {
            std::fprintf(stderr, "%s: bake: %s\n", name.c_str(), st.message().c_str());
            return 1;
        }
        const Model& base = ev.base();
        const int nf = eval::region_free_dofs(base, 0);
        auto ref = ev.reference(1.0);
        if (!ref) {
            std::fprintf(stderr, "%s: reference: %s\n", name.c_str(), ref.message().c_str());
            return 1;
        }
        const eval::ReferenceRun& R = **ref;
        if (!R.finite) {
            std::fprintf(stderr, "%s: reference stopped: %s\n", name.c_str(), R.failure.c_str());
            return 1;
        }
        const double diag = base.bbox_diagonal;
        const int tip = eval::tip_node(base);
        double tip_max = 0;
        for (const auto& f : R.nodes) tip_max = std::max(tip_max, (f[tip] - c.sc.mesh.nodes[tip]).norm());
        const double tip_end = (R.nodes.back()[tip] - c.sc.mesh.nodes[tip]).norm();
        const double rot = max_tet_rotation(c.sc.mesh, R.nodes, 5);
        {
            char b[400];
            std::snprintf(b, sizeof b,
                          "%s: %zu nodes, %zu tets, %d free DOFs, bbox diagonal %.3f m, %d frames of %.3g s; "
                          "reference: tip node %d moves up to %.3f m (%.0f %% of %.2f m), %.3f m at the end; "
                          "largest tet rotation %.0f deg",
                          name.c_str(), n, c.sc.mesh.tets.size(), nf, diag, frames, c.sc.scene.simulation.dt, tip,
                          tip_max, 100 * tip_max / c.L, c.L, tip_end, rot * 180 / std::numbers::pi);
            notes.emplace_back(b);
            std::fprintf(stderr, "%s\n", b);
        }
        rows.push_back({name, "reference (full co-rotational FEM)", std::to_string(nf), 0, 0, R.median_step_ms});
        const RouteA route(c.sc.mesh, c.sc.scene, base.tet_region);
        for (int k0 : modes) {
            const int k = k0 <= 0 ? nf : k0;
            if (k > nf) continue;
            const std::string klabel = k0 <= 0 ? "all (" + std::to_string(nf) + ")" : std::to_string(k);
            eval::Knobs kn;
            kn.modes = k;
            kn.warping = true;
            eval::Measured mw = ev.measure(kn, false);  // bakes (cached for the linear run)
            if (!mw.model) {
                std::fprintf(stderr, "%s k=%d: %s\n", name.c_str(), k, mw.error.c_str());
                return 1;
            }
            const Eigen::MatrixXd Phi = global_basis(*mw.model, n);
            // Route A.
            const auto ra = route.run(Phi, frames);
            auto ea = metrics::trajectory_error(ra.nodes, R.nodes, diag);
            if (!ra.finite || !ea) {
                rows.push_back({name, "A: reduced co-rot FEM (not finite)", klabel, NAN, NAN, -1});
            } else {
                rows.push_back({name, "A: reduced co-rot FEM, all tets", klabel, ea->mean_rms, ea->max_max,
                                eval::median(ra.step_ms)});
            }
            // Runtime tiers.
            if (runtime) {
                rows.push_back({name, "runtime warped", klabel, mw.ok ? mw.cmp.rms_mean : NAN,
                                mw.ok ? mw.cmp.max_node : NAN, mw.ms_per_step});
                kn.warping = false;
                eval::Measured ml = ev.measure(kn, false);
                rows.push_back({name, "runtime linear", klabel, ml.ok ? ml.cmp.rms_mean : NAN,
                                ml.ok ? ml.cmp.max_node : NAN, ml.ms_per_step});
            }
            // Best linear-subspace projection of the reference.
            auto ep = metrics::trajectory_error(route.project(Phi, R.nodes), R.nodes, diag);
            if (ep) rows.push_back({name, "best projection onto the k modes", klabel, ep->mean_rms, ep->max_max, -1});
            std::fprintf(stderr, "%s k=%s done (%.1f s so far)\n", name.c_str(), klabel.c_str(),
                         ms_since(t_all) / 1000);
        }
        // Route A in the span of m modes and their modal derivatives.
        for (int m : md_modes) {
            if (m <= 0 || m > nf) continue;
            eval::Knobs kn;
            kn.modes = m;
            eval::Measured mm = ev.measure(kn, false);
            if (!mm.model) {
                std::fprintf(stderr, "%s m=%d: %s\n", name.c_str(), m, mm.error.c_str());
                return 1;
            }
            const Eigen::MatrixXd U = route.modal_derivatives(global_basis(*mm.model, n), m, diag);
            const std::string klabel = std::to_string(U.cols()) + " (" + std::to_string(m) + " modes + MD)";
            const auto ra = route.run(U, frames);
            auto ea = metrics::trajectory_error(ra.nodes, R.nodes, diag);
            if (!ra.finite || !ea)
                rows.push_back({name, "A + modal derivatives (not finite)", klabel, NAN, NAN, -1});
            else
                rows.push_back({name, "A + modal derivatives, all tets", klabel, ea->mean_rms, ea->max_max,
                                eval::median(ra.step_ms)});
            auto ep = metrics::trajectory_error(route.project(U, R.nodes), R.nodes, diag);
            if (ep) rows.push_back({name, "best projection onto modes + MD", klabel, ep->mean_rms, ep->max_max, -1});
            std::fprintf(stderr, "%s md m=%d done (%.1f s so far)\n", name.c_str(), m, ms_since(t_all) / 1000);
        }
    }
    std::printf("| mesh | tier / route | k | rms error | worst node | ms/step |\n");
    std::printf("|---|---|---:|---:|---:|---:|\n");
    for (const auto& r : rows) {
        char ms[32];
        if (r.ms >= 0)
            std::snprintf(ms, sizeof ms, "%.3f", r.ms);
        else
            std::snprintf(ms, sizeof ms, "-");
        std::printf("| %s | %s | %s | %s | %s | %s |\n", r.mesh.c_str(), r.tier.c_str(), r.k.c_str(),
                    std::isfinite(r.rms) ? pct(r.rms).c_str() : "n/a", std::isfinite(r.worst) ? pct(r.worst).c_str() : "n/a",
                    ms);
    }
    std::printf("\n");
    for (const auto& s : notes) std::printf("- %s\n", s.c_str());
    std::printf("\nrms error: node RMS over the mesh / rest bbox diagonal, mean over frames; worst node: max over "
                "nodes and frames / diagonal. Total wall time %.1f s.\n",
                ms_since(t_all) / 1000);
    return 0;
}
