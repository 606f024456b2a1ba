// oneDNN (the libdnnl that LibTorch itself links): the engine, streams and packed linears.
#include "onednn.hpp"
#include "onednn_internal.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <map>
#include <string>
#include <tuple>
#include <unordered_map>
#include <vector>
#include <mutex>
#include <utility>

#include <fmt/format.h>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone::onednn {
namespace detail {

namespace {
std::atomic<std::size_t> preparations{0};
}  // namespace

void count_preparation() noexcept { preparations.fetch_add(1, std::memory_order_relaxed); }

dnnl::engine& cpu_engine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

dnnl::stream& thread_stream() {
  thread_local dnnl::stream stream(cpu_engine());
  return stream;
}

dnnl::primitive_attr user_scratchpad() {
  dnnl::primitive_attr attr;
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  return attr;
}

namespace {
thread_local Scratch* thread_scratch = nullptr;
}  // namespace

dnnl::memory scratch_memory(int slot, const dnnl::memory::desc& desc) {
  const std::size_t bytes = desc.get_size();
  if (!thread_scratch || bytes == 0) return dnnl::memory(desc, cpu_engine());
  return dnnl::memory(desc, cpu_engine(), thread_scratch->get(slot, bytes));
}

void execute(const dnnl::primitive& primitive, const dnnl::memory::desc& scratchpad,
             std::unordered_map<int, dnnl::memory> args) {
  args.emplace(DNNL_ARG_SCRATCHPAD, scratch_memory(0, scratchpad));
  primitive.execute(thread_stream(), args);
  thread_stream().wait();
}

}  // namespace detail

void* Scratch::get(int slot, std::size_t bytes) {
  memory::Block& block = blocks_[slot];
  if (block.size() < bytes) {
    block = memory::Block();  // the old one goes before the larger one is mapped
    block = memory::Block(bytes);
  }
  return block.data();
}

std::size_t Scratch::bytes() const noexcept {
  std::size_t n = 0;
  for (const auto& block : blocks_) n += block.size();
  return n;
}

ScratchScope::ScratchScope(Scratch& scratch) {
  if (detail::thread_scratch) return;
  detail::thread_scratch = &scratch;
  installed_ = true;
}

ScratchScope::~ScratchScope() {
  if (installed_) detail::thread_scratch = nullptr;
}

using detail::cpu_engine;
using detail::guarded;
using detail::thread_stream;
using detail::user_scratchpad;

std::string conv3x3_implementation(std::int64_t in, std::int64_t out, std::int64_t height, std::int64_t width,
                                   bool winograd) {
  using dt = dnnl::memory::data_type;
  using tag = dnnl::memory::format_tag;
  const dnnl::memory::desc src({1, in, height, width}, dt::f32, tag::any), weights({out, in, 3, 3}, dt::f32, tag::any),
      bias({out}, dt::f32, tag::any), dst({1, out, height, width}, dt::f32, tag::any);
  try {
    const dnnl::convolution_forward::desc desc(
        dnnl::prop_kind::forward_inference,
        winograd ? dnnl::algorithm::convolution_winograd : dnnl::algorithm::convolution_direct, src, weights, bias,
        dst, {1, 1}, {1, 1}, {1, 1});
    return dnnl::convolution_forward::primitive_desc(desc, cpu_engine()).impl_info_str();
  } catch (const dnnl::error& e) {
    if (e.status == dnnl_unimplemented) return "";  // no implementation of that algorithm here
    throw DependencyError(fmt::format("onednn::convolution_query: oneDNN (dnnl::error): {} (status {})", e.what(), static_cast<int>(e.status)));
  }
}

struct WinogradConv3x3::State {
  std::int64_t out = 0, in = 0;
  std::size_t band_bytes = 0;
  std::mutex mutex;
  detail::LayoutCache weights;  // from (out, in, 3, 3) oihw
  dnnl::memory bias;            // (out) f32, or empty

