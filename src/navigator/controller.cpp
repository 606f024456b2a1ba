// The controller forms of Navigator::navigate (CallOptions): a bad frame as status failed, a stop
// request or a passed deadline as status cancelled.
#include "rasr/navigator/navigator.hpp"

#include <chrono>
#include <filesystem>
#include <string>

#include "rasr/backbone.hpp"
#include "rasr/error.hpp"

#include "frame_images.hpp"
#include "impl.hpp"

namespace rasr {
namespace fs = std::filesystem;
using namespace navigator_detail;
using Clock = std::chrono::steady_clock;

namespace {

// The controller forms: the call under a StopScope of the stop token and deadline, a bad frame
// as status failed, a stop as status cancelled.
template <class F>
Command frame_call(const char* where, unsigned threads, WorkerPool* workers, const CallOptions& call,
                   NavigationTrace* trace, F&& body) {
  NavigationTrace local;
  NavigationTrace& t = trace ? *trace : local;
  const auto should_stop = [&call] {
    return call.stop.stop_requested() || (call.deadline && Clock::now() >= *call.deadline);
  };
  try {
    return at_boundary(where, threads, workers, [&]() -> Command {
      if (should_stop()) throw backbone::Cancelled(std::string(where) + ": stopped before it started");
      const backbone::StopScope scope(should_stop);
      return body(t);
    });
  } catch (const backbone::Cancelled&) {
    const double loading = t.timings.load_images;
    t = NavigationTrace{};
    t.timings.load_images = loading;
    return Command::cancelled();
  } catch (const FrameError& e) {
    return Command::failed(e.reason(), e.what());
  } catch (const InputError& e) {
    return Command::failed("bad_input", e.what());
  }
}

}  // namespace

Command Navigator::navigate(const ImageView& current, const CallOptions& call, NavigationTrace* trace) const {
  const auto goal = current_goal();
  if (!goal) throw_no_goal();
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return call_view_goal(current, *goal, t); });
}

Command Navigator::navigate(const fs::path& current, const CallOptions& call, NavigationTrace* trace) const {
  const auto goal = current_goal();
  if (!goal) throw_no_goal();
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return call_path_goal(current, *goal, t); });
}

Command Navigator::navigate(const ImageView& current, const ImageView& goal, const CallOptions& call,
                            NavigationTrace* trace) const {
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return navigate(current, goal, &t); });
}

Command Navigator::navigate(const fs::path& current, const fs::path& goal, const CallOptions& call,
                            NavigationTrace* trace) const {
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return navigate(current, goal, &t); });
}

}  // namespace rasr
