#pragma once
// Distance heads: the four head families that turn a pair descriptor (422 named features) into
// a signed range candidate, evaluated with Eigen in float32 exactly as the PyTorch reference
// computes them (LayerNorm eps 1e-5, exact-erf GELU, SiLU, softmax).
//
// - HierarchicalBucketResidualHead: proj -> residual blocks -> LayerNorm -> softmax over the
//   distance buckets . (bucket centre + per-bucket residual).
// - DirectResidualRegressionHead ("specialist"): proj -> residual blocks -> LayerNorm -> Linear(1).
// - BucketHybridHead: [Linear, LayerNorm, SiLU] x depth -> Linear(3 + K); prediction =
//   centres[argmax(logits)] + out[2] * 132.
// - PublicMlpHead (from-scratch layout): LayerNorm -> Linear -> GELU -> ... -> Linear(1), times
//   the target scale.
//
// A DistanceHead couples one of them with its input contract: the feature names in checkpoint
// order and the standardisation x = (x - mean) / std (std == 0 treated as 1). Rows are evaluated
// in blocks with matrix-matrix products; predict() splits the rows over threads, predict_one()
// serves the per-pair path. Products and activations run on a register-blocked AVX2/FMA kernel
// when the CPU has one (chosen at run time, see Kernel in rasr/heads_kernel.hpp), else on
// Eigen's baseline build.
// Loading from checkpoints: rasr/io/head_files.hpp; feature CSVs: rasr/io/feature_table.hpp.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <unsupported/Eigen/SpecialFunctions>

#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/heads_kernel.hpp"  // Kernel, set_kernel, the AVX2/FMA GEMM and activations
#include "rasr/parallel.hpp"

RASR_EXACT_BEGIN

namespace rasr::heads {

template <class S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class S>
using RowVector = Eigen::Matrix<S, 1, Eigen::Dynamic>;
template <class S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
// A block of rows of a row-major feature matrix.
template <class S>
using ConstRowsRef = Eigen::Ref<const Matrix<S>, 0, Eigen::OuterStride<>>;

// The reference's fixed distance buckets of the hierarchical family (metres).
inline const std::vector<double>& hierarchical_distance_edges() {
  static const std::vector<double> edges = {-132.0, -110.0, -90.0, -65.0, -45.0, -30.0, -18.0,
                                            -10.0,  0.0,    10.0,  30.0,  65.0,  132.0};
  return edges;
}
// Range normalisation of the bucket-hybrid family's regression output.
inline constexpr double kBucketHybridRangeScale = 132.0;
inline constexpr double kLayerNormEps = 1e-5;


// y = x W^T + b, with W stored transposed (in x out) so that rows stream through one GEMM.
template <class S = float>
struct Linear {
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> weight_t;  // in x out
  RowVector<S> bias;                                          // out
  // W^T in panels of 16 outputs (k-major inside a panel) and the bias padded to whole panels,
  // for the AVX2/FMA kernel; built by pack(), empty for other scalar types.
  std::vector<float> packed, packed_bias;

  Index in() const { return weight_t.rows(); }
  Index out() const { return weight_t.cols(); }

  // From PyTorch's layout: weight (out, in) row-major, bias (out).
  static Linear from_torch(const S* weight, Index out, Index in, const S* bias) {
    Linear l;
    l.weight_t = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>>(weight, in, out);
    l.bias = Eigen::Map<const RowVector<S>>(bias, out);
    l.pack();
    return l;
  }

  // Rebuilds the packed copy after weight_t or bias changed.
  void pack() {
    packed.clear();
    packed_bias.clear();
#ifdef RASR_HEADS_FMA_KERNEL
    if constexpr (std::is_same_v<S, float>) {
      detail::pack_panels(weight_t.data(), bias.data(), in(), out(), packed, packed_bias);
    }
#endif
  }

