// The headers that moved keep building from their old paths for one release (each forward warns
// once, naming the new path), with the names they had: embedders upgrade without edits.
#include "rasr/io/heading_files.hpp"
#include "rasr/navigator.hpp"
#include "rasr/navigator_frames.hpp"
#include "rasr/navigator_opencv.hpp"
#include "rasr/preprocess.hpp"

// The old names resolve to the moved declarations.
static_assert(sizeof(rasr::io::HeadingReadOptions) == sizeof(rasr::heading::HeadingReadOptions));
rasr::io::NonFinite old_mode() { return rasr::io::parse_non_finite("mean"); }
rasr::image::RgbImage (*old_reader)(const std::filesystem::path&) = &rasr::image::read_rgb;
rasr::NavigatorConfig old_config() { return rasr::NavigatorConfig{}; }
