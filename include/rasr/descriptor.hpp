#pragma once
// The 422-value pair descriptor: summary statistics of the backbone's point maps, confidences and
// local descriptors for one ordered pair (a = current view, b = goal view).
//
//   // The backbone's outputs (xtensor containers), viewed in place: nothing is copied.
//   rasr::descriptor::PairMaps<float> maps = rasr::descriptor::pair_maps(
//       out.pred1_pts3d, out.pred2_pts3d_in_other_view, out.pred1_conf, out.pred2_conf,
//       out.pred1_desc, out.pred2_desc);
//   rasr::descriptor::Descriptor d = rasr::descriptor::compute(maps, {/*threads=*/2});
//   // d[i] is the value of feature_names()[i]
//
// Maps held elsewhere enter as views too: map_view(pointer, H, W, C) (an xt::adapt). compute()
// is three blocks, also callable one by one: point_statistics (values 0..143),
// confidence_statistics (144..171) and descriptor_statistics (172..421).
//
// Semantics reproduce the reference feature extractor (NumPy on float32 inputs) exactly:
//  - every statistic uses the finite values of its series only; a series without any is NaN,
//    except the confidence shares, which are then 0;
//  - mean and population std are computed in float32 with NumPy's pairwise summation (in its
//    8192-element reduction buffers), so they are bit-identical to np.mean / np.std;
//  - percentiles are NumPy's 'linear' method: virtual index (n-1)*q/100 between the two order
//    statistics, interpolated with NumPy's _lerp (float32 difference, float64 blend);
//  - L2 norms are float32, summed in NumPy's order.
// The fixtures' 1266 values and randomised checks against NumPy 1.24 agree bit for bit.
// Order statistics come from an exact two-level radix selection on the float bit patterns (no
// sort), so the cost is a few linear passes per series; the 68 series of a pair run in parallel
// on `threads`. A 512x384 pair takes about 35 ms of one core (rasr-bench-descriptor); pass a
// Workspace to compute() to reuse its ~40 MB of buffers across pairs.#include <algorithm>
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "rasr/array.hpp"
#include "rasr/descriptor/detail/columns.hpp"
#include "rasr/descriptor/detail/select.hpp"
#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"

RASR_EXACT_BEGIN

