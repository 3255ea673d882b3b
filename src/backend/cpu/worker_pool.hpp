// A small persistent thread pool for the world and the CPU backend when the engine gives
// no parallel_for of its own (starting a std::thread costs ~50 us on a VM: more than a
// whole frame of a small body). Internal (not installed).
#pragma once
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "hybridmodal/backend.hpp"

namespace hm::cpu {

class WorkerPool {
public:
    /// `threads` workers in all (clamped to [1, kMaxThreads]): the calling thread and up to
    /// threads - 1 pool threads (fewer if the system refuses to start more).
    static constexpr int kMaxThreads = 256;
    explicit WorkerPool(int threads);
    ~WorkerPool();
    WorkerPool(const WorkerPool&) = delete;
    WorkerPool& operator=(const WorkerPool&) = delete;

    [[nodiscard]] int threads() const { return static_cast<int>(workers_.size()) + 1; }
    /// fn(begin, end) over [0, count) in up to threads() contiguous ranges, the first on the
    /// calling thread; returns when all are done. A call made while another is running (from
    /// another thread, or from inside fn) runs serially on its caller.
    void run(int count, const std::function<void(int, int)>& fn);
    /// This pool as an engine-style ParallelFor (the pool must outlive it).
    [[nodiscard]] ParallelFor as_parallel_for() {
        return [this](int count, const std::function<void(int, int)>& fn) { run(count, fn); };
    }

private:
    void loop(int index);
    std::mutex mu_;
    std::condition_variable work_, done_;
    const std::function<void(int, int)>* job_ = nullptr;
    int count_ = 0, parts_ = 0, remaining_ = 0;
    uint64_t generation_ = 0;
    bool stop_ = false, busy_ = false;
    std::vector<std::thread> workers_;
};

}  // namespace hm::cpu
