#pragma once
// rasr::Navigator: the per-pair API. The current and the goal image in, the command out.
//
//   rasr::NavigatorConfig config;
//   config.backbone = "MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth";
//   config.heads = {"distance_head_a.pt", "distance_head_b.pt", "distance_head_c.pt", "distance_head_d.pt"};
//   rasr::Navigator nav(config);                       // loads and cross-checks everything
//   rasr::Command cmd = nav.navigate(current_view, goal_view);  // rasr::ImageView (rgb8, bgr8, ...)
//   // cmd.heading_deg in [-180, 180), cmd.distance_m signed metres, cmd.status: ok, same_view,
//   // degraded (cmd.reasons), failed or cancelled (the CallOptions forms below), cmd.arrived
//   // (rasr/command.hpp says what they mean); cv::Mat: rasr/navigator/opencv.hpp
//
// One call runs: preprocessing (resize, centre crop, normalise), the symmetric MASt3R forward
// (both directions in one batch), the 422-value descriptor, the distance heads, the bucketed
// convex stacker, the regime calibrator (or the protocol decoder, when the calibration config
// selects it), the heading estimate phi and the heading transform.
//
// Defaults: the calibration and heading transform are the bundled release artifacts
// (rasr::io::release_dir(): lastmeter_config.json, heading_transform.json); the heads are the
// distance_head_*.pt (or all *.pt) files of `models_dir` when `heads` is empty. No backbone
// checkpoint is bundled: `backbone` (or a MASt3R checkpoint in models_dir, see below) is
// required. The heading estimate is geometric (rasr/geometric_heading.hpp) unless
// `heading_model` names a ridge baseline JSON.
//
// The constructor validates the parts together and throws rasr::ConfigError naming the file:
// a missing checkpoint, a head count that differs from the calibration's weight columns, head
// or heading-model feature names the descriptor does not produce.
//
// Consistency with the file pipeline: by default the candidates and phi are rounded to the
// six decimals the tools write (rasr-heads and rasr-heading print %.6f, rasr-calibrate reads
// them back), so navigate() returns exactly what rasr-extract -> rasr-heads, rasr-backbone ->
// rasr-heading geometric and rasr-calibrate produce for the same pair (tests/test_navigator_e2e).
// Set `file_pipeline_rounding = false` to skip the rounding.
//
// A fixed goal, as a drone flying to an image goal asks: set_goal() preprocesses and encodes the
// goal once, and each navigate(current) runs only what depends on the current view (its encoder,
// both decoder directions, the heads). The result is bit-identical to navigate(current, goal):
//   nav.set_goal(goal_view);
//   for (;;) rasr::Command cmd = nav.navigate(next_frame());
// Both forms run the backbone as a pair of batch-1 directions and compute the local-feature
// MLP only for the two views the descriptor reads (a->b's head 1 and head 2 outputs).
//
// Same view: NavigatorConfig::same_view decides when the two views are "the same image", which
// gives (0, 0) with status same_view without running the model. by_content (the default, for
// live use) compares the decoded pixels: identical pixels are the same view whatever the file
// names, and different pixels always run the model. by_name is the PairUAV dataset's rule
// (equal basenames, rasr::is_self_pair), for dataset splits; it applies only to the path forms.
// off never short-cuts.
//
// Threads: `threads` is this navigator's own: each call runs with that many intra-op threads
// on the calling thread (LibTorch's OpenMP pool and oneDNN follow the calling thread's setting)
// and restores the caller's setting on return, so two navigators with different counts do not
// disturb each other (except through OpenBLAS's single process-wide count, set for the call and
// restored: see backbone::ThreadScope). threads = 0 means the CPUs this process may run on
// (rasr::available_cpus(): affinity mask and cgroup quota, read at construction), everywhere in
// rasr. The navigator's own threads (descriptor) start with it and live as long as it: a call
// starts none. LibTorch's OpenMP pool is the process's, not rasr's: libgomp keeps one team of
// threads per calling thread and reuses it, so calls from one thread start none either, but a
// caller that calls from a new thread each time gets new OpenMP threads each time; at::
// set_num_threads, OMP_NUM_THREADS and other users of LibTorch in the process share that pool.
//
// Thread-safety: every member may be called from several threads at once. navigate() is const
// (each call takes its own scratch buffers). The goal is an immutable, shared handle:
// navigate(current) takes the goal current when it starts and finishes on it, whatever
// set_goal() or clear_goal() do meanwhile; set_goal() encodes the new goal before it swaps it
// in, so a call started after set_goal() returns sees the new goal (tests/test_navigator's race
// test runs under ThreadSanitizer in scripts/test.sh). The backbone already uses all LibTorch
// intra-op threads for one call, so concurrent calls share the cores rather than run faster.
//
// Frames as statuses, for controllers: the forms that take CallOptions never throw for a bad
// frame. An undecodable or missing image, a view of another aspect ratio than the goal's (with
// aspect = refuse), an unusable image, or a pose fit that fails give status failed with a reason
// code and the message (rasr/command.hpp); a stop request or a passed deadline gives status
// cancelled, checked between the backbone's blocks (latency: one transformer block). They
// still throw rasr::InvalidArgument for a misuse (no goal set) and a rasr::DependencyError when
// a dependency fails (out of memory). The forms without CallOptions keep throwing
// rasr::InputError for a bad frame, for batch tools that stop on the first bad pair.
//   rasr::CallOptions call;
//   call.deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
//   rasr::Command cmd = nav.navigate(frame, call);
//   if (cmd.ok()) fly(cmd); else if (cmd.arrived) land();
//
// Cost of one call: the backbone forward dominates (two decoder passes over both images'
// tokens; Mast3rConfig::pair_gflop() counts the work: about 1.3 GFLOP for the 128 px test
// model, hundreds of GFLOP for the released ViT-L at 512 px, i.e. seconds to tens of seconds
// on a CPU). The descriptor is a few linear passes over the maps (~25 ms at 96x128), the
// geometric heading two 3x3 SVD fits over all pixels (~1 ms at 96x128), heads, stacking and
// calibration well under a millisecond. NavigationTrace::timings reports the split of every
// call; rasr-bench-navigator measures it.
#include <array>
#include <chrono>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

