#pragma once
// Bucketed convex distance stacker (RASR step 4).
//
// A range proxy (the gate: one head's candidate, or the median or mean of all candidates)
// selects a bucket by its magnitude: bucket = number of boundaries <= |gate| (numpy's
// searchsorted(..., side="right")). The stacked distance is r = sum_m w[bucket][m] * c_m with
// convex weights (each row >= 0, summing to 1). Arithmetic follows the reference's numpy order
// so results are bit-identical.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/span.hpp"

RASR_EXACT_BEGIN

namespace rasr {

namespace detail {
// numpy's add.reduce over a short contiguous float64 array: accumulate left to right.
template <class Scalar>
Scalar numpy_sum(const Scalar* values, std::size_t n) noexcept {
  Scalar total = values[0];
  for (std::size_t i = 1; i < n; ++i) total += values[i];
  return total;
}
}  // namespace detail

// Mean of the candidates, as numpy.mean.
template <class Scalar>
Scalar candidate_mean(Span<Scalar> c) noexcept {
  return detail::numpy_sum(c.data(), c.size()) / static_cast<Scalar>(c.size());
}

// Population standard deviation of the candidates, as numpy.std (ddof = 0): the regime
// calibrator's spread.
template <class Scalar>
Scalar candidate_spread(Span<Scalar> c) noexcept {
  const Scalar mean = candidate_mean(c);
  // Squares summed left to right, as numpy.std does for short rows.
  Scalar d = c[0] - mean;
  Scalar total = d * d;
  for (std::size_t i = 1; i < c.size(); ++i) {
    d = c[i] - mean;
    total += d * d;
  }
  return std::sqrt(total / static_cast<Scalar>(c.size()));
}

// Median of the candidates, as numpy.median (mean of the two middle values for even counts).
template <class Scalar>
Scalar candidate_median(Span<Scalar> c) {
  std::vector<Scalar> v(c.begin(), c.end());
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  if (n % 2 == 1) return v[n / 2];
  return (v[n / 2 - 1] + v[n / 2]) / Scalar(2);
}

// Which quantity selects the bucket.
struct Gate {
  enum class Kind { head, median, mean };
  Kind kind = Kind::head;
  std::size_t head = 0;  // for Kind::head

  // "head<k>", "median" or "mean"; throws rasr::ConfigError otherwise.
  static Gate parse(std::string_view name) {
    if (name == "median") return {Kind::median, 0};
    if (name == "mean") return {Kind::mean, 0};
    if (name.size() > 4 && name.substr(0, 4) == "head") {
      std::size_t k = 0;
      for (char ch : name.substr(4)) {
        if (ch < '0' || ch > '9') throw ConfigError("unknown gate '" + std::string(name) + "' (use head<k>, median or mean)");
        k = k * 10 + static_cast<std::size_t>(ch - '0');
      }
      return {Kind::head, k};
    }
    throw ConfigError("unknown gate '" + std::string(name) + "' (use head<k>, median or mean)");
  }

  std::string name() const {
    switch (kind) {
      case Kind::median: return "median";
      case Kind::mean: return "mean";
      default: return "head" + std::to_string(head);
    }
  }

  template <class Scalar>
  Scalar value(Span<Scalar> c) const {
    switch (kind) {
      case Kind::median: return candidate_median(c);
      case Kind::mean: return candidate_mean(c);
      default: return c[head];
    }
  }
};

template <class Scalar = double>
class ConvexStacker {
 public:
  struct Result {
    std::size_t bucket = 0;
    Scalar distance = 0;  // r
  };

  ConvexStacker() = default;

  // Validates: boundaries strictly increasing and finite; weights.size() == boundaries.size()+1;
  // every row as wide as the number of heads, finite, >= -1e-12, summing to 1 within 1e-8; a
  // head gate within range. Throws rasr::ConfigError saying which row/column is wrong.
  ConvexStacker(Gate gate, std::vector<Scalar> boundaries, std::vector<std::vector<Scalar>> weights)
      : gate_(gate), boundaries_(std::move(boundaries)), weights_(std::move(weights)) {
    validate();
  }