  void forward(const Matrix<S>& x, Matrix<S>& y) const {
    y.resize(x.rows(), out());
#ifdef RASR_HEADS_FMA_KERNEL
    if constexpr (std::is_same_v<S, float>) {
      if (!packed.empty() && x.cols() == in() && active_kernel() == Kernel::avx2_fma) {
        detail::fma_gemm_bias(x.data(), x.rows(), x.cols(), packed.data(), packed_bias.data(), in(), out(),
                              y.data(), y.cols());
        return;
      }
    }
#endif
    y.noalias() = x * weight_t;
    y.rowwise() += bias;
  }
};

template <class S = float>
struct LayerNorm {
  RowVector<S> weight, bias;
  S eps = static_cast<S>(kLayerNormEps);

  Index dim() const { return weight.size(); }

  // Normalises every row of x in place over its last dimension (biased variance). Each row is
  // reduced in an aligned copy: Eigen vectorises a reduction from the first aligned address, so
  // reducing the row where it sits would make its sums depend on its place in the block, and a
  // row predicted alone would differ in the last bits from the same row in a batch.
  void apply(Matrix<S>& x) const {
    const S n = static_cast<S>(x.cols());
    RowVector<S> row;
    for (Index r = 0; r < x.rows(); ++r) {
      row = x.row(r);
      const S mean = row.sum() / n;
      row.array() -= mean;
      const S var = row.squaredNorm() / n;
      const S inv = S(1) / std::sqrt(var + eps);
      x.row(r) = (row.array() * inv * weight.array() + bias.array()).matrix();
    }
  }
};

// GELU, exact (erf) form: 0.5 x (1 + erf(x / sqrt 2)).
template <class S>
void gelu_inplace(Matrix<S>& x) {
#ifdef RASR_HEADS_FMA_KERNEL
  if constexpr (std::is_same_v<S, float>) {
    if (active_kernel() == Kernel::avx2_fma) return detail::gelu8(x.data(), x.size());
  }
#endif
  const S inv_sqrt2 = static_cast<S>(0.70710678118654752440);
  x.array() = S(0.5) * x.array() * (S(1) + (x.array() * inv_sqrt2).erf());
}

// SiLU: x / (1 + exp(-x)).
template <class S>
void silu_inplace(Matrix<S>& x) {
#ifdef RASR_HEADS_FMA_KERNEL
  if constexpr (std::is_same_v<S, float>) {
    if (active_kernel() == Kernel::avx2_fma) return detail::silu8(x.data(), x.size());
  }
#endif
  x.array() = x.array() / (S(1) + (-x.array()).exp());
}

// Scratch matrices reused across blocks; one per thread.
template <class S = float>
struct Workspace {
  Matrix<S> x, h, t, u;
};

template <class S = float>
struct ResidualBlock {
  LayerNorm<S> norm;
  Linear<S> up;    // dim -> 2 dim, then GELU
  Linear<S> down;  // 2 dim -> dim

  // h += down(GELU(up(LN(h)))); dropout is the identity at inference.
  void apply(Matrix<S>& h, Workspace<S>& ws) const {
    ws.t = h;
    norm.apply(ws.t);
    up.forward(ws.t, ws.u);
    gelu_inplace(ws.u);
    down.forward(ws.u, ws.t);
    h += ws.t;
  }
};

namespace detail {
inline void require(bool ok, const std::string& what) {
  if (!ok) throw InvalidArgument("heads: " + what);
}
template <class S>
void check_chain(const std::vector<ResidualBlock<S>>& blocks, Index dim) {
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const auto& b = blocks[i];
    require(b.norm.dim() == dim && b.norm.bias.size() == dim && b.up.in() == dim &&
                b.down.in() == b.up.out() && b.down.out() == dim,
            "residual block " + std::to_string(i) + " does not match width " + std::to_string(dim));
  }
}
}  // namespace detail

template <class S = float>
class HierarchicalBucketResidualHead {
 public:
  Linear<S> proj;
  std::vector<ResidualBlock<S>> blocks;
  LayerNorm<S> norm;
  Linear<S> distance_bucket;    // logits over K buckets
  Linear<S> distance_residual;  // per-bucket residual (m)
  RowVector<S> centers;         // K bucket centres (m)

  static constexpr const char* family() { return "hierarchical_bucket_residual"; }
  Index input_dim() const { return proj.in(); }

