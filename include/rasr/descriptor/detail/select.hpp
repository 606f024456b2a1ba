#pragma once
// Exact order statistics of a float series without sorting it, for the descriptor's percentiles
// (part of rasr/descriptor.hpp): a two-level radix selection on the float bit patterns. Its
// stages, in order: the upper 16 key bits are counted (histogram_high), each wanted rank is
// located in its bin (locate_ranks), the lower 16 bits of the few target bins are collected
// (collect_low_halves) and ranked directly (rank_within_bins). The cost is a few linear passes.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "rasr/error.hpp"

namespace rasr::descriptor::detail {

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

// Where the wanted ranks fall: the target bins (slots, in ascending bin order, one per distinct
// bin) and, per rank, its slot and its rank inside the bin. Arrays are filled up to `slots` and
// the rank count; nothing is initialised beyond that.
struct RankTargets {
  static constexpr std::size_t kMax = 32;
  std::uint32_t bin[kMax];
  std::size_t size[kMax], offset[kMax];  // per slot: values in the bin, their start in ws.low
  std::size_t slot_of_rank[kMax], rank_in_bin[kMax];
  std::size_t slots = 0;
};

// Stage 1: the upper key half of every value into ws.bins, and their histogram into ws.counts.
// Keys first (vectorised), then the counting, which cannot be.
inline void histogram_high(const float* v, std::size_t n, SeriesScratch& ws) {
  std::uint32_t* hist = ws.counts.data();
  ws.bins.resize(n);
  std::uint16_t* bins = ws.bins.data();
  for (std::size_t i = 0; i < n; ++i) bins[i] = static_cast<std::uint16_t>(float_key(v[i]) >> 16);
  for (std::size_t i = 0; i < n; ++i) ++hist[bins[i]];
}

// Stage 2: each rank's bin and its rank inside the bin. Blocks of 64 bins are summed first
// (vectorised) and skipped whole when no rank falls in them; every block is cleared on the way,
// so ws.counts is zero again afterwards.
inline void locate_ranks(std::size_t n, const std::size_t* ranks, std::size_t count, SeriesScratch& ws,
                         RankTargets& t) {
  std::uint32_t* hist = ws.counts.data();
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
          if (t.slots == 0 || t.bin[t.slots - 1] != block + i) {
            t.bin[t.slots] = block + i;
            t.size[t.slots] = c;
            ++t.slots;
          }
          t.slot_of_rank[r] = t.slots - 1;
          t.rank_in_bin[r] = ranks[r] - below;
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

// Stage 3: the low key halves of the target bins' values into ws.low, slot by slot. Blocks of
// bins are matched against the targets with plain 16-bit comparisons (vectorised), and only
// groups of 8 with a hit are walked.
inline void collect_low_halves(const float* v, std::size_t n, SeriesScratch& ws, RankTargets& t) {
  std::size_t total = 0;
  for (std::size_t s = 0; s < t.slots; ++s) {
    ws.slot[t.bin[s]] = static_cast<std::uint8_t>(s);
    t.offset[s] = total;
    total += t.size[s];
  }
  ws.low.resize(std::max<std::size_t>(total, 1));
  std::size_t fill[RankTargets::kMax];
  std::copy(t.offset, t.offset + t.slots, fill);
  const std::uint8_t* slot = ws.slot.data();
  const std::uint16_t* bins = ws.bins.data();
  std::uint16_t* low = ws.low.data();
  constexpr std::size_t kBlock = 512;
  alignas(64) std::uint16_t hit[kBlock];
  for (std::size_t start = 0; start < n; start += kBlock) {
    const std::size_t m = std::min(kBlock, n - start);
    const std::uint16_t* b = bins + start;
    for (std::size_t i = 0; i < kBlock; ++i) hit[i] = 0;
    for (std::size_t s = 0; s < t.slots; ++s) {
      const auto target = static_cast<std::uint16_t>(t.bin[s]);
      for (std::size_t i = 0; i < m; ++i) hit[i] |= b[i] == target ? 0xffffu : 0u;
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
  for (std::size_t s = 0; s < t.slots; ++s) ws.slot[t.bin[s]] = 0xff;
}

// Stage 4: the ranks inside each target bin, written to out: successive selections for small
// bins, counts for crowded ones (ws.counts2 is zero again afterwards).
inline void rank_within_bins(std::size_t count, SeriesScratch& ws, const RankTargets& t, float* out) {
  std::uint16_t* low = ws.low.data();
  for (std::size_t s = 0; s < t.slots; ++s) {
    std::uint16_t* first = low + t.offset[s];
    const std::size_t m = t.size[s];
    if (m <= 8192) {
      std::size_t done = 0;  // first[done - 1] is in its sorted place, smaller ones before it
      for (std::size_t r = 0; r < count; ++r) {
        if (t.slot_of_rank[r] != s) continue;
        const std::size_t k = t.rank_in_bin[r];
        if (k >= done) {
          std::nth_element(first + done, first + k, first + m);
          done = k + 1;
        }
        out[r] = key_float((t.bin[s] << 16) | first[k]);
      }
    } else {
      std::uint32_t* h2 = ws.counts2.data();
      for (std::size_t i = 0; i < m; ++i) ++h2[first[i]];
      std::size_t below = 0;
      std::uint32_t b = 0;
      for (std::size_t r = 0; r < count; ++r) {
        if (t.slot_of_rank[r] != s) continue;
        while (below + h2[b] <= t.rank_in_bin[r]) below += h2[b++];
        out[r] = key_float((t.bin[s] << 16) | b);
      }
      for (std::size_t i = 0; i < m; ++i) h2[first[i]] = 0;
    }
  }
}

// Exact order statistics of v[0..n) (finite, n >= 1) at `ranks` (ascending, < n), written to
// `out`, through the four stages above; a tiny series is sorted instead.
inline void select_ranks(const float* v, std::size_t n, const std::size_t* ranks, std::size_t count, float* out,
                         SeriesScratch& ws) {
  if (n <= 256) {  // tiny series: a sort is cheaper than the histograms
    std::vector<float> sorted(v, v + n);
    std::sort(sorted.begin(), sorted.end());
    for (std::size_t i = 0; i < count; ++i) out[i] = sorted[ranks[i]];
    return;
  }
  if (count > RankTargets::kMax) throw InvalidArgument("descriptor: too many order statistics");
  RankTargets targets;
  histogram_high(v, n, ws);
  locate_ranks(n, ranks, count, ws, targets);
  collect_low_halves(v, n, ws, targets);
  rank_within_bins(count, ws, targets, out);
}

}  // namespace rasr::descriptor::detail
