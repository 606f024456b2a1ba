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
// when the CPU has one (chosen at run time, see Kernel), else on Eigen's baseline build.
// Loading from checkpoints: rasr/io/head_files.hpp; feature CSVs: rasr/io/feature_table.hpp.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <exception>
#include <iterator>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

#include <Eigen/Core>
#include <unsupported/Eigen/SpecialFunctions>

#include "rasr/error.hpp"

namespace rasr::heads {

using Index = Eigen::Index;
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

// Matrix-product kernels. Eigen's products are compiled for the build's baseline ISA (SSE2 on
// x86-64 by default), which caps a core at about half its float throughput; on CPUs with AVX2
// and FMA a register-blocked kernel (6 rows x 16 outputs per tile) is selected at run time, so
// the same binary runs everywhere and uses the wide units where they exist.
enum class Kernel { automatic, eigen, avx2_fma };

namespace detail {

inline std::atomic<Kernel>& kernel_setting() {
  static std::atomic<Kernel> setting{Kernel::automatic};
  return setting;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define RASR_HEADS_FMA_KERNEL 1
inline bool cpu_has_avx2_fma() {
  static const bool has = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return has;
}

constexpr Index kPanel = 16;  // outputs per packed weight panel (two 8-float registers)

// Writes one tile row; a partial panel (the layer's last) goes through a buffer.
__attribute__((target("avx2,fma"))) inline void store_tile_row(float* y, __m256 a0, __m256 a1, Index cols) {
  if (cols == kPanel) {
    _mm256_storeu_ps(y, a0);
    _mm256_storeu_ps(y + 8, a1);
  } else {
    alignas(32) float tmp[kPanel];
    _mm256_store_ps(tmp, a0);
    _mm256_store_ps(tmp + 8, a1);
    for (Index c = 0; c < cols; ++c) y[c] = tmp[c];
  }
}

// y[r, 0..cols) = bias + sum_k x[r, k] * panel[k, 0..16) for R rows (R < 6: the block's tail).
template <int R>
__attribute__((target("avx2,fma"))) inline void fma_tile(const float* x, Index ldx, const float* panel,
                                                         Index in, const float* bias, float* y, Index ldy,
                                                         Index cols) {
  __m256 acc0[R], acc1[R];
  const __m256 b0 = _mm256_loadu_ps(bias), b1 = _mm256_loadu_ps(bias + 8);
  for (int r = 0; r < R; ++r) {
    acc0[r] = b0;
    acc1[r] = b1;
  }
  for (Index k = 0; k < in; ++k) {
    const __m256 w0 = _mm256_loadu_ps(panel + kPanel * k), w1 = _mm256_loadu_ps(panel + kPanel * k + 8);
    for (int r = 0; r < R; ++r) {
      const __m256 xb = _mm256_broadcast_ss(x + r * ldx + k);
      acc0[r] = _mm256_fmadd_ps(xb, w0, acc0[r]);
      acc1[r] = _mm256_fmadd_ps(xb, w1, acc1[r]);
    }
  }
  for (int r = 0; r < R; ++r) store_tile_row(y + r * ldy, acc0[r], acc1[r], cols);
}

// The main 6 x 16 tile: twelve named accumulators so that they stay in registers (an array
// indexed in the store loop makes GCC keep them in memory).
template <>
__attribute__((target("avx2,fma"))) inline void fma_tile<6>(const float* x, Index ldx, const float* panel,
                                                            Index in, const float* bias, float* y, Index ldy,
                                                            Index cols) {
  const __m256 b0 = _mm256_loadu_ps(bias), b1 = _mm256_loadu_ps(bias + 8);
  __m256 a00 = b0, a01 = b1, a10 = b0, a11 = b1, a20 = b0, a21 = b1;
  __m256 a30 = b0, a31 = b1, a40 = b0, a41 = b1, a50 = b0, a51 = b1;
  const float *x0 = x, *x1 = x + ldx, *x2 = x + 2 * ldx, *x3 = x + 3 * ldx, *x4 = x + 4 * ldx,
              *x5 = x + 5 * ldx;
  for (Index k = 0; k < in; ++k) {
    const __m256 w0 = _mm256_loadu_ps(panel + kPanel * k), w1 = _mm256_loadu_ps(panel + kPanel * k + 8);
    __m256 xb = _mm256_broadcast_ss(x0 + k);
    a00 = _mm256_fmadd_ps(xb, w0, a00);
    a01 = _mm256_fmadd_ps(xb, w1, a01);
    xb = _mm256_broadcast_ss(x1 + k);
    a10 = _mm256_fmadd_ps(xb, w0, a10);
    a11 = _mm256_fmadd_ps(xb, w1, a11);
    xb = _mm256_broadcast_ss(x2 + k);
    a20 = _mm256_fmadd_ps(xb, w0, a20);
    a21 = _mm256_fmadd_ps(xb, w1, a21);
    xb = _mm256_broadcast_ss(x3 + k);
    a30 = _mm256_fmadd_ps(xb, w0, a30);
    a31 = _mm256_fmadd_ps(xb, w1, a31);
    xb = _mm256_broadcast_ss(x4 + k);
    a40 = _mm256_fmadd_ps(xb, w0, a40);
    a41 = _mm256_fmadd_ps(xb, w1, a41);
    xb = _mm256_broadcast_ss(x5 + k);
    a50 = _mm256_fmadd_ps(xb, w0, a50);
    a51 = _mm256_fmadd_ps(xb, w1, a51);
  }
  store_tile_row(y, a00, a01, cols);
  store_tile_row(y + ldy, a10, a11, cols);
  store_tile_row(y + 2 * ldy, a20, a21, cols);
  store_tile_row(y + 3 * ldy, a30, a31, cols);
  store_tile_row(y + 4 * ldy, a40, a41, cols);
  store_tile_row(y + 5 * ldy, a50, a51, cols);
}

// Rows outer, panels inner: a 6-row tile of x stays in L1 while the packed weights (a few
// hundred KB) stream from L2.
template <int R>
__attribute__((target("avx2,fma"))) inline void fma_row_tile(const float* x, Index ldx, const float* packed,
                                                             const float* bias, Index in, Index out, float* y,
                                                             Index ldy) {
  for (Index p = 0; p * kPanel < out; ++p) {
    fma_tile<R>(x, ldx, packed + p * kPanel * in, in, bias + p * kPanel, y + p * kPanel, ldy,
                std::min(kPanel, out - p * kPanel));
  }
}

__attribute__((target("avx2,fma"))) inline void fma_gemm_bias(const float* x, Index rows, Index ldx,
                                                              const float* packed, const float* bias,
                                                              Index in, Index out, float* y, Index ldy) {
  Index r = 0;
  for (; r + 6 <= rows; r += 6) fma_row_tile<6>(x + r * ldx, ldx, packed, bias, in, out, y + r * ldy, ldy);
  const float* xr = x + r * ldx;
  float* yr = y + r * ldy;
  switch (rows - r) {
    case 5: fma_row_tile<5>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 4: fma_row_tile<4>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 3: fma_row_tile<3>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 2: fma_row_tile<2>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 1: fma_row_tile<1>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    default: break;
  }
}

// exp(x) for 8 floats: Cephes-style range reduction x = n ln2 + r, degree-5 polynomial for
// e^r, n added to the exponent bits (about 1 ulp, the accuracy of Eigen's and Sleef's expf).
__attribute__((target("avx2,fma"))) inline __m256 exp8(__m256 x) {
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.33654475f)), _mm256_set1_ps(88.0f));  // e^88 < FLT_MAX
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), r);
  __m256 p = _mm256_set1_ps(1.9875691500e-4f);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.3981999507e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(8.3334519073e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(4.1665795894e-2f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.6666665459e-1f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(5.0000001201e-1f));
  p = _mm256_fmadd_ps(p, _mm256_mul_ps(r, r), _mm256_add_ps(r, _mm256_set1_ps(1.0f)));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
}

