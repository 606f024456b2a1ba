#pragma once
// The one way rasr spreads work over threads: parallel_for(count, threads, task). The
// descriptor's series, the heads' row blocks, rasr-heads' chunks and rasr-calibrate's pipeline
// stages all run through it. Threads start per call and are joined before it returns: a call
// costs a few tens of microseconds per extra thread, small beside the milliseconds each caller
// hands it, and nothing lives between calls (no pool to size, to shut down, or to share between
// two callers that each asked for their own threads).
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace rasr {

// `threads`, or one per hardware thread when it is 0 (every `threads` option means this).
inline unsigned thread_count(unsigned threads) {
  return threads ? threads : std::max(1u, std::thread::hardware_concurrency());
}

// Runs task(i, worker) for every i in [0, count) on min(threads, count) workers: the calling
// thread is worker 0, the others start here. Indices go out in increasing order to whichever
// worker is free, and `worker` (< threads) picks that worker's scratch. A worker takes a new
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
