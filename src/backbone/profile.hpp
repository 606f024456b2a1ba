#pragma once
// The opt-in stage profiler of the MASt3R layers (set_profiling): regions (encoder, decoder, dpt, local_mlp,
// postprocess) time their whole span, ops (linear, attention, softmax, conv, upsample) time
// themselves and count their FLOPs, both keyed "<region>" and "<region>.<op>". When off, each
// timer costs one relaxed atomic load. profile.cpp holds the table (no LibTorch there).
#include <atomic>
#include <chrono>
#include <string>

#include "rasr/clock.hpp"

namespace rasr::backbone::profiling {

inline std::atomic<bool> enabled{false};
inline thread_local const char* region = "other";

// Adds one timing to the process's table (take_profile empties it).
void add(const std::string& key, double seconds, double flop);

// Sets the region of the ops inside it; regions do not nest.
class Region {
 public:
  explicit Region(const char* name) : on_(enabled.load(std::memory_order_relaxed)) {
    if (!on_) return;
    saved_ = region;
    region = name;
    t0_ = Clock::now();
  }
  ~Region() {
    if (!on_) return;
    add(region, seconds_since(t0_), 0);
    region = saved_;
  }
  Region(const Region&) = delete;
  Region& operator=(const Region&) = delete;

 private:
  bool on_;
  const char* saved_ = nullptr;
  Clock::time_point t0_;
};

// One op of `flop` floating-point operations; ops do not nest.
class Op {
 public:
  Op(const char* kind, double flop) : on_(enabled.load(std::memory_order_relaxed)) {
    if (!on_) return;
    kind_ = kind;
    flop_ = flop;
    t0_ = Clock::now();
  }
  ~Op() {
    if (on_) add(std::string(region) + "." + kind_, seconds_since(t0_), flop_);
  }
  Op(const Op&) = delete;
  Op& operator=(const Op&) = delete;
  void set_flop(double flop) { flop_ = flop; }

 private:
  bool on_;
  const char* kind_ = nullptr;
  double flop_ = 0;
  Clock::time_point t0_;
};

}  // namespace rasr::backbone::profiling