// The stage profiler's table: set_profiling and take_profile (rasr/backbone.hpp), filled by the
// layers' timers (profile.hpp). No LibTorch here.
#include "profile.hpp"

#include <map>
#include <mutex>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/backbone/probes.hpp"

namespace rasr::backbone {
namespace profiling {
namespace {
std::mutex mutex;
std::map<std::string, StageTime> table;
}  // namespace

void add(const std::string& key, double seconds, double flop) {
  std::lock_guard<std::mutex> lock(mutex);
  StageTime& e = table[key];
  e.stage = key;
  e.seconds += seconds;
  e.gflop += flop * 1e-9;
  ++e.calls;
}
}  // namespace profiling

void set_profiling(bool on) { profiling::enabled.store(on, std::memory_order_relaxed); }

std::vector<StageTime> take_profile() {
  std::lock_guard<std::mutex> lock(profiling::mutex);
  std::vector<StageTime> out;
  for (auto& [key, stage] : profiling::table) out.push_back(stage);
  profiling::table.clear();
  return out;
}

}  // namespace rasr::backbone