namespace rasr::descriptor {

inline constexpr std::size_t kPointFeatures = 4 * 4 * 9;             // 144
inline constexpr std::size_t kConfidenceFeatures = 2 * (9 + 5);      // 28
inline constexpr std::size_t kDescriptorChannels = 24;
inline constexpr std::size_t kDescriptorFeatures = 2 * (kDescriptorChannels + 1) * 5;  // 250
inline constexpr std::size_t kFeatureCount =
    kPointFeatures + kConfidenceFeatures + kDescriptorFeatures;  // 422

using Descriptor = std::array<double, kFeatureCount>;

// The 422 column names in order: point maps (pts3d_a, pts3d_b, pts3d_b_in_a, delta_pts3d_ba;
// each c0, c1, c2, norm; each mean std p05 p25 p50 p75 p95 min max), confidences (conf_a,
// conf_b; mean std p10 p25 p50 p75 p90 min max, then conf_X_ge_{1p0,2p0,3p0,5p0,10p0}_ratio),
// descriptors (desc_a, desc_b; c0..c23 then norm; mean std p10 p50 p90).
inline const std::array<std::string, kFeatureCount>& feature_names() {
  static const std::array<std::string, kFeatureCount> names = [] {
    std::array<std::string, kFeatureCount> out;
    std::size_t i = 0;
    for (const char* array : detail::kPointArrays)
      for (const char* series : {"c0", "c1", "c2", "norm"})
        for (const char* stat : detail::kPointStats)
          out[i++] = std::string(array) + "_" + series + "_" + stat;
    for (const char* conf : {"conf_a", "conf_b"}) {
      for (const char* stat : detail::kConfStats) out[i++] = std::string(conf) + "_" + stat;
      for (const char* t : detail::kConfThresholdNames)
        out[i++] = std::string(conf) + "_ge_" + t + "_ratio";
    }
    for (const char* desc : {"desc_a", "desc_b"}) {
      for (std::size_t c = 0; c <= kDescriptorChannels; ++c) {
        const std::string series = c < kDescriptorChannels ? "c" + std::to_string(c) : "norm";
        for (const char* stat : detail::kDescStats)
          out[i++] = std::string(desc) + "_" + series + "_" + stat;
      }
    }
    return out;
  }();
  return names;
}

// A read-only H x W x C map (C = 1 for confidences): an xtensor view of row-major elements that
// live elsewhere (the backbone's outputs, a .npy, any buffer), so nothing is copied.
template <class T>
using MapView = ConstView<T, 3>;

// The map at `data`, e.g. one's own buffer: xt::adapt without ownership.
template <class T>
MapView<T> map_view(const T* data, std::size_t height, std::size_t width, std::size_t channels) {
  return const_view(data, std::array<std::size_t, 3>{height, width, channels});
}

// The seven maps of one ordered pair (direction a->b of the backbone's symmetric batch). The
// descriptor maps may be absent (std::nullopt): their statistics are NaN, as the reference leaves
// them empty.
template <class T>
struct PairMaps {
  MapView<T> pts3d_a;       // pred1_pts3d[0], (H, W, 3)
  MapView<T> pts3d_b;       // pred1_pts3d[1], (H, W, 3)
  MapView<T> pts3d_b_in_a;  // pred2_pts3d_in_other_view[0], (H, W, 3)
  MapView<T> conf_a;        // pred1_conf[0], (H, W, 1)
  MapView<T> conf_b;        // pred2_conf[0], (H, W, 1)
  std::optional<MapView<T>> desc_a;  // pred1_desc[0], (H, W, D); the first min(D, 24) channels are used
  std::optional<MapView<T>> desc_b;  // pred2_desc[0]
};

struct Options {
  unsigned threads = 1;  // worker threads (0 = hardware concurrency)
};

// Batch item `index` of an array shaped (B, H, W, C) (channels_last) or (B, H, W), viewed in
// place: any row-major xtensor container or adaptor (xt::xtensor, xt::xarray, xt::adapt).
// Throws rasr::InvalidArgument naming `name` when the shape or layout does not fit.
template <class E>
MapView<typename E::value_type> batch_view(const E& array, std::size_t index, bool has_channels,
                                           const std::string& name) {
  const std::size_t want = has_channels ? 4 : 3;
  const auto& shape = array.shape();
  if (array.dimension() != want || static_cast<std::size_t>(shape[0]) <= index)
    throw InvalidArgument("descriptor: " + name + " must be shaped " +
                          (has_channels ? "(B, H, W, C)" : "(B, H, W)") + " with B > " +
                          std::to_string(index) + ", got " + format_shape(shape));
  const std::size_t h = shape[1], w = shape[2], c = has_channels ? shape[3] : 1;
  return map_view(contiguous_data(array, "descriptor: " + name) + index * h * w * c, h, w, c);
}

// The reference's mapping from the symmetric batch outputs (batch 0 = a->b, 1 = b->a) to the
// pair's maps, viewed in place. Descriptor arrays may be empty (size 0, e.g. a default
// xt::xtensor<float, 4>: no local-feature head): their columns are NaN.
template <class Points, class Confidences, class Descriptors>
PairMaps<typename Points::value_type> pair_maps(const Points& pred1_pts3d, const Points& pred2_pts3d_in_other_view,
                                                const Confidences& pred1_conf, const Confidences& pred2_conf,
                                                const Descriptors& pred1_desc, const Descriptors& pred2_desc) {
  static_assert(std::is_same<typename Points::value_type, typename Confidences::value_type>::value &&
                    std::is_same<typename Points::value_type, typename Descriptors::value_type>::value,
                "rasr::descriptor::pair_maps: all maps must have one element type");
  using T = typename Points::value_type;
  auto desc = [](const Descriptors& d, const char* name) {
    return d.size() == 0 ? std::optional<MapView<T>>() : std::optional<MapView<T>>(batch_view(d, 0, true, name));
  };
  return {batch_view(pred1_pts3d, 0, true, "pred1_pts3d"),
          batch_view(pred1_pts3d, 1, true, "pred1_pts3d"),
          batch_view(pred2_pts3d_in_other_view, 0, true, "pred2_pts3d_in_other_view"),
          batch_view(pred1_conf, 0, false, "pred1_conf"),
          batch_view(pred2_conf, 0, false, "pred2_conf"),
          desc(pred1_desc, "pred1_desc"),
          desc(pred2_desc, "pred2_desc")};
}

namespace detail {
struct WorkspaceAccess;
}  // namespace detail

// Reusable buffers of compute() and the block functions: per-thread selection scratch and the
// transposed descriptor planes (about 40 MB at 512x384). Keep one per concurrent caller to avoid
// reallocating and page-faulting them for every pair; it holds no results between calls.
class Workspace {
 public:
  Workspace() = default;
  Workspace(const Workspace&) = delete;
  Workspace& operator=(const Workspace&) = delete;
  Workspace(Workspace&&) = default;
  Workspace& operator=(Workspace&&) = default;

