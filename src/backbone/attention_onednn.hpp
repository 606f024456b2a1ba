#pragma once
// The oneDNN route of the attention driver (CPUs without rasr's AVX-512 products, and
// Products::onednn): the two products of a block of query rows as oneDNN matmul primitives,
// bound to each block's memory per call. Internal linkage, included by attention.cpp alone.
#include <cstdint>
#include <unordered_map>

#include "attention_kernels.hpp"
#include "onednn_internal.hpp"

namespace rasr::backbone::attention {
namespace {

using onednn::detail::cpu_engine;
using onednn::detail::guarded;
using onednn::detail::thread_stream;
using onednn::detail::user_scratchpad;
using dt = dnnl::memory::data_type;
using desc = dnnl::memory::desc;

// A primitive with its operands bound to memory objects whose handles move per call, and its
// own scratchpad.
struct Step {
  dnnl::primitive primitive;
  std::unordered_map<int, dnnl::memory> args;

  template <class Primitive, class PrimitiveDesc>
  void set(const PrimitiveDesc& pd, std::unordered_map<int, desc> operands) {
    primitive = Primitive(pd);
    args.clear();
    for (auto& [arg, d] : operands) args.emplace(arg, dnnl::memory(d, cpu_engine(), DNNL_MEMORY_NONE));
    args.emplace(DNNL_ARG_SCRATCHPAD, dnnl::memory(pd.scratchpad_desc(), cpu_engine()));
  }
  void bind(int arg, const void* data) { args.at(arg).set_data_handle(const_cast<void*>(data)); }
  void run() { primitive.execute(thread_stream(), args); }
};

// The two products for blocks of `rows` query rows (the softmax between them is rasr's).
struct BlockSteps {
  std::int64_t rows = 0;
  Step scores, mix;

  BlockSteps() = default;
  BlockSteps(std::int64_t rows_, const Shape& s, dt type) : rows(rows_) {
    const std::int64_t m = s.keys, hd = s.head_dim;
    const float scale = score_scale(hd);
    const desc q_block({rows, hd}, type, {hd, 1}), k_t({hd, m}, type, {1, hd}), logits({rows, m}, dt::f32, {m, 1}),
        weights({rows, m}, type, {m, 1}), values({m, hd}, type, {hd, 1}),
        out_block({rows, hd}, type, {s.heads * hd, 1});
    dnnl::primitive_attr scaled = user_scratchpad();
    scaled.set_output_scales(0, {scale});
    const dnnl::matmul::primitive_desc scores_pd(dnnl::matmul::desc(q_block, k_t, logits), scaled, cpu_engine());
    scores.set<dnnl::matmul>(
        scores_pd, {{DNNL_ARG_SRC, q_block}, {DNNL_ARG_WEIGHTS, k_t}, {DNNL_ARG_DST, logits}});
    const dnnl::matmul::primitive_desc mix_pd(dnnl::matmul::desc(weights, values, out_block), user_scratchpad(),
                                              cpu_engine());
    mix.set<dnnl::matmul>(
        mix_pd, {{DNNL_ARG_SRC, weights}, {DNNL_ARG_WEIGHTS, values}, {DNNL_ARG_DST, out_block}});
  }
};

}  // namespace
}  // namespace rasr::backbone::attention
