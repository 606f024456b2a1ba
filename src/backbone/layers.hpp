#pragma once
// The MASt3R layers on ATen, for the model (mast3r.cpp) and the runtime's matmul measurement
// (runtime.cpp): parameter loading (checkpoint or random), Linear on oneDNN with packed weights,
// norms, convolutions, 2D RoPE, attention, the encoder and decoder blocks, the DPT and
// local-feature heads, and the conversions between tensors and xtensor arrays. Internal to
// rasr::backbone: this header includes LibTorch.
#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "attention.hpp"
#include "checkpoint_source.hpp"
#include "onednn.hpp"
#include "profile.hpp"
#include "upsample.hpp"
#include "weight_memory.hpp"
#include "winograd.hpp"
#include "rasr/backbone.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone::layers {

using at::Tensor;
constexpr double kNormEps = 1e-6;  // the reference's partial(nn.LayerNorm, eps=1e-6)

// Throws Cancelled when this thread's StopScope says stop (mast3r.cpp); asked between blocks.
void check_stop(const char* where);

// Where parameters come from: a checkpoint (shape-checked) or a random initialisation.
class ParameterSource {
 public:
  enum class Init { weight, bias, norm_weight, norm_bias };

  explicit ParameterSource(const detail::WeightSource& weights)
      : weights_(&weights), scratch_(std::make_shared<memory::Pool>()) {
    // Like the reference's load_state_dict: a checkpoint without a second decoder reuses the first.
    alias_second_decoder_ = !weights.contains("dec_blocks2.0.norm1.weight");
  }
  explicit ParameterSource(std::uint64_t seed) : generator_(at::detail::createCPUGenerator(seed)) {}

  // Random weights are also handed to `record` (name, tensor) when set: write_random_checkpoint.
  std::function<void(const std::string&, const Tensor&)> record;

  // A parameter the layer keeps as it is read (norms, biases, convolutions).
  Tensor get(const std::string& name, std::vector<std::int64_t> shape, Init init) {
    return fetch(name, shape, init, Place::heap);
  }
  // A parameter the layer only packs (a product's weights): its plain copy lives in a buffer of
  // the source's pool, which the next such parameter reuses once this one is packed.
  Tensor get_packed(const std::string& name, std::vector<std::int64_t> shape, Init init) {
    return fetch(name, shape, init, Place::pool);
  }
  // A parameter a layer keeps until it may let it go (a stride-1 convolution's weights, which
  // only sizes not yet prepared need: Conv::release_plain). With releasable_apart all of them
  // share one arena, unmapped once the last is gone, so that letting them go returns their
  // memory to the system instead of leaving holes in the heap that a forward's larger maps
  // cannot use; without, they are in the heap as get()'s (a model that keeps them: measured,
  // apart they would cost 50 MB more there).
  bool releasable_apart = false;
  // Later releasable tensors go to an arena of their own (one per head: each is unmapped as soon
  // as its head lets go of its weights).
  void next_releasable_arena() { releasable_ = std::make_shared<memory::Arena>(kReleasableBlockBytes); }
  Tensor get_releasable(const std::string& name, std::vector<std::int64_t> shape, Init init) {
    return fetch(name, shape, init, Place::releasable);
  }
  // Unmaps the pool's buffers not in use (memory::Pool::trim): once the largest tensors are packed.
  void trim_pool() {
    if (scratch_) scratch_->trim();
  }
  // Bytes of the releasable tensors still alive, as they are let go (Mast3r::plain_weight_bytes).
  std::shared_ptr<const std::atomic<std::size_t>> releasable_bytes() const { return releasable_bytes_; }

 private:
  static constexpr std::size_t kReleasableBlockBytes = std::size_t(16) << 20;
  enum class Place { heap, pool, releasable };
  Tensor fetch(const std::string& name, const std::vector<std::int64_t>& shape, Init init, Place place) {
    if (!weights_) {
      Tensor t = random(shape, init);
      if (record) record(name, t);
      return place == Place::releasable ? released_with_arena(shape).copy_(t) : t;
    }
    std::string stored = name;
    if (alias_second_decoder_ && name.rfind("dec_blocks2.", 0) == 0) stored = "dec_blocks." + name.substr(12);
    if (!weights_->contains(stored))
      throw ConfigError(fmt::format("{}: missing tensor '{}' (shape {})", weights_->origin(), stored,
                                    format_shape(shape)));
    const auto found = weights_->shape(stored);
    if (found != shape)
      throw ConfigError(fmt::format("{}: tensor '{}' has shape {}, expected {}", weights_->origin(), stored,
                                    format_shape(found), format_shape(shape)));
    Tensor t = place == Place::pool ? pooled(shape) : place == Place::releasable ? released_with_arena(shape)
                                                                                 : at::empty(shape, at::kFloat);
    weights_->read(stored, t.data_ptr<float>());
    return t;
  }

  Tensor pooled(const std::vector<std::int64_t>& shape) {
    std::size_t count = 1;
    for (const std::int64_t n : shape) count *= static_cast<std::size_t>(n);
    std::shared_ptr<void> buffer = scratch_->take(count * sizeof(float));
    void* data = buffer.get();
    return at::from_blob(data, shape, [buffer](void*) {}, at::kFloat);
  }

  Tensor released_with_arena(const std::vector<std::int64_t>& shape) {
    std::size_t count = 1;
    for (const std::int64_t n : shape) count *= static_cast<std::size_t>(n);
    const std::size_t bytes = count * sizeof(float);
    *releasable_bytes_ += bytes;
    std::shared_ptr<std::atomic<std::size_t>> live = releasable_bytes_;
    if (!releasable_apart) {
      const Tensor heap = at::empty(shape, at::kFloat);
      return at::from_blob(heap.data_ptr(), shape, [heap, live, bytes](void*) { *live -= bytes; }, at::kFloat);
    }
    std::shared_ptr<memory::Arena> arena = releasable_;
    return at::from_blob(arena->allocate(bytes), shape, [arena, live, bytes](void*) { *live -= bytes; }, at::kFloat);
  }