  void validate() const {
    const Index w = proj.out();
    detail::check_chain(blocks, w);
    detail::require(norm.dim() == w && distance_bucket.in() == w && distance_residual.in() == w &&
                        distance_bucket.out() == centers.size() &&
                        distance_residual.out() == centers.size(),
                    "hierarchical head layers do not chain");
  }

  void predict(const Matrix<S>& x, S* out, Workspace<S>& ws) const {
    proj.forward(x, ws.h);
    for (const auto& b : blocks) b.apply(ws.h, ws);
    norm.apply(ws.h);
    distance_bucket.forward(ws.h, ws.t);    // logits
    distance_residual.forward(ws.h, ws.u);  // residuals
    // Per row in aligned copies, as in LayerNorm::apply: the same bits alone or in a block.
    RowVector<S> probs, residual;
    for (Index r = 0; r < ws.t.rows(); ++r) {
      probs = ws.t.row(r);  // softmax, normalised before the weighted sum
      residual = ws.u.row(r);
      const S m = probs.maxCoeff();
      probs = (probs.array() - m).exp().matrix();
      probs /= probs.sum();
      out[r] = (probs.array() * (centers.array() + residual.array())).sum();
    }
  }
};

template <class S = float>
class DirectResidualRegressionHead {
 public:
  Linear<S> proj;
  std::vector<ResidualBlock<S>> blocks;
  LayerNorm<S> norm;
  Linear<S> head;  // width -> 1

  static constexpr const char* family() { return "direct_residual_regression"; }
  Index input_dim() const { return proj.in(); }

  void validate() const {
    const Index w = proj.out();
    detail::check_chain(blocks, w);
    detail::require(norm.dim() == w && head.in() == w && head.out() == 1,
                    "direct regression head layers do not chain");
  }

  void predict(const Matrix<S>& x, S* out, Workspace<S>& ws) const {
    proj.forward(x, ws.h);
    for (const auto& b : blocks) b.apply(ws.h, ws);
    norm.apply(ws.h);
    head.forward(ws.h, ws.t);
    for (Index r = 0; r < ws.t.rows(); ++r) out[r] = ws.t(r, 0);
  }
};

template <class S = float>
class BucketHybridHead {
 public:
  struct Stage {
    Linear<S> linear;
    LayerNorm<S> norm;  // then SiLU
  };
  std::vector<Stage> stages;
  Linear<S> out;         // 3 + K outputs: [.., .., range / 132, bucket logits...]
  RowVector<S> centers;  // K bucket centres (m)

  static constexpr const char* family() { return "bucket_hybrid"; }
  Index input_dim() const { return stages.empty() ? out.in() : stages.front().linear.in(); }

  void validate() const {
    Index dim = input_dim();
    for (std::size_t i = 0; i < stages.size(); ++i) {
      const auto& s = stages[i];
      detail::require(s.linear.in() == dim && s.norm.dim() == s.linear.out(),
                      "bucket-hybrid stage " + std::to_string(i) + " does not chain");
      dim = s.linear.out();
    }
    detail::require(out.in() == dim && out.out() == 3 + centers.size(),
                    "bucket-hybrid output has " + std::to_string(out.out()) + " values for " +
                        std::to_string(centers.size()) + " centres (needs 3 + K)");
  }

  void predict(const Matrix<S>& x, S* result, Workspace<S>& ws) const {
    const Matrix<S>* cur = nullptr;
    if (stages.empty()) {
      ws.h = x;
      cur = &ws.h;
    }
    for (std::size_t i = 0; i < stages.size(); ++i) {
      Matrix<S>& dst = (i % 2 == 0) ? ws.h : ws.t;
      if (i == 0) {
        stages[i].linear.forward(x, dst);
      } else {
        stages[i].linear.forward(*cur, dst);
      }
      stages[i].norm.apply(dst);
      silu_inplace(dst);
      cur = &dst;
    }
    out.forward(*cur, ws.u);
    const Index k = centers.size();
    const S scale = static_cast<S>(kBucketHybridRangeScale);
    for (Index r = 0; r < ws.u.rows(); ++r) {
      const S* row = ws.u.data() + r * ws.u.cols();
      Index best = 0;  // first maximum, as torch.argmax
      for (Index j = 1; j < k; ++j) {
        if (row[3 + j] > row[3 + best]) best = j;
      }
      result[r] = centers[best] + row[2] * scale;
    }
  }
};