  // One shape's primitives: the convolution with and without a residual (sum post-op) and
  // with and without a ReLU, and the re-orders between NHWC and the layouts it picked. A map
  // whose call would need more than band_bytes of blocked copies and scratchpad runs as bands
  // of output rows instead, each its own shape.
  struct Band;
  struct Prepared {
    bool ok = false;
    std::string implementation;
    dnnl::memory::desc nhwc_in, nhwc_out, src, dst;
    dnnl::convolution_forward primitive[2][2];  // [residual][relu]
    dnnl::memory::desc scratchpad[2][2];
    dnnl::memory weights;
    std::vector<Band> bands;  // empty: the whole map at once
  };
  // Output rows [row, row + rows) from input rows [row - (1 - top), ...): a band inside the map
  // reads its neighbours' edge rows instead of the zero padding, and starts on a multiple of the
  // tile size, so every tile sees the same inputs as in the whole map.
  struct Band {
    std::int64_t row = 0, rows = 0, input_row = 0;
    std::shared_ptr<const Prepared> prepared;
  };
  using Key = std::tuple<std::int64_t, std::int64_t, std::int64_t, int, int>;  // batch, h, w, pad top, bottom
  std::map<Key, std::shared_ptr<const Prepared>> by_shape;

  std::shared_ptr<const Prepared> prepare(std::int64_t batch, std::int64_t height, std::int64_t width) {
    std::lock_guard<std::mutex> lock(mutex);
    auto whole = find_or_build(batch, height, width, 1, 1);
    if (!whole->ok || batch != 1 || !band_bytes || whole->bands.size() || height < 8) return whole;
    auto bytes = [](const dnnl::memory::desc& a, const dnnl::memory::desc& b) {
      return a == b ? std::size_t(0) : a.get_size();
    };
    std::size_t scratch = 0;
    for (const auto& row : whole->scratchpad)
      for (const auto& pad : row) scratch = std::max(scratch, pad.get_size());
    const std::size_t working = bytes(whole->src, whole->nhwc_in) + bytes(whole->dst, whole->nhwc_out) + scratch;
    if (working <= band_bytes) return whole;
    const std::int64_t count = static_cast<std::int64_t>((working + band_bytes - 1) / band_bytes);
    const std::int64_t rows = ((height + count - 1) / count + 3) / 4 * 4;  // whole F(4x4) tiles
    if (rows >= height) return whole;
    std::vector<Band> bands;
    for (std::int64_t row = 0; row < height; row += rows) {
      Band band;
      band.row = row;
      band.rows = std::min(rows, height - row);
      const int top = row == 0, bottom = row + band.rows == height;
      band.input_row = row - (1 - top);
      band.prepared = find_or_build(batch, band.rows + 2 - top - bottom, width, top, bottom);
      // A band's kernel or weight layout that differs from the whole map's would change bits.
      if (!band.prepared->ok || band.prepared->implementation != whole->implementation ||
          band.prepared->weights.get_desc() != whole->weights.get_desc())
        return whole;
      bands.push_back(std::move(band));
    }
    auto banded = std::make_shared<Prepared>(*whole);
    banded->bands = std::move(bands);
    by_shape[Key(batch, height, width, 1, 1)] = banded;
    return banded;
  }

  std::shared_ptr<const Prepared> find_or_build(std::int64_t batch, std::int64_t height, std::int64_t width, int top,
                                                int bottom) {
    const Key key(batch, height, width, top, bottom);
    auto it = by_shape.find(key);
    if (it == by_shape.end()) it = by_shape.emplace(key, build(batch, height, width, top, bottom)).first;
    return it->second;
  }

