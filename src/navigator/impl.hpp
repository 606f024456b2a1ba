#pragma once
// What the navigator's sources share (navigator.cpp, controller.cpp): its state, the goal
// handle, and the boundary every public call runs inside.
#include <array>
#include <cstddef>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/navigator/navigator.hpp"
#include "rasr/parallel.hpp"

namespace rasr {
namespace navigator_detail {

// Runs `body` with the navigator's thread count on the calling thread (restored after) and its
// workers serving parallel_for, and turns whatever a dependency throws into a rasr::Error
// naming `where`.
template <class F>
decltype(auto) at_boundary(const char* where, unsigned threads, WorkerPool* workers, F&& body) {
  try {
    const backbone::ThreadScope scope(static_cast<int>(threads));
    const WorkerPool::Use use(workers);
    return body();
  } catch (...) {
    rethrow_as_error(where);
  }
}

[[noreturn]] inline void throw_no_goal() {
  throw InvalidArgument("Navigator::navigate(current): no goal is set; call set_goal() first, or use "
                        "navigate(current, goal)");
}

}  // namespace navigator_detail

// The goal of set_goal(): encoded once, read by every navigate(current); immutable once made.
struct Navigator::Goal {
  backbone::EncodedImage encoded;
  std::array<std::size_t, 4> input_shape{};  // preprocessed (1, 3, H, W)
  int width = 0, height = 0;              // of the decoded image
  std::string name;                       // file name for the by_name rule; empty for a view
  image::RgbImage pixels;                   // decoded pixels for the by_content rule
};

struct Navigator::Impl {
  NavigatorConfig config;
  // The goal handle: swapped under the mutex, never changed in place, so a running call keeps
  // the goal it started with.
  mutable std::mutex goal_mutex;
  std::shared_ptr<const Goal> goal;
  backbone::Mast3r model;
  std::vector<io::DistanceHead> heads;
  std::vector<std::vector<std::size_t>> head_columns;  // descriptor index per head feature
  std::vector<std::string> head_names;
  Calibration calibration;
  std::optional<heading::RidgeHeadingModel> ridge;
  std::vector<std::size_t> ridge_columns;
  std::vector<char> read_by_heads;  // per descriptor value: some head reads it

  // Descriptor scratch buffers, one per concurrent call.
  mutable std::mutex pool_mutex;
  mutable std::vector<std::unique_ptr<descriptor::Workspace>> pool;

  std::string attention_kernel;  // backbone::attention_kernel of the model, fixed per process

  // Every call's thread count (config.threads, or the CPUs available at construction) and the
  // threads besides the caller's that serve its parallel_for for the navigator's lifetime.
  unsigned threads;
  std::unique_ptr<WorkerPool> workers;

  Impl(NavigatorConfig c, backbone::Mast3r m)
      : config(std::move(c)), model(std::move(m)), attention_kernel(backbone::attention_kernel(model.config())),
        threads(thread_count(static_cast<unsigned>(config.threads))),
        workers(threads > 1 ? std::make_unique<WorkerPool>(threads - 1) : nullptr) {}

  std::unique_ptr<descriptor::Workspace> acquire() const {
    std::lock_guard<std::mutex> lock(pool_mutex);
    if (pool.empty()) return std::make_unique<descriptor::Workspace>();
    auto w = std::move(pool.back());
    pool.pop_back();
    return w;
  }
  void release(std::unique_ptr<descriptor::Workspace> w) const {
    std::lock_guard<std::mutex> lock(pool_mutex);
    pool.push_back(std::move(w));
  }
};

}  // namespace rasr
