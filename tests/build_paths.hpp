#pragma once
// Where the tests find their data (tests/data), the built tools (bin/) and the source tree. The
// macros keep the spelling the tests have always used; their values live in one compiled file,
// build_paths.cpp, built with this build's absolute paths. A test's own compile line then holds no
// absolute path, so ccache (with CCACHE_BASEDIR) shares its object between two clones of the same
// commit: the bare-machine check's root reuses what the host's build just compiled.
#include <string>

namespace rasr::test {
const std::string& data_dir();
const std::string& bin_dir();
const std::string& source_dir();
}  // namespace rasr::test

#define RASR_TEST_DATA (::rasr::test::data_dir())
#define RASR_BIN_DIR (::rasr::test::bin_dir())
#define RASR_SOURCE_DIR (::rasr::test::source_dir())
