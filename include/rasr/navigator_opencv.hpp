#pragma once
// Deprecated: this header moved to rasr/navigator/opencv.hpp (the component's folder). This forward stays for
// one release so that embedding code keeps building; include the new path.
// A note, not a warning (a -Werror build keeps building); renamed names carry [[deprecated]].
#pragma message("rasr/navigator_opencv.hpp is deprecated: include rasr/navigator/opencv.hpp")
#include "rasr/navigator/opencv.hpp"
