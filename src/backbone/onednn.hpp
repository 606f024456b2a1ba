#pragma once
// Direct oneDNN primitives for the products that LibTorch 1.13 would send to generic BLAS or
// re-order on every call: the linears with weights packed once, and the convolution query the
// bench reports. Attention's products are in attention.hpp, the Winograd ones in winograd.hpp.
// No LibTorch here.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "weight_memory.hpp"

namespace rasr::backbone::onednn {

enum class Type { f32, bf16 };

// Preparations made so far in this process (weight re-orders, primitives; see
// backbone::preparation_count).
std::size_t preparations() noexcept;
namespace detail {
void count_preparation() noexcept;  // one more of them
}  // namespace detail

// The implementation oneDNN picks for a batch-1, 3x3, stride-1, padding-1 f32 convolution of
// `in` -> `out` channels on height x width, with the Winograd or the direct algorithm: its name
// ("jit:avx2", "jit_wino_4x3:avx512_core"), or "" when oneDNN offers none for that algorithm.
std::string conv3x3_implementation(std::int64_t in, std::int64_t out, std::int64_t height, std::int64_t width,
                                   bool winograd);

// Buffers for the primitives' scratchpads and the Winograd convolution's blocked copies, reused
// call after call by the thread that holds them in a ScratchScope, instead of each call
// allocating its own: with glibc's defaults each call would map and fault its 10-50 MB in
// again, and with the tools' kept heap (keep_freed_memory) those pieces split the free heap so
// that later large maps no longer fit (the heap grew 200 MB past its live peak). Each buffer
// grows to its largest request; its memory is mapped apart from the heap (memory::Block). One
// thread at a time.
class Scratch {
 public:
  static constexpr int kSlots = 3;  // the scratchpad, a blocked input, a blocked output
  void* get(int slot, std::size_t bytes);
  std::size_t bytes() const noexcept;  // mapped now

 private:
  memory::Block blocks_[kSlots];
};

// While alive, the calling thread's primitive calls take their scratch from `scratch`; inside
// another scope (a forward within a forward), the outer one's stays in use.
class ScratchScope {
 public:
  explicit ScratchScope(Scratch& scratch);
  ~ScratchScope();
  ScratchScope(const ScratchScope&) = delete;
  ScratchScope& operator=(const ScratchScope&) = delete;

 private:
  bool installed_ = false;
};

// A 3x3, stride-1, padding-1 fp32 convolution by oneDNN's own Winograd F(4x4, 3x3) kernel, on
// channels-last (NHWC) input and output: Debian's oneDNN 2.6 has it for AVX-512
// (jit_wino_4x3:avx512_core) and measured 1.3-1.7x faster there than rasr's Winograd on
// oneDNN matmuls, its own blocked-layout re-orders included. Where oneDNN has no Winograd for a
// layer and image size, available() is false and the caller convolves otherwise. The weights are
// re-ordered once per layout a shape asks for. A const object may be called from several threads.
// Memory: oneDNN's kernel transforms a whole map at once (its blocked copies and scratchpad are
// 6-7x the output: 630 MB for the released DPT's last 384x512 layer), so a batch-1 map whose call
// would need more than `band_bytes` runs as bands of output rows, each reading its neighbours'
// edge rows and starting on a whole tile: the same bits, a band's memory.
class WinogradConv3x3 {
 public:
  static constexpr std::size_t kBandBytes = std::size_t(40) << 20;
  WinogradConv3x3() = default;
  // weight: (out, in, 3, 3) row-major fp32 (PyTorch's layout); bias: `out` values or nullptr.
  // band_bytes 0: every map at once. With an `owner`, the weights are read in place (owner keeps
  // them alive until they are re-ordered) instead of copied.
  WinogradConv3x3(const float* weight, const float* bias, std::int64_t out, std::int64_t in,
                  std::size_t band_bytes = kBandBytes, std::shared_ptr<const void> owner = nullptr);
  bool empty() const noexcept { return !state_; }
  // Whether oneDNN offers its Winograd F(4x4) kernel for this layer on batch x height x width.
  bool available(std::int64_t batch, std::int64_t height, std::int64_t width) const;
  // y = conv(x) + bias [+ residual] [then ReLU], x (batch, height, width, in), y and residual
  // (batch, height, width, out); residual may be nullptr. Only where available().
  void operator()(const float* x, std::int64_t batch, std::int64_t height, std::int64_t width, float* y,
                  const float* residual, bool relu) const;
  // The implementation oneDNN picked for that shape ("jit_wino_4x3:avx512_core"), or "".
  std::string implementation(std::int64_t batch, std::int64_t height, std::int64_t width) const;
  // How many bands a call on that shape runs as (1: the whole map or a batch; 0: not available()).
  std::size_t bands(std::int64_t batch, std::int64_t height, std::int64_t width) const;
  // A band of a batch-1 call: output rows [row, row + rows), made from input rows
  // [input_row, input_row + input_rows) (its neighbours' edge rows included).
  struct Band {
    std::int64_t row = 0, rows = 0, input_row = 0, input_rows = 0;
  };
  // The bands of a batch-1 call on height x width, in order; one {0, height, 0, height} when the
  // map runs whole, none where not available(). band() computes one of them alone, so a caller
  // can make each band's input and consume its output before the next (the DPT's last layers).
  std::vector<Band> band_rows(std::int64_t height, std::int64_t width) const;
  // Output rows of band `index` into y_rows ((rows, width, out)) from x_rows, that band's input
  // rows ((input_rows, width, in): the whole map's from input_row on).
  void band(const float* x_rows, std::int64_t height, std::int64_t width, std::size_t index, float* y_rows,
            bool relu) const;

 private:
  struct State;
  std::shared_ptr<State> state_;
};

// y = x W^T + b for row-major x (rows, in) and y (rows, out) of one type. W is packed on first use
// into the blocked layout oneDNN's matmul picks for that row count and kept packed, so calls do
// not re-order the weights (LibTorch's convolution and linear paths re-order them every call).
// A const object may be called from several threads.
class PackedLinear {
 public:
  PackedLinear() = default;
  // weight: (out, in) row-major fp32, copied; bias: `out` values or nullptr. With `gelu` the
  // exact (erf) GELU is applied to the fp32 result inside the product, saving a pass over it.
  PackedLinear(const float* weight, const float* bias, std::int64_t out, std::int64_t in, bool gelu = false);
  // The same without the copy: `weight` is read where it lies, and `owner`, which keeps it
  // alive, is let go once the weights are packed (prepare or the first call).
  PackedLinear(const float* weight, std::shared_ptr<const void> owner, const float* bias, std::int64_t out,
               std::int64_t in, bool gelu = false);
  // Rounds the weights to bf16 (nearest even) when they are packed; inputs and outputs are then
  // bf16, the bias and the accumulation stay fp32. Only before the first call.
  void to_bf16();
  // Packs the weights (releasing the plain copy) and makes the primitives for `rows`, the plain
  // and, without `gelu`, the accumulating product: what the first call of that row count would do.
  void prepare(std::int64_t rows) const;
  void operator()(const void* x, std::int64_t rows, void* y) const;
  // y += x W^T + b, y (rows, out) fp32 whatever the operands' type: a residual add inside the
  // product (oneDNN's sum post-op) instead of a pass of its own. Not with `gelu`.
  void accumulate(const void* x, std::int64_t rows, float* y) const;

 private:
  struct State;
  std::shared_ptr<State> state_;
};

}  // namespace rasr::backbone::onednn
