#pragma once
// Work items spread over OpenMP threads, each item wholly on one thread with the oneDNN calls
// inside it single-threaded: a kernel built this way gives the same bits at any thread count and
// for an input alone or in a batch. Shared by the Winograd convolutions and fused attention.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <exception>
#include <mutex>

namespace rasr::backbone::detail {

// Calls body(state, item) for each item in [0, count), with `state` made once per thread by
// make_state() (its buffers and primitives). The first exception thrown anywhere is rethrown
// here after the region ends; items after it are skipped.
template <class MakeState, class Body>
void for_each_item_alone(std::int64_t count, MakeState&& make_state, Body&& body) {
  if (count <= 0) return;
  const int threads = static_cast<int>(std::min<std::int64_t>(omp_get_max_threads(), count));
  std::exception_ptr failure;
  std::atomic<bool> failed{false};
  std::mutex failure_mutex;
  auto record = [&] {
    std::lock_guard<std::mutex> lock(failure_mutex);
    if (!failure) failure = std::current_exception();
    failed = true;
  };
#pragma omp parallel num_threads(threads)
  {
    // Scoped to this parallel region: oneDNN called from here runs on this thread alone.
    omp_set_num_threads(1);
    bool ready = false;
    decltype(make_state()) state{};
    try {
      state = make_state();
      ready = true;
    } catch (...) {
      record();
    }
#pragma omp for schedule(dynamic, 1)
    for (std::int64_t item = 0; item < count; ++item) {
      if (!ready || failed) continue;
      try {
        body(state, item);
      } catch (...) {
        record();
      }
    }
  }
  if (failure) std::rethrow_exception(failure);
}

}  // namespace rasr::backbone::detail
