// oneDNN (the libdnnl that LibTorch itself links) for attention's products and softmax.
#include "onednn.hpp"
#include "onednn_internal.hpp"

#include <cstring>
#include <map>
#include <unordered_map>
#include <mutex>
#include <utility>

#include <fmt/format.h>

#include "rasr/error.hpp"

namespace rasr::backbone::onednn {
namespace detail {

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

void execute(const dnnl::primitive& primitive, const dnnl::memory::desc& scratchpad,
             std::unordered_map<int, dnnl::memory> args) {
  args.emplace(DNNL_ARG_SCRATCHPAD, dnnl::memory(scratchpad, cpu_engine()));
  primitive.execute(thread_stream(), args);
  thread_stream().wait();
}

}  // namespace detail

namespace {

using detail::cpu_engine;
using detail::execute;
using detail::guarded;
using detail::thread_stream;
using detail::user_scratchpad;

dnnl::memory::desc describe(const Operand& op) {
  const auto type = op.type == Type::bf16 ? dnnl::memory::data_type::bf16 : dnnl::memory::data_type::f32;
  return dnnl::memory::desc(dnnl::memory::dims(op.dims.begin(), op.dims.end()), type,
                            dnnl::memory::dims(op.strides.begin(), op.strides.end()));
}

dnnl::memory bind(const Operand& op, const dnnl::memory::desc& desc) {
  return dnnl::memory(desc, cpu_engine(), const_cast<void*>(op.data));
}

}  // namespace

void matmul(const Operand& a, const Operand& b, const Operand& dst, float scale) {
  guarded("matmul", [&] {
    const auto da = describe(a), db = describe(b), dd = describe(dst);
    dnnl::primitive_attr attr = user_scratchpad();
    if (scale != 1.0f) attr.set_output_scales(0, {scale});
    // oneDNN's primitive cache makes re-creating the same product cheap.
    const dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(da, db, dd), attr, cpu_engine());
    execute(dnnl::matmul(pd), pd.scratchpad_desc(),
            {{DNNL_ARG_SRC, bind(a, da)}, {DNNL_ARG_WEIGHTS, bind(b, db)}, {DNNL_ARG_DST, bind(dst, dd)}});
  });
}

void softmax_last(const Operand& src, const Operand& dst) {
  guarded("softmax", [&] {
    const auto ds = describe(src), dd = describe(dst);
    const int axis = static_cast<int>(src.dims.size()) - 1;
    const dnnl::softmax_v2_forward::primitive_desc pd(
        dnnl::softmax_v2_forward::desc(dnnl::prop_kind::forward_inference, dnnl::algorithm::softmax_accurate, ds,
                                       dd, axis),
        user_scratchpad(), cpu_engine());
    execute(dnnl::softmax_v2_forward(pd), pd.scratchpad_desc(),
            {{DNNL_ARG_SRC, bind(src, ds)}, {DNNL_ARG_DST, bind(dst, dd)}});
  });
}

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
    throw Error(fmt::format("oneDNN convolution query: {} (status {})", e.what(), static_cast<int>(e.status)));
  }
}

struct PackedLinear::State {
  std::int64_t out = 0, in = 0;
  Type type = Type::f32;
  bool gelu = false;
  std::mutex mutex;
  detail::LayoutCache weights;  // from the (in, out) view of the (out, in) weights
  dnnl::memory bias;            // (1, out) f32, or empty
  std::map<std::int64_t, std::shared_ptr<const detail::PreparedMatmul>> by_rows;

  dnnl::memory::data_type data_type() const {
    return type == Type::bf16 ? dnnl::memory::data_type::bf16 : dnnl::memory::data_type::f32;
  }

  std::shared_ptr<const detail::PreparedMatmul> prepare(std::int64_t rows) {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = by_rows.find(rows); it != by_rows.end()) return it->second;
    using tag = dnnl::memory::format_tag;
    dnnl::primitive_attr attr = user_scratchpad();
    if (gelu) {
      dnnl::post_ops ops;
      ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_gelu_erf, 0.0f, 0.0f);
      attr.set_post_ops(ops);
    }
    auto p = std::make_shared<const detail::PreparedMatmul>(
        dnnl::memory::desc({rows, in}, data_type(), tag::ab), dnnl::memory::desc({in, out}, data_type(), tag::any),
        bias, dnnl::memory::desc({rows, out}, data_type(), tag::ab), attr, weights);
    by_rows.emplace(rows, p);
    return p;
  }
};

PackedLinear::PackedLinear(const float* weight, const float* bias, std::int64_t out, std::int64_t in, bool gelu)
    : state_(std::make_shared<State>()) {
  guarded("linear weights", [&] {
    using dt = dnnl::memory::data_type;
    state_->out = out;
    state_->in = in;
    state_->gelu = gelu;
    // W^T (in, out) is W (out, in) read with strides (1, in).
    dnnl::memory plain(dnnl::memory::desc({in, out}, dt::f32, {1, in}), cpu_engine());
    std::memcpy(plain.get_data_handle(), weight, sizeof(float) * static_cast<std::size_t>(out * in));
    state_->weights = detail::LayoutCache(plain);
    if (bias) {
      state_->bias = dnnl::memory(dnnl::memory::desc({1, out}, dt::f32, dnnl::memory::format_tag::ab), cpu_engine());
      std::memcpy(state_->bias.get_data_handle(), bias, sizeof(float) * static_cast<std::size_t>(out));
    }
  });
}

void PackedLinear::to_bf16() {
  guarded("linear weights to bf16", [&] {
    State& s = *state_;
    dnnl::memory& plain = s.weights.plain();
    if (s.weights.used() || s.type == Type::bf16) throw InvalidArgument("PackedLinear::to_bf16 after first use");
    dnnl::memory rounded(dnnl::memory::desc({s.in, s.out}, dnnl::memory::data_type::bf16, {1, s.in}), cpu_engine());
    dnnl::reorder(plain, rounded).execute(thread_stream(), plain, rounded);
    thread_stream().wait();
    plain = rounded;
    s.type = Type::bf16;
  });
}

void PackedLinear::operator()(const void* x, std::int64_t rows, void* y) const {
  guarded("linear", [&] { (*state_->prepare(rows))(x, y); });
}

}  // namespace rasr::backbone::onednn