  Tensor random(const std::vector<std::int64_t>& shape, Init init) {
    switch (init) {
      case Init::bias: return at::zeros(shape, at::kFloat);
      case Init::norm_weight: return at::ones(shape, at::kFloat);
      case Init::norm_bias: return at::zeros(shape, at::kFloat);
      case Init::weight: break;
    }
    // Variance-preserving scale over the input fan so activations stay finite through depth.
    std::int64_t fan_in = 1;
    for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= shape[i];
    const double bound = 1.0 / std::sqrt(static_cast<double>(fan_in));
    return at::empty(shape, at::kFloat).uniform_(-bound, bound, generator_);
  }

  const detail::WeightSource* weights_ = nullptr;
  std::shared_ptr<memory::Pool> scratch_;
  std::shared_ptr<memory::Arena> releasable_ = std::make_shared<memory::Arena>(kReleasableBlockBytes);
  std::shared_ptr<std::atomic<std::size_t>> releasable_bytes_ = std::make_shared<std::atomic<std::size_t>>(0);
  bool alias_second_decoder_ = false;
  at::Generator generator_;
};
using Init = ParameterSource::Init;

// y = x W^T + b over the last dimension, on oneDNN's matmul with the weights packed once
// (onednn::PackedLinear): about 20% faster than LibTorch's 1x1-convolution route, which
// re-orders the weights on every call, and twice the generic BLAS behind at::linear.
struct Linear {
  onednn::PackedLinear product;
  std::int64_t in = 0, out = 0;
  bool bf16 = false;  // inputs are rounded to bf16, outputs are bf16

  void load(ParameterSource& p, const std::string& name, std::int64_t out_, std::int64_t in_, bool bias = true,
            bool gelu = false) {
    set(p.get_packed(name + ".weight", {out_, in_}, Init::weight),
        bias ? p.get(name + ".bias", {out_}, Init::bias) : Tensor(), gelu);
  }
  // A 1x1 convolution, used on tokens before they are laid out spatially.
  void load_conv1x1(ParameterSource& p, const std::string& name, std::int64_t out_, std::int64_t in_) {
    set(p.get_packed(name + ".weight", {out_, in_, 1, 1}, Init::weight).view({out_, in_}),
        p.get(name + ".bias", {out_}, Init::bias));
  }
  // `gelu`: the exact GELU follows the product, fused into it.
  void set(const Tensor& weight, const Tensor& bias, bool gelu = false) {
    out = weight.size(0);
    in = weight.size(1);
    const Tensor w = weight.contiguous();
    const Tensor b = bias.defined() ? bias.contiguous() : Tensor();
    // No copy: the product packs from the tensor's memory, which it keeps until then.
    product = onednn::PackedLinear(w.data_ptr<float>(), std::make_shared<const Tensor>(w),
                                   b.defined() ? b.data_ptr<float>() : nullptr, out, in, gelu);
  }
  // For Precision::bf16: bf16 operands, fp32 accumulation and bias.
  void to_bf16() {
    product.to_bf16();
    bf16 = true;
  }
  // Packs the weights for `rows` and makes that row count's primitives (onednn::PackedLinear).
  void prepare(std::int64_t rows) const { product.prepare(rows); }
  Tensor operator()(const Tensor& x) const {
    profiling::Op op("linear", flop(x));
    const Tensor rows = rows_of(x);
    Tensor y = at::empty({rows.size(0), out}, rows.scalar_type());
    product(rows.data_ptr(), rows.size(0), y.data_ptr());
    auto shape = x.sizes().vec();
    shape.back() = out;
    return y.view(shape);
  }
  // acc += this(x) in place, acc an fp32 contiguous (.., out) tensor: the residual add rides in
  // the product instead of a pass of its own.
  void add_to(const Tensor& x, Tensor& acc) const {
    profiling::Op op("linear", flop(x));
    if (acc.scalar_type() != at::kFloat || !acc.is_contiguous() || acc.numel() != x.numel() / in * out)
      throw Error(fmt::format("backbone Linear::add_to: accumulator {} for input {}", format_shape(acc.sizes().vec()),
                              format_shape(x.sizes().vec())));
    const Tensor rows = rows_of(x);
    product.accumulate(rows.data_ptr(), rows.size(0), acc.data_ptr<float>());
  }

 private:
  double flop(const Tensor& x) const { return 2.0 * static_cast<double>(x.numel()) * static_cast<double>(out); }
  // x as the contiguous (rows, in) matrix of the product's operand type.
  Tensor rows_of(const Tensor& x) const {
    return x.reshape({-1, in}).to(bf16 ? at::kBFloat16 : at::kFloat).contiguous();
  }
};

struct Norm {
  Tensor w, b;
  void load(ParameterSource& p, const std::string& name, std::int64_t dim) {
    w = p.get(name + ".weight", {dim}, Init::norm_weight);
    b = p.get(name + ".bias", {dim}, Init::norm_bias);
  }
  Tensor operator()(const Tensor& x) const { return at::layer_norm(x, {w.size(0)}, w, b, kNormEps); }
};

struct Conv {
  mutable Tensor w;  // the plain weights: empty once released (release_plain, on a const model)
  Tensor b;
  std::int64_t out = 0, in = 0, kernel = 0, stride = 1, padding = 0;
  // A 3x3 stride-1 layer, when the configuration asks for Winograd: rasr's own, made on the first
  // call of a map size oneDNN's kernel does not take (with F(4x4) on AVX-512, usually none:
  // its transformed weights are 4x the layer's).
  mutable winograd::Conv3x3 winograd_conv;
  int winograd_tile = 0;
  std::shared_ptr<std::mutex> winograd_lock = std::make_shared<std::mutex>();
  // F(4x4) by oneDNN's own kernel, where it has one (AVX-512); mutable for release_plain.
  mutable onednn::WinogradConv3x3 onednn_winograd;
  onednn::PackedLinear pointwise;    // a 1x1 stride-1 layer: one product over the channels-last pixels
  bool has_pointwise = false;