  // ok stays false where oneDNN has no F(4x4) Winograd for the shape, or its kernel or layouts
  // differ by epilogue (not worth a second copy of the weights). `height` is the input's; the
  // output has height + top + bottom - 2 rows.
  std::shared_ptr<const Prepared> build(std::int64_t batch, std::int64_t height, std::int64_t width, int top,
                                        int bottom) {
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;
    detail::count_preparation();
    auto p = std::make_shared<Prepared>();
    const std::int64_t out_height = height + top + bottom - 2;
    p->nhwc_in = dnnl::memory::desc({batch, in, height, width}, dt::f32, tag::nhwc);
    p->nhwc_out = dnnl::memory::desc({batch, out, out_height, width}, dt::f32, tag::nhwc);
    const dnnl::memory::desc src_any({batch, in, height, width}, dt::f32, tag::any),
        weights_any({out, in, 3, 3}, dt::f32, tag::any), dst_any({batch, out, out_height, width}, dt::f32, tag::any);
    const dnnl::memory::dims pad_l{top, 1}, pad_r{bottom, 1};
    try {
      for (int residual = 0; residual < 2; ++residual)
        for (int relu = 0; relu < 2; ++relu) {
          dnnl::primitive_attr attr = user_scratchpad();
          dnnl::post_ops ops;
          if (residual) ops.append_sum(1.0f);
          if (relu) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, 0.0f, 0.0f);
          attr.set_post_ops(ops);
          const dnnl::convolution_forward::desc desc =
              bias ? dnnl::convolution_forward::desc(dnnl::prop_kind::forward_inference,
                                                     dnnl::algorithm::convolution_winograd, src_any, weights_any,
                                                     bias.get_desc(), dst_any, {1, 1}, pad_l, pad_r)
                   : dnnl::convolution_forward::desc(dnnl::prop_kind::forward_inference,
                                                     dnnl::algorithm::convolution_winograd, src_any, weights_any,
                                                     dst_any, {1, 1}, pad_l, pad_r);
          const dnnl::convolution_forward::primitive_desc pd(desc, attr, cpu_engine());
          if (residual == 0 && relu == 0) {
            p->implementation = pd.impl_info_str();
            // Only the F(4x4) kernel: oneDNN's F(2x2) one (for small maps) was not faster here.
            if (p->implementation.find("wino_4x3") == std::string::npos) return p;
            p->src = pd.src_desc();
            p->dst = pd.dst_desc();
            p->weights = weights.in(pd.weights_desc());
          } else if (pd.impl_info_str() != p->implementation || pd.src_desc() != p->src || pd.dst_desc() != p->dst ||
                     pd.weights_desc() != p->weights.get_desc()) {
            return p;
          }
          p->primitive[residual][relu] = dnnl::convolution_forward(pd);
          p->scratchpad[residual][relu] = pd.scratchpad_desc();
        }
      p->ok = true;
    } catch (const dnnl::error& e) {
      if (e.status != dnnl_unimplemented) throw;
    }
    return p;
  }

  // One shape's convolution: x and residual in the layouts of p's nhwc_in and nhwc_out.
  void run(const Prepared& p, const float* x, float* y, const float* residual, bool relu) const {
    const auto& engine = cpu_engine();
    auto& stream = thread_stream();
    dnnl::memory in_nhwc(p.nhwc_in, engine, const_cast<float*>(x)), out_nhwc(p.nhwc_out, engine, y);
    dnnl::memory src = in_nhwc, dst = out_nhwc;
    if (p.src != p.nhwc_in) {
      src = detail::scratch_memory(1, p.src);
      dnnl::reorder(in_nhwc, src).execute(stream, in_nhwc, src);
    }
    if (p.dst != p.nhwc_out) dst = detail::scratch_memory(2, p.dst);
    if (residual) {
      dnnl::memory skip(p.nhwc_out, engine, const_cast<float*>(residual));
      dnnl::reorder(skip, dst).execute(stream, skip, dst);  // the sum post-op adds to what dst holds
    }
    const int r = residual ? 1 : 0, u = relu ? 1 : 0;
    std::unordered_map<int, dnnl::memory> args{{DNNL_ARG_SRC, src}, {DNNL_ARG_WEIGHTS, p.weights}, {DNNL_ARG_DST, dst}};
    if (bias) args.emplace(DNNL_ARG_BIAS, bias);
    detail::execute(p.primitive[r][u], p.scratchpad[r][u], std::move(args));
    if (dst.get_data_handle() != out_nhwc.get_data_handle()) dnnl::reorder(dst, out_nhwc).execute(stream, dst, out_nhwc);
    stream.wait();
  }
};

