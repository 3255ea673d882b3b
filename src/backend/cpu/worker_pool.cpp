#include "backend/cpu/worker_pool.hpp"

#include <algorithm>
#include <system_error>

namespace hm::cpu {

WorkerPool::WorkerPool(int threads) {
    threads = std::clamp(threads, 1, kMaxThreads);
    for (int i = 1; i < threads; ++i) {
        try {
            workers_.emplace_back([this, i] { loop(i); });
        } catch (const std::system_error&) {  // the system gives no more threads: use those it gave
            break;
        }
    }
}

WorkerPool::~WorkerPool() {
    {
        std::lock_guard<std::mutex> l(mu_);
        stop_ = true;
    }
    work_.notify_all();
    for (auto& t : workers_) t.join();
}

void WorkerPool::run(int count, const std::function<void(int, int)>& fn) {
    const int parts = std::min(count, threads());
    if (parts <= 1) return fn(0, std::max(count, 0));
    {
        std::unique_lock<std::mutex> l(mu_);
        if (busy_) {  // nested or concurrent: serial on this thread
            l.unlock();
            fn(0, count);
            return;
        }
        busy_ = true;
        job_ = &fn;
        count_ = count;
        parts_ = parts;
        remaining_ = parts - 1;
        ++generation_;
    }
    work_.notify_all();
    const int per = (count + parts - 1) / parts;
    fn(0, std::min(count, per));
    std::unique_lock<std::mutex> l(mu_);
    done_.wait(l, [this] { return remaining_ == 0; });
    job_ = nullptr;
    busy_ = false;
}

void WorkerPool::loop(int index) {
    uint64_t seen = 0;
    std::unique_lock<std::mutex> l(mu_);
    for (;;) {
        work_.wait(l, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
        if (index >= parts_) continue;
        const auto* fn = job_;
        const int per = (count_ + parts_ - 1) / parts_;
        const int b = index * per, e = std::min(count_, b + per);
        l.unlock();
        if (b < e) (*fn)(b, e);
        l.lock();
        if (--remaining_ == 0) done_.notify_one();
    }
}

}  // namespace hm::cpu
