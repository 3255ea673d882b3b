// The persistent pool behind the world and the CPU backend (src/backend/cpu/worker_pool.*):
// every index exactly once, nested and concurrent calls, many calls in a row.
#include <doctest/doctest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "backend/cpu/worker_pool.hpp"
#include "test_util.hpp"

using hm::cpu::WorkerPool;

TEST_CASE("worker pool: every index exactly once, for any count and thread count") {
    for (int threads : {1, 2, 4}) {
        WorkerPool pool(threads);
        CHECK(pool.threads() == threads);
        for (int count : {0, 1, 2, 3, 7, 1000}) {
            CAPTURE(threads);
            CAPTURE(count);
            std::vector<std::atomic<int>> hits(count);
            std::atomic<int> calls{0};
            pool.run(count, [&](int b, int e) {
                ++calls;
                for (int i = b; i < e; ++i) ++hits[i];
            });
            for (int i = 0; i < count; ++i) CHECK(hits[i].load() == 1);
            CHECK(calls.load() <= std::max(1, std::min(count, threads)));
        }
    }
}

TEST_CASE("worker pool: nested and concurrent calls run serially and stay correct; many calls in a row") {
    WorkerPool pool(2);
    std::atomic<long> sum{0};
    pool.run(8, [&](int b, int e) {
        for (int i = b; i < e; ++i)
            pool.run(10, [&](int b2, int e2) {  // nested: serial on the calling thread
                for (int j = b2; j < e2; ++j) sum += i * 10 + j;
            });
    });
    CHECK(sum.load() == 79L * 80 / 2);  // 0 .. 79 once each
    std::atomic<long> a{0}, c{0};
    auto many = [&](std::atomic<long>& acc) {
        for (int r = 0; r < 2000; ++r)
            pool.run(5, [&](int b, int e) {
                for (int i = b; i < e; ++i) acc += i;
            });
    };
    std::thread other(many, std::ref(a));
    many(c);
    other.join();
    CHECK(a.load() == 2000L * 10);
    CHECK(c.load() == 2000L * 10);
}

TEST_CASE("worker pool: absurd thread counts are clamped, never thrown at the engine") {
    CHECK(WorkerPool(-3).threads() == 1);
    CHECK(WorkerPool(100000).threads() <= WorkerPool::kMaxThreads);
    const auto model = hmtest::share(hm::bake(hmtest::box_mesh(4, 1, 1, 1.0, 0.25, 0.25), nullptr, hmtest::one_region_scene(1e5, 0.4, 1000, 6)));
    for (int threads : {-5, 0, 1, 100000}) {
        CAPTURE(threads);
        hm::WorldDesc wd;
        wd.threads = threads;
        hm::World w(wd);
        auto b = w.create_body(model);
        REQUIRE(b.is_ok());
        CHECK(w.step(0.01).is_ok());
        hm::HostVertices hv;
        CHECK(w.render_vertices(*b, hv).is_ok());
    }
}