WinogradConv3x3::WinogradConv3x3(const float* weight, const float* bias, std::int64_t out, std::int64_t in,
                                 std::size_t band_bytes, std::shared_ptr<const void> owner)
    : state_(std::make_shared<State>()) {
  guarded("Winograd convolution weights", [&] {
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;
    state_->out = out;
    state_->in = in;
    state_->band_bytes = band_bytes;
    const dnnl::memory::desc desc({out, in, 3, 3}, dt::f32, tag::oihw);
    dnnl::memory plain;
    if (owner) {
      plain = dnnl::memory(desc, cpu_engine(), const_cast<float*>(weight));
    } else {
      plain = dnnl::memory(desc, cpu_engine());
      std::memcpy(plain.get_data_handle(), weight, sizeof(float) * static_cast<std::size_t>(out * in * 9));
    }
    state_->weights = detail::LayoutCache(plain, std::move(owner));
    if (bias) {
      state_->bias = dnnl::memory(dnnl::memory::desc({out}, dt::f32, tag::x), cpu_engine());
      std::memcpy(state_->bias.get_data_handle(), bias, sizeof(float) * static_cast<std::size_t>(out));
    }
  });
}

bool WinogradConv3x3::available(std::int64_t batch, std::int64_t height, std::int64_t width) const {
  bool ok = false;
  guarded("Winograd convolution", [&] { ok = state_ && state_->prepare(batch, height, width)->ok; });
  return ok;
}

std::string WinogradConv3x3::implementation(std::int64_t batch, std::int64_t height, std::int64_t width) const {
  std::string impl;
  guarded("Winograd convolution", [&] { impl = state_ ? state_->prepare(batch, height, width)->implementation : ""; });
  return impl;
}

std::size_t WinogradConv3x3::bands(std::int64_t batch, std::int64_t height, std::int64_t width) const {
  std::size_t n = 0;
  guarded("Winograd convolution", [&] {
    const auto p = state_ ? state_->prepare(batch, height, width) : nullptr;
    n = p && p->ok ? std::max<std::size_t>(1, p->bands.size()) : 0;
  });
  return n;
}

std::vector<WinogradConv3x3::Band> WinogradConv3x3::band_rows(std::int64_t height, std::int64_t width) const {
  std::vector<Band> rows;
  guarded("Winograd convolution", [&] {
    const auto p = state_ ? state_->prepare(1, height, width) : nullptr;
    if (!p || !p->ok) return;
    if (p->bands.empty()) rows.push_back({0, height, 0, height});
    for (const State::Band& band : p->bands)
      rows.push_back({band.row, band.rows, band.input_row, band.prepared->nhwc_in.dims()[2]});
  });
  return rows;
}

void WinogradConv3x3::band(const float* x_rows, std::int64_t height, std::int64_t width, std::size_t index,
                           float* y_rows, bool relu) const {
  guarded("Winograd convolution", [&] {
    const auto p = state_ ? state_->prepare(1, height, width) : nullptr;
    if (!p || !p->ok) throw InvalidArgument("onednn::WinogradConv3x3: oneDNN has no Winograd kernel for this shape");
    if (p->bands.empty()) {
      if (index != 0) throw InvalidArgument(fmt::format("onednn::WinogradConv3x3: band {} of 1", index));
      return state_->run(*p, x_rows, y_rows, nullptr, relu);
    }
    if (index >= p->bands.size())
      throw InvalidArgument(fmt::format("onednn::WinogradConv3x3: band {} of {}", index, p->bands.size()));
    state_->run(*p->bands[index].prepared, x_rows, y_rows, nullptr, relu);
  });
}

void WinogradConv3x3::operator()(const float* x, std::int64_t batch, std::int64_t height, std::int64_t width,
                                 float* y, const float* residual, bool relu) const {
  guarded("Winograd convolution", [&] {
    const auto p = state_ ? state_->prepare(batch, height, width) : nullptr;
    if (!p || !p->ok) throw InvalidArgument("onednn::WinogradConv3x3: oneDNN has no Winograd kernel for this shape");
    if (p->bands.empty()) return state_->run(*p, x, y, residual, relu);
    // Batch 1, channels-last: a band of rows is a contiguous stretch of each map.
    const std::int64_t in_row = width * state_->in, out_row = width * state_->out;
    for (const State::Band& band : p->bands)
      state_->run(*band.prepared, x + band.input_row * in_row, y + band.row * out_row,
                  residual ? residual + band.row * out_row : nullptr, relu);
  });
}

