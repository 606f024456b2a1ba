// rasr::Navigator as a guest in a host program: no process-wide allocator change (mallopt) and
// no thread started per call once it is built, and threads = 0 follows the affinity mask. This
// program interposes pthread_create and mallopt (its own definitions win over libc's for every
// caller in the process, LibTorch and libgomp included) and counts the calls.
#include <catch2/catch.hpp>

#include <dlfcn.h>
#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/image_view.hpp"
#include "rasr/navigator/navigator.hpp"
#include "rasr/parallel.hpp"
#include "build_paths.hpp"

namespace {
std::atomic<int> threads_created{0};
std::atomic<int> mallopt_calls{0};
}  // namespace

extern "C" int pthread_create(pthread_t* thread, const pthread_attr_t* attr, void* (*start)(void*), void* arg) {
  using Real = int (*)(pthread_t*, const pthread_attr_t*, void* (*)(void*), void*);
  static const Real real = reinterpret_cast<Real>(dlsym(RTLD_NEXT, "pthread_create"));
  ++threads_created;
  return real(thread, attr, start, arg);
}

extern "C" int mallopt(int param, int value) {
  using Real = int (*)(int, int);
  static const Real real = reinterpret_cast<Real>(dlsym(RTLD_NEXT, "mallopt"));
  ++mallopt_calls;
  return real(param, value);
}

namespace {

namespace fs = std::filesystem;
const fs::path kData = RASR_TEST_DATA;

rasr::NavigatorConfig fixture_config(int threads) {
  rasr::NavigatorConfig c;
  c.backbone = kData / "mast3r" / "model.pth";
  c.heads = {kData / "heads" / "hierarchical.pt", kData / "heads" / "specialist.pt",
             kData / "heads" / "bucket_hybrid.pt", kData / "heads" / "public_mlp.pt"};
  c.image_size = 128;
  c.threads = threads;
  return c;
}

// A textured rgb8 view, different per seed (so no call is a same-view short cut).
std::vector<std::uint8_t> pixels(int width, int height, int seed) {
  std::vector<std::uint8_t> p(static_cast<std::size_t>(width) * height * 3);
  for (std::size_t i = 0; i < p.size(); ++i) p[i] = static_cast<std::uint8_t>((i * 131 + seed * 977 + (i / 7) * 29) % 251);
  return p;
}

// Restores the calling thread's affinity mask on exit.
class AffinityMask {
 public:
  explicit AffinityMask(int cpus) {
    sched_getaffinity(0, sizeof(saved_), &saved_);
    cpu_set_t mask;
    CPU_ZERO(&mask);
    int taken = 0;
    for (int cpu = 0; cpu < CPU_SETSIZE && taken < cpus; ++cpu) {
      if (CPU_ISSET(cpu, &saved_)) {
        CPU_SET(cpu, &mask);
        ++taken;
      }
    }
    ok_ = taken == cpus && sched_setaffinity(0, sizeof(mask), &mask) == 0;
  }
  ~AffinityMask() { sched_setaffinity(0, sizeof(saved_), &saved_); }
  bool ok() const { return ok_; }

 private:
  cpu_set_t saved_;
  bool ok_ = false;
};

}  // namespace

TEST_CASE("the interposers see the calls they count") {
  const int before = threads_created.load();
  std::thread([] {}).join();
  CHECK(threads_created.load() == before + 1);
}

TEST_CASE("navigator: no mallopt, and no thread started per call after the first") {
  const int mallopt_before = mallopt_calls.load();
  const rasr::Navigator nav(fixture_config(2));
  REQUIRE(nav.threads() == 2u);
  const int w = 160, h = 120;
  const auto goal = pixels(w, h, 0);
  const rasr::ImageView goal_view = rasr::ImageView{goal.data(), w, h};
  // The first call may start what lives on: LibTorch's OpenMP team for this thread.
  {
    const auto current = pixels(w, h, 1);
    nav.navigate(rasr::ImageView{current.data(), w, h}, goal_view);
  }
  const int started = threads_created.load();
  for (int seed = 2; seed < 5; ++seed) {
    const auto current = pixels(w, h, seed);
    const rasr::Command cmd = nav.navigate(rasr::ImageView{current.data(), w, h}, goal_view);
    CHECK(cmd.status != rasr::CommandStatus::same_view);
  }
  CHECK(threads_created.load() == started);
  CHECK(mallopt_calls.load() == mallopt_before);

  // The opt-in is the one thing that calls it (unless RASR_KEEP_MALLOC vetoes it).
  if (rasr::backbone::keep_freed_memory()) CHECK(mallopt_calls.load() > mallopt_before);
}

TEST_CASE("navigator: threads = 0 uses the CPUs of the affinity mask") {
  for (int cpus : {1, 2}) {
    const AffinityMask mask(cpus);
    if (!mask.ok()) {
      WARN("cannot restrict this process to " << cpus << " CPUs here; skipped");
      continue;
    }
    CHECK(rasr::available_cpus() == static_cast<unsigned>(cpus));
    const rasr::Navigator nav(fixture_config(0));
    CHECK(nav.threads() == static_cast<unsigned>(cpus));
  }
}

TEST_CASE("navigator: the heading estimator is the configuration's, never a file's presence") {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_navigator_guest_models";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // A usable ridge model in the models folder: its presence alone must not switch the heading.
  std::ofstream(dir / "heading_ridge.json")
      << R"({"model_type": "public_heading_ridge_sincos", "feature_names": ["pts3d_a_c0_mean"],)"
      << R"( "mean": [0.0], "std": [1.0], "sin_weights": [0.0, 0.0], "cos_weights": [0.0, 1.0]})";
  auto c = fixture_config(1);
  c.models_dir = dir;
  {
    const rasr::Navigator nav(c);
    CHECK(nav.config().heading_model.empty());
    CHECK_THAT(nav.summary(), Catch::Contains("heading: geometric"));
  }
  c.heading_model = dir / "heading_ridge.json";
  const rasr::Navigator ridge(c);
  CHECK_THAT(ridge.summary(), Catch::Contains("heading: ridge"));
  fs::remove_all(dir);
}