  void load(ParameterSource& p, const std::string& name, std::int64_t out_, std::int64_t in_, std::int64_t k,
            bool bias = true, std::int64_t stride_ = 1) {
    w = stride_ == 1 ? p.get_releasable(name + ".weight", {out_, in_, k, k}, Init::weight)
                     : p.get(name + ".weight", {out_, in_, k, k}, Init::weight);
    if (bias) b = p.get(name + ".bias", {out_}, Init::bias);
    out = out_;
    in = in_;
    kernel = k;
    stride = stride_;
    padding = k / 2;
  }
  // Packs the weights for the faster routes once: Winograd F(tile x tile, 3x3) for a 3x3 stride-1
  // layer (tile: Mast3rConfig::dpt_winograd_tile; 0 keeps LibTorch's direct convolution), by
  // oneDNN's own F(4x4) kernel where it has one for the map's size and by rasr's elsewhere;
  // oneDNN's matmul for a 1x1 one (LibTorch's convolution re-orders the weights on every call).
  // A 1x1 layer's plain copy goes at once: its product keeps the tensor until the first re-order
  // and makes later layouts from an earlier one.
  void pack(int tile) {
    if (stride != 1) return;
    const Tensor weight = w.contiguous();
    const float* bias = b.defined() ? b.data_ptr<float>() : nullptr;
    if (kernel == 3 && tile) winograd_tile = tile;
    if (kernel == 3 && tile == 4)
      onednn_winograd = onednn::WinogradConv3x3(weight.data_ptr<float>(), bias, out, in,
                                                onednn::WinogradConv3x3::kBandBytes,
                                                std::make_shared<const Tensor>(weight));
    if (winograd_tile && onednn_winograd.empty()) (void)rasr_winograd();
    if (kernel == 1) {
      pointwise = onednn::PackedLinear(weight.data_ptr<float>(), std::make_shared<const Tensor>(weight), bias, out, in);
      has_pointwise = true;
      w = Tensor();
    }
  }
  // What the first batch-1 call on a height x width map would prepare (weights in the kernel's
  // layout, primitives). The direct route (LibTorch's convolution) has nothing to prepare.
  void prepare(std::int64_t height, std::int64_t width) const {
    if (stride != 1) return;
    if (!onednn_winograd.empty() && onednn_winograd.available(1, height, width)) return;
    if (winograd_tile) rasr_winograd().prepare(height, width);
    if (has_pointwise) pointwise.prepare(height * width);
  }
  // Lets the plain weights go once prepare(height, width) has made what that size runs, for a
  // model that runs no other (Options::single_size): a 3x3 layer with Winograd, whose oneDNN
  // kernel goes too where that size runs rasr's (it would keep the plain copy for later). The
  // direct and strided routes convolve from the plain weights: those keep them. Not beside
  // forwards of the layer (Mast3r holds its lock).
  void release_plain(std::int64_t height, std::int64_t width) const {
    if (stride != 1 || !winograd_tile) return;
    if (!onednn_winograd.empty() && !onednn_winograd.available(1, height, width)) onednn_winograd = {};
    w = Tensor();
  }
  // rasr's Winograd of this layer, its weights transformed on first use.
  winograd::Conv3x3 rasr_winograd() const {
    std::lock_guard<std::mutex> lock(*winograd_lock);
    if (winograd_conv.empty()) {
      if (!w.defined()) throw Error("backbone: a convolution's plain weights were released before its Winograd was made");
      const Tensor weight = w.contiguous();
      onednn::detail::count_preparation();
      winograd_conv = winograd::Conv3x3(weight.data_ptr<float>(), b.defined() ? b.data_ptr<float>() : nullptr, out, in,
                                        winograd_tile);
    }
    return winograd_conv;
  }
  // conv(relu_input ? relu(x) : x) [+ residual] [then ReLU]: the extra elementwise work rides in
  // the Winograd transforms when the layer has them, and is separate passes otherwise.
  Tensor operator()(const Tensor& x, bool relu_input = false, const Tensor* residual = nullptr,
                    bool relu_output = false) const {
    profiling::Op op("conv", 0);
    constexpr auto last = at::MemoryFormat::ChannelsLast;
    Tensor y;
    const bool by_onednn = !onednn_winograd.empty() && onednn_winograd.available(x.size(0), x.size(2), x.size(3));
    if (by_onednn || winograd_tile) {
      const Tensor skip = residual ? residual->contiguous(last) : Tensor();
      const float* skip_data = skip.defined() ? skip.data_ptr<float>() : nullptr;
      y = at::empty({x.size(0), out, x.size(2), x.size(3)}, x.options().memory_format(last));
      if (by_onednn) {
        // oneDNN's kernel takes no input ReLU: that is one pass here, on the smaller side.
        const Tensor in = (relu_input ? at::relu(x) : x).contiguous(last);
        onednn_winograd(in.data_ptr<float>(), x.size(0), x.size(2), x.size(3), y.data_ptr<float>(), skip_data,
                        relu_output);
      } else {
        const Tensor in = x.contiguous(last);
        rasr_winograd()(in.data_ptr<float>(), x.size(0), x.size(2), x.size(3), y.data_ptr<float>(), relu_input,
                      {skip_data, relu_output});
      }
    } else {
      if (has_pointwise) {
        const Tensor in = (relu_input ? at::relu(x) : x).contiguous(last);
        y = at::empty({x.size(0), out, x.size(2), x.size(3)}, x.options().memory_format(last));
        pointwise(in.data_ptr(), x.size(0) * x.size(2) * x.size(3), y.data_ptr());
      } else {
        y = at::conv2d(relu_input ? at::relu(x) : x, w, b, stride, padding);
      }
      if (residual) y = y + *residual;
      if (relu_output) y = at::relu(y);
    }
    op.set_flop(2.0 * static_cast<double>(y.numel()) * static_cast<double>(in * kernel * kernel));
    return y;
  }
};