template <class S = float>
class PublicMlpHead {
 public:
  LayerNorm<S> input_norm;
  std::vector<Linear<S>> layers;  // GELU between consecutive layers; the last gives 1 value
  S target_scale = 1;

  static constexpr const char* family() { return "public_mlp"; }
  Index input_dim() const { return input_norm.dim(); }

  void validate() const {
    detail::require(!layers.empty(), "public MLP head has no layers");
    Index dim = input_dim();
    for (std::size_t i = 0; i < layers.size(); ++i) {
      detail::require(layers[i].in() == dim, "public MLP layer " + std::to_string(i) + " does not chain");
      dim = layers[i].out();
    }
    detail::require(dim == 1, "public MLP head must end in one output");
  }

  void predict(const Matrix<S>& x, S* out, Workspace<S>& ws) const {
    ws.h = x;
    input_norm.apply(ws.h);
    Matrix<S>* cur = &ws.h;
    Matrix<S>* other = &ws.t;
    for (std::size_t i = 0; i < layers.size(); ++i) {
      layers[i].forward(*cur, *other);
      if (i + 1 < layers.size()) gelu_inplace(*other);
      std::swap(cur, other);
    }
    for (Index r = 0; r < cur->rows(); ++r) out[r] = (*cur)(r, 0) * target_scale;
  }
};

template <class S = float>
using HeadModel = std::variant<HierarchicalBucketResidualHead<S>, DirectResidualRegressionHead<S>,
                               BucketHybridHead<S>, PublicMlpHead<S>>;

// For each wanted name, its index among `available`. Throws rasr::InputError
// "<context>: missing N required feature columns; first missing: a, b, ..." (at most 8 named).
inline std::vector<Index> map_features(const std::vector<std::string>& wanted,
                                       const std::vector<std::string>& available,
                                       const std::string& context) {
  std::vector<std::pair<std::string, Index>> sorted;
  sorted.reserve(available.size());
  for (std::size_t i = 0; i < available.size(); ++i) sorted.emplace_back(available[i], static_cast<Index>(i));
  // A name repeated in the header resolves to its last column, as csv.DictReader does.
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Index> index;
  std::vector<std::string> missing;
  index.reserve(wanted.size());
  for (const auto& name : wanted) {
    auto hi = std::upper_bound(sorted.begin(), sorted.end(), name,
                               [](const std::string& n, const auto& e) { return n < e.first; });
    if (hi == sorted.begin() || std::prev(hi)->first != name) {
      missing.push_back(name);
      index.push_back(-1);
    } else {
      index.push_back(std::prev(hi)->second);
    }
  }
  if (!missing.empty()) {
    std::string msg = context + ": missing " + std::to_string(missing.size()) +
                      " required feature column" + (missing.size() == 1 ? "" : "s") +
                      "; first missing: ";
    for (std::size_t i = 0; i < missing.size() && i < 8; ++i) msg += (i ? ", " : "") + missing[i];
    throw InputError(msg);
  }
  return index;
}

// A head with its input contract. Raw rows hold the checkpoint's features in feature_names()
// order (non-finite values already replaced by 0); standardisation happens here.
template <class S = float>
class DistanceHead {
 public:
  DistanceHead(std::string name, std::vector<std::string> feature_names, RowVector<S> mean,
               RowVector<S> stddev, HeadModel<S> model)
      : name_(std::move(name)),
        features_(std::move(feature_names)),
        mean_(std::move(mean)),
        std_(std::move(stddev)),
        model_(std::move(model)) {
    const Index n = static_cast<Index>(features_.size());
    detail::require(mean_.size() == n && std_.size() == n,
                    name_ + ": mean/std length does not match the " + std::to_string(n) + " features");
    std::visit([&](const auto& m) {
      m.validate();
      detail::require(m.input_dim() == n, name_ + ": the model takes " + std::to_string(m.input_dim()) +
                                              " inputs, the checkpoint lists " + std::to_string(n) +
                                              " features");
    }, model_);
    for (Index i = 0; i < n; ++i) {
      if (std_[i] == S(0)) std_[i] = S(1);
    }
  }

