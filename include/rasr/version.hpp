#pragma once
// The rasr version, to check at compile time (the macros: the headers this code is compiled
// against) and at run time (rasr::version(): the rasr::io library it is linked with).
//
//   #if RASR_VERSION_NUMBER < 200  // before 0.2.0
//   std::printf("rasr %s\n", rasr::version());  // "0.2.0 (git 1d3f8c4a5b6c)"
//
// CMakeLists.txt's project() version is read from here; CHANGELOG.md says what each one changed.
#define RASR_VERSION_MAJOR 0
#define RASR_VERSION_MINOR 2
#define RASR_VERSION_PATCH 0
#define RASR_VERSION_STRING "0.2.0"
// MAJOR * 10000 + MINOR * 100 + PATCH, for #if comparisons.
#define RASR_VERSION_NUMBER (RASR_VERSION_MAJOR * 10000 + RASR_VERSION_MINOR * 100 + RASR_VERSION_PATCH)

#include "rasr/export.hpp"

namespace rasr {

// "MAJOR.MINOR.PATCH (git <12-digit commit>)" of the linked library ("unknown" commit outside a
// git checkout). Defined in rasr::io (and exported by librasr_navigator.so).
RASR_API const char* version() noexcept;
// The commit alone, as in version().
RASR_API const char* git_commit() noexcept;

}  // namespace rasr