// A stride = kernel transposed convolution (no overlap) as one matmul and a reshuffle.
struct PatchUpsample {
  Linear product;  // (out * k * k, in)
  Tensor b;
  std::int64_t out = 0, k = 1;
  void load(ParameterSource& p, const std::string& name, std::int64_t channels, std::int64_t kernel) {
    out = channels;
    k = kernel;
    // ConvTranspose2d weights are (in, out, k, k): out[o, i*k+p, j*k+q] = sum_c x[c, i, j] w[c, o, p, q].
    const Tensor w = p.get_packed(name + ".weight", {channels, channels, kernel, kernel}, Init::weight);
    product.set(w.view({channels, -1}).t().contiguous(), Tensor());
    b = p.get(name + ".bias", {channels}, Init::bias).view({1, channels, 1, 1});
  }
  void prepare(std::int64_t tokens) const { product.prepare(tokens); }
  // tokens (B, nh*nw, in) -> (B, out, nh*k, nw*k), channels-last
  Tensor operator()(const Tensor& tokens, std::int64_t nh, std::int64_t nw) const {
    const std::int64_t batch = tokens.size(0);
    const Tensor y = product(tokens).view({batch, nh, nw, out, k, k});
    profiling::Op op("upsample", 0);
    // (B, nh, k, nw, k, out) in memory is the channels-last layout of (B, out, nh k, nw k).
    return (y.permute({0, 1, 4, 2, 5, 3}).reshape({batch, nh * k, nw * k, out}).permute({0, 3, 1, 2}) + b)
        .contiguous(at::MemoryFormat::ChannelsLast);
  }
};

// 2D rotary embedding tables for one token grid: the first half of each head's channels rotates
// with the row, the second half with the column (RoPE2D of CroCo).
struct Rope {
  Tensor cos, sin_signed;  // (N, head_dim), broadcast over batch and heads

  Rope(std::int64_t nh, std::int64_t nw, std::int64_t head_dim, double base) {
    const std::int64_t d = head_dim / 2;
    const Tensor inv_freq =
        1.0 / at::pow(base, at::arange(0, d, 2, at::kLong).to(at::kFloat) / static_cast<double>(d));
    const Tensor t = at::arange(std::max(nh, nw), at::kFloat);
    Tensor freqs = at::outer(t, inv_freq);  // (S, d/2)
    freqs = at::cat({freqs, freqs}, -1);    // (S, d)
    const Tensor c = freqs.cos(), s = freqs.sin();
    const Tensor token = at::arange(nh * nw, at::kLong);
    const Tensor row = at::floor_divide(token, nw), col = token.remainder(nw);
    cos = at::cat({c.index_select(0, row), c.index_select(0, col)}, -1).contiguous();
    // rotate_half(x) * sin == swap_quarters(x) * (-sin, +sin) per half.
    const Tensor sign = at::cat({-at::ones({d / 2}), at::ones({d / 2})}).repeat({2});
    sin_signed = (at::cat({s.index_select(0, row), s.index_select(0, col)}, -1) * sign).contiguous();
  }

  // The tables as the fused attention kernel reads them.
  attention::Rotary tables() const { return {cos.data_ptr<float>(), sin_signed.data_ptr<float>(), cos.size(0)}; }
};

// softmax(rope(q) rope(k)^T / sqrt(d)) v per image and head, fused (attention.hpp): q, k, v are
// (B, tokens, heads, d) views with contiguous channels, as the projections leave them; the result
// is (B, N, heads * d), the layout the output projection reads. With `bf16` the products take
// bf16 operands and the result is bf16, as in the reference's autocast regions.
inline Tensor attend(const Tensor& q, const Tensor& k, const Tensor& v, std::int64_t heads, const Rope& rope,
                     bool bf16) {
  const std::int64_t b = q.size(0), n = q.size(1), m = k.size(1), d = q.size(-1) / heads;
  // The heads split by view(): LibTorch refuses channels that do not divide into them.
  auto view = [&](const Tensor& t) {
    if (t.stride(-1) != 1 || t.scalar_type() != (bf16 ? at::kBFloat16 : at::kFloat))
      throw Error("backbone attention: an operand of the wrong type or layout");
    const Tensor split = t.view({t.size(0), t.size(1), heads, d});
    return attention::Heads{split.data_ptr(), split.stride(0), split.stride(1), split.stride(2)};
  };
  profiling::Op op("attention", 4.0 * static_cast<double>(b * n * m) * static_cast<double>(heads * d));
  Tensor out = at::empty({b, n, heads * d}, q.options());
  attention::attend(view(q), view(k), view(v), {b, heads, n, m, d}, rope.tables(),
                    bf16 ? onednn::Type::bf16 : onednn::Type::f32, out.data_ptr());
  return out;
}

// Multi-head self-attention with RoPE on q and k.
struct SelfAttention {
  Linear qkv, proj;
  std::int64_t heads = 1;
  void load(ParameterSource& p, const std::string& name, std::int64_t dim, std::int64_t heads_) {
    heads = heads_;
    qkv.load(p, name + ".qkv", 3 * dim, dim);
    proj.load(p, name + ".proj", dim, dim);
  }
  Tensor operator()(const Tensor& x, const Rope& rope) const { return proj(heads_of(x, rope)); }
  // acc += this(x)
  void add_to(const Tensor& x, const Rope& rope, Tensor& acc) const { proj.add_to(heads_of(x, rope), acc); }
  // The attended heads before the output projection.
  Tensor heads_of(const Tensor& x, const Rope& rope) const {
    const std::int64_t c = x.size(2);
    const Tensor t = qkv(x);  // (B, N, 3 C): q, k, v side by side per token
    return attend(t.narrow(2, 0, c), t.narrow(2, c, c), t.narrow(2, 2 * c, c), heads, rope, bf16);
  }
  void to_bf16() {
    qkv.to_bf16();
    proj.to_bf16();
    bf16 = true;
  }
  void prepare(std::int64_t tokens) const {
    qkv.prepare(tokens);
    proj.prepare(tokens);
  }
  bool bf16 = false;
};

