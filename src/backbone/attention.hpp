#pragma once
// Multi-head attention as one fused kernel: for each (image, head), RoPE on q and k, then blocks
// of query rows whose scores, softmax and product with v stay in the cache. The unfused route
// wrote every head's whole (tokens x tokens) score matrix to memory, read it back for the
// softmax, wrote the weights and read them again for the second product: at 768 tokens and 16
// heads that is 38 MB per layer and pass. The two products run on oneDNN's matmul (fp32
// accumulation), the softmax on oneDNN's. No LibTorch here.
//
// Bits: each (image, head) runs wholly on one thread, in query-row blocks fixed by the token
// counts alone, so the result does not depend on the thread count or the batch.
#include <cstdint>

#include "onednn.hpp"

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
void attend(const Heads& q, const Heads& k, const Heads& v, const Shape& shape, const Rotary& rope, onednn::Type type,
            void* out);

// Query rows per block for `keys` keys: what the kernel uses (for tests and the bench).
std::int64_t query_block(std::int64_t keys);

}  // namespace rasr::backbone::attention