  const std::string& name() const { return name_; }
  const std::vector<std::string>& feature_names() const { return features_; }
  Index input_dim() const { return static_cast<Index>(features_.size()); }
  const RowVector<S>& mean() const { return mean_; }
  const RowVector<S>& stddev() const { return std_; }  // zeros already replaced by 1
  const HeadModel<S>& model() const { return model_; }
  std::string family() const {
    return std::visit([](const auto& m) { return std::string(m.family()); }, model_);
  }

  // Evaluates a block of raw rows (rows x input_dim) into out[0..rows).
  void predict_block(const ConstRowsRef<S>& raw, S* out, Workspace<S>& ws) const {
    detail::require(raw.cols() == input_dim(), name_ + ": rows have " + std::to_string(raw.cols()) +
                                                   " values, the head needs " +
                                                   std::to_string(input_dim()));
    ws.x = ((raw.rowwise() - mean_).array().rowwise() / std_.array()).matrix();
    std::visit([&](const auto& m) { m.predict(ws.x, out, ws); }, model_);
  }

  // One row (the per-pair path): `raw` holds input_dim() values in feature_names() order.
  // Non-finite values count as 0, as they do when read from a feature CSV.
  S predict_one(const S* raw) const {
    Workspace<S> ws;
    Matrix<S> row(1, input_dim());
    for (Index j = 0; j < input_dim(); ++j) row(0, j) = std::isfinite(raw[j]) ? raw[j] : S(0);
    S out = 0;
    predict_block(row, &out, ws);
    return out;
  }
  S predict_one(const std::vector<S>& raw) const {
    detail::require(static_cast<Index>(raw.size()) == input_dim(),
                    name_ + ": got " + std::to_string(raw.size()) + " features, needs " +
                        std::to_string(input_dim()));
    return predict_one(raw.data());
  }

  // Where each of this head's features sits in another layout (e.g. the descriptor's 422
  // names in their fixed order); computed once, then used with predict_one(row, binding).
  // Throws rasr::InputError naming the first missing features.
  std::vector<Index> bind(const std::vector<std::string>& columns) const {
    return map_features(features_, columns, name_);
  }
  S predict_one(const S* row, const std::vector<Index>& binding) const {
    detail::require(static_cast<Index>(binding.size()) == input_dim(), name_ + ": binding of the wrong size");
    std::vector<S> raw(binding.size());
    for (std::size_t j = 0; j < binding.size(); ++j) raw[j] = row[binding[j]];
    return predict_one(raw.data());
  }

  // All rows of `raw`, in blocks of `block_rows`, spread over `threads` threads (0: one per
  // hardware core). Each thread runs single-threaded Eigen products on its own blocks, so the
  // bits do not depend on the thread count.
  void predict(const ConstRowsRef<S>& raw, S* out, unsigned threads = 0, Index block_rows = 512) const {
    const Index rows = raw.rows();
    if (rows == 0) return;
    block_rows = std::max<Index>(1, block_rows);
    const Index blocks = (rows + block_rows - 1) / block_rows;
    threads = static_cast<unsigned>(std::min<Index>(thread_count(threads), blocks));
    std::vector<Workspace<S>> ws(threads);
    parallel_for(static_cast<std::size_t>(blocks), threads, [&](std::size_t b, unsigned worker) {
      const Index r0 = static_cast<Index>(b) * block_rows, n = std::min(block_rows, rows - r0);
      predict_block(raw.middleRows(r0, n), out + r0, ws[worker]);
    });
  }
  Vector<S> predict(const Matrix<S>& raw, unsigned threads = 0, Index block_rows = 512) const {
    Vector<S> out(raw.rows());
    predict(raw, out.data(), threads, block_rows);
    return out;
  }

 private:
  std::string name_;
  std::vector<std::string> features_;
  RowVector<S> mean_, std_;
  HeadModel<S> model_;
};

}  // namespace rasr::heads

RASR_EXACT_END
