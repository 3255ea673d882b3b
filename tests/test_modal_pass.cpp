// The fused basis pass (src/backend/cpu/modal_pass.*): displacements and the warped force
// projection against an independent double-precision evaluation, on every vector path the
// CPU has, for batches of bodies with different states, with 1 and 2 threads; and, through
// the World, that reusing the reconstruction's projection changes nothing in the dynamics.
#include <doctest/doctest.h>

#include <cstring>
#include <random>

#include "backend/cpu/modal_pass.hpp"
#include "hybridmodal/hybridmodal.hpp"
#include "test_util.hpp"

using namespace hm;

namespace {

// Hybrid free box (soft flesh, rigid core, 16 modes) and an anchored hybrid bar (30 + rigid modes).
std::vector<ModelPtr> models() {
    const auto bar = hmtest::share(bake(hmtest::box_mesh(10, 2, 2, 1.0, 0.2, 0.2), nullptr, hmtest::hybrid_bar_scene(30, 3)));
    return {hmtest::soft_box_with_core(), bar};
}

// q with node rotations up to ~1 rad (warping matters) and displacements of a few % of the size.
Eigen::VectorXd random_q(const Model& m, std::mt19937_64& g) {
    std::normal_distribution<double> n(0, 1);
    Eigen::VectorXd q(m.total_modes);
    for (int i = 0; i < q.size(); ++i) q[i] = n(g);
    double wmax = 0;
    for (const auto& R : m.regions)
        if (R.modes()) wmax = std::max(wmax, (R.psi * q.segment(R.offset, R.modes())).cwiseAbs().maxCoeff());
    return q * (0.8 / std::max(wmax, 1e-12));
}

// In double, straight from phi/psi: rotated sum_i Phi_i^T R(w_i)^T f_i, or consistent (deformable
// regions) sum_i Phi_i^T W(w_i)^T f_i + Psi_i^T D_i^T f_i, D_i = d(W(w) uL)/dw (warping.hpp).
Eigen::VectorXd reference_projection(const Model& m, const Eigen::VectorXd& q, const ForceField& F, bool warping) {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(m.total_modes);
    for (const auto& R : m.regions) {
        const int k = R.modes();
        if (!k) continue;
        const Eigen::VectorXd qr = q.segment(R.offset, k);
        for (int i = 0; i < R.local_nodes(); ++i) {
            const Eigen::Vector3d X = m.rest_positions[R.nodes[i]];
            const Eigen::Vector3d fi = R.node_mass[i] * (F.accel - F.omega.cross(F.omega.cross(X - F.center)));
            const Eigen::Vector3d w = R.psi.middleRows<3>(3 * i) * qr;
            if (warping && F.projection == ForceProjection::Consistent && R.kind == RegionKind::Deformable) {
                const Eigen::Vector3d uL = R.phi.middleRows<3>(3 * i) * qr;
                f.segment(R.offset, k) += R.phi.middleRows<3>(3 * i).transpose() * (warp::W<double>(w).transpose() * fi) +
                                          R.psi.middleRows<3>(3 * i).transpose() * (warp::dW_dw<double>(w, uL).transpose() * fi);
                continue;
            }
            const Eigen::Vector3d fl = warping ? warp::R<double>(w).transpose() * fi : fi;
            f.segment(R.offset, k) += R.phi.middleRows<3>(3 * i).transpose() * fl;
        }
    }
    return f;
}

struct Run {
    std::vector<float> disp;
    std::vector<double> proj;
};

Run run_pass(const Model& m, const std::vector<Eigen::VectorXd>& qs, const std::vector<ForceField>& F,
             const std::vector<uint8_t>& warp, int threads) {
    const int nb = static_cast<int>(qs.size());
    Run r;
    r.disp.assign(static_cast<size_t>(nb) * 3 * m.total_copies, -1.0f);
    r.proj.assign(static_cast<size_t>(nb) * m.total_modes, 0.0);
    std::vector<cpu::PassBody> pb(nb);
    for (int b = 0; b < nb; ++b) {
        pb[b].q = qs[b].data();
        pb[b].warping = warp[b] != 0;
        pb[b].field = &F[b];
        pb[b].projection = r.proj.data() + static_cast<size_t>(b) * m.total_modes;
        pb[b].displacement = r.disp.data() + static_cast<size_t>(b) * 3 * m.total_copies;
    }
    cpu::modal_pass(m, pb.data(), nb, threads, nullptr);
    return r;
}

}  // namespace

