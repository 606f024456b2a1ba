// rasr::version(): the version macros and the commit the build saw (rasr_git_commit.h, written
// at build time by src/cli/git_commit.cmake, so a new commit needs no reconfigure).
#include "rasr/version.hpp"

#include "rasr_git_commit.h"

namespace rasr {

const char* version() noexcept { return RASR_VERSION_STRING " (git " RASR_GIT_COMMIT ")"; }
const char* git_commit() noexcept { return RASR_GIT_COMMIT; }

}  // namespace rasr
