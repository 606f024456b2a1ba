#pragma once
// Deprecated: this header moved to rasr/image/preprocess.hpp (the component's folder). This forward stays for
// one release so that embedding code keeps building; include the new path.
#if defined(__GNUC__) || defined(__clang__)
#warning "rasr/preprocess.hpp is deprecated: include rasr/image/preprocess.hpp"
#endif
#include "rasr/image/preprocess.hpp"
