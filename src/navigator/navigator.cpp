#include "rasr/navigator/navigator.hpp"

#include <fmt/format.h>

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
#include "rasr/image/preprocess.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/pair_features.hpp"
#include "rasr/parallel.hpp"

#include "frame_images.hpp"
#include "impl.hpp"

namespace rasr {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

using namespace navigator_detail;

// What the tools write and read back: "%.6f" parsed as a double.
double like_file(double value) {
  if (!std::isfinite(value)) return value;
  char buf[io::kFixedChars];
  char* end = io::format_fixed(buf, value, 6);
  *end = '\0';
  return std::strtod(buf, nullptr);
}

// The trace and command of a same-view pair; keeps the loading time already measured.
Command same_view_command(NavigationTrace& t) {
  const double loading = t.timings.load_images;
  t = NavigationTrace{};
  t.calibration.self_pair = true;
  t.timings.load_images = t.timings.total = loading;
  return Command::same_view();
}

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
  config.backbone_options = model.options();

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
    t.geometric = heading::summary(*f.geometric);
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
    t.relative_pose =
        heading::relative_pose_rep103(f.geometric->ab.fit, heading::to_eigen(s.config.geometric.vertical_axis));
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
  // Every current view is made this size (or refused): its preparations happen here, not in
  // the first navigate.
  s.model.prepare(static_cast<int>(input.shape()[2]), static_cast<int>(input.shape()[3]));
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