struct CrossAttention {
  Linear projq, projk, projv, proj;
  std::int64_t heads = 1;
  void load(ParameterSource& p, const std::string& name, std::int64_t dim, std::int64_t heads_) {
    heads = heads_;
    projq.load(p, name + ".projq", dim, dim);
    projk.load(p, name + ".projk", dim, dim);
    projv.load(p, name + ".projv", dim, dim);
    proj.load(p, name + ".proj", dim, dim);
  }
  // acc += the attention of x to y, projected
  void add_to(const Tensor& x, const Tensor& y, const Rope& rope, Tensor& acc) const {
    // k and v read the same y: in bf16 it is rounded once for both, not once per product.
    const Tensor operand = bf16 ? y.to(at::kBFloat16) : y;
    proj.add_to(attend(projq(x), projk(operand), projv(operand), heads, rope, bf16), acc);
  }
  void to_bf16() {
    for (Linear* l : {&projq, &projk, &projv, &proj}) l->to_bf16();
    bf16 = true;
  }
  void prepare(std::int64_t tokens) const {
    for (const Linear* l : {&projq, &projk, &projv, &proj}) l->prepare(tokens);
  }
  bool bf16 = false;
};

struct Mlp {
  Linear fc1, fc2;
  // pack_rows > 0 packs fc1 for that many rows before fc2 is read, and fc2 after it, so that
  // their plain copies are never in memory together (the local-feature MLP's are 51 and 175 MiB
  // in fp32). Only for fp32 products: to_bf16 must come before any packing.
  void load(ParameterSource& p, const std::string& name, std::int64_t dim, std::int64_t hidden, std::int64_t out,
            std::int64_t pack_rows = 0) {
    fc1.load(p, name + ".fc1", hidden, dim, true, /*gelu=*/true);
    if (pack_rows) fc1.prepare(pack_rows);
    fc2.load(p, name + ".fc2", out, hidden);
    if (pack_rows) fc2.prepare(pack_rows);
  }
  Tensor operator()(const Tensor& x) const { return fc2(fc1(x)); }  // fc1 applies the GELU
  void add_to(const Tensor& x, Tensor& acc) const { fc2.add_to(fc1(x), acc); }  // acc += this(x)
  void to_bf16() {
    fc1.to_bf16();
    fc2.to_bf16();
  }
  void prepare(std::int64_t tokens) const {
    fc1.prepare(tokens);
    fc2.prepare(tokens);
  }
};

struct EncoderBlock {
  Norm norm1, norm2;
  SelfAttention attn;
  Mlp mlp;
  void load(ParameterSource& p, const std::string& name, const Mast3rConfig& c) {
    norm1.load(p, name + ".norm1", c.enc_embed_dim);
    attn.load(p, name + ".attn", c.enc_embed_dim, c.enc_num_heads);
    norm2.load(p, name + ".norm2", c.enc_embed_dim);
    mlp.load(p, name + ".mlp", c.enc_embed_dim, c.enc_mlp_dim, c.enc_embed_dim);
  }
  // The first residual add makes the block's own stream (the caller's x is kept intact); the
  // second rides in fc2.
  Tensor operator()(const Tensor& x0, const Rope& rope) const {
    Tensor x = x0 + attn(norm1(x0), rope);
    mlp.add_to(norm2(x), x);
    return x;
  }
  void to_bf16() {
    attn.to_bf16();
    mlp.to_bf16();
  }
  void prepare(std::int64_t tokens) const {
    attn.prepare(tokens);
    mlp.prepare(tokens);
  }
};

struct DecoderBlock {
  Norm norm1, norm2, norm3, norm_y;
  SelfAttention attn;
  CrossAttention cross;
  Mlp mlp;
  void load(ParameterSource& p, const std::string& name, const Mast3rConfig& c) {
    const std::int64_t d = c.dec_embed_dim;
    norm1.load(p, name + ".norm1", d);
    attn.load(p, name + ".attn", d, c.dec_num_heads);
    cross.load(p, name + ".cross_attn", d, c.dec_num_heads);
    norm2.load(p, name + ".norm2", d);
    norm3.load(p, name + ".norm3", d);
    norm_y.load(p, name + ".norm_y", d);
    mlp.load(p, name + ".mlp", d, c.dec_mlp_dim, d);
  }
  // x attends to itself, then to the other view's previous-layer tokens y.
  // The other decoder still reads x0 as its y: the first residual add makes this block's own
  // stream, and the cross-attention's and the MLP's adds ride in their last products.
  Tensor operator()(const Tensor& x0, const Tensor& y, const Rope& rope) const {
    Tensor x = x0 + attn(norm1(x0), rope);
    cross.add_to(norm2(x), norm_y(y), rope, x);
    mlp.add_to(norm3(x), x);
    return x;
  }
  void to_bf16() {
    attn.to_bf16();
    cross.to_bf16();
    mlp.to_bf16();
  }
  void prepare(std::int64_t tokens) const {
    attn.prepare(tokens);
    cross.prepare(tokens);
    mlp.prepare(tokens);
  }
};

inline Tensor upsample2x(const Tensor& x) {
  profiling::Op op("upsample", 0);
  return at::upsample_bilinear2d(x, {2 * x.size(2), 2 * x.size(3)}, /*align_corners=*/true);
}

