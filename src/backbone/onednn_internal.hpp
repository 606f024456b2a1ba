#pragma once
// What onednn.cpp and winograd.cpp share: the engine, the per-thread stream, execution with a
// caller-owned scratchpad, oneDNN errors as rasr::Error, and weights kept in every layout a
// primitive asked for. Includes oneDNN; internal to rasr::backbone.
#include <oneapi/dnnl/dnnl.hpp>

#include <memory>
#include <unordered_map>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "weight_memory.hpp"

namespace rasr::backbone::onednn::detail {

dnnl::engine& cpu_engine();
// Streams are not meant to be shared between threads; a const model may serve several.
dnnl::stream& thread_stream();
// Each call brings its own scratchpad: the library's shared one is not safe when a const model
// serves several threads at once.
dnnl::primitive_attr user_scratchpad();
void execute(const dnnl::primitive& primitive, const dnnl::memory::desc& scratchpad,
             std::unordered_map<int, dnnl::memory> args);
// Memory of `desc` for a call: in the calling thread's Scratch slot where a ScratchScope holds
// one (valid until that slot's next use), else its own.
dnnl::memory scratch_memory(int slot, const dnnl::memory::desc& desc);

template <class F>
void guarded(const char* what, F&& f) {
  try {
    f();
  } catch (const dnnl::error& e) {
    throw DependencyError(fmt::format("onednn: {}: oneDNN (dnnl::error): {} (status {})", what, e.what(), static_cast<int>(e.status)));
  }
}

// One more preparation (a weight re-order into a kernel's layout, a primitive created): the
// process-wide count backbone::preparation_count() reports.
void count_preparation() noexcept;

// Weights in their plain layout until a primitive asks for a blocked one; each layout asked for
// is re-ordered once (from the plain copy, released then, or an earlier blocked one) and kept,
// in the arena current when the cache was made (memory::ArenaScope; else oneDNN's allocation).
// A layout equal to the plain one, of memory the cache owns outside any arena, is kept as it is.
// The plain memory may be the caller's (`owner` keeps it alive until the first re-order), and
// of another element type than the layouts: bf16 weights are rounded by that re-order, straight
// from the checkpoint's fp32, never held as a plain bf16 copy. Not thread-safe: callers hold
// their own lock.
class LayoutCache {
 public:
  LayoutCache() = default;
  explicit LayoutCache(dnnl::memory plain, std::shared_ptr<const void> owner = nullptr)
      : plain_(std::move(plain)), owner_(std::move(owner)), arena_(memory::current_arena()) {}
  bool used() const { return !packed_.empty(); }
  dnnl::memory& plain() { return plain_; }
  dnnl::memory in(const dnnl::memory::desc& layout) {
    for (const auto& m : packed_)
      if (m.get_desc() == layout) return m;
    if (plain_ && !owner_ && !arena_ && plain_.get_desc() == layout) {
      // The kernel takes the plain layout and the memory is this cache's own: no copy to make.
      count_preparation();
      packed_.push_back(plain_);
      plain_ = dnnl::memory();
      return packed_.back();
    }
    dnnl::memory from = plain_ ? plain_ : packed_.front();
    dnnl::memory to = arena_ ? dnnl::memory(layout, cpu_engine(), arena_->allocate(layout.get_size()))
                             : dnnl::memory(layout, cpu_engine());
    count_preparation();
    dnnl::reorder(from, to).execute(thread_stream(), from, to);
    thread_stream().wait();
    packed_.push_back(to);
    plain_ = dnnl::memory();
    owner_.reset();
    return to;
  }

 private:
  dnnl::memory plain_;
  std::shared_ptr<const void> owner_;
  std::shared_ptr<memory::Arena> arena_;  // holds the packed layouts' memory
  std::vector<dnnl::memory> packed_;
};

// A matmul primitive with its operand layouts and the weights in the layout it asked for: what a
// layer keeps per shape it has been called with.
struct PreparedMatmul {
  dnnl::matmul primitive;
  dnnl::memory::desc src, dst, scratchpad;
  dnnl::memory weights;
  dnnl::memory bias;  // empty without one

  // src (weights in `weights`' layout, format any) [+ bias] -> dst, with `attr` (user scratchpad).
  PreparedMatmul(const dnnl::memory::desc& src_desc, const dnnl::memory::desc& any_weights,
                 const dnnl::memory& bias_memory, const dnnl::memory::desc& dst_desc, const dnnl::primitive_attr& attr,
                 LayoutCache& weights_cache)
      : src(src_desc), dst(dst_desc), bias(bias_memory) {
    const dnnl::matmul::desc desc = bias ? dnnl::matmul::desc(src, any_weights, bias.get_desc(), dst)
                                         : dnnl::matmul::desc(src, any_weights, dst);
    const dnnl::matmul::primitive_desc pd(desc, attr, cpu_engine());
    count_preparation();
    scratchpad = pd.scratchpad_desc();
    weights = weights_cache.in(pd.weights_desc());
    primitive = dnnl::matmul(pd);
  }

  // dst = src x weights [+ bias], on the calling thread's stream.
  void operator()(const void* src_data, void* dst_data) const {
    std::unordered_map<int, dnnl::memory> args{
        {DNNL_ARG_SRC, dnnl::memory(src, cpu_engine(), const_cast<void*>(src_data))},
        {DNNL_ARG_WEIGHTS, weights},
        {DNNL_ARG_DST, dnnl::memory(dst, cpu_engine(), dst_data)}};
    if (bias) args.emplace(DNNL_ARG_BIAS, bias);
    execute(primitive, scratchpad, std::move(args));
  }
};

}  // namespace rasr::backbone::onednn::detail