// Only what the API names: no nlohmann-json, xtensor or Eigen (a consumer of the shared library
// needs none of them; tests/check_public_headers.cmake). The backbone's model API is
// rasr/backbone.hpp, the geometric estimator rasr/geometric_heading.hpp.
#include "rasr/backbone/options.hpp"
#include "rasr/calibration.hpp"
#include "rasr/command.hpp"
#include "rasr/export.hpp"
#include "rasr/geometric_types.hpp"
#include "rasr/image_view.hpp"
#include "rasr/io/model_bundle.hpp"
#include "rasr/io/paths.hpp"  // also finds an installed package's bundled models
#include "rasr/stop_token.hpp"

namespace rasr {

namespace image {
struct RgbImage;
}
namespace backbone {  // rasr/backbone.hpp
class EncodedImage;
class Mast3r;
struct Mast3rConfig;
}  // namespace backbone

// When two views count as the same image (see the header comment).
enum class SameView { by_content, by_name, off };

// A current view whose aspect ratio differs from the goal's (the decoders need equal sizes):
//  - refuse (the default): the frame fails (status failed, reason aspect_ratio; the forms
//    without CallOptions throw rasr::InputError);
//  - crop: the largest centred crop of the current view with the goal's aspect ratio, resized
//    to the goal's size (bilinear);
//  - letterbox: the whole current view scaled to fit the goal's size, centred, the border black.
// Views of the same aspect ratio are never touched, so the commands of such pairs do not depend
// on the policy.
enum class AspectPolicy { refuse, crop, letterbox };

// Per call: a stop token and a deadline (steady clock), both optional (see the header comment).
struct CallOptions {
  StopToken stop;
  std::optional<std::chrono::steady_clock::time_point> deadline;
};

// The model files (io::ModelBundle: models_dir, backbone, heads, calibration, heading_transform,
// heading_model, with how a partly given set is completed) and how the navigator runs them.
struct NavigatorConfig : io::ModelBundle {
  heading::GeometricOptions geometric;          // options of the geometric heading
  int image_size = 512;                         // long side after preprocessing (MASt3R 512)
  int threads = 0;                              // this navigator's threads per call; 0: available CPUs
  SameView same_view = SameView::by_content;    // see the header comment
  // The geometric heading counts as degraded (reason low_inliers) below this fraction of its
  // points consistent with the pose fit (Command::inlier_fraction, GeometricOptions::
  // inlier_tolerance says which points are).
  double min_inlier_fraction = 0.5;
  // A command whose calibrated distance interval is wider than this (metres) counts as
  // degraded (reason wide_interval); 0: never. Needs a calibration with intervals.
  double max_interval_width_m = 0.0;
  AspectPolicy aspect = AspectPolicy::refuse;   // see AspectPolicy
  ArrivalRule arrival;                          // sets Command::arrived (rasr/command.hpp)
  bool file_pipeline_rounding = true;           // see the header comment
  // Backbone arithmetic (rasr/backbone.hpp): fp32 (default) or bf16 on a CPU with AVX512-BF16
  // or AMX-BF16 (a ConfigError otherwise). With a preloaded backbone, that model's precision.
  // The DPT heads' 3x3 convolutions (Options::dpt_winograd_tile): 4 (Winograd F(4x4,3x3), the
  // default), 2 or 0 (direct). single_size: the first goal's size is the only one (less
  // memory; a goal of another size then fails in set_goal). With a preloaded backbone, that
  // model's.
  backbone::Options backbone_options;
};

// `config` with every default resolved to a concrete, existing file, exactly as the Navigator
// constructor resolves it (see io::ModelBundle::models_dir): for tools that need the same models
// without a Navigator (rasr-pairuav). need_backbone = false skips finding the MASt3R checkpoint.
// Throws rasr::ConfigError naming what is missing.
RASR_API NavigatorConfig resolve_navigator_config(NavigatorConfig config, bool need_backbone = true);

// Wall-clock seconds of each stage of one navigate() call.
struct RASR_API StageTimings {
  double load_images = 0;   // decoding files (the path forms only)
  double preprocess = 0;
  double backbone = 0;
  double descriptor = 0;
  double heads = 0;
  double heading = 0;       // phi
  double calibration = 0;   // stacker + calibrator (or decoder) + heading transform
  double total = 0;

