// Contact broadphase (src/runtime/contact_broadphase.hpp): the cluster bound
// |x_i(q) - C| <= rho + reach . |q| must hold for every sample at any state, with and without
// warping, and the gathered-row reconstruction must be the backends' maths; so must each sample's own
// bound, and its gathered contact rows must equal the general rows and dx/dq.
#include <doctest/doctest.h>

#include <random>

#include "hybridmodal/cpu_backend.hpp"
#include "runtime/body.hpp"
#include "runtime/contact_broadphase.hpp"
#include "test_util.hpp"

namespace {

// Sample k's position from every copy reconstructed by the CPU backend (the reference maths).
Eigen::Vector3d backend_position(const hm::Model& /*m*/, const hm::rt::ContactSampling& s, int k, const std::vector<double>& copies) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (const auto& [copy, w] : s.samples[static_cast<size_t>(k)]) x += w * Eigen::Map<const Eigen::Vector3d>(&copies[3 * copy]);
    return x;
}

}  // namespace

TEST_CASE("contact broadphase: every sample lies within its cluster's bound at random states; gathered rows = backend") {
    auto gen = hmtest::rng("contact broadphase");
    std::normal_distribution<double> N(0, 1);
    const std::vector<std::pair<std::string, hm::ModelPtr>> models = {
        {"soft box with rigid core", hmtest::soft_box_with_core()},
        {"free hybrid bar", hmtest::share(hm::bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.25, 0.25), nullptr,
                                                   hmtest::hybrid_bar_scene(12, -1, 0.75, false)))},
        {"fine soft box", hmtest::share(hm::bake(hmtest::box_mesh(16, 8, 8, 0.4, 0.2, 0.2), nullptr,
                                                 hmtest::one_region_scene(1e5, 0.3, 1000, 12)))},
    };
    bool multi = false;  // some cluster holds several samples (its radius is tested, not only its reach)
    for (const auto& entry : models) {
        const hm::Model& m = *entry.second;
        CAPTURE(entry.first);
        for (bool render : {false, true}) {
            const auto s = hm::rt::build_contact_sampling(m, render);
            REQUIRE(!s.samples.empty());
            REQUIRE(!s.clusters.empty());
            size_t members = 0;
            for (const auto& c : s.clusters) members += c.members.size(), multi = multi || c.members.size() > 1;
            CHECK(members == s.samples.size());  // a partition of the samples
            double tightest = 0;                 // largest (distance - rho) / reach seen: how tight
            for (double scale : {0.0, 1e-3, 0.1, 1.0, 10.0}) {
                for (int trial = 0; trial < 4; ++trial) {
                    Eigen::VectorXd q(m.total_modes);
                    for (int j = 0; j < q.size(); ++j) q[j] = scale * N(gen);
                    const Eigen::VectorXd aq = q.cwiseAbs();
                    for (bool warping : {false, true}) {
                        std::vector<double> copies;
                        hm::reconstruct_copies(m, q.data(), warping, copies);
                        for (const auto& c : s.clusters) {
                            const double bound = c.radius + hm::rt::cluster_reach(c, aq);
                            for (int k : c.members) {
                                const Eigen::Vector3d x = hm::rt::sample_position(s, m, k, q.data(), warping);
                                const Eigen::Vector3d ref = backend_position(m, s, k, copies);
                                CHECK((x - ref).norm() <= 1e-12 * (1 + ref.norm()));
                                const double d = (x - c.center).norm();
                                CHECK(d <= bound);
                                const double reach = bound - c.radius;
                                if (reach > 0) tightest = std::max(tightest, (d - c.radius) / reach);
                            }
                        }
                    }
                }
            }
            MESSAGE(entry.first << std::string(render ? " (render surface)" : " (tet boundary)") << ": " << s.samples.size() << " samples in "
                                << s.clusters.size() << " clusters; tightest use of the bound " << tightest);
            CHECK(tightest > 0.05);  // the bound is not vacuous: states come within 20x of it
        }
    }
    CHECK(multi);
}

