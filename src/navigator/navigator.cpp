#include "rasr/navigator/navigator.hpp"

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <mutex>
#include <optional>

#include "rasr/backbone.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/heads.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/model_bundle.hpp"
#include "rasr/io/paths.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/pair_features.hpp"
#include "rasr/parallel.hpp"

namespace rasr {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

using io::seconds_since;

// A bad frame, with the reason code a failed Command carries (rasr/command.hpp). An InputError,
// so the throwing forms of navigate() keep their error class.
class FrameError : public InputError {
 public:
  FrameError(std::string reason, const std::string& what) : InputError(what), reason_(std::move(reason)) {}
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string reason_;
};

// Re-throws the InputError in flight with `prefix` before its message, keeping its reason.
[[noreturn]] void rethrow_with_prefix(const std::string& prefix) {
  try {
    throw;
  } catch (const FrameError& e) {
    throw FrameError(e.reason(), prefix + e.what());
  } catch (const InputError& e) {
    throw InputError(prefix + e.what());
  }
}

// What the tools write and read back: "%.6f" parsed as a double.
double like_file(double value) {
  if (!std::isfinite(value)) return value;
  char buf[io::kFixedChars];
  char* end = io::format_fixed(buf, value, 6);
  *end = '\0';
  return std::strtod(buf, nullptr);
}

// A view as the 8-bit RGB image the reference's PIL convert('RGB') gives: channel copies (grey
// replicated, alpha dropped), the same bytes OpenCV's cvtColor gives for these conversions.
image::RgbImage to_rgb(const ImageView& view, const char* which) {
  if (view.data == nullptr || view.width <= 0 || view.height <= 0) {
    throw FrameError("bad_image", fmt::format("{} image is empty ({}x{}{})", which, view.width, view.height,
                                              view.data ? "" : ", no data"));
  }
  const int channels = channel_count(view.format);
  const std::ptrdiff_t stride = view.row_bytes();
  if (stride < static_cast<std::ptrdiff_t>(view.width) * channels) {
    throw FrameError("bad_image", fmt::format("{} image: stride {} bytes is shorter than a row of {} {} pixels ({} bytes)", which,
                                 stride, view.width, pixel_format_name(view.format), view.width * channels));
  }
  // Where R, G and B sit within a pixel.
  const bool bgr = view.format == PixelFormat::bgr8 || view.format == PixelFormat::bgra8;
  const int r = channels == 1 ? 0 : (bgr ? 2 : 0), g = channels == 1 ? 0 : 1, b = channels == 1 ? 0 : (bgr ? 0 : 2);
  image::RgbImage out(view.width, view.height);
  std::uint8_t* dst = out.pixels.data();
  for (int y = 0; y < view.height; ++y) {
    const std::uint8_t* src = view.data + static_cast<std::ptrdiff_t>(y) * stride;
    for (int x = 0; x < view.width; ++x, src += channels, dst += 3) {
      dst[0] = src[r];
      dst[1] = src[g];
      dst[2] = src[b];
    }
  }
  return out;
}

bool same_pixels(const image::RgbImage& a, const image::RgbImage& b) {
  return a.width == b.width && a.height == b.height && a.pixels == b.pixels;
}

// The trace and command of a same-view pair; keeps the loading time already measured.
Command same_view_command(NavigationTrace& t) {
  const double loading = t.timings.load_images;
  t = NavigationTrace{};
  t.calibration.self_pair = true;
  t.timings.load_images = t.timings.total = loading;
  return Command::same_view();
}

// Decoded exactly as the tools decode it (rasr::image::read_rgb), so both agree.
image::RgbImage read_image(const fs::path& path, const char* which) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw FrameError("image_not_found", fmt::format("{} image not found: {}", which, path.string()));
  try {
    return image::read_rgb(path);
  } catch (const Error& e) {
    throw FrameError("undecodable_image", fmt::format("{} image {} could not be decoded: {}", which, path.string(), e.what()));
  }
}

// Runs `body` with the navigator's thread count on the calling thread (restored after) and its
// workers serving parallel_for, and turns whatever a dependency throws into a rasr::Error
// naming `where`.
template <class F>
decltype(auto) at_boundary(const char* where, unsigned threads, WorkerPool* workers, F&& body) {
  try {
    const backbone::ThreadScope scope(static_cast<int>(threads));
    const WorkerPool::Use use(workers);
    return body();
  } catch (...) {
    rethrow_as_error(where);
  }
}