// Whether upsample::bilinear2x_rows, band by band, gives upsample2x's bits on a random
// channels-last map of `channels` (the DPT bands its head's upsampling only where it does: a
// LibTorch built to fuse its products would not).
inline bool banded_upsample_exact(std::int64_t channels, std::int64_t height = 6, std::int64_t width = 10,
                                  std::int64_t band = 5) {
  at::Generator generator = at::detail::createCPUGenerator(7);
  constexpr auto last = at::MemoryFormat::ChannelsLast;
  const Tensor x = at::empty({1, channels, height, width}).uniform_(-1, 1, generator).contiguous(last);
  const Tensor want = upsample2x(x).contiguous(last);
  const Tensor got = at::empty_like(want);
  const std::int64_t row = 2 * width * channels;
  for (std::int64_t r = 0; r < 2 * height; r += band)
    upsample::bilinear2x_rows(x.data_ptr<float>(), height, width, channels, r, std::min(band, 2 * height - r),
                              got.data_ptr<float>() + r * row);
  return std::memcmp(want.data_ptr<float>(), got.data_ptr<float>(), want.nbytes()) == 0;
}

struct ResidualConvUnit {
  Conv conv1, conv2;
  void load(ParameterSource& p, const std::string& name, std::int64_t f) {
    conv1.load(p, name + ".conv1", f, f, 3);
    conv2.load(p, name + ".conv2", f, f, 3);
  }
  void pack(int tile) {
    conv1.pack(tile);
    conv2.pack(tile);
  }
  void release_plain(std::int64_t height, std::int64_t width) const {
    conv1.release_plain(height, width);
    conv2.release_plain(height, width);
  }
  void prepare(std::int64_t height, std::int64_t width) const {
    conv1.prepare(height, width);
    conv2.prepare(height, width);
  }
  // conv2(relu(conv1(relu(x)))) + x
  Tensor operator()(const Tensor& x) const { return conv2(conv1(x, true, nullptr, true), false, &x); }
};

// A 2x upsampling that feeds a 1x1 convolution is made and multiplied a band of this many
// bytes of upsampled rows at a time.
constexpr std::int64_t kUpsampleBandBytes = std::int64_t(8) << 20;
inline std::int64_t upsample_band_rows(std::int64_t out_width, std::int64_t channels) {
  return std::max<std::int64_t>(1, kUpsampleBandBytes / (out_width * channels * std::int64_t(sizeof(float))));
}

struct FusionBlock {
  ResidualConvUnit unit1, unit2;
  Conv out_conv;
  bool banded_upsample = false;  // out_conv on the upsampling band by band (banded_upsample_exact)
  void load(ParameterSource& p, const std::string& name, std::int64_t f) {
    out_conv.load(p, name + ".out_conv", f, f, 1);
    unit1.load(p, name + ".resConfUnit1", f);
    unit2.load(p, name + ".resConfUnit2", f);
  }
  void pack(int tile) {
    out_conv.pack(tile);
    unit1.pack(tile);
    unit2.pack(tile);
    banded_upsample = out_conv.has_pointwise && banded_upsample_exact(out_conv.in);
  }
  // Its units on height x width maps; the output convolution after the 2x upsampling.
  void prepare(std::int64_t height, std::int64_t width, bool skip) const {
    if (skip) unit1.prepare(height, width);
    unit2.prepare(height, width);
    out_conv.prepare(2 * height, 2 * width);
    if (!banded_upsample) return;
    const std::int64_t band = upsample_band_rows(2 * width, out_conv.in);
    out_conv.pointwise.prepare(std::min(band, 2 * height) * 2 * width);
    if ((2 * height) % band) out_conv.pointwise.prepare((2 * height) % band * 2 * width);
  }
  void release_plain(std::int64_t height, std::int64_t width, bool skip) const {
    if (skip) unit1.release_plain(height, width);
    unit2.release_plain(height, width);
  }
  Tensor operator()(Tensor x, const Tensor* skip = nullptr) const {
    if (skip) x = x + unit1(*skip);
    x = unit2(x);
    if (banded_upsample && x.size(0) == 1) return upsampled_product(x);
    return out_conv(upsample2x(x));
  }
  // out_conv(upsample2x(x)) for batch 1, the upsampled map made and multiplied a band of rows at
  // a time, so that it is never whole (48 MiB for refinenet1 at the released size). The
  // product's rows are the whole map's, so each output pixel has the same products.
  Tensor upsampled_product(const Tensor& x) const {
    profiling::Op op("conv", 0);  // with its upsampling, as the head's tail
    constexpr auto last = at::MemoryFormat::ChannelsLast;
    const Tensor source = x.contiguous(last);
    const std::int64_t channels = x.size(1), height = 2 * x.size(2), width = 2 * x.size(3);
    const std::int64_t out = out_conv.out, band = upsample_band_rows(width, channels);
    const Tensor rows = at::empty({std::min(band, height) * width * channels}, x.options());
    Tensor y = at::empty({1, out, height, width}, x.options().memory_format(last));
    for (std::int64_t row = 0; row < height; row += band) {
      const std::int64_t count = std::min(band, height - row);
      upsample::bilinear2x_rows(source.data_ptr<float>(), x.size(2), x.size(3), channels, row, count,
                                rows.data_ptr<float>());
      out_conv.pointwise(rows.data_ptr(), count * width, y.data_ptr<float>() + row * width * out);
    }
    op.set_flop(2.0 * static_cast<double>(height * width) * static_cast<double>(channels * out));
    return y;
  }
};

// DPT adapter of one head: four token maps -> (B, 3 + conf, H, W).
struct Dpt {
  Linear act_in[4];  // the 1x1 convolutions of act_postprocess
  PatchUpsample up1, up2;
  Conv down4;
  Conv layer_rn[4];
  FusionBlock refine[4];
  Conv head0, head2, head4;
  bool banded_upsample = false;  // head.2's input made band by band (banded_upsample_exact)

