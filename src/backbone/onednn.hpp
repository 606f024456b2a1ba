#pragma once
// Direct oneDNN primitives for the products that LibTorch 1.13 would send to generic BLAS: fp32
// batched attention products (at::matmul loops OpenBLAS over heads at ~65 GFLOP/s on 2 cores)
// and the softmax between them. Operands are strided views of existing buffers, so attention
// reads q, k and v where the projections left them and writes its output straight in the
// token-major layout the next projection reads. No LibTorch here.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rasr::backbone::onednn {

enum class Type { f32, bf16 };

// A strided view of a plain buffer (dims and strides in elements, outermost first).
struct Operand {
  const void* data = nullptr;
  Type type = Type::f32;
  std::vector<std::int64_t> dims, strides;
};

// dst = scale * (a @ b) over the last two dims, batched over the leading ones; accumulation in
// fp32 for either type. The scale multiplies the fp32 product, as (q @ k^T) * scale does.
void matmul(const Operand& a, const Operand& b, const Operand& dst, float scale = 1.0f);

// Softmax over the last dim; src f32, dst f32 (may alias src) or bf16.
void softmax_last(const Operand& src, const Operand& dst);

// The implementation oneDNN picks for a batch-1, 3x3, stride-1, padding-1 f32 convolution of
// `in` -> `out` channels on height x width, with the Winograd or the direct algorithm: its name
// ("jit:avx2", "jit_wino_4x3:avx512_core"), or "" when oneDNN offers none for that algorithm.
std::string conv3x3_implementation(std::int64_t in, std::int64_t out, std::int64_t height, std::int64_t width,
                                   bool winograd);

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
  // Rounds the weights to bf16 (nearest even); inputs and outputs are then bf16, the bias and the
  // accumulation stay fp32. Only before the first call.
  void to_bf16();
  void operator()(const void* x, std::int64_t rows, void* y) const;

 private:
  struct State;
  std::shared_ptr<State> state_;
};

}  // namespace rasr::backbone::onednn