[[noreturn]] void throw_no_goal() {
  throw InvalidArgument("Navigator::navigate(current): no goal is set; call set_goal() first, or use "
                        "navigate(current, goal)");
}

// Preprocessing of one view; `which` ("current", "goal") names it in the error.
xt::xtensor<float, 4> preprocess_view(const image::RgbImage& rgb, int size, const char* which) {
  image::PreprocessOptions prep;
  prep.size = size;
  try {
    return image::preprocess(rgb, prep);
  } catch (const Error& e) {
    throw FrameError("bad_image",
                     fmt::format("{} image ({}x{}) cannot be preprocessed: {}", which, rgb.width, rgb.height, e.what()));
  }
}

void require_same_input(const xt::xtensor<float, 4>& current, int current_w, int current_h,
                        const std::array<std::size_t, 4>& goal_shape, int goal_w, int goal_h) {
  if (current.shape() == goal_shape) return;
  throw FrameError("aspect_ratio",
                   fmt::format("current image {}x{} and goal image {}x{} preprocess to different sizes ({} vs {}); "
                               "both views must have the same aspect ratio (NavigatorConfig::aspect: crop or letterbox "
                               "adapts the current view)",
                               current_w, current_h, goal_w, goal_h, format_shape(current.shape()),
                               format_shape(goal_shape)));
}

// The current view adapted to the goal's width x height by the aspect policy (crop or letterbox).
image::RgbImage fit_to_goal(const image::RgbImage& rgb, int goal_w, int goal_h, AspectPolicy policy) {
  const cv::Mat src(rgb.height, rgb.width, CV_8UC3, const_cast<std::uint8_t*>(rgb.pixels.data()));
  image::RgbImage out(goal_w, goal_h);
  cv::Mat dst(goal_h, goal_w, CV_8UC3, out.pixels.data());
  if (policy == AspectPolicy::crop) {
    // The largest centred window of the goal's aspect ratio.
    int w = rgb.width, h = static_cast<int>(std::lround(static_cast<double>(rgb.width) * goal_h / goal_w));
    if (h > rgb.height) {
      h = rgb.height;
      w = static_cast<int>(std::lround(static_cast<double>(rgb.height) * goal_w / goal_h));
    }
    w = std::max(1, std::min(w, rgb.width));
    h = std::max(1, std::min(h, rgb.height));
    const cv::Rect window((rgb.width - w) / 2, (rgb.height - h) / 2, w, h);
    cv::resize(src(window), dst, dst.size(), 0, 0, cv::INTER_LINEAR);
  } else {
    const double scale = std::min(static_cast<double>(goal_w) / rgb.width, static_cast<double>(goal_h) / rgb.height);
    const int w = std::max(1, std::min(goal_w, static_cast<int>(std::lround(rgb.width * scale))));
    const int h = std::max(1, std::min(goal_h, static_cast<int>(std::lround(rgb.height * scale))));
    cv::resize(src, dst(cv::Rect((goal_w - w) / 2, (goal_h - h) / 2, w, h)), cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
  }
  return out;
}

}  // namespace

std::vector<std::pair<std::string, double>> StageTimings::stages() const {
  return {{"load_images", load_images}, {"preprocess", preprocess}, {"backbone", backbone},
          {"descriptor", descriptor},   {"heads", heads},           {"heading", heading},
          {"calibration", calibration}};
}

// The goal of set_goal(): encoded once, read by every navigate(current); immutable once made.
struct Navigator::Goal {
  backbone::EncodedImage encoded;
  std::array<std::size_t, 4> input_shape{};  // preprocessed (1, 3, H, W)
  int width = 0, height = 0;              // of the decoded image
  std::string name;                       // file name for the by_name rule; empty for a view
  image::RgbImage pixels;                   // decoded pixels for the by_content rule
};

