#pragma once
// A real allocation failure for the tests of the boundary translation: the process's address
// space capped just above what it maps, so the next large allocation fails (std::bad_alloc, or
// OpenCV's own "Insufficient memory") as on a machine out of memory, without using the memory.
// Not under AddressSanitizer, whose shadow memory the cap would starve: RASR_TEST_ASAN is then
// defined and the tests that need the cap are left out.
#include <sys/resource.h>
#include <unistd.h>

#include <cstddef>
#include <cstdlib>
#include <fstream>

#if defined(__SANITIZE_ADDRESS__)
#define RASR_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define RASR_TEST_ASAN 1
#endif
#endif

namespace rasr_test {

class AddressSpaceCap {
 public:
  explicit AddressSpaceCap(std::size_t headroom) {
    ::getrlimit(RLIMIT_AS, &saved_);
    std::size_t pages = 0;
    std::ifstream("/proc/self/statm") >> pages;
    rlimit cap = saved_;
    cap.rlim_cur = pages * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE)) + headroom;
    // Read back: qemu-user accepts RLIMIT_AS and does not apply it (it would cap the emulator).
    rlimit now{};
    ok_ = ::setrlimit(RLIMIT_AS, &cap) == 0 && ::getrlimit(RLIMIT_AS, &now) == 0 && now.rlim_cur == cap.rlim_cur;
  }
  ~AddressSpaceCap() { ::setrlimit(RLIMIT_AS, &saved_); }
  AddressSpaceCap(const AddressSpaceCap&) = delete;
  AddressSpaceCap& operator=(const AddressSpaceCap&) = delete;
  bool ok() const { return ok_; }  // the cap is in force
  // Under an emulator (scripts/check-aarch64.sh sets RASR_TEST_EMULATOR), where a cap can fail to
  // take effect and its test is then skipped with a warning; natively a cap that fails is an error.
  static bool emulated() { return std::getenv("RASR_TEST_EMULATOR") != nullptr; }

 private:
  rlimit saved_{};
  bool ok_ = false;
};

}  // namespace rasr_test