  void load(ParameterSource& p, const std::string& name, const Mast3rConfig& c) {
    const auto& L = c.dpt_layer_dims;
    const std::int64_t in_dims[4] = {c.enc_embed_dim, c.dec_embed_dim, c.dec_embed_dim, c.dec_embed_dim};
    for (int i = 0; i < 4; ++i)
      act_in[i].load_conv1x1(p, fmt::format("{}.act_postprocess.{}.0", name, i), L[i], in_dims[i]);
    up1.load(p, name + ".act_postprocess.0.1", L[0], 4);
    up2.load(p, name + ".act_postprocess.1.1", L[1], 2);
    down4.load(p, name + ".act_postprocess.3.1", L[3], L[3], 3, true, 2);
    const std::int64_t f = c.dpt_feature_dim;
    for (int i = 0; i < 4; ++i) {
      layer_rn[i].load(p, fmt::format("{}.scratch.layer_rn.{}", name, i), f, L[i], 3, false);
      refine[i].load(p, fmt::format("{}.scratch.refinenet{}", name, i + 1), f);
    }
    head0.load(p, name + ".head.0", f / 2, f, 3);
    head2.load(p, name + ".head.2", c.dpt_last_dim, f / 2, 3);
    head4.load(p, name + ".head.4", 4, c.dpt_last_dim, 1);
    for (int i = 0; i < 4; ++i) {
      layer_rn[i].pack(c.dpt_winograd_tile);
      refine[i].pack(c.dpt_winograd_tile);
    }
    for (Conv* conv : {&head0, &head2, &head4}) conv->pack(c.dpt_winograd_tile);
    // refinenet4 has no skip input: its first unit is in the checkpoint (and read, shape-checked)
    // but never runs.
    refine[3].unit1 = ResidualConvUnit{};
    banded_upsample = banded_upsample_exact(f / 2);
  }
  // After prepare(nh, nw), for a model that runs no other grid (Conv::release_plain).
  void release_plain(std::int64_t nh, std::int64_t nw) const {
    const auto [h, w] = map_sizes(nh, nw);
    for (int i = 0; i < 4; ++i) {
      layer_rn[i].release_plain(h[i], w[i]);
      refine[i].release_plain(h[i], w[i], i < 3);
    }
    head0.release_plain(8 * nh, 8 * nw);
    head2.release_plain(16 * nh, 16 * nw);
  }

  // The heights and widths of maps[0..3] on an nh x nw grid: 4x, 2x, 1x and (the stride-2
  // convolution) half the grid.
  static std::pair<std::array<std::int64_t, 4>, std::array<std::int64_t, 4>> map_sizes(std::int64_t nh, std::int64_t nw) {
    return {{4 * nh, 2 * nh, nh, (nh + 1) / 2}, {4 * nw, 2 * nw, nw, (nw + 1) / 2}};
  }

  // The products that work on the tokens themselves (act_postprocess), for `tokens` of them.
  void prepare_token_products(std::int64_t tokens) const {
    for (const Linear& l : act_in) l.prepare(tokens);
    up1.prepare(tokens);
    up2.prepare(tokens);
  }

  // Every product of a batch-1 call on an nh x nw token grid, at the map sizes operator() makes.
  void prepare(std::int64_t nh, std::int64_t nw) const {
    prepare_token_products(nh * nw);
    const auto [h, w] = map_sizes(nh, nw);
    for (int i = 0; i < 4; ++i) {
      layer_rn[i].prepare(h[i], w[i]);
      refine[i].prepare(h[i], w[i], i < 3);
    }
    head0.prepare(8 * nh, 8 * nw);
    head2.prepare(16 * nh, 16 * nw);
    const auto bands = tail_bands(1, 16 * nh, 16 * nw);
    if (bands.empty()) head4.prepare(16 * nh, 16 * nw);
    for (const auto& band : bands) head4.pointwise.prepare(band.rows * 16 * nw);
  }

  Tensor operator()(const std::array<Tensor, 4>& tokens, std::int64_t nh, std::int64_t nw) const {
    const std::int64_t b = tokens[0].size(0);
    // Token maps are channels-last images already: (B, N, C) is (B, nh, nw, C) in memory.
    auto spatial = [&](const Tensor& t) { return t.reshape({b, nh, nw, t.size(2)}).permute({0, 3, 1, 2}); };
    std::array<Tensor, 4> maps;
    maps[0] = up1(act_in[0](tokens[0]), nh, nw);
    maps[1] = up2(act_in[1](tokens[1]), nh, nw);
    maps[2] = spatial(act_in[2](tokens[2]));
    maps[3] = down4(spatial(act_in[3](tokens[3])));
    for (int i = 0; i < 4; ++i) maps[i] = layer_rn[i](maps[i]);
    // A head is a quarter second at the released size: stop checks between its stages too.
    check_stop("decode");
    Tensor path = refine[3](maps[3]);
    path = path.narrow(2, 0, maps[2].size(2)).narrow(3, 0, maps[2].size(3));
    path = refine[2](path, &maps[2]);
    check_stop("decode");
    path = refine[1](path, &maps[1]);
    check_stop("decode");
    path = refine[0](path, &maps[0]);
    check_stop("decode");
    // The head's maps are the largest of the pass (head.2 is full-size, 128 channels): each
    // intermediate is let go as soon as the next exists, so at most two are alive at once.
    maps = {};
    Tensor x = head0(path);
    path = Tensor();
    if (const auto bands = tail_bands(x.size(0), 2 * x.size(2), 2 * x.size(3)); !bands.empty()) return tail(x, bands);
    x = upsample2x(x);
    x = head2(x, false, nullptr, true);
    return head4(x);
  }

