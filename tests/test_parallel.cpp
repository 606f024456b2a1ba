// rasr::parallel_for (rasr/parallel.hpp), the one way rasr spreads work over threads: every
// index once, workers in range, the lowest failure rethrown whatever the thread count, and
// tasks that wait on one another (pipeline stages) all running when threads >= count.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <string>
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
    try {
      rasr::parallel_for(200, threads, [&](std::size_t i, unsigned) {
        ++ran;
        if (i == 37 || i == 38 || i == 150) throw std::runtime_error("task " + std::to_string(i));
      });
      FAIL("no exception");
    } catch (const std::runtime_error& e) {
      CHECK(std::string(e.what()) == "task 37");
    }
    // Indices after a failure that had not started are skipped: a plain loop stops at 37.
    CHECK(ran.load() >= 38);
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