TEST_CASE("modal pass: displacements and projection equal the double evaluation on every vector path") {
    auto g = hmtest::rng("modal_pass");
    std::normal_distribution<double> n(0, 1);
    const cpu::Simd best = cpu::set_simd_path(cpu::Simd::Avx512);
    for (const auto& mp : models()) {
        const Model& m = *mp;
        const int nb = 5;
        std::vector<Eigen::VectorXd> qs;
        std::vector<ForceField> F(nb);
        std::vector<uint8_t> warp;
        for (int b = 0; b < nb; ++b) {
            qs.push_back(random_q(m, g));
            F[b].accel = Eigen::Vector3d(n(g), n(g), n(g)) * 5;
            F[b].omega = b % 2 ? Eigen::Vector3d(Eigen::Vector3d(n(g), n(g), n(g)) * 3) : Eigen::Vector3d::Zero();
            F[b].center = m.frame_com;
            F[b].projection = b == 1 || b == 4 ? ForceProjection::Rotated : ForceProjection::Consistent;
            warp.push_back(b == 3 ? 0 : 1);
        }
        for (int path = 0; path <= static_cast<int>(best); ++path) {
            const cpu::Simd used = cpu::set_simd_path(static_cast<cpu::Simd>(path));
            CAPTURE(cpu::simd_name(used));
            // the batch (vectorised across bodies) and each body alone (vectorised along the modes)
            const Run batch = run_pass(m, qs, F, warp, 1);
            for (int b = 0; b < 2 * nb; ++b) {
                CAPTURE(b);
                const bool alone = b >= nb;
                const Run r = alone ? run_pass(m, {qs[b - nb]}, {F[b - nb]}, {warp[b - nb]}, 1) : batch;
                if (alone) b -= nb;
                const int slot = alone ? 0 : b;
                std::vector<double> cp;
                reconstruct_copies(m, qs[b].data(), warp[b] != 0, cp);
                double err = 0, scale = 0;
                for (int c = 0; c < m.total_copies; ++c) {
                    const auto& R = m.regions[m.copy_region[c]];
                    const Eigen::Vector3d X = m.rest_positions[R.nodes[m.copy_local[c]]];
                    for (int k = 0; k < 3; ++k) {
                        const double u = cp[3 * c + k] - X[k];
                        err = std::max(err, std::abs(r.disp[3 * (static_cast<size_t>(slot) * m.total_copies + c) + k] - u));
                        scale = std::max(scale, std::abs(u));
                    }
                }
                CHECK(scale > 1e-3);  // a state that moves the nodes
                CHECK(err <= 2e-6 * scale);
                const Eigen::VectorXd ref = reference_projection(m, qs[b], F[b], warp[b] != 0);
                const Eigen::Map<const Eigen::VectorXd> got(r.proj.data() + static_cast<size_t>(slot) * m.total_modes, m.total_modes);
                CHECK(ref.norm() > 0);
                CHECK((got - ref).norm() <= 1e-6 * ref.norm());
                // the warped projection is not the linear one at these rotations (the test sees R(w))
                if (warp[b]) CHECK((reference_projection(m, qs[b], F[b], false) - ref).norm() > 1e-2 * ref.norm());
                // and the two warped projections differ there (the test sees which one ran)
                if (warp[b]) {
                    ForceField other = F[b];
                    other.projection = F[b].projection == ForceProjection::Rotated ? ForceProjection::Consistent : ForceProjection::Rotated;
                    CHECK((reference_projection(m, qs[b], other, true) - ref).norm() > 1e-2 * ref.norm());
                }
                if (alone) b += nb;
            }
        }
        cpu::set_simd_path(best);
    }
}

