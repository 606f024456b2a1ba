#pragma once
// Multi-head attention as one fused kernel: for each (image, head), RoPE on q and k, then blocks
// of query rows whose scores, softmax and product with v stay in the cache. The unfused route
// wrote every head's whole (tokens x tokens) score matrix to memory, read it back for the
// softmax, wrote the weights and read them again for the second product: at 768 tokens and 16
// heads that is 38 MB per layer and pass. On AVX-512 the two products are rasr's own
// register-blocked kernels (fp32 FMA, bf16 VDPBF16PS) over 8 query rows at a time, in L1, with
// the rows' maxima taken as the scores are stored so that the softmax is one pass; elsewhere
// they run on oneDNN's matmul over L2-sized blocks (query_block). No LibTorch here.
//
// Bits: each (image, head) runs wholly on one thread, in steps fixed by the shapes alone, so the
// result does not depend on the thread count or the batch.
#include <cstdint>

#include "onednn.hpp"
#include "rasr/backbone/probes.hpp"  // measure_attention

namespace rasr::backbone::attention {

// One operand: per image, `tokens` rows of `heads` heads of head_dim contiguous channels.
// Strides are in elements of the operand's type.
struct Heads {
  const void* data = nullptr;
  std::int64_t batch_stride = 0, token_stride = 0, head_stride = 0;
};

// 2D RoPE tables, (tokens, head_dim) fp32 each: q and k channels become
// x * cos + swap_quarters(x) * sin_signed, row by token index (CroCo's RoPE2D written as one
// product-sum per channel). Null tables: no rotation.
struct Rotary {
  const float* cos = nullptr;
  const float* sin_signed = nullptr;
  std::int64_t tokens = 0;
};

struct Shape {
  std::int64_t batch = 0, heads = 0, queries = 0, keys = 0, head_dim = 0;
};

// out (batch, queries, heads * head_dim), row-major: per image and head,
// softmax(rope(q) rope(k)^T / sqrt(head_dim)) v. q, k, v and out all of `type`: with bf16 the
// products take bf16 operands (RoPE computed in fp32, rounded once), scores and softmax are fp32
// and the weights are rounded to bf16 for the second product. Runs on the calling thread's
// OpenMP thread count. Throws rasr::InvalidArgument on a bad shape, rasr::Error from oneDNN.
// Which kernels run the two products: rasr's AVX-512 ones where the CPU has them (fp32:
// AVX-512F; bf16: AVX512-BF16) and head_dim is a multiple of 16, else oneDNN's matmul; `onednn`
// asks for oneDNN's on any CPU (tests and the bench compare the two).
enum class Products { fastest, onednn };

void attend(const Heads& q, const Heads& k, const Heads& v, const Shape& shape, const Rotary& rope, onednn::Type type,
            void* out, Products products = Products::fastest);

// The kernels Products::fastest runs for `type` and `head_dim` on this CPU: "rasr avx512",
// "rasr avx512-bf16" or "oneDNN matmul".
const char* products_kernel(onednn::Type type, std::int64_t head_dim);

// Query rows per block for `keys` keys on the oneDNN route (for tests and the bench).
std::int64_t query_block(std::int64_t keys);

}  // namespace rasr::backbone::attention
