#pragma once
// The descriptor's kernels (part of rasr/descriptor.hpp, which includes this after PairMaps,
// Options and Workspace; not a header of its own): the statistics of one series, the point,
// confidence and local-descriptor series read through raw pointers (the hot path), the map
// checks, and the scheduling of series over the workspace's per-thread scratch.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "rasr/descriptor/detail/columns.hpp"
#include "rasr/descriptor/detail/numpy.hpp"
#include "rasr/descriptor/detail/select.hpp"
#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/parallel.hpp"

RASR_EXACT_BEGIN

namespace rasr::descriptor::detail {

// Statistics of one series, in the order of its names; `percentiles` holds the q values and
// writes land at out[2 .. 2 + count) between std and min, as every reference stat list has them.
inline void series_stats(SeriesScratch& ws, std::size_t n, const double* percentiles,
                         std::size_t percentile_count, bool with_min_max, double* out) {
  const std::size_t stat_count = 2 + percentile_count + (with_min_max ? 2 : 0);
  if (n == 0) {
    std::fill(out, out + stat_count, std::numeric_limits<double>::quiet_NaN());
    return;
  }
  const float* v = ws.values.data();
  const float mean = numpy_mean(v, n);
  out[0] = mean;
  out[1] = numpy_std(v, n, mean);

  std::size_t ranks[16];
  std::size_t count = 0;
  PercentilePosition pos[8];
  for (std::size_t i = 0; i < percentile_count; ++i) {
    pos[i] = percentile_position(n, percentiles[i]);
    ranks[count++] = pos[i].lo;
    ranks[count++] = pos[i].hi;
  }
  if (with_min_max) {
    ranks[count++] = 0;
    ranks[count++] = n - 1;
  }
  // Sort the requested ranks (with their destinations) for the selection.
  std::size_t order[16];
  for (std::size_t i = 0; i < count; ++i) order[i] = i;
  std::sort(order, order + count, [&](std::size_t a, std::size_t b) { return ranks[a] < ranks[b]; });
  std::size_t sorted_ranks[16] = {};
  for (std::size_t i = 0; i < count; ++i) sorted_ranks[i] = ranks[order[i]];
  float sorted_values[16], values[16];
  select_ranks(v, n, sorted_ranks, count, sorted_values, ws);
  for (std::size_t i = 0; i < count; ++i) values[order[i]] = sorted_values[i];

  for (std::size_t i = 0; i < percentile_count; ++i)
    out[2 + i] = numpy_lerp(values[2 * i], values[2 * i + 1], pos[i].t);
  if (with_min_max) {
    out[2 + percentile_count] = values[2 * percentile_count];
    out[3 + percentile_count] = values[2 * percentile_count + 1];
  }
}

// Fills ws.values with the finite results of f(i) for i in [0, n); returns their count.
template <class F>
std::size_t gather_finite(SeriesScratch& ws, std::size_t n, const F& f) {
  ws.values.resize(n);
  float* dst = ws.values.data();
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float x = f(i);
    dst[m] = x;
    m += std::isfinite(x) ? 1 : 0;
  }
  return m;
}

// The maps' sizes: every point and confidence map has pts3d_a's H x W and the channels it needs;
// present descriptor maps the same H x W. rasr::InvalidArgument names the first that does not.
template <class T>
void check_maps(const PairMaps<T>& maps) {
  const auto& shape = maps.pts3d_a.shape();
  const std::size_t h = shape[0], w = shape[1];
  auto check = [&](const MapView<T>& m, std::size_t channels, const char* name) {
    const auto& s = m.shape();
    if (s[0] != h || s[1] != w || (channels && s[2] != channels))
      throw InvalidArgument(std::string("descriptor: ") + name + " is " + std::to_string(s[0]) + "x" +
                            std::to_string(s[1]) + "x" + std::to_string(s[2]) + ", expected " +
                            std::to_string(h) + "x" + std::to_string(w) +
                            (channels ? "x" + std::to_string(channels) : ""));
  };
  check(maps.pts3d_a, 3, "pts3d_a");
  check(maps.pts3d_b, 3, "pts3d_b");
  check(maps.pts3d_b_in_a, 3, "pts3d_b_in_a");
  check(maps.conf_a, 1, "conf_a");
  check(maps.conf_b, 1, "conf_b");
  if (maps.desc_a) check(*maps.desc_a, 0, "desc_a");
  if (maps.desc_b) check(*maps.desc_b, 0, "desc_b");
}