struct Navigator::Impl {
  NavigatorConfig config;
  // The goal handle: swapped under the mutex, never changed in place, so a running call keeps
  // the goal it started with.
  mutable std::mutex goal_mutex;
  std::shared_ptr<const Goal> goal;
  backbone::Mast3r model;
  std::vector<io::DistanceHead> heads;
  std::vector<std::vector<std::size_t>> head_columns;  // descriptor index per head feature
  std::vector<std::string> head_names;
  Calibration calibration;
  std::optional<heading::RidgeHeadingModel> ridge;
  std::vector<std::size_t> ridge_columns;
  std::vector<char> read_by_heads;  // per descriptor value: some head reads it

  // Descriptor scratch buffers, one per concurrent call.
  mutable std::mutex pool_mutex;
  mutable std::vector<std::unique_ptr<descriptor::Workspace>> pool;

  std::string attention_kernel;  // backbone::attention_kernel of the model, fixed per process

  // Every call's thread count (config.threads, or the CPUs available at construction) and the
  // threads besides the caller's that serve its parallel_for for the navigator's lifetime.
  unsigned threads;
  std::unique_ptr<WorkerPool> workers;

  Impl(NavigatorConfig c, backbone::Mast3r m)
      : config(std::move(c)), model(std::move(m)), attention_kernel(backbone::attention_kernel(model.config())),
        threads(thread_count(static_cast<unsigned>(config.threads))),
        workers(threads > 1 ? std::make_unique<WorkerPool>(threads - 1) : nullptr) {}

  std::unique_ptr<descriptor::Workspace> acquire() const {
    std::lock_guard<std::mutex> lock(pool_mutex);
    if (pool.empty()) return std::make_unique<descriptor::Workspace>();
    auto w = std::move(pool.back());
    pool.pop_back();
    return w;
  }
  void release(std::unique_ptr<descriptor::Workspace> w) const {
    std::lock_guard<std::mutex> lock(pool_mutex);
    pool.push_back(std::move(w));
  }
};

// Every default resolved to a concrete path, every file checked to exist.
NavigatorConfig resolve_navigator_config(NavigatorConfig c, bool need_backbone) {
  io::ModelBundle files{c.models_dir, c.backbone, c.heads, c.calibration, c.heading_transform, c.heading_model};
  files = io::resolve_model_bundle(std::move(files), need_backbone);
  c.models_dir = files.models_dir;
  c.backbone = files.backbone;
  c.heads = files.heads;
  c.calibration = files.calibration;
  c.heading_transform = files.heading_transform;
  c.heading_model = files.heading_model;
  if (c.image_size < 16) throw ConfigError("image_size must be >= 16, got " + std::to_string(c.image_size));
  return c;
}

namespace {

// For each wanted name, its column in the descriptor; a ConfigError names the model file and
// the first names the descriptor does not produce.
std::vector<std::size_t> descriptor_columns(const std::vector<std::string>& wanted, const std::string& model) {
  const auto& names = descriptor::feature_names();
  std::vector<std::string> available(names.begin(), names.end());
  try {
    const auto index = heads::map_features(wanted, available, model);
    return std::vector<std::size_t>(index.begin(), index.end());
  } catch (const InputError& e) {
    throw ConfigError(std::string(e.what()) + " (the 422-value descriptor does not produce them)");
  }
}

}  // namespace

Navigator::Navigator(NavigatorConfig config) try
    : Navigator(resolve_navigator_config(std::move(config)), std::nullopt) {
} catch (...) {
  rethrow_as_error("Navigator");
}

Navigator::Navigator(NavigatorConfig config, backbone::Mast3r backbone) try
    : Navigator(resolve_navigator_config(std::move(config), false), std::optional<backbone::Mast3r>(std::move(backbone))) {
} catch (...) {
  rethrow_as_error("Navigator");
}

