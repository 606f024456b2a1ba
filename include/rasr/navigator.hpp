#pragma once
// Deprecated: this header moved to rasr/navigator/navigator.hpp (the component's folder). This forward stays for
// one release so that embedding code keeps building; include the new path.
#if defined(__GNUC__) || defined(__clang__)
#warning "rasr/navigator.hpp is deprecated: include rasr/navigator/navigator.hpp"
#endif
#include "rasr/navigator/navigator.hpp"