// The kernels read the maps through raw pointers: the loops below are the hot path, and the
// views are contiguous by construction.
template <class T>
inline float f32(const T* p, std::size_t i) {
  return static_cast<float>(p[i]);
}

// Point series `series` (0..15): map series / 4 (pts3d_a, pts3d_b, pts3d_b_in_a, then
// delta_pts3d_ba = pts3d_b_in_a - pts3d_a in float32), component series % 4 (c0, c1, c2, then the
// L2 norm). Its 9 statistics go to out[0..9).
template <class T>
void point_series(const PairMaps<T>& maps, std::size_t series, SeriesScratch& ws, double* out) {
  const std::size_t n = maps.pts3d_a.shape()[0] * maps.pts3d_a.shape()[1];
  const std::size_t array = series / 4, c = series % 4;
  std::size_t m;
  if (array < 3) {
    const MapView<T>* points[3] = {&maps.pts3d_a, &maps.pts3d_b, &maps.pts3d_b_in_a};
    const T* p = points[array]->data();
    if (c < 3) {
      m = gather_finite(ws, n, [&](std::size_t i) { return f32(p, 3 * i + c); });
    } else {
      m = gather_finite(ws, n, [&](std::size_t i) {
        const float x[3] = {f32(p, 3 * i), f32(p, 3 * i + 1), f32(p, 3 * i + 2)};
        return l2_norm(x, 3);
      });
    }
  } else {
    const T* a = maps.pts3d_a.data();
    const T* b = maps.pts3d_b_in_a.data();
    if (c < 3) {
      m = gather_finite(ws, n, [&](std::size_t i) { return f32(b, 3 * i + c) - f32(a, 3 * i + c); });
    } else {
      m = gather_finite(ws, n, [&](std::size_t i) {
        const float x[3] = {f32(b, 3 * i) - f32(a, 3 * i), f32(b, 3 * i + 1) - f32(a, 3 * i + 1),
                            f32(b, 3 * i + 2) - f32(a, 3 * i + 2)};
        return l2_norm(x, 3);
      });
    }
  }
  series_stats(ws, m, kPointPercentiles, 5, true, out);
}

// The 14 confidence statistics of one (H, W, 1) map: 9 order statistics, then the shares of its
// finite values at or above each threshold (0 for an empty series).
template <class View>
void confidence_series(const View& conf, SeriesScratch& ws, double* out) {
  const auto* p = conf.data();
  const std::size_t m = gather_finite(ws, conf.size(), [&](std::size_t i) { return f32(p, i); });
  series_stats(ws, m, kConfPercentiles, 5, true, out);
  const float* v = ws.values.data();
  for (int t = 0; t < 5; ++t) {
    const float threshold = static_cast<float>(kConfThresholds[t]);
    std::size_t above = 0;
    for (std::size_t i = 0; i < m; ++i) above += v[i] >= threshold ? 1 : 0;
    out[9 + t] = static_cast<double>(above) / static_cast<double>(std::max<std::size_t>(m, 1));
  }
}

// The first `channels` channels of a descriptor map and their per-pixel L2 norm, transposed into
// planes[0..channels] holding only the finite values: 24 strided passes over a 19 MB map would
// cost far more than this one.
template <class View>
void descriptor_planes(const View& desc, std::size_t channels, std::vector<std::vector<float>>& planes) {
  using T = typename View::value_type;
  const std::size_t n = desc.shape()[0] * desc.shape()[1], stride = desc.shape()[2];
  const T* p = desc.data();
  if (planes.size() < channels + 1) planes.resize(channels + 1);
  std::vector<float*> dst(channels + 1);
  std::vector<std::size_t> fill(channels + 1, 0);
  for (std::size_t c = 0; c <= channels; ++c) {
    planes[c].resize(n);
    dst[c] = planes[c].data();
  }
  // Blocks of pixels that are all finite (the usual case) are copied without compaction.
  constexpr std::size_t kBlock = 64;
  float norms[kBlock];
  float pixel[kDescriptorChannels];
  for (std::size_t start = 0; start < n; start += kBlock) {
    const std::size_t m = std::min(kBlock, n - start);
    const T* block = p + start * stride;
    bool finite = true;
    for (std::size_t i = 0; i < m; ++i) {
      for (std::size_t c = 0; c < channels; ++c) pixel[c] = static_cast<float>(block[i * stride + c]);
      norms[i] = l2_norm(pixel, channels);
      finite &= std::isfinite(norms[i]);  // a non-finite channel makes the norm non-finite
    }
    if (finite) {
      for (std::size_t c = 0; c < channels; ++c) {
        float* d = dst[c] + fill[c];
        for (std::size_t i = 0; i < m; ++i) d[i] = static_cast<float>(block[i * stride + c]);
        fill[c] += m;
      }
      std::copy(norms, norms + m, dst[channels] + fill[channels]);
      fill[channels] += m;
      continue;
    }
    for (std::size_t i = 0; i < m; ++i) {
      for (std::size_t c = 0; c < channels; ++c) {
        const float x = static_cast<float>(block[i * stride + c]);
        dst[c][fill[c]] = x;
        fill[c] += std::isfinite(x) ? 1 : 0;
      }
      dst[channels][fill[channels]] = norms[i];
      fill[channels] += std::isfinite(norms[i]) ? 1 : 0;
    }
  }
  for (std::size_t c = 0; c <= channels; ++c) planes[c].resize(fill[c]);
}

