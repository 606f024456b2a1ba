#pragma once
// How rasr's own code spreads work over threads: parallel_for(count, threads, task) (the backbone's
// LibTorch and oneDNN ops use OpenMP instead). The descriptor's series, the heads' row blocks,
// rasr-heads' chunks and rasr-calibrate's pipeline stages run through it. By default threads
// start per call and are joined before it returns (a few tens of microseconds per extra
// thread). A caller that runs many short calls installs a WorkerPool on its thread
// (WorkerPool::Use): parallel_for then runs on the pool's threads, which live as long as the
// pool (rasr::Navigator keeps one for its lifetime).
//
// threads = 0 means available_cpus() everywhere in rasr: the CPUs this process may run on (the
// calling thread's affinity mask, e.g. taskset), capped by its cgroup's CPU quota (v2 cpu.max,
// v1 cfs_quota_us / cfs_period_us, rounded up), not every core of the machine.
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

namespace rasr {

namespace parallel_detail {

// The CPU limit of a cgroup v2 cpu.max text ("max 100000" or "150000 100000"), rounded up: 0
// when unlimited or unreadable.
inline unsigned cpu_max_limit(const std::string& text) {
  std::istringstream in(text);
  std::string quota;
  long long period = 0;
  if (!(in >> quota >> period) || quota == "max" || period <= 0) return 0;
  long long q = 0;
  try {
    q = std::stoll(quota);
  } catch (...) {
    return 0;
  }
  if (q <= 0) return 0;
  return static_cast<unsigned>((q + period - 1) / period);
}

// The same from cgroup v1's cpu.cfs_quota_us and cpu.cfs_period_us (-1: unlimited).
inline unsigned cfs_quota_limit(long long quota, long long period) {
  if (quota <= 0 || period <= 0) return 0;
  return static_cast<unsigned>((quota + period - 1) / period);
}

inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return in ? text.str() : std::string();
}

// The tightest quota of this process's cgroup and its parents (each level's limit applies), 0
// when none. Read once: quotas are set by whoever starts the process, not changed under it.
inline unsigned cgroup_cpu_limit() {
  static const unsigned limit = [] {
    unsigned best = 0;
    auto take = [&](unsigned l) {
      if (l && (!best || l < best)) best = l;
    };
    std::istringstream lines(read_text("/proc/self/cgroup"));
    for (std::string line; std::getline(lines, line);) {
      // "hierarchy-id:controllers:path"; v2 is "0::/path".
      const auto first = line.find(':'), second = line.find(':', first + 1);
      if (first == std::string::npos || second == std::string::npos) continue;
      const std::string controllers = line.substr(first + 1, second - first - 1);
      std::string path = line.substr(second + 1);
      const bool v2 = controllers.empty();
      const bool v1_cpu = (',' + controllers + ',').find(",cpu,") != std::string::npos;
      if (!v2 && !v1_cpu) continue;
      // The process's own cgroup and each parent up to the root; inside a container the path
      // may not exist under /sys/fs/cgroup (its namespace root is mounted there): then the root.
      for (;;) {
        if (v2) {
          take(cpu_max_limit(read_text("/sys/fs/cgroup" + path + "/cpu.max")));
        } else {
          for (const char* mount : {"/sys/fs/cgroup/cpu,cpuacct", "/sys/fs/cgroup/cpu"}) {
            const std::string dir = mount + path;
            std::istringstream q(read_text(dir + "/cpu.cfs_quota_us")), p(read_text(dir + "/cpu.cfs_period_us"));
            long long quota = -1, period = 0;
            if (q >> quota && p >> period) take(cfs_quota_limit(quota, period));
          }
        }
        if (path.empty() || path == "/") break;
        const auto slash = path.find_last_of('/');
        path = slash == 0 || slash == std::string::npos ? std::string("/") : path.substr(0, slash);
      }
    }
    return best;
  }();
  return limit;
}

}  // namespace parallel_detail

// The CPUs this process may run on: the calling thread's affinity mask (sched_getaffinity),
// capped by the cgroup CPU quota; at least 1. Falls back on std::thread::hardware_concurrency()
// where the mask cannot be read.
inline unsigned available_cpus() {
  unsigned cpus = 0;
  cpu_set_t mask;
  CPU_ZERO(&mask);
  if (sched_getaffinity(0, sizeof(mask), &mask) == 0) cpus = static_cast<unsigned>(CPU_COUNT(&mask));
  if (!cpus) cpus = std::thread::hardware_concurrency();
  const unsigned quota = parallel_detail::cgroup_cpu_limit();
  if (quota && quota < cpus) cpus = quota;
  return std::max(1u, cpus);
}