struct PackedLinear::State {
  std::int64_t out = 0, in = 0;
  Type type = Type::f32;
  bool gelu = false;
  std::mutex mutex;
  detail::LayoutCache weights;  // from the (in, out) view of the (out, in) weights
  dnnl::memory bias;            // (1, out) f32, or empty
  // Per row count, the plain product and the accumulating one.
  std::map<std::pair<std::int64_t, bool>, std::shared_ptr<const detail::PreparedMatmul>> by_rows;

  dnnl::memory::data_type data_type() const {
    return type == Type::bf16 ? dnnl::memory::data_type::bf16 : dnnl::memory::data_type::f32;
  }

  std::shared_ptr<const detail::PreparedMatmul> prepare(std::int64_t rows, bool accumulate) {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = by_rows.find({rows, accumulate}); it != by_rows.end()) return it->second;
    using tag = dnnl::memory::format_tag;
    dnnl::primitive_attr attr = user_scratchpad();
    dnnl::post_ops ops;
    if (gelu) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_gelu_erf, 0.0f, 0.0f);
    if (accumulate) ops.append_sum(1.0f);
    attr.set_post_ops(ops);
    const auto dst_type = accumulate ? dnnl::memory::data_type::f32 : data_type();
    auto p = std::make_shared<const detail::PreparedMatmul>(
        dnnl::memory::desc({rows, in}, data_type(), tag::ab), dnnl::memory::desc({in, out}, data_type(), tag::any),
        bias, dnnl::memory::desc({rows, out}, dst_type, tag::ab), attr, weights);
    by_rows.emplace(std::make_pair(rows, accumulate), p);
    return p;
  }
};

PackedLinear::PackedLinear(const float* weight, const float* bias, std::int64_t out, std::int64_t in, bool gelu)
    : PackedLinear(weight, nullptr, bias, out, in, gelu) {}

PackedLinear::PackedLinear(const float* weight, std::shared_ptr<const void> owner, const float* bias, std::int64_t out,
                           std::int64_t in, bool gelu)
    : state_(std::make_shared<State>()) {
  guarded("linear weights", [&] {
    using dt = dnnl::memory::data_type;
    state_->out = out;
    state_->in = in;
    state_->gelu = gelu;
    // W^T (in, out) is W (out, in) read with strides (1, in).
    const dnnl::memory::desc desc({in, out}, dt::f32, {1, in});
    dnnl::memory plain;
    if (owner) {
      plain = dnnl::memory(desc, cpu_engine(), const_cast<float*>(weight));
    } else {
      plain = dnnl::memory(desc, cpu_engine());
      std::memcpy(plain.get_data_handle(), weight, sizeof(float) * static_cast<std::size_t>(out * in));
    }
    state_->weights = detail::LayoutCache(plain, std::move(owner));
    if (bias) {
      state_->bias = dnnl::memory(dnnl::memory::desc({1, out}, dt::f32, dnnl::memory::format_tag::ab), cpu_engine());
      std::memcpy(state_->bias.get_data_handle(), bias, sizeof(float) * static_cast<std::size_t>(out));
    }
  });
}

void PackedLinear::to_bf16() {
  // The plain fp32 weights stay as they are: the re-order into the packed bf16 layout rounds them.
  State& s = *state_;
  if (s.weights.used() || s.type == Type::bf16) throw InvalidArgument("PackedLinear::to_bf16 after first use");
  s.type = Type::bf16;
}

std::size_t preparations() noexcept { return detail::preparations.load(std::memory_order_relaxed); }

void PackedLinear::prepare(std::int64_t rows) const {
  guarded("linear weights (packing)", [&] {
    state_->prepare(rows, false);
    if (!state_->gelu) state_->prepare(rows, true);
  });
}

void PackedLinear::operator()(const void* x, std::int64_t rows, void* y) const {
  guarded("linear", [&] { (*state_->prepare(rows, false))(x, y); });
}

void PackedLinear::accumulate(const void* x, std::int64_t rows, float* y) const {
  if (state_->gelu) throw InvalidArgument("PackedLinear::accumulate on a product with GELU");
  guarded("linear (accumulating)", [&] { (*state_->prepare(rows, true))(x, y); });
}

}  // namespace rasr::backbone::onednn