  // ("preprocess", seconds) ... in pipeline order, for reports.
  std::vector<std::pair<std::string, double>> stages() const;
};

// Everything one pair went through.
struct NavigationTrace {
  std::vector<double> candidates;                // c1..c4 as the calibration saw them
  std::vector<std::string> head_names;
  double phi = 0;                                // heading estimate before the transform
  // When the heading is geometric: heading::geometric_heading's estimate without its fits'
  // matrices (heading::summary).
  heading::GeometricSummary geometric;
  // The geometric relative pose of the goal camera in the current one's REP-103 body axes
  // (x forward, y left, z up; yaw counter-clockwise, radians), from the a->b fit
  // (heading::relative_pose_rep103); when the heading is geometric.
  std::optional<heading::BodyPose> relative_pose;
  Calibration::Trace calibration;                // bucket, stacked r, spread, regime
  std::array<int, 2> input_size{0, 0};           // preprocessed height, width
  // The code that ran on this CPU: heads::kernel_report() and backbone::attention_kernel(), so
  // that a figure can be traced to its kernels (empty for a same-view pair: nothing ran).
  std::string heads_kernel, attention_kernel;
  StageTimings timings;
};

class RASR_API Navigator {
 public:
  explicit Navigator(NavigatorConfig config);
  // With a backbone the caller already holds (config.backbone is then only informational),
  // e.g. rasr::backbone::Mast3r::random(rasr::backbone::Mast3rConfig::released()) to time the
  // released architecture without its weights.
  Navigator(NavigatorConfig config, backbone::Mast3r backbone);
  Navigator(Navigator&&) noexcept;
  Navigator& operator=(Navigator&&) noexcept;
  ~Navigator();