TEST_CASE("modal pass: 1 or 2 threads give bit-identical results, for one body and for batches") {
    auto g = hmtest::rng("modal_pass_batch");
    std::normal_distribution<double> n(0, 1);
    const auto mp = hmtest::share(bake(hmtest::box_mesh(18, 7, 7, 1.0, 0.3, 0.3), nullptr, hmtest::one_region_scene(1e5, 0.4, 1000, 40)));
    const Model& m = *mp;
    // large enough that 2 threads really split a single body (nodes x stride above the pass's threshold)
    REQUIRE(static_cast<double>(m.regions[0].local_nodes()) * m.regions[0].basis_stride * 9 >= 2e5);
    for (int nb : {1, 2, 37}) {  // one body; a pair (per-body path); a batch of 37 (groups of lanes, padded)
        CAPTURE(nb);
        std::vector<Eigen::VectorXd> qs;
        std::vector<ForceField> F(nb);
        std::vector<uint8_t> warp(nb, 1);
        for (int b = 0; b < nb; ++b) {
            qs.push_back(random_q(m, g));
            F[b].accel = Eigen::Vector3d(n(g), n(g), n(g));
            F[b].omega = Eigen::Vector3d(n(g), n(g), n(g));
            if (b % 3 == 2) F[b].projection = ForceProjection::Rotated;
        }
        const Run r1 = run_pass(m, qs, F, warp, 1), r2 = run_pass(m, qs, F, warp, 2);
        CHECK(std::memcmp(r1.disp.data(), r2.disp.data(), r1.disp.size() * sizeof(float)) == 0);
        CHECK(std::memcmp(r1.proj.data(), r2.proj.data(), r1.proj.size() * sizeof(double)) == 0);
        // and the batch agrees with each body alone to float rounding
        for (int b = 0; b < nb; b += 9) {
            const Run one = run_pass(m, {qs[b]}, {F[b]}, {warp[b]}, 1);
            const Eigen::Map<const Eigen::VectorXd> pa(one.proj.data(), m.total_modes),
                pb(r1.proj.data() + static_cast<size_t>(b) * m.total_modes, m.total_modes);
            CHECK((pa - pb).norm() <= 1e-6 * pa.norm());
            const Eigen::Map<const Eigen::VectorXf> da(one.disp.data(), 3 * m.total_copies),
                db(r1.disp.data() + static_cast<size_t>(b) * 3 * m.total_copies, 3 * m.total_copies);
            CHECK((da - db).cwiseAbs().maxCoeff() <= 2e-6f * da.cwiseAbs().maxCoeff());
        }
    }
}

TEST_CASE("fused projection: rendering between steps reuses the pass and changes nothing in the dynamics") {
    // An anchored hybrid bar under gravity, dragged, and a spinning free hybrid box: the first
    // world renders every frame (the step then takes the projection from the render pass), the
    // second never renders (each step makes its own pass). The trajectories are bit-identical.
    const auto bar = hmtest::share(bake(hmtest::box_mesh(10, 2, 2, 1.0, 0.2, 0.2), nullptr, hmtest::hybrid_bar_scene(30, 3)));
    const auto box = hmtest::soft_box_with_core();
    for (int threads : {1, 2}) {
        CAPTURE(threads);
        WorldDesc wd;
        wd.threads = threads;
        World a(wd), b(wd);
        std::vector<BodyId> ia, ib;
        for (World* w : {&a, &b}) {
            auto& ids = w == &a ? ia : ib;
            ids.push_back(w->create_body(bar).value());
            BodyDesc d;
            d.transform.translation() = Eigen::Vector3d(0, 2, 0);
            ids.push_back(w->create_body(box, d).value());
            REQUIRE(w->set_frame_velocity(ids[1], Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(1, 6, 2)).is_ok());
            const int tip = static_cast<int>(bar->rest_positions.size()) - 1;  // the corner at (1, 0.2, 0.2)
            REQUIRE(w->add_position_constraint(ids[0], tip, Eigen::Vector3d(1.0, -0.2, 0.4), 40.0).is_ok());
        }
        HostVertices hv;
        int reused = 0;
        for (int s = 0; s < 60; ++s) {
            for (auto id : ia) REQUIRE(a.render_vertices(id, hv).is_ok());
            REQUIRE(a.step(1.0 / 120).is_ok());
            REQUIRE(b.step(1.0 / 120).is_ok());
            for (auto id : ia) reused += a.stats(id)->projection_reused ? 1 : 0;
            for (auto id : ib) CHECK_FALSE(b.stats(id)->projection_reused);
        }
        CHECK(reused == 2 * 60);  // every step of both bodies took the render pass's projection
        for (size_t i = 0; i < ia.size(); ++i) {
            Eigen::VectorXd qa, va, qb, vb;
            REQUIRE(a.get_state(ia[i], qa, va).is_ok());
            REQUIRE(b.get_state(ib[i], qb, vb).is_ok());
            CHECK(qa.norm() > 1e-3);  // they moved
            CHECK(std::memcmp(qa.data(), qb.data(), qa.size() * sizeof(double)) == 0);
            CHECK(std::memcmp(va.data(), vb.data(), va.size() * sizeof(double)) == 0);
        }
    }
}