  // head.2 (3x3, ReLU) and head.4 (1x1) on the 2x upsampling of head.0's output, band by band
  // where oneDNN's Winograd runs head.2 in bands: the full-size 128-channel maps, head.2's input
  // (upsampled per band where banded_upsample) and its output, are never whole. Each output
  // pixel comes from the same products as in the whole layers.
  std::vector<onednn::WinogradConv3x3::Band> tail_bands(std::int64_t batch, std::int64_t height,
                                                        std::int64_t width) const {
    if (batch != 1 || head2.onednn_winograd.empty() || !head4.has_pointwise) return {};
    auto bands = head2.onednn_winograd.band_rows(height, width);
    if (bands.size() < 2) return {};
    return bands;
  }
  Tensor tail(const Tensor& small, const std::vector<onednn::WinogradConv3x3::Band>& bands) const {
    profiling::Op op("conv", 0);
    constexpr auto last = at::MemoryFormat::ChannelsLast;
    const Tensor source = small.contiguous(last);
    const std::int64_t channels = small.size(1), height = 2 * small.size(2), width = 2 * small.size(3);
    const std::int64_t mid = head2.out, out = head4.out;
    std::int64_t most = 0, most_in = 0;
    for (const auto& band : bands) {
      most = std::max(most, band.rows);
      most_in = std::max(most_in, band.input_rows);
    }
    const Tensor whole = banded_upsample ? Tensor() : upsample2x(source).contiguous(last);
    const Tensor in_rows = banded_upsample ? at::empty({most_in * width * channels}, small.options()) : Tensor();
    Tensor y = at::empty({1, out, height, width}, small.options().memory_format(last));
    Tensor rows = at::empty({most * width * mid}, small.options());
    for (std::size_t i = 0; i < bands.size(); ++i) {
      const auto& band = bands[i];
      const float* x_rows = nullptr;
      if (banded_upsample) {
        upsample::bilinear2x_rows(source.data_ptr<float>(), small.size(2), small.size(3), channels, band.input_row,
                                  band.input_rows, in_rows.data_ptr<float>());
        x_rows = in_rows.data_ptr<float>();
      } else {
        x_rows = whole.data_ptr<float>() + band.input_row * width * channels;
      }
      head2.onednn_winograd.band(x_rows, height, width, i, rows.data_ptr<float>(), true);
      head4.pointwise(rows.data_ptr(), band.rows * width, y.data_ptr<float>() + band.row * width * out);
    }
    op.set_flop(2.0 * static_cast<double>(height * width) * static_cast<double>(mid * (head2.in * 9 + out)));
    return y;
  }
};

struct Head {
  Dpt dpt;
  Mlp local;
  // The head's two parts load apart (Mast3r::Impl::load reads the local-feature MLPs first).
  void load_dpt(ParameterSource& p, const std::string& name, const Mast3rConfig& c) { dpt.load(p, name + ".dpt", c); }
  // tokens > 0: packed for that many as it is read (Mlp::load).
  void load_local(ParameterSource& p, const std::string& name, const Mast3rConfig& c, std::int64_t tokens) {
    const std::int64_t idim = c.enc_embed_dim + c.dec_embed_dim;
    const std::int64_t out = (c.local_feat_dim + (c.two_confs ? 1 : 0)) * c.patch_size * c.patch_size;
    local.load(p, name + ".head_local_features", idim, c.local_hidden_dim, out, tokens);
  }
  void prepare(std::int64_t nh, std::int64_t nw) const {
    dpt.prepare(nh, nw);
    local.prepare(nh * nw);
  }
  void release_plain(std::int64_t nh, std::int64_t nw) const { dpt.release_plain(nh, nw); }
};

inline Tensor dense_depth(const Tensor& xyz, const RangeMode& mode) {
  if (mode.kind == "linear") return xyz;
  const Tensor d = xyz.norm(2, {-1}, /*keepdim=*/true);
  const Tensor unit = xyz / d.clamp_min(1e-8);
  if (mode.kind == "square") return unit * d.square();
  return unit * at::expm1(d);
}

inline Tensor dense_conf(const Tensor& x, const RangeMode& mode) {
  if (mode.kind == "sigmoid") return (mode.vmax - mode.vmin) * at::sigmoid(x) + mode.vmin;
  Tensor e = x.exp();
  if (std::isfinite(mode.vmax - mode.vmin)) e = e.clamp_max(mode.vmax - mode.vmin);
  return mode.vmin + e;
}

// A head output copied into an xtensor container: LibTorch owns the tensor's memory, and the
// public outputs must outlive it without LibTorch. copy_ writes the (often permuted) tensor
// straight into the container, one pass instead of contiguous() and a memcpy.
template <std::size_t N>
xt::xtensor<float, N> to_xtensor(const Tensor& t) {
  if (t.dim() != static_cast<std::int64_t>(N))
    throw Error(fmt::format("Mast3r: a head output has {} dimensions, expected {}", t.dim(), N));
  std::array<std::size_t, N> shape;
  for (std::size_t i = 0; i < N; ++i) shape[i] = static_cast<std::size_t>(t.size(static_cast<std::int64_t>(i)));
  auto out = xt::xtensor<float, N>::from_shape(shape);
  if (out.size()) at::from_blob(out.data(), t.sizes(), at::kFloat).copy_(t);
  return out;
}

// The image's own buffer as a tensor (no copy). `what` names the image in messages, e.g.
// "backbone::Mast3r::forward_pair: image a".
inline Tensor from_image(const xt::xtensor<float, 4>& image, const std::string& what, int patch) {
  const auto& s = image.shape();
  if (s[0] != 1 || s[1] != 3)
    throw InvalidArgument(fmt::format("{} has shape {}, expected (1, 3, H, W)", what, format_shape(s)));
  if (s[2] % patch || s[3] % patch || s[2] == 0 || s[3] == 0)
    throw InvalidArgument(fmt::format("{} is {}x{}, H and W must be positive multiples of the patch size {}", what,
                                      s[2], s[3], patch));
  const std::vector<std::int64_t> shape(s.begin(), s.end());
  return at::from_blob(const_cast<float*>(image.data()), shape, at::kFloat);
}

}  // namespace rasr::backbone::layers