// The 5 statistics of descriptor series `series` (0..23 a channel, 24 the norm) from the planes of
// a map with `channels` used channels; channels beyond those have no column in the reference and
// stay NaN, as does everything of an absent map (channels 0).
inline void descriptor_series(std::vector<std::vector<float>>& planes, std::size_t channels, std::size_t series,
                              SeriesScratch& ws, double* out) {
  if (!channels || (series != kDescriptorChannels && series >= channels)) return;
  std::vector<float>& plane = planes[series == kDescriptorChannels ? channels : series];
  std::swap(ws.values, plane);  // series_stats reads ws.values; the plane is lent, not copied
  series_stats(ws, ws.values.size(), kDescPercentiles, 3, false, out);
  std::swap(ws.values, plane);
}

struct WorkspaceAccess {
  static unsigned threads(const Options& options) {
    return thread_count(options.threads);
  }
  // Scratch for `threads` workers.
  static std::vector<SeriesScratch>& scratch(Workspace& w, unsigned threads) {
    if (w.scratch_.size() < threads) w.scratch_.resize(threads);
    return w.scratch_;
  }
  static std::vector<std::vector<float>>& planes(Workspace& w, int which) { return w.planes_[which]; }
};

// Channels of descriptor map `which` (0 = desc_a, 1 = desc_b) that have columns; 0 when absent.
template <class T>
std::size_t descriptor_channels(const PairMaps<T>& maps, int which) {
  const auto& desc = which ? maps.desc_b : maps.desc_a;
  return desc ? std::min<std::size_t>(desc->shape()[2], kDescriptorChannels) : 0;
}

// The planes of descriptor map `which` (0 = desc_a, 1 = desc_b), when it is present.
template <class T>
void planes_task(const PairMaps<T>& maps, int which, Workspace& workspace) {
  const auto& desc = which ? maps.desc_b : maps.desc_a;
  if (desc) descriptor_planes(*desc, descriptor_channels(maps, which), WorkspaceAccess::planes(workspace, which));
}

// Descriptor series `task` of the 2 x 25 (map, then channel), from the planes, into its 5 values
// of the block's out[0..250).
template <class T>
void descriptor_task(const PairMaps<T>& maps, std::size_t task, Workspace& workspace, SeriesScratch& ws,
                     double* out) {
  const int which = static_cast<int>(task / (kDescriptorChannels + 1));
  const std::size_t series = task % (kDescriptorChannels + 1);
  descriptor_series(WorkspaceAccess::planes(workspace, which), descriptor_channels(maps, which), series, ws,
                    out + task * 5);
}

// Runs task(i, scratch) for i in [0, count) on the options' threads, each worker with its own
// scratch from the workspace.
template <class F>
void for_each_series(const Options& options, Workspace& workspace, std::size_t count, const F& task) {
  const unsigned threads = WorkspaceAccess::threads(options);
  std::vector<SeriesScratch>& scratch = WorkspaceAccess::scratch(workspace, threads);
  rasr::parallel_for(count, threads, [&](std::size_t i, unsigned worker) { task(i, scratch[worker]); });
}

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One block on its own: the maps checked, then task(i, scratch, out) for i in [0, count) into N
// values that start as NaN.
template <std::size_t N, class T, class F>
std::array<double, N> run_block(const PairMaps<T>& maps, const Options& options, Workspace& workspace,
                                std::size_t count, const F& task) {
  check_maps(maps);
  std::array<double, N> out;
  out.fill(kNaN);
  for_each_series(options, workspace, count, [&](std::size_t i, SeriesScratch& ws) { task(i, ws, out.data()); });
  return out;
}

}  // namespace rasr::descriptor::detail

RASR_EXACT_END