Navigator::Navigator(NavigatorConfig config, std::optional<backbone::Mast3r> preloaded) {
  if (config.threads < 0) throw ConfigError("threads must be >= 0 (0: all cores), got " + std::to_string(config.threads));
  if (!(config.min_inlier_fraction >= 0.0 && config.min_inlier_fraction <= 1.0)) {
    throw ConfigError(fmt::format("min_inlier_fraction must be in [0, 1], got {}", config.min_inlier_fraction));
  }
  if (!(config.max_interval_width_m >= 0.0 && std::isfinite(config.max_interval_width_m))) {
    throw ConfigError(fmt::format("max_interval_width_m must be finite and >= 0 (0: off), got {}",
                                  config.max_interval_width_m));
  }
  if (!(config.geometric.inlier_tolerance > 0.0 && std::isfinite(config.geometric.inlier_tolerance))) {
    throw ConfigError(fmt::format("geometric.inlier_tolerance must be finite and > 0, got {}",
                                  config.geometric.inlier_tolerance));
  }
  if (!(config.arrival.max_distance_m >= 0.0 && std::isfinite(config.arrival.max_distance_m))) {
    throw ConfigError(fmt::format("arrival.max_distance_m must be finite and >= 0, got {}", config.arrival.max_distance_m));
  }
  const backbone::ThreadScope scope(config.threads);
  Calibration calibration = io::load_calibration(config.calibration, config.heading_transform);
  if (config.heads.size() != calibration.heads()) {
    std::string list;
    for (const auto& h : config.heads) list += (list.empty() ? "" : ", ") + h.filename().string();
    throw ConfigError(fmt::format("{} expects {} distance heads (weight columns), got {}: {}", config.calibration.string(),
                                  calibration.heads(), config.heads.size(), list.empty() ? "none" : list));
  }
  // Heads first: they are cheap to load and the likelier to be wrong.
  std::vector<io::DistanceHead> heads;
  std::vector<std::vector<std::size_t>> columns;
  std::vector<std::string> names;
  for (const auto& path : config.heads) {
    heads.push_back(io::load_distance_head(path));
    columns.push_back(descriptor_columns(heads.back().feature_names(), path.string()));
    names.push_back(heads.back().name());
  }
  std::optional<heading::RidgeHeadingModel> ridge;
  std::vector<std::size_t> ridge_columns;
  if (!config.heading_model.empty()) {
    ridge = io::load_ridge_heading_model(config.heading_model);
    ridge_columns = descriptor_columns(ridge->feature_names, config.heading_model.string());
  }
  backbone::Mast3r model =
      preloaded ? std::move(*preloaded)
                : backbone::Mast3r::load(config.backbone, config.backbone_options);
  config.backbone_options = {model.config().precision, model.config().dpt_winograd_tile};

  impl_ = std::make_unique<Impl>(std::move(config), std::move(model));
  impl_->heads = std::move(heads);
  impl_->head_columns = std::move(columns);
  impl_->head_names = std::move(names);
  impl_->calibration = std::move(calibration);
  impl_->ridge = std::move(ridge);
  impl_->ridge_columns = std::move(ridge_columns);
  impl_->read_by_heads.assign(descriptor::feature_names().size(), 0);
  for (const auto& cols : impl_->head_columns)
    for (std::size_t c : cols) impl_->read_by_heads[c] = 1;
}

Navigator::Navigator(Navigator&&) noexcept = default;
Navigator& Navigator::operator=(Navigator&&) noexcept = default;
Navigator::~Navigator() = default;

const NavigatorConfig& Navigator::config() const noexcept { return impl_->config; }
const Calibration& Navigator::calibration() const noexcept { return impl_->calibration; }
const backbone::Mast3rConfig& Navigator::backbone_config() const noexcept { return impl_->model.config(); }
const backbone::Mast3r& Navigator::backbone() const noexcept { return impl_->model; }
const std::vector<std::string>& Navigator::head_names() const noexcept { return impl_->head_names; }
unsigned Navigator::threads() const noexcept { return impl_->threads; }

std::string Navigator::summary() const {
  const auto& c = impl_->config;
  std::string heads;
  for (std::size_t i = 0; i < impl_->heads.size(); ++i) {
    heads += fmt::format("{}{} ({})", i ? ", " : "", impl_->head_names[i], impl_->heads[i].family());
  }
  return fmt::format("backbone: {} [{}]; heads: {}; calibration: {} + {}; heading: {}; image size {}",
                     c.backbone.empty() ? impl_->model.source() : c.backbone.string(), impl_->model.config().summary(), heads, c.calibration.string(),
                     c.heading_transform.string(),
                     impl_->ridge ? "ridge " + c.heading_model.string() : std::string("geometric (point maps)"),
                     c.image_size);
}

