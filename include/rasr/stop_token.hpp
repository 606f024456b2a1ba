#pragma once
// A stop request shared between the thread that runs a long call and the one that may want it
// to stop, in the manner of C++20's std::stop_source / std::stop_token (rasr is C++17).
//
//   rasr::StopSource source;
//   rasr::CallOptions call;  call.stop = source.token();       // rasr/navigator/navigator.hpp
//   std::thread worker([&] { cmd = nav.navigate(frame, call); });
//   source.request_stop();   // the call returns status cancelled within one backbone block
//
// A default-constructed token never stops. Copies share the state; all members are thread-safe.
#include <atomic>
#include <memory>

namespace rasr {

class StopToken {
 public:
  StopToken() = default;
  bool stop_requested() const noexcept { return state_ && state_->load(std::memory_order_acquire); }
  bool stop_possible() const noexcept { return static_cast<bool>(state_); }

 private:
  friend class StopSource;
  explicit StopToken(std::shared_ptr<std::atomic<bool>> state) : state_(std::move(state)) {}
  std::shared_ptr<std::atomic<bool>> state_;
};

class StopSource {
 public:
  StopSource() : state_(std::make_shared<std::atomic<bool>>(false)) {}
  StopToken token() const noexcept { return StopToken(state_); }
  // Returns true when this call made the request (false: it was already made).
  bool request_stop() noexcept { return !state_->exchange(true, std::memory_order_acq_rel); }
  bool stop_requested() const noexcept { return state_->load(std::memory_order_acquire); }

 private:
  std::shared_ptr<std::atomic<bool>> state_;
};

}  // namespace rasr
