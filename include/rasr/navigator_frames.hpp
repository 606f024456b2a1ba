#pragma once
// Deprecated: this header moved to rasr/navigator/frames.hpp (the component's folder). This forward stays for
// one release so that embedding code keeps building; include the new path.
#if defined(__GNUC__) || defined(__clang__)
#warning "rasr/navigator_frames.hpp is deprecated: include rasr/navigator/frames.hpp"
#endif
#include "rasr/navigator/frames.hpp"