  // One pair of decoded images (rasr/image_view.hpp). Throws rasr::InputError for an empty or
  // null view, a stride shorter than a row, images too small to give one 16-pixel patch, and
  // when the two preprocess to different sizes.
  Command navigate(const ImageView& current, const ImageView& goal, NavigationTrace* trace = nullptr) const;

  // Image files (anything OpenCV decodes), with the same_view rule of the config.
  Command navigate(const std::filesystem::path& current, const std::filesystem::path& goal,
                   NavigationTrace* trace = nullptr) const;

  // Several pairs, one after the other (the backbone uses every core for each pair).
  // `traces`, when given, receives one trace per pair.
  std::vector<Command> navigate(const std::vector<std::pair<std::filesystem::path, std::filesystem::path>>& pairs,
                                std::vector<NavigationTrace>* traces = nullptr) const;

  // Fixes the goal for navigate(current): preprocesses and encodes it once, replacing any goal
  // set before. Same image rules as navigate(current, goal); throws rasr::InputError (naming
  // the file for the path form) and keeps the previous goal when the new one is unusable. Safe
  // beside running navigate() calls, which finish on the goal they started with.
  void set_goal(const ImageView& goal);
  void set_goal(const std::filesystem::path& goal);
  void clear_goal() noexcept;
  bool has_goal() const noexcept;

  // One frame toward the goal of set_goal(): bit-identical to navigate(current, goal). The
  // same_view rule compares with the goal's pixels (by_content) or its file name (by_name; only
  // the path form, and only against a goal set from a file). Throws rasr::InvalidArgument when no goal is set, rasr::InputError when the current
  // view is unusable or preprocesses to another size than the goal.
  Command navigate(const ImageView& current, NavigationTrace* trace = nullptr) const;
  Command navigate(const std::filesystem::path& current, NavigationTrace* trace = nullptr) const;

  // The controller forms (see "Frames as statuses"): never throw for a bad frame, stop on
  // request. Same numbers as the forms above for a frame that runs.
  Command navigate(const ImageView& current, const CallOptions& call, NavigationTrace* trace = nullptr) const;
  Command navigate(const std::filesystem::path& current, const CallOptions& call,
                   NavigationTrace* trace = nullptr) const;
  Command navigate(const ImageView& current, const ImageView& goal, const CallOptions& call,
                   NavigationTrace* trace = nullptr) const;
  Command navigate(const std::filesystem::path& current, const std::filesystem::path& goal, const CallOptions& call,
                   NavigationTrace* trace = nullptr) const;

  const NavigatorConfig& config() const noexcept;  // with the defaults resolved to paths
  const Calibration& calibration() const noexcept;
  const backbone::Mast3rConfig& backbone_config() const noexcept;
  // The loaded backbone, for callers that want its raw outputs (the Python module's
  // Navigator.backbone_outputs); const calls are thread-safe.
  const backbone::Mast3r& backbone() const noexcept;
  const std::vector<std::string>& head_names() const noexcept;
  // The threads every call runs on: config().threads, or rasr::available_cpus() at construction
  // when that is 0.
  unsigned threads() const noexcept;
  // "backbone: ...; heads: ...; calibration: ...; heading: ..." for logs and --verbose.
  std::string summary() const;

 private:
  Navigator(NavigatorConfig resolved, std::optional<backbone::Mast3r> preloaded);
  struct Goal;
  Command navigate_rgb(const image::RgbImage& current, const image::RgbImage& goal, NavigationTrace& trace) const;
  Command navigate_to_goal(const image::RgbImage& current, const Goal& goal, NavigationTrace& trace) const;
  std::shared_ptr<const Goal> current_goal() const;
  Command call_path_goal(const std::filesystem::path& current, const Goal& goal, NavigationTrace& t) const;
  Command call_view_goal(const ImageView& current, const Goal& goal, NavigationTrace& t) const;
  void set_goal_rgb(const image::RgbImage& goal, std::string name);
  Command finish(const backbone::EncodedImage& current, const backbone::EncodedImage& goal, NavigationTrace& trace,
                 std::chrono::steady_clock::time_point start) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rasr
