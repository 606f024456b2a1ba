// rasr::parallel_for (rasr/parallel.hpp), how rasr's own code spreads work over threads: every
// index once, workers in range, the lowest failure rethrown whatever the thread count, and
// tasks that wait on one another (pipeline stages) all running when threads >= count.
#include <catch2/catch.hpp>

#include <sched.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rasr/parallel.hpp"

TEST_CASE("parallel_for: every index exactly once, each worker below the thread count") {
  for (unsigned threads : {0u, 1u, 2u, 3u, 8u}) {
    for (std::size_t count : {0u, 1u, 2u, 7u, 1000u}) {
      std::vector<std::atomic<int>> seen(count);
      std::atomic<unsigned> max_worker{0};
      rasr::parallel_for(count, threads, [&](std::size_t i, unsigned worker) {
        ++seen[i];
        unsigned m = max_worker.load();
        while (worker > m && !max_worker.compare_exchange_weak(m, worker)) {
        }
      });
      for (std::size_t i = 0; i < count; ++i) REQUIRE(seen[i] == 1);
      if (count) CHECK(max_worker.load() < std::max(1u, std::min<unsigned>(threads, static_cast<unsigned>(count))));
    }
  }
}

TEST_CASE("parallel_for: the lowest failed index is rethrown, as a plain loop throws it") {
  for (unsigned threads : {1u, 2u, 4u}) {
    std::atomic<int> ran{0};
    std::atomic<bool> first_failed{false};
    try {
      rasr::parallel_for(200, threads, [&](std::size_t i, unsigned) {
        ++ran;
        if (i == 37) first_failed = true;
        if (i == 37 || i == 38 || i == 150) throw std::runtime_error("task " + std::to_string(i));
        if (i > 38 && threads > 1) {
          // Later tasks wait until task 37 is failing, then take a while: the failure is
          // recorded long before index 199 is handed out however the threads are scheduled
          // (an emulator runs them slowly), so the check below does not depend on timing.
          const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
          while (!first_failed && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
      });
      FAIL("no exception");
    } catch (const std::runtime_error& e) {
      CHECK(std::string(e.what()) == "task 37");
    }
    // Every index below the failure was handed out before it; those after it that had not
    // started are skipped. A plain loop stops right at 37.
    CHECK(ran.load() >= 38);
    if (threads == 1) CHECK(ran.load() == 38);
    CHECK(ran.load() < 200);
  }
}

TEST_CASE("parallel_for: with threads >= count, tasks that wait on each other all run") {
  // Each task waits until all have arrived: it would hang if one waited for a thread.
  std::mutex m;
  std::condition_variable cv;
  std::size_t arrived = 0;
  constexpr std::size_t kTasks = 3;
  bool all = true;
  rasr::parallel_for(kTasks, kTasks, [&](std::size_t, unsigned) {
    std::unique_lock<std::mutex> lock(m);
    ++arrived;
    cv.notify_all();
    if (!cv.wait_for(lock, std::chrono::seconds(30), [&] { return arrived == kTasks; })) all = false;
  });
  CHECK(all);
  CHECK(arrived == kTasks);
}

TEST_CASE("thread_count: 0 means one per hardware thread") {
  CHECK(rasr::thread_count(3) == 3);
  CHECK(rasr::thread_count(0) >= 1);
}

TEST_CASE("available_cpus: the affinity mask, and a cgroup quota read rounded up") {
  cpu_set_t saved;
  REQUIRE(sched_getaffinity(0, sizeof(saved), &saved) == 0);
  const int all = CPU_COUNT(&saved);
  CHECK(rasr::available_cpus() <= static_cast<unsigned>(all));
  CHECK(rasr::thread_count(0) == rasr::available_cpus());
  CHECK(rasr::thread_count(3) == 3u);
  for (int cpus = 1; cpus <= std::min(all, 2); ++cpus) {
    cpu_set_t mask;
    CPU_ZERO(&mask);
    for (int cpu = 0, taken = 0; cpu < CPU_SETSIZE && taken < cpus; ++cpu)
      if (CPU_ISSET(cpu, &saved)) CPU_SET(cpu, &mask), ++taken;
    REQUIRE(sched_setaffinity(0, sizeof(mask), &mask) == 0);
    CHECK(rasr::available_cpus() == static_cast<unsigned>(cpus));
    REQUIRE(sched_setaffinity(0, sizeof(saved), &saved) == 0);
  }
  using rasr::parallel_detail::cfs_quota_limit;
  using rasr::parallel_detail::cpu_max_limit;
  CHECK(cpu_max_limit("max 100000\n") == 0u);
  CHECK(cpu_max_limit("200000 100000\n") == 2u);
  CHECK(cpu_max_limit("150000 100000") == 2u);
  CHECK(cpu_max_limit("50000 100000") == 1u);
  CHECK(cpu_max_limit("") == 0u);
  CHECK(cpu_max_limit("garbage") == 0u);
  CHECK(cfs_quota_limit(-1, 100000) == 0u);
  CHECK(cfs_quota_limit(300000, 100000) == 3u);
  CHECK(cfs_quota_limit(250000, 100000) == 3u);
}

TEST_CASE("WorkerPool: parallel_for runs on the pool's threads, the same ones every call") {
  rasr::WorkerPool pool(3);
  REQUIRE(pool.size() == 3u);
  const rasr::WorkerPool::Use use(&pool);
  std::mutex m;
  std::set<std::thread::id> first, later;
  for (int call = 0; call < 20; ++call) {
    std::vector<std::atomic<int>> seen(500);
    rasr::parallel_for(seen.size(), 4, [&](std::size_t i, unsigned worker) {
      ++seen[i];
      REQUIRE(worker < 4u);
      std::this_thread::sleep_for(std::chrono::microseconds(i % 50 == 0 ? 200 : 0));
      std::lock_guard<std::mutex> lock(m);
      (call == 0 ? first : later).insert(std::this_thread::get_id());
    });
    for (auto& s : seen) REQUIRE(s == 1);
  }
  // Every thread of the later calls is the caller's or one that already ran the first call's work
  // or is one of the pool's: nothing new per call beyond its 3 workers.
  first.insert(later.begin(), later.end());
  CHECK(first.size() <= 4u);
  CHECK(first.count(std::this_thread::get_id()) == 1);
}

TEST_CASE("WorkerPool: the lowest failure rethrown; a nested or too-wide call starts its own threads") {
  rasr::WorkerPool pool(1);
  const rasr::WorkerPool::Use use(&pool);
  try {
    rasr::parallel_for(100, 2, [&](std::size_t i, unsigned) {
      if (i == 10 || i == 60) throw std::runtime_error("task " + std::to_string(i));
    });
    FAIL("no exception");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()) == "task 10");
  }
  // Nested in a task the pool is busy; wider than the pool it does not fit: both still run
  // every index (pipeline stages that wait on one another included).
  std::atomic<int> inner{0};
  rasr::parallel_for(2, 2, [&](std::size_t, unsigned) {
    rasr::parallel_for(3, 3, [&](std::size_t, unsigned) { ++inner; });
  });
  CHECK(inner.load() == 6);
  std::mutex m;
  std::condition_variable cv;
  int arrived = 0;
  rasr::parallel_for(3, 3, [&](std::size_t, unsigned) {
    std::unique_lock<std::mutex> lock(m);
    ++arrived;
    cv.notify_all();
    cv.wait(lock, [&] { return arrived == 3; });
  });
  CHECK(arrived == 3);
}
