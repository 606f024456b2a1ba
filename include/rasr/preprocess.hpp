#pragma once
// Deprecated: this header moved to rasr/image/preprocess.hpp (the component's folder). This forward stays for
// one release so that embedding code keeps building; include the new path.
// A note, not a warning (a -Werror build keeps building); renamed names carry [[deprecated]].
#pragma message("rasr/preprocess.hpp is deprecated: include rasr/image/preprocess.hpp")
#include "rasr/image/preprocess.hpp"