Command Navigator::navigate(const ImageView& current, const ImageView& goal, NavigationTrace* trace) const {
  return at_boundary("Navigator::navigate", impl_->threads, impl_->workers.get(), [&]() -> Command {
    const auto t0 = Clock::now();
    const image::RgbImage a = to_rgb(current, "current");
    const image::RgbImage b = to_rgb(goal, "goal");
    const double convert = seconds_since(t0);
    NavigationTrace local;
    NavigationTrace& t = trace ? *trace : local;
    t.timings.load_images = 0;
    if (impl_->config.same_view == SameView::by_content && same_pixels(a, b)) return same_view_command(t);
    const Command cmd = navigate_rgb(a, b, t);
    t.timings.preprocess += convert;
    t.timings.total += convert;
    return cmd;
  });
}

// A fresh trace for one call, keeping the image-loading time the caller already measured;
// returns the call's start time.
namespace {
Clock::time_point restart_trace(NavigationTrace& t) {
  const double loading = t.timings.load_images;
  t = NavigationTrace{};
  t.timings.load_images = loading;
  return Clock::now();
}
}  // namespace

Command Navigator::navigate_rgb(const image::RgbImage& rgb_a, const image::RgbImage& rgb_b, NavigationTrace& t) const {
  const Impl& s = *impl_;
  const auto start = restart_trace(t);

  auto t0 = Clock::now();
  xt::xtensor<float, 4> input_a = preprocess_view(rgb_a, s.config.image_size, "current");
  const xt::xtensor<float, 4> input_b = preprocess_view(rgb_b, s.config.image_size, "goal");
  if (input_a.shape() != input_b.shape() && s.config.aspect != AspectPolicy::refuse) {
    input_a = preprocess_view(fit_to_goal(rgb_a, rgb_b.width, rgb_b.height, s.config.aspect), s.config.image_size,
                              "current");
  }
  require_same_input(input_a, rgb_a.width, rgb_a.height, input_b.shape(), rgb_b.width, rgb_b.height);
  t.input_size = {static_cast<int>(input_a.shape()[2]), static_cast<int>(input_a.shape()[3])};
  t.timings.preprocess = seconds_since(t0);

  t0 = Clock::now();
  const backbone::EncodedImage encoded_a = s.model.encode(input_a), encoded_b = s.model.encode(input_b);
  t.timings.backbone = seconds_since(t0);
  return finish(encoded_a, encoded_b, t, start);
}

Command Navigator::navigate_to_goal(const image::RgbImage& rgb, const Goal& goal, NavigationTrace& t) const {
  const Impl& s = *impl_;
  const auto start = restart_trace(t);

  auto t0 = Clock::now();
  xt::xtensor<float, 4> input = preprocess_view(rgb, s.config.image_size, "current");
  if (input.shape() != goal.input_shape && s.config.aspect != AspectPolicy::refuse) {
    input = preprocess_view(fit_to_goal(rgb, goal.width, goal.height, s.config.aspect), s.config.image_size, "current");
  }
  require_same_input(input, rgb.width, rgb.height, goal.input_shape, goal.width, goal.height);
  t.input_size = {static_cast<int>(input.shape()[2]), static_cast<int>(input.shape()[3])};
  t.timings.preprocess = seconds_since(t0);

  t0 = Clock::now();
  const backbone::EncodedImage encoded = s.model.encode(input);
  t.timings.backbone = seconds_since(t0);
  return finish(encoded, goal.encoded, t, start);
}