// `threads`, or available_cpus() when it is 0 (every `threads` option means this).
inline unsigned thread_count(unsigned threads) { return threads ? threads : available_cpus(); }

// Threads that live as long as the pool and run parallel_for's workers 1..size() for the
// thread that installed it (WorkerPool::Use). One parallel_for at a time: a call made while the
// pool is busy (another thread's, or one nested in a task) starts its own threads, as without
// a pool. Not copyable or movable (its threads refer to it).
class WorkerPool {
 public:
  explicit WorkerPool(unsigned workers) {
    threads_.reserve(workers);
    try {
      for (unsigned w = 0; w < workers; ++w) threads_.emplace_back([this, w] { serve(w + 1); });
    } catch (const std::system_error&) {
      // No more threads to be had: the pool is as large as the system allowed.
    }
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    for (auto& t : threads_) t.join();
  }

  // Workers besides the calling thread.
  unsigned size() const noexcept { return static_cast<unsigned>(threads_.size()); }

  // Installs `pool` for the calling thread's parallel_for calls until destroyed (the previous
  // one, if any, is restored). A null pool uninstalls.
  class Use {
   public:
    explicit Use(WorkerPool* pool) noexcept : previous_(current()) { current() = pool; }
    Use(const Use&) = delete;
    Use& operator=(const Use&) = delete;
    ~Use() { current() = previous_; }

   private:
    WorkerPool* previous_;
  };

  // The pool installed on the calling thread, or null.
  static WorkerPool*& current() noexcept {
    static thread_local WorkerPool* pool = nullptr;
    return pool;
  }

  // Runs work(1) .. work(workers) on the pool's threads and work(0) on the caller, and returns
  // once all have returned; false (nothing run) when the pool is busy or too small.
  bool run(unsigned workers, const std::function<void(unsigned)>& work) {
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy || workers > size()) return false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      work_ = &work;
      active_ = workers;
      pending_ = workers;
      ++generation_;
    }
    wake_.notify_all();
    work(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    work_ = nullptr;
    return true;
  }

 private:
  void serve(unsigned worker) {
    unsigned long long seen = 0;
    for (;;) {
      const std::function<void(unsigned)>* work = nullptr;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
        if (stopping_) return;
        seen = generation_;
        if (worker > active_) continue;
        work = work_;
      }
      (*work)(worker);  // parallel_for's worker body catches every task's exception
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_all();
    }
  }

  std::mutex busy_;  // held by the parallel_for running on the pool
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(unsigned)>* work_ = nullptr;
  unsigned active_ = 0, pending_ = 0;
  unsigned long long generation_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

// Runs task(i, worker) for every i in [0, count) on min(threads, count) workers: the calling
// thread is worker 0, the others start here (or are the calling thread's WorkerPool's).
// Indices go out in increasing order to whichever worker is free, and `worker` (< threads)
// picks that worker's scratch. A worker takes a new
// index only once its task has returned, so with threads >= count every task gets a thread of
// its own while the others run: tasks may then wait on one another (pipeline stages joined by
// queues; a failing stage must wake the others itself).
// A failure skips the indices after it that have not started and, once every worker is done,
// the failure of the lowest failed index is rethrown, as a plain loop would throw it: the error
// does not depend on the thread count or on timing.
template <class F>
void parallel_for(std::size_t count, unsigned threads, const F& task) {
  threads = static_cast<unsigned>(std::min<std::size_t>(std::max(1u, threads), count));
  if (threads <= 1) {
    for (std::size_t i = 0; i < count; ++i) task(i, 0u);
    return;
  }
  std::atomic<std::size_t> next{0}, failed_at{count};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&](unsigned worker) {
    for (std::size_t i; (i = next.fetch_add(1)) < failed_at.load();) {
      try {
        task(i, worker);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (i < failed_at.load()) {
          failed_at = i;
          failure = std::current_exception();
        }
      }
    }
  };
  if (WorkerPool* installed = WorkerPool::current()) {
    if (installed->run(threads - 1, work)) {
      if (failure) std::rethrow_exception(failure);
      return;
    }
  }
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  try {
    for (unsigned w = 1; w < threads; ++w) pool.emplace_back(work, w);
  } catch (const std::system_error&) {
    // No more threads to be had: the ones started and this one share the indices.
  }
  work(0);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace rasr
