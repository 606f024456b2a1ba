#pragma once
// The DPT's 2x bilinear upsampling (align_corners) of a batch-1 channels-last map, a band of
// output rows at a time: the head's last 3x3 convolution then reads each band as it is made and
// the full-size map (96 MiB at the released size) never exists. The arithmetic is that of
// Debian's LibTorch 1.13 channels-last CPU kernel as compiled (float scale, double source
// position, float weights, three of the four products fused with the sums), found and checked
// bit for bit against it; a LibTorch that rounds otherwise fails the DPT's check at load, and
// the DPT then upsamples the whole map with LibTorch (layers.hpp). No LibTorch here.
#include <cstdint>

namespace rasr::backbone::upsample {

// Output rows [first, first + rows) of the (2 height, 2 width, channels) upsampling of x
// ((height, width, channels)) into y ((rows, 2 width, channels)). Rows run on the calling
// thread's OpenMP threads; each row's bits do not depend on their count.
void bilinear2x_rows(const float* x, std::int64_t height, std::int64_t width, std::int64_t channels,
                     std::int64_t first, std::int64_t rows, float* y);

}  // namespace rasr::backbone::upsample
