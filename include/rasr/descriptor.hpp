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
// Workspace to compute() to reuse its ~40 MB of buffers across pairs.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "rasr/array.hpp"
#include "rasr/error.hpp"

namespace rasr::descriptor {

inline constexpr std::size_t kPointFeatures = 4 * 4 * 9;             // 144
inline constexpr std::size_t kConfidenceFeatures = 2 * (9 + 5);      // 28
inline constexpr std::size_t kDescriptorChannels = 24;
inline constexpr std::size_t kDescriptorFeatures = 2 * (kDescriptorChannels + 1) * 5;  // 250
inline constexpr std::size_t kFeatureCount =
    kPointFeatures + kConfidenceFeatures + kDescriptorFeatures;  // 422

using Descriptor = std::array<double, kFeatureCount>;

namespace detail {
inline constexpr const char* kPointArrays[4] = {"pts3d_a", "pts3d_b", "pts3d_b_in_a",
                                                "delta_pts3d_ba"};
inline constexpr const char* kPointStats[9] = {"mean", "std", "p05", "p25", "p50",
                                               "p75",  "p95", "min", "max"};
inline constexpr double kPointPercentiles[5] = {5, 25, 50, 75, 95};
inline constexpr const char* kConfStats[9] = {"mean", "std", "p10", "p25", "p50",
                                              "p75",  "p90", "min", "max"};
inline constexpr double kConfPercentiles[5] = {10, 25, 50, 75, 90};
inline constexpr double kConfThresholds[5] = {1, 2, 3, 5, 10};
inline constexpr const char* kConfThresholdNames[5] = {"1p0", "2p0", "3p0", "5p0", "10p0"};
inline constexpr const char* kDescStats[5] = {"mean", "std", "p10", "p50", "p90"};
inline constexpr double kDescPercentiles[3] = {10, 50, 90};
}  // namespace detail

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

// ---------------------------------------------------------------------------------------------
// NumPy-compatible building blocks.

// np.add.reduce over a contiguous float32 vector: pairwise summation with 8 partial sums in
// blocks of up to 128 (numpy/core/src/umath/loops_utils.h). `f` maps each element first, so the
// variance pass can sum squared deviations without storing them.
template <class F>
float pairwise_sum(const float* a, std::size_t n, const F& f) {
  if (n < 8) {
    float res = 0.0f;
    for (std::size_t i = 0; i < n; ++i) res += f(a[i]);
    return res;
  }
  if (n <= 128) {
    float r[8];
    for (int j = 0; j < 8; ++j) r[j] = f(a[j]);
    std::size_t i = 8;
    const std::size_t whole = n - n % 8;
    for (; i < whole; i += 8)
      for (int j = 0; j < 8; ++j) r[j] += f(a[i + j]);
    float res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += f(a[i]);
    return res;
  }
  std::size_t n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_sum(a, n2, f) + pairwise_sum(a + n2, n - n2, f);
}

inline float pairwise_sum(const float* a, std::size_t n) {
  return pairwise_sum(a, n, [](float x) { return x; });
}

// np.add.reduce as the ufunc machinery runs it on a long vector: the inner loop sees buffers of
// NPY_BUFSIZE (8192) elements, each summed pairwise, accumulated in order into the float32 output.
template <class F>
float numpy_sum(const float* a, std::size_t n, const F& f) {
  constexpr std::size_t kBuffer = 8192;
  float total = 0.0f;
  for (std::size_t i = 0; i < n; i += kBuffer) total += pairwise_sum(a + i, std::min(kBuffer, n - i), f);
  return total;
}

// np.mean of a float32 vector (float32 sum, divided as NumPy does, rounded to float32).
inline float numpy_mean(const float* a, std::size_t n) {
  const float sum = numpy_sum(a, n, [](float x) { return x; });
  return static_cast<float>(static_cast<double>(sum) / static_cast<double>(n));
}

// np.std (ddof 0) of a float32 vector, given its np.mean.
inline float numpy_std(const float* a, std::size_t n, float mean) {
  const float ss = numpy_sum(a, n, [mean](float x) {
    const float d = x - mean;
    return d * d;
  });
  return std::sqrt(static_cast<float>(static_cast<double>(ss) / static_cast<double>(n)));
}

// Where NumPy's 'linear' percentile q (0..100) of n sorted values falls: the lower order
// statistic `lo`, the upper one `lo + 1` (or lo itself at the top) and the blend weight.
struct PercentilePosition {
  std::size_t lo = 0, hi = 0;
  double t = 0.0;
};

inline PercentilePosition percentile_position(std::size_t n, double q) {
  const double virtual_index = static_cast<double>(n - 1) * (q / 100.0);
  PercentilePosition p;
  const double lo = std::floor(virtual_index);
  p.t = virtual_index - lo;
  if (virtual_index >= static_cast<double>(n - 1)) {
    p.lo = p.hi = n - 1;
  } else {
    p.lo = static_cast<std::size_t>(lo);
    p.hi = p.lo + 1;
  }
  return p;
}

// NumPy's _lerp(a, b, t) on float32 order statistics: the difference is a float32 subtraction,
// the blend float64, taken from the nearer end for accuracy.
inline double numpy_lerp(float a, float b, double t) {
  const float diff = b - a;
  if (t >= 0.5) return static_cast<double>(b) - static_cast<double>(diff) * (1.0 - t);
  return static_cast<double>(a) + static_cast<double>(diff) * t;
}

// Order-preserving map of a (non-NaN) float onto uint32, and back.
inline std::uint32_t float_key(float f) noexcept {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}
inline float key_float(std::uint32_t k) noexcept {
  const std::uint32_t u = (k & 0x80000000u) ? (k & 0x7fffffffu) : ~k;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

namespace detail {

// Per-thread buffers of the selection, kept between series so nothing is reallocated.
struct SeriesScratch {
  std::vector<float> values;           // the finite values of the current series
  std::vector<std::uint32_t> counts;   // 65536 bins, all zero between uses
  std::vector<std::uint8_t> slot;      // bin -> target slot, 0xff between uses
  std::vector<std::uint16_t> bins;     // upper key half of every value
  std::vector<std::uint16_t> low;      // low key halves of the target bins
  std::vector<std::uint32_t> counts2;  // 65536 bins for a crowded target bin, zero between uses

  SeriesScratch() : counts(65536, 0), slot(65536, 0xff), counts2(65536, 0) {}
};

// Exact order statistics of v[0..n) (finite, n >= 1) at `ranks` (ascending, < n), written to
// `out`: a histogram of the upper 16 key bits locates each rank's bin, one more pass collects the
// lower 16 bits of the few target bins, which are then ranked directly.
inline void select_ranks(const float* v, std::size_t n, const std::size_t* ranks,
                         std::size_t count, float* out, SeriesScratch& ws) {
  if (n <= 256) {  // tiny series: a sort is cheaper than the histograms
    std::vector<float> sorted(v, v + n);
    std::sort(sorted.begin(), sorted.end());
    for (std::size_t i = 0; i < count; ++i) out[i] = sorted[ranks[i]];
    return;
  }
  constexpr std::size_t kMaxTargets = 32;
  if (count > kMaxTargets) throw InvalidArgument("descriptor: too many order statistics");
  std::uint32_t* hist = ws.counts.data();
  ws.bins.resize(n);
  std::uint16_t* bins = ws.bins.data();
  // Keys first (vectorised), then the counting, which cannot be.
  for (std::size_t i = 0; i < n; ++i) bins[i] = static_cast<std::uint16_t>(float_key(v[i]) >> 16);
  for (std::size_t i = 0; i < n; ++i) ++hist[bins[i]];

  // Locate each rank: its bin, and its rank inside the bin. Blocks of 64 bins are summed first
  // (vectorised) and skipped whole when no rank falls in them; every block is cleared on the way.
  std::uint32_t target_bin[kMaxTargets];
  std::size_t rank_in_bin[kMaxTargets], rank_slot[kMaxTargets];
  std::size_t slot_size[kMaxTargets], slot_offset[kMaxTargets];
  std::size_t slots = 0;
  {
    constexpr std::uint32_t kBins = 64;
    std::size_t below = 0, r = 0;
    for (std::uint32_t block = 0; block < 65536 && below < n; block += kBins) {
      std::uint32_t* h = hist + block;
      std::size_t sum = 0;
      for (std::uint32_t i = 0; i < kBins; ++i) sum += h[i];
      if (sum == 0) continue;
      if (r < count && ranks[r] < below + sum) {
        for (std::uint32_t i = 0; i < kBins; ++i) {
          const std::size_t c = h[i];
          while (r < count && ranks[r] < below + c) {
            if (slots == 0 || target_bin[slots - 1] != block + i) {
              target_bin[slots] = block + i;
              slot_size[slots] = c;
              ++slots;
            }
            rank_slot[r] = slots - 1;
            rank_in_bin[r] = ranks[r] - below;
            ++r;
          }
          below += c;
        }
      } else {
        below += sum;
      }
      std::memset(h, 0, kBins * sizeof(std::uint32_t));
    }
  }

  // Collect the low halves of the target bins' keys.
  std::size_t total = 0;
  for (std::size_t s = 0; s < slots; ++s) {
    ws.slot[target_bin[s]] = static_cast<std::uint8_t>(s);
    slot_offset[s] = total;
    total += slot_size[s];
  }
  ws.low.resize(std::max<std::size_t>(total, 1));
  std::size_t fill[kMaxTargets];
  std::copy(slot_offset, slot_offset + slots, fill);
  const std::uint8_t* slot = ws.slot.data();
  std::uint16_t* low = ws.low.data();
  // Blocks of bins are matched against the targets with plain 16-bit comparisons (vectorised),
  // and only groups of 8 with a hit are walked.
  constexpr std::size_t kBlock = 512;
  alignas(64) std::uint16_t hit[kBlock];
  for (std::size_t start = 0; start < n; start += kBlock) {
    const std::size_t m = std::min(kBlock, n - start);
    const std::uint16_t* b = bins + start;
    for (std::size_t i = 0; i < kBlock; ++i) hit[i] = 0;
    for (std::size_t s = 0; s < slots; ++s) {
      const auto t = static_cast<std::uint16_t>(target_bin[s]);
      for (std::size_t i = 0; i < m; ++i) hit[i] |= b[i] == t ? 0xffffu : 0u;
    }
    for (std::size_t i = 0; i < m; i += 8) {
      std::uint64_t w0, w1;
      std::memcpy(&w0, hit + i, 8);
      std::memcpy(&w1, hit + i + 4, 8);
      if (!(w0 | w1)) continue;
      for (std::size_t j = i; j < std::min(i + 8, m); ++j) {
        if (!hit[j]) continue;
        const std::uint32_t k = float_key(v[start + j]);
        low[fill[slot[k >> 16]]++] = static_cast<std::uint16_t>(k & 0xffffu);
      }
    }
  }
  for (std::size_t s = 0; s < slots; ++s) ws.slot[target_bin[s]] = 0xff;

  // Rank inside each target bin: successive selections for small bins, counts for crowded ones.
  for (std::size_t s = 0; s < slots; ++s) {
    std::uint16_t* first = low + slot_offset[s];
    const std::size_t m = slot_size[s];
    if (m <= 8192) {
      std::size_t done = 0;  // first[done - 1] is in its sorted place, smaller ones before it
      for (std::size_t r = 0; r < count; ++r) {
        if (rank_slot[r] != s) continue;
        const std::size_t k = rank_in_bin[r];
        if (k >= done) {
          std::nth_element(first + done, first + k, first + m);
          done = k + 1;
        }
        out[r] = key_float((target_bin[s] << 16) | first[k]);
      }
    } else {
      std::uint32_t* h2 = ws.counts2.data();
      for (std::size_t i = 0; i < m; ++i) ++h2[first[i]];
      std::size_t below = 0;
      std::uint32_t b = 0;
      for (std::size_t r = 0; r < count; ++r) {
        if (rank_slot[r] != s) continue;
        while (below + h2[b] <= rank_in_bin[r]) below += h2[b++];
        out[r] = key_float((target_bin[s] << 16) | b);
      }
      for (std::size_t i = 0; i < m; ++i) h2[first[i]] = 0;
    }
  }
}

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

// np.linalg.norm(x, axis=-1) of one float32 pixel: squares summed as NumPy's reduction does
// (sequentially below 8 channels, else pairwise with 8 partial sums).
inline float l2_norm(const float* x, std::size_t channels) {
  if (channels == 3) return std::sqrt((x[0] * x[0] + x[1] * x[1]) + x[2] * x[2]);
  if (channels == 24) {
    float r[8];
    for (int j = 0; j < 8; ++j) r[j] = x[j] * x[j];
    for (int j = 0; j < 8; ++j) r[j] += x[8 + j] * x[8 + j];
    for (int j = 0; j < 8; ++j) r[j] += x[16 + j] * x[16 + j];
    return std::sqrt(((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7])));
  }
  return std::sqrt(pairwise_sum(x, channels, [](float a) { return a * a; }));
}

// Runs task(i, worker) for i in [0, count) on `threads` workers; rethrows the first failure.
template <class F>
void parallel_for(std::size_t count, unsigned threads, const F& task) {
  threads = std::max(1u, std::min<unsigned>(threads, static_cast<unsigned>(count)));
  if (threads == 1) {
    for (std::size_t i = 0; i < count; ++i) task(i, 0u);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&](unsigned worker) {
    for (std::size_t i; (i = next.fetch_add(1)) < count;) {
      try {
        task(i, worker);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = count;
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned w = 1; w < threads; ++w) pool.emplace_back(work, w);
  work(0);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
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

namespace detail {

struct WorkspaceAccess {
  static unsigned threads(const Options& options) {
    return options.threads ? options.threads : std::max(1u, std::thread::hardware_concurrency());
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
  parallel_for(count, threads, [&](std::size_t i, unsigned worker) { task(i, scratch[worker]); });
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

}  // namespace detail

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