// erf(x) for 8 floats: the same 13/8-degree rational interpolant as Eigen's float erf.
__attribute__((target("avx2,fma"))) inline __m256 erf8(__m256 x) {
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-4.0f)), _mm256_set1_ps(4.0f));
  const __m256 x2 = _mm256_mul_ps(x, x);
  __m256 p = _mm256_fmadd_ps(x2, _mm256_set1_ps(-2.72614225801306e-10f), _mm256_set1_ps(2.77068142495902e-08f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-2.10102402082508e-06f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-5.69250639462346e-05f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-7.34990630326855e-04f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-2.95459980854025e-03f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-1.60960333262415e-02f));
  p = _mm256_mul_ps(x, p);
  __m256 q = _mm256_fmadd_ps(x2, _mm256_set1_ps(-1.45660718464996e-05f), _mm256_set1_ps(-2.13374055278905e-04f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-1.68282697438203e-03f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-7.37332916720468e-03f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-1.42647390514189e-02f));
  return _mm256_div_ps(p, q);
}

// In place over n floats; the tail (n % 8) goes through a padded register.
template <class F>
__attribute__((target("avx2,fma"))) inline void map8(float* v, Index n, F f) {
  Index i = 0;
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(v + i, f(_mm256_loadu_ps(v + i)));
  if (i < n) {
    alignas(32) float tmp[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    for (Index j = i; j < n; ++j) tmp[j - i] = v[j];
    _mm256_store_ps(tmp, f(_mm256_load_ps(tmp)));
    for (Index j = i; j < n; ++j) v[j] = tmp[j - i];
  }
}

struct Silu8 {
  __attribute__((target("avx2,fma"))) __m256 operator()(__m256 x) const {
    const __m256 e = exp8(_mm256_sub_ps(_mm256_setzero_ps(), x));
    return _mm256_div_ps(x, _mm256_add_ps(_mm256_set1_ps(1.0f), e));
  }
};
struct Gelu8 {
  __attribute__((target("avx2,fma"))) __m256 operator()(__m256 x) const {
    const __m256 e = erf8(_mm256_mul_ps(x, _mm256_set1_ps(0.70710678118654752440f)));
    return _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), x), _mm256_add_ps(_mm256_set1_ps(1.0f), e));
  }
};
__attribute__((target("avx2,fma"))) inline void silu8(float* v, Index n) { map8(v, n, Silu8{}); }
__attribute__((target("avx2,fma"))) inline void gelu8(float* v, Index n) { map8(v, n, Gelu8{}); }
#else
inline bool cpu_has_avx2_fma() { return false; }
#endif

}  // namespace detail

