#pragma once
// 3x3, stride-1, padding-1 fp32 convolutions by Winograd's minimal filtering F(m x m, 3 x 3) on
// oneDNN batched matmuls: each output tile of m x m pixels is computed from an (m+2) x (m+2)
// input patch with (m+2)^2 products per channel pair instead of 9 m^2, so F(4x4, 3x3) makes 4x
// fewer multiplications than the direct convolution, F(2x2, 3x3) 2.25x. The work per layer is
// three steps over chunks of tiles: the input transform (B^T d B, with an optional ReLU on the
// input), (m+2)^2 matmuls of (tiles x in) by (in x out) with the transformed weights packed once,
// and the output transform (A^T M A) with the bias, an optional residual and an optional ReLU
// fused in. Debian's oneDNN 2.6 offers its own Winograd only on AVX-512; this runs wherever its
// matmul does. No LibTorch here.
//
// Bits: each image is cut into chunks of tiles fixed by the image's size alone, and each chunk
// runs on one thread (products included), so the result does not depend on the thread count, on
// the batch an image is in, or on what else is in that batch.
#include <cstdint>
#include <memory>

namespace rasr::backbone::winograd {

// What the output transform applies after the bias, in this order: + residual, then ReLU.
struct Epilogue {
  const float* residual = nullptr;  // the output's layout and shape
  bool relu = false;
};

class Conv3x3 {
 public:
  Conv3x3() = default;
  // weight: (out, in, 3, 3) row-major fp32, as PyTorch stores it (a cross-correlation); bias:
  // `out` values or nullptr. tile: the output tile size m, 2 or 4. Throws rasr::InvalidArgument
  // otherwise.
  Conv3x3(const float* weight, const float* bias, std::int64_t out, std::int64_t in, int tile);

  bool empty() const noexcept { return !state_; }
  std::int64_t in() const noexcept;
  std::int64_t out() const noexcept;
  int tile() const noexcept;

  // x: (batch, height, width, in) and y: (batch, height, width, out), channels-last fp32, zero
  // padding of 1 around each image. `relu_input` applies max(x, 0) as the input is read. Runs on
  // the calling thread's OpenMP thread count. A const object may be called from several threads.
  void operator()(const float* x, std::int64_t batch, std::int64_t height, std::int64_t width, float* y,
                  bool relu_input = false, const Epilogue& epilogue = {}) const;
  // The products' weights and primitives for height x width, as the first call of it makes them.
  void prepare(std::int64_t height, std::int64_t width) const;

 private:
  struct State;
  std::shared_ptr<State> state_;
};

}  // namespace rasr::backbone::winograd