 private:
  friend struct detail::WorkspaceAccess;
  std::vector<detail::SeriesScratch> scratch_;
  std::vector<std::vector<float>> planes_[2];
};

}  // namespace rasr::descriptor

RASR_EXACT_END

// The kernels behind the functions below (they see PairMaps, Options and Workspace).
#include "rasr/descriptor/detail/kernels.hpp"

RASR_EXACT_BEGIN

namespace rasr::descriptor {

// The descriptor's three blocks, each on its own (they are also what compute() runs). The maps
// are checked as compute() checks them.

// Block 1, the 144 point-map statistics (descriptor values [0, 144)): for pts3d_a, pts3d_b,
// pts3d_b_in_a and delta_pts3d_ba, for c0, c1, c2 and the L2 norm, the 9 statistics.
template <class T>
std::array<double, kPointFeatures> point_statistics(const PairMaps<T>& maps, const Options& options,
                                                    Workspace& workspace) {
  return detail::run_block<kPointFeatures>(maps, options, workspace, 16,
                                           [&](std::size_t series, detail::SeriesScratch& ws, double* out) {
                                             detail::point_series(maps, series, ws, out + series * 9);
                                           });
}

// Block 2, the 28 confidence statistics (values [144, 172)): for conf_a and conf_b, 9 statistics
// and the 5 threshold shares.
template <class T>
std::array<double, kConfidenceFeatures> confidence_statistics(const PairMaps<T>& maps, const Options& options,
                                                              Workspace& workspace) {
  return detail::run_block<kConfidenceFeatures>(maps, options, workspace, 2,
                                                [&](std::size_t which, detail::SeriesScratch& ws, double* out) {
                                                  detail::confidence_series(which ? maps.conf_b : maps.conf_a, ws,
                                                                            out + which * 14);
                                                });
}

// Block 3, the 250 local-descriptor statistics (values [172, 422)): for desc_a and desc_b, for
// channels c0..c23 and the norm, 5 statistics; NaN for an absent map or a missing channel.
template <class T>
std::array<double, kDescriptorFeatures> descriptor_statistics(const PairMaps<T>& maps, const Options& options,
                                                              Workspace& workspace) {
  detail::check_maps(maps);
  detail::for_each_series(options, workspace, 2, [&](std::size_t which, detail::SeriesScratch&) {
    detail::planes_task(maps, static_cast<int>(which), workspace);
  });
  return detail::run_block<kDescriptorFeatures>(maps, options, workspace, 2 * (kDescriptorChannels + 1),
                                                [&](std::size_t task, detail::SeriesScratch& ws, double* out) {
                                                  detail::descriptor_task(maps, task, workspace, ws, out);
                                                });
}

// Computes the descriptor of one pair: the three blocks above, scheduled together. All point and
// confidence maps must share pts3d_a's H x W (rasr::InvalidArgument names the one that does not);
// descriptor maps may be absent (NaN columns) and must otherwise have the same H x W.
template <class T>
Descriptor compute(const PairMaps<T>& maps, const Options& options, Workspace& workspace) {
  detail::check_maps(maps);
  Descriptor out;
  out.fill(detail::kNaN);
  double* conf_out = out.data() + kPointFeatures;
  double* desc_out = conf_out + kConfidenceFeatures;
  // The descriptor transposes run first, beside the point and confidence series, so that the
  // second phase (the descriptor series, which need them) finds them done.
  detail::for_each_series(options, workspace, 2 + 16 + 2, [&](std::size_t task, detail::SeriesScratch& ws) {
    if (task < 2) detail::planes_task(maps, static_cast<int>(task), workspace);
    else if (task < 18) detail::point_series(maps, task - 2, ws, out.data() + (task - 2) * 9);
    else detail::confidence_series(task == 18 ? maps.conf_a : maps.conf_b, ws, conf_out + (task - 18) * 14);
  });
  detail::for_each_series(options, workspace, 2 * (kDescriptorChannels + 1),
                          [&](std::size_t task, detail::SeriesScratch& ws) {
                            detail::descriptor_task(maps, task, workspace, ws, desc_out);
                          });
  return out;
}

// As above with buffers of their own (allocated for this call).
template <class T>
Descriptor compute(const PairMaps<T>& maps, const Options& options = {}) {
  Workspace workspace;
  return compute(maps, options, workspace);
}

}  // namespace rasr::descriptor

RASR_EXACT_END