// Forces a kernel (benchmarks, tests); automatic picks AVX2/FMA when the CPU has it.
inline void set_kernel(Kernel k) { detail::kernel_setting().store(k); }
inline Kernel active_kernel() {
  const Kernel k = detail::kernel_setting().load();
  const bool fma = detail::cpu_has_avx2_fma();
  if (k == Kernel::eigen || !fma) return Kernel::eigen;
  return Kernel::avx2_fma;
}
inline const char* kernel_name(Kernel k) {
  switch (k) {
    case Kernel::automatic: return "automatic";
    case Kernel::eigen: return "eigen";
    case Kernel::avx2_fma: return "avx2_fma";
  }
  return "?";
}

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
      const Index panels = (out() + detail::kPanel - 1) / detail::kPanel;
      packed.assign(static_cast<std::size_t>(panels * detail::kPanel * in()), 0.0f);
      packed_bias.assign(static_cast<std::size_t>(panels * detail::kPanel), 0.0f);
      for (Index j = 0; j < out(); ++j) {
        const Index p = j / detail::kPanel, c = j % detail::kPanel;
        packed_bias[static_cast<std::size_t>(j)] = bias[j];
        for (Index k = 0; k < in(); ++k) {
          packed[static_cast<std::size_t>((p * in() + k) * detail::kPanel + c)] = weight_t(k, j);
        }
      }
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
  if (!ok) throw InvalidArgument("rasr::heads: " + what);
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
  // hardware core). Each thread runs single-threaded Eigen products on its own blocks.
  void predict(const ConstRowsRef<S>& raw, S* out, unsigned threads = 0, Index block_rows = 512) const {
    const Index rows = raw.rows();
    if (rows == 0) return;
    block_rows = std::max<Index>(1, block_rows);
    const Index blocks = (rows + block_rows - 1) / block_rows;
    if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
    threads = static_cast<unsigned>(std::min<Index>(threads, blocks));
    auto work = [&](unsigned t) {
      Workspace<S> ws;
      for (Index b = t; b < blocks; b += threads) {
        const Index r0 = b * block_rows, n = std::min(block_rows, rows - r0);
        predict_block(raw.middleRows(r0, n), out + r0, ws);
      }
    };
    if (threads == 1) {
      work(0);
      return;
    }
    std::vector<std::thread> pool;
    std::vector<std::exception_ptr> errors(threads);
    for (unsigned t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        try {
          work(t);
        } catch (...) {
          errors[t] = std::current_exception();
        }
      });
    }
    for (auto& th : pool) th.join();
    for (auto& e : errors) {
      if (e) std::rethrow_exception(e);
    }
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