TEST_CASE("contact broadphase: each sample lies within its own bound; its gathered rows are the general rows and dx/dq") {
    auto gen = hmtest::rng("contact sample bound");
    std::normal_distribution<double> N(0, 1);
    const std::vector<std::pair<std::string, hm::ModelPtr>> models = {
        {"soft box with rigid core", hmtest::soft_box_with_core()},
        {"free hybrid bar", hmtest::share(hm::bake(hmtest::box_mesh(8, 2, 2, 1.0, 0.25, 0.25), nullptr,
                                                   hmtest::hybrid_bar_scene(12, -1, 0.75, false)))},
    };
    for (const auto& entry : models) {
        const hm::Model& m = *entry.second;
        CAPTURE(entry.first);
        for (bool render : {false, true}) {
            const auto s = hm::rt::build_contact_sampling(m, render);
            REQUIRE(s.rest.size() == s.samples.size());
            double tightest = 0, worst_rows = 0, worst_fd = 0;
            for (double scale : {0.0, 1e-3, 0.1, 1.0}) {
                for (int trial = 0; trial < 3; ++trial) {
                    Eigen::VectorXd q(m.total_modes);
                    for (int j = 0; j < q.size(); ++j) q[j] = scale * N(gen);
                    std::vector<double> norms;
                    for (const auto& R : m.regions) norms.push_back(R.modes() ? q.segment(R.offset, R.modes()).norm() : 0.0);
                    for (bool warping : {false, true}) {
                        // A body and a planned step with only what the row builders read.
                        hm::rt::Body b;
                        b.model = entry.second;
                        b.floating = m.floating;
                        b.desc.warping = warping;
                        hm::rt::StepWork w;
                        w.h = 0.01, w.hq = 0.005;  // (Newmark's hq: the scale h / hq is tested too)
                        w.D = m.total_modes + (b.floating ? 6 : 0);
                        w.q1 = q;
                        w.u1 = Eigen::VectorXd::Zero(w.D);
                        w.Rt = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
                        const Eigen::Matrix3d B = Eigen::AngleAxisd(-1.1, Eigen::Vector3d(3, -1, 2).normalized()).toRotationMatrix();
                        for (int k = 0; k < static_cast<int>(s.samples.size()); ++k) {
                            const Eigen::Vector3d x = hm::rt::sample_position(s, m, k, q.data(), warping);
                            const double d = (x - s.rest[static_cast<size_t>(k)]).norm();
                            const double bound = hm::rt::sample_reach(s, k, norms);
                            CHECK(d <= bound);
                            if (bound > 0) tightest = std::max(tightest, d / bound);
                            if (k % 7 != 0) continue;  // rows: every 7th sample
                            Eigen::MatrixXd fast(3, w.D);
                            hm::rt::sample_velocity_rows(b, w, s, k, B, fast);
                            const Eigen::MatrixXd general = B.transpose() * hm::rt::point_velocity_rows(b, w, s.samples[static_cast<size_t>(k)]);
                            worst_rows = std::max(worst_rows, (fast - general).norm() / (1 + general.norm()));
                            // The modal columns are (hq / h) B^T Rt dx/dq: central differences.
                            Eigen::MatrixXd fd(3, m.total_modes);
                            const double e = 1e-6;
                            for (int j = 0; j < m.total_modes; ++j) {
                                Eigen::VectorXd qp = q, qm = q;
                                qp[j] += e, qm[j] -= e;
                                fd.col(j) = (hm::rt::sample_position(s, m, k, qp.data(), warping) -
                                             hm::rt::sample_position(s, m, k, qm.data(), warping)) / (2 * e);
                            }
                            fd = (w.hq / w.h) * B.transpose() * w.Rt * fd;
                            worst_fd = std::max(worst_fd, (fast.leftCols(m.total_modes) - fd).norm() / (1 + fd.norm()));
                        }
                    }
                }
            }
            MESSAGE(entry.first << std::string(render ? " (render surface)" : " (tet boundary)") << ": tightest use of the sample bound " << tightest
                                << ", gathered vs general rows " << worst_rows << ", vs finite differences " << worst_fd);
            CHECK(tightest > 0.05);  // not vacuous
            CHECK(worst_rows < 1e-12);
            CHECK(worst_fd < 1e-6);
        }
    }
}