// Everything after the encoders: both decoder directions, the descriptor, heads, heading and
// calibration. One code path for the two-image and the fixed-goal calls, so both give the same bits.
Command Navigator::finish(const backbone::EncodedImage& current, const backbone::EncodedImage& goal,
                          NavigationTrace& t, std::chrono::steady_clock::time_point start) const {
  const Impl& s = *impl_;
  auto t0 = Clock::now();
  // The descriptor reads the local features of a->b only (pred1[0] and pred2[0]); the geometric
  // heading reads none, so b->a skips the local-feature MLP.
  backbone::DirectionOutputs ab = s.model.decode(current, goal, backbone::LocalFeatures::compute);
  const backbone::DirectionOutputs ba = s.model.decode(goal, current, backbone::LocalFeatures::skip);
  xt::xtensor<float, 4> desc_a = std::move(ab.desc), desc_b_in_a = std::move(ab.desc2);
  ab.desc = ab.desc2 = xt::xtensor<float, 4>{};
  ab.desc_conf = ab.desc_conf2 = xt::xtensor<float, 3>{};
  backbone::PairOutputs out = backbone::PairOutputs::from_directions(ab, ba);
  out.pred1_desc = std::move(desc_a);  // (1, H, W, D): batch 0 is all the descriptor reads
  out.pred2_desc = std::move(desc_b_in_a);
  t.timings.backbone += seconds_since(t0);

  // The descriptor, and the geometric heading unless the ridge model gives phi: the features
  // the split job computes for its tables (rasr/pair_features.hpp).
  PairFeatureOptions features;
  features.descriptor.threads = s.threads;
  if (!s.ridge) features.geometric = s.config.geometric;
  auto workspace = s.acquire();
  const PairFeatures f = pair_features(out, features, *workspace);
  s.release(std::move(workspace));
  const descriptor::Descriptor& values = f.descriptor;
  t.timings.descriptor = f.descriptor_seconds;

  t0 = Clock::now();
  t.candidates.resize(s.heads.size());
  t.head_names = s.head_names;
  t.heads_kernel = heads::kernel_report();
  t.attention_kernel = s.attention_kernel;
  // The reference's feature reading: a value that is not finite (in float32) counts as 0. The
  // command then equals the file pipeline's, and its status says degraded.
  std::size_t replaced = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (s.read_by_heads[i] && !std::isfinite(static_cast<float>(values[i]))) ++replaced;
  }
  std::vector<float> row;
  for (std::size_t h = 0; h < s.heads.size(); ++h) {
    const auto& cols = s.head_columns[h];
    row.resize(cols.size());
    for (std::size_t j = 0; j < cols.size(); ++j) {
      const float v = static_cast<float>(values[cols[j]]);
      row[j] = std::isfinite(v) ? v : 0.0f;
    }
    const double c = static_cast<double>(s.heads[h].predict_one(row));
    t.candidates[h] = s.config.file_pipeline_rounding ? like_file(c) : c;
  }
  t.timings.heads = seconds_since(t0);

  t0 = Clock::now();
  double phi = 0;
  if (s.ridge) {
    std::vector<double> x(s.ridge_columns.size());
    for (std::size_t j = 0; j < x.size(); ++j) {
      const double v = values[s.ridge_columns[j]];
      x[j] = std::isfinite(v) ? v : s.ridge->mean[j];  // rasr-heading predict --non-finite mean
      if (!std::isfinite(v) && !s.read_by_heads[s.ridge_columns[j]]) ++replaced;
    }
    phi = s.ridge->predict(Span<double>(x));
  } else {
    if (f.geometric_error) {
      try {
        std::rethrow_exception(f.geometric_error);
      } catch (const InputError& e) {
        throw FrameError("fit_failed", e.what());
      }
    }
    t.geometric = *f.geometric;
    phi = t.geometric.heading_deg;
  }
  t.phi = s.config.file_pipeline_rounding ? like_file(phi) : phi;
  t.timings.heading = seconds_since(t0) + f.geometric_seconds;

  t0 = Clock::now();
  Command cmd;
  try {
    cmd = s.calibration.command(Span<double>(t.candidates), t.phi, &t.calibration);
  } catch (const InputError& e) {
    throw FrameError("non_finite", e.what());
  }
  cmd.replaced_values = replaced;
  if (!s.ridge) {
    const std::size_t valid = t.geometric.ab.valid_points + t.geometric.ba.valid_points;
    cmd.inlier_fraction =
        valid ? static_cast<double>(t.geometric.ab.consistent + t.geometric.ba.consistent) / valid : 0.0;
    t.relative_pose = heading::relative_pose_rep103(t.geometric.ab.fit, s.config.geometric.vertical_axis);
  }
  if (replaced > 0) cmd.reasons.push_back("replaced_values");
  if (cmd.inlier_fraction && *cmd.inlier_fraction < s.config.min_inlier_fraction) cmd.reasons.push_back("low_inliers");
  if (s.config.max_interval_width_m > 0 && cmd.distance_interval_m &&
      cmd.distance_interval_m->width() > s.config.max_interval_width_m)
    cmd.reasons.push_back("wide_interval");
  if (!cmd.reasons.empty()) cmd.status = CommandStatus::degraded;
  cmd.arrived = s.config.arrival(cmd);
  t.timings.calibration = seconds_since(t0);
  t.timings.total = seconds_since(start) + t.timings.load_images;
  return cmd;
}