  const Gate& gate() const noexcept { return gate_; }
  const std::vector<Scalar>& boundaries() const noexcept { return boundaries_; }
  const std::vector<std::vector<Scalar>>& weights() const noexcept { return weights_; }
  std::size_t buckets() const noexcept { return weights_.size(); }
  std::size_t heads() const noexcept { return weights_.empty() ? 0 : weights_[0].size(); }

  // Bucket index of a range proxy value: the count of boundaries <= |proxy|.
  std::size_t bucket_of(Scalar proxy) const noexcept {
    const Scalar magnitude = std::abs(proxy);
    return static_cast<std::size_t>(std::upper_bound(boundaries_.begin(), boundaries_.end(), magnitude) -
                                    boundaries_.begin());
  }

  std::size_t bucket(Span<Scalar> candidates) const {
    check(candidates);
    return bucket_of(gate_.value(candidates));
  }

  // sum_m w[bucket][m] * c_m, multiplied then summed left to right as numpy does.
  Scalar combine(Span<Scalar> candidates, std::size_t bucket) const noexcept {
    const auto& w = weights_[bucket];
    Scalar total = candidates[0] * w[0];
    for (std::size_t m = 1; m < w.size(); ++m) total += candidates[m] * w[m];
    return total;
  }

  Result operator()(Span<Scalar> candidates) const {
    const std::size_t b = bucket(candidates);
    return {b, combine(candidates, b)};
  }

 private:
  void check(Span<Scalar> candidates) const {
    if (candidates.size() != heads()) {
      throw InvalidArgument("stacker expects " + std::to_string(heads()) + " candidates, got " +
                            std::to_string(candidates.size()));
    }
  }

  void validate() const {
    for (std::size_t i = 0; i < boundaries_.size(); ++i) {
      if (!std::isfinite(boundaries_[i])) throw ConfigError("boundaries[" + std::to_string(i) + "] is not finite");
      if (i > 0 && !(boundaries_[i] > boundaries_[i - 1])) {
        throw ConfigError("boundaries must be strictly increasing: boundaries[" + std::to_string(i) + "] <= boundaries[" +
                          std::to_string(i - 1) + "]");
      }
    }
    if (weights_.size() != boundaries_.size() + 1) {
      throw ConfigError("weights has " + std::to_string(weights_.size()) + " rows, expected boundaries + 1 = " +
                        std::to_string(boundaries_.size() + 1));
    }
    const std::size_t width = weights_[0].size();
    if (width == 0) throw ConfigError("weights[0] is empty");
    for (std::size_t b = 0; b < weights_.size(); ++b) {
      const auto& row = weights_[b];
      const std::string where = "weights[" + std::to_string(b) + "]";
      if (row.size() != width) {
        throw ConfigError(where + " has " + std::to_string(row.size()) + " values, expected " + std::to_string(width));
      }
      Scalar sum = 0;
      for (std::size_t m = 0; m < row.size(); ++m) {
        if (!std::isfinite(row[m]) || row[m] < Scalar(-1e-12)) {
          throw ConfigError(where + "[" + std::to_string(m) + "] must be finite and >= 0");
        }
        sum += row[m];
      }
      if (std::abs(sum - Scalar(1)) > Scalar(1e-8)) throw ConfigError(where + " sums to " + std::to_string(sum) + ", not 1");
    }
    if (gate_.kind == Gate::Kind::head && gate_.head >= width) {
      throw ConfigError("gate " + gate_.name() + " names a head beyond the " + std::to_string(width) + " heads");
    }
  }

  Gate gate_;
  std::vector<Scalar> boundaries_;
  std::vector<std::vector<Scalar>> weights_;
};

}  // namespace rasr

RASR_EXACT_END
