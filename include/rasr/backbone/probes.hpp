#pragma once
// The backbone's probes for benchmarks (rasr-bench-backbone) and its tests, beside the model API
// of rasr/backbone.hpp: the per-stage profile, the matmul rates, and the DPT convolutions',
// attention's and linears' shapes of a configuration timed on their own. No torch in it.
#include <cstdint>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"

namespace rasr::backbone {

// Opt-in per-stage profile of the backbone (benchmarks). While on, every encode/decode records
// the wall time of its regions, "encoder", "decoder", "dpt", "local_mlp" and "postprocess", and
// within them of each kind of op, "<region>.linear", ".attention" (the fused kernel: RoPE on q
// and k, both products and the softmax), ".conv" and ".upsample", with the FLOPs of the linears,
// products and convolutions. A region's time includes its ops; what its ops leave is LayerNorm,
// the first residual add of each block (the others ride in the products) and copies. Off (the default), each timer costs one relaxed atomic load. The table is
// process-wide: profile one caller at a time.
struct StageTime {
  std::string stage;  // "decoder" or "decoder.attention"
  double seconds = 0;
  double gflop = 0;
  std::int64_t calls = 0;
};
void set_profiling(bool on);
// The stages recorded since the last call (sorted by name), and a fresh table.
std::vector<StageTime> take_profile();

// Achieved fp32 GFLOP/s of an n x n x n matmul on the current threads (best of `repeats`): through
// torch::mm (LibTorch's BLAS) and through the oneDNN path the backbone's linears use (0 when
// LibTorch lacks MKL-DNN). The larger is the practical peak for the backbone.
struct MatmulRates {
  double blas = 0, onednn = 0;
  double best() const { return blas > onednn ? blas : onednn; }
};
MatmulRates measure_matmul_gflops(int n = 2048, int repeats = 3);
// The DPT heads' 3x3 stride-1 convolutions for a height x width image, each with the oneDNN
// implementation it would get with the Winograd algorithm ("" where oneDNN offers none on this
// CPU: Debian's oneDNN 2.6 has f32 Winograd kernels for AVX-512 only) and with the direct one.
// rasr runs these layers as its own Winograd F(m x m, 3 x 3) on oneDNN matmuls
// (Mast3rConfig::dpt_winograd_tile) wherever oneDNN's matmul runs.
struct ConvProbe {
  std::string layer;  // e.g. "layer_rn.0", "refinenet2 residual units (4 convs)"
  int in = 0, out = 0, height = 0, width = 0, count = 1;
  std::string winograd, direct;
  // Filled by measure_dpt_convolutions: best seconds of one convolution through LibTorch's direct
  // convolution and through rasr's Winograd, and max |winograd - direct| / max |direct|; the
  // same for oneDNN's own F(4x4) kernel where it has one for the layer (tile 4; else 0), which
  // the model then uses.
  double direct_seconds = 0, winograd_seconds = 0, max_relative_difference = 0;
  double onednn_seconds = 0, onednn_max_relative_difference = 0;
};
std::vector<ConvProbe> probe_dpt_convolutions(const Mast3rConfig& config, int height, int width);
// The probes, each layer also run once per repeat (after a warm-up) with random weights and input
// on the current threads, directly and by Winograd F(tile x tile, 3 x 3) (tile 2 or 4).
std::vector<ConvProbe> measure_dpt_convolutions(const Mast3rConfig& config, int height, int width, int tile = 4,
                                                int repeats = 3);
// The DPT head's 2x bilinear upsampling (align_corners), made by rasr a band of `band_rows`
// output rows at a time so that the full-size map never exists whole, against LibTorch's
// upsample_bilinear2d of the whole map: whether every bit agrees, on a random channels-last
// height x width map of `channels`. The model bands its heads' upsampling only where this holds
// for their channel count (checked at load).
bool banded_upsample_matches_libtorch(int channels, int height, int width, int band_rows);
// The attention of the model's three shapes for a height x width image (encoder self-attention,
// decoder self- and cross-attention: one image, all heads, RoPE), timed on the current threads
// with random operands by the kernels the model runs (`kernel`: rasr's AVX-512 products where the
// CPU has them, else oneDNN's matmul) and by oneDNN's matmul, with the largest output difference
// between the two. seconds are the best of `repeats` after a warm-up; GFLOP counts both products.
struct AttentionProbe {
  std::string what;  // "encoder self", "decoder self", "decoder cross"
  int heads = 0, queries = 0, keys = 0, head_dim = 0;
  double gflop = 0;
  std::string kernel;
  double seconds = 0, onednn_seconds = 0, max_abs_difference = 0;
};
std::vector<AttentionProbe> measure_attention(const Mast3rConfig& config, int height, int width,
                                              Precision precision = Precision::fp32, int repeats = 5);
// The model's linear shapes for a height x width image (rows = its tokens), each timed on the
// current threads as the model runs it (packed fp32 weights, fused GELU or residual sum):
// `hot_gflops` repeats one layer, so its weights stay in the cache; `cold_gflops` runs
// `cold_layers` layers with weights of their own (about `cold_bytes` in all, as a model's 2.4 GB
// are) once each in turn, with the same activations: what the weights' coming from memory costs.
struct LinearProbe {
  std::string what;  // e.g. "encoder fc1"
  int rows = 0, in = 0, out = 0;
  std::string post;  // "", "gelu" or "sum"
  int cold_layers = 0;
  double hot_gflops = 0, cold_gflops = 0;
};
std::vector<LinearProbe> measure_linears(const Mast3rConfig& config, int height, int width,
                                         double cold_bytes = 1e9, int repeats = 3);
// The LibTorch build configuration (BLAS, MKL-DNN, OpenMP), for benchmark reports.
std::string torch_config();

}  // namespace rasr::backbone