Command Navigator::navigate(const fs::path& current, const fs::path& goal, NavigationTrace* trace) const {
  return at_boundary("Navigator::navigate", impl_->threads, impl_->workers.get(), [&]() -> Command {
    NavigationTrace local;
    NavigationTrace& t = trace ? *trace : local;
    const SameView rule = impl_->config.same_view;
    if (rule == SameView::by_name && is_self_pair(current.string(), goal.string())) {
      // Same image id: (0, 0), as the release's self-pair rule; nothing is run.
      t.timings.load_images = 0;
      return same_view_command(t);
    }
    const auto t0 = Clock::now();
    const image::RgbImage a = read_image(current, "current");
    const image::RgbImage b = read_image(goal, "goal");
    t.timings.load_images = seconds_since(t0);
    if (rule == SameView::by_content && same_pixels(a, b)) return same_view_command(t);
    try {
      return navigate_rgb(a, b, t);
    } catch (const InputError&) {
      rethrow_with_prefix(fmt::format("{} -> {}: ", current.string(), goal.string()));
    }
  });
}

void Navigator::set_goal_rgb(const image::RgbImage& rgb, std::string name) {
  const Impl& s = *impl_;
  auto goal = std::make_shared<Goal>();
  const xt::xtensor<float, 4> input = preprocess_view(rgb, s.config.image_size, "goal");
  goal->encoded = s.model.encode(input);
  goal->input_shape = input.shape();
  goal->width = rgb.width;
  goal->height = rgb.height;
  goal->name = std::move(name);
  if (s.config.same_view == SameView::by_content) goal->pixels = rgb;
  // Only now, and as a whole: a failure above keeps the previous goal, and running calls keep
  // theirs (they hold their own reference).
  std::shared_ptr<const Goal> old;
  {
    std::lock_guard<std::mutex> lock(impl_->goal_mutex);
    old = std::exchange(impl_->goal, std::move(goal));
  }
}

std::shared_ptr<const Navigator::Goal> Navigator::current_goal() const {
  std::lock_guard<std::mutex> lock(impl_->goal_mutex);
  return impl_->goal;
}

void Navigator::set_goal(const ImageView& goal) {
  at_boundary("Navigator::set_goal", impl_->threads, impl_->workers.get(),
              [&] { set_goal_rgb(to_rgb(goal, "goal"), std::string()); });
}

void Navigator::set_goal(const fs::path& goal) {
  return at_boundary("Navigator::set_goal", impl_->threads, impl_->workers.get(), [&]() -> void {
    const image::RgbImage rgb = read_image(goal, "goal");
    try {
      set_goal_rgb(rgb, goal.string());
    } catch (const InputError& e) {
      throw InputError(fmt::format("{}: {}", goal.string(), e.what()));
    }
  });
}

void Navigator::clear_goal() noexcept {
  std::shared_ptr<const Goal> old;
  std::lock_guard<std::mutex> lock(impl_->goal_mutex);
  old.swap(impl_->goal);
}
bool Navigator::has_goal() const noexcept {
  std::lock_guard<std::mutex> lock(impl_->goal_mutex);
  return impl_->goal != nullptr;
}

Command Navigator::call_view_goal(const ImageView& current, const Goal& goal, NavigationTrace& t) const {
  const auto t0 = Clock::now();
  const image::RgbImage rgb = to_rgb(current, "current");
  const double convert = seconds_since(t0);
  t.timings.load_images = 0;
  if (impl_->config.same_view == SameView::by_content && same_pixels(rgb, goal.pixels)) return same_view_command(t);
  const Command cmd = navigate_to_goal(rgb, goal, t);
  t.timings.preprocess += convert;
  t.timings.total += convert;
  return cmd;
}

Command Navigator::navigate(const ImageView& current, NavigationTrace* trace) const {
  return at_boundary("Navigator::navigate", impl_->threads, impl_->workers.get(), [&]() -> Command {
    const auto goal = current_goal();
    if (!goal) throw_no_goal();
    NavigationTrace local;
    return call_view_goal(current, *goal, trace ? *trace : local);
  });
}

Command Navigator::navigate(const fs::path& current, NavigationTrace* trace) const {
  return at_boundary("Navigator::navigate", impl_->threads, impl_->workers.get(), [&]() -> Command {
    const auto goal = current_goal();
    if (!goal) throw_no_goal();
    NavigationTrace local;
    return call_path_goal(current, *goal, trace ? *trace : local);
  });
}

Command Navigator::call_path_goal(const fs::path& current, const Goal& goal, NavigationTrace& t) const {
  {
    const SameView rule = impl_->config.same_view;
    if (rule == SameView::by_name && !goal.name.empty() && is_self_pair(current.string(), goal.name)) {
      t.timings.load_images = 0;
      return same_view_command(t);
    }
    const auto t0 = Clock::now();
    const image::RgbImage rgb = read_image(current, "current");
    t.timings.load_images = seconds_since(t0);
    if (rule == SameView::by_content && same_pixels(rgb, goal.pixels)) return same_view_command(t);
    try {
      return navigate_to_goal(rgb, goal, t);
    } catch (const InputError&) {
      rethrow_with_prefix(fmt::format("{} -> {}: ", current.string(), goal.name.empty() ? "goal" : goal.name));
    }
  }
}

namespace {

// The controller forms: the call under a StopScope of the stop token and deadline, a bad frame
// as status failed, a stop as status cancelled.
template <class F>
Command frame_call(const char* where, unsigned threads, WorkerPool* workers, const CallOptions& call,
                   NavigationTrace* trace, F&& body) {
  NavigationTrace local;
  NavigationTrace& t = trace ? *trace : local;
  const auto should_stop = [&call] {
    return call.stop.stop_requested() || (call.deadline && Clock::now() >= *call.deadline);
  };
  try {
    return at_boundary(where, threads, workers, [&]() -> Command {
      if (should_stop()) throw backbone::Cancelled(std::string(where) + ": stopped before it started");
      const backbone::StopScope scope(should_stop);
      return body(t);
    });
  } catch (const backbone::Cancelled&) {
    const double loading = t.timings.load_images;
    t = NavigationTrace{};
    t.timings.load_images = loading;
    return Command::cancelled();
  } catch (const FrameError& e) {
    return Command::failed(e.reason(), e.what());
  } catch (const InputError& e) {
    return Command::failed("bad_input", e.what());
  }
}

}  // namespace

Command Navigator::navigate(const ImageView& current, const CallOptions& call, NavigationTrace* trace) const {
  const auto goal = current_goal();
  if (!goal) throw_no_goal();
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return call_view_goal(current, *goal, t); });
}

Command Navigator::navigate(const fs::path& current, const CallOptions& call, NavigationTrace* trace) const {
  const auto goal = current_goal();
  if (!goal) throw_no_goal();
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return call_path_goal(current, *goal, t); });
}

Command Navigator::navigate(const ImageView& current, const ImageView& goal, const CallOptions& call,
                            NavigationTrace* trace) const {
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return navigate(current, goal, &t); });
}

Command Navigator::navigate(const fs::path& current, const fs::path& goal, const CallOptions& call,
                            NavigationTrace* trace) const {
  return frame_call("Navigator::navigate", impl_->threads, impl_->workers.get(), call, trace,
                    [&](NavigationTrace& t) { return navigate(current, goal, &t); });
}

std::vector<Command> Navigator::navigate(const std::vector<std::pair<fs::path, fs::path>>& pairs,
                                         std::vector<NavigationTrace>* traces) const {
  std::vector<Command> out;
  out.reserve(pairs.size());
  if (traces) traces->assign(pairs.size(), NavigationTrace{});
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    out.push_back(navigate(pairs[i].first, pairs[i].second, traces ? &(*traces)[i] : nullptr));
  }
  return out;
}

}  // namespace rasr
