#pragma once
// What a caller chooses about the backbone's arithmetic (Precision, Options), apart from the
// model API of rasr/backbone.hpp, which includes it: rasr/navigator/navigator.hpp names these by
// value and so includes only this (no nlohmann-json, xtensor or LibTorch).

namespace rasr::backbone {

// Arithmetic of the encoder and decoder. fp32 (the default, and what every golden is checked
// in) runs everything in float32. bf16 (opt-in) runs the encoder's and decoders' matmuls and
// attention products in bfloat16 through oneDNN (products accumulate in fp32, results are rounded
// to bf16), as the reference's fp16 autocast did on its GPU; LayerNorm, RoPE (rounded to bf16
// once, for the product), softmax, the residual stream, the DPT and local-feature heads and all
// post-processing stay fp32. bf16 needs
// a CPU with AVX512-BF16 or AMX-BF16 (require_precision); it is never emulated.
enum class Precision { fp32, bf16 };

// What a caller chooses about the backbone's arithmetic when loading a checkpoint (the rest of
// Mast3rConfig comes from the checkpoint): one value carried whole from the tools' flags
// (--precision, --dpt-conv) through the pipeline's options to Mast3r::load.
struct Options {
  Precision precision = Precision::fp32;
  int dpt_winograd_tile = 4;  // Mast3rConfig::dpt_winograd_tile (rasr/backbone.hpp)
  // The input size (height, width; multiples of the patch size) to prepare at load: every
  // product's weights re-ordered into the layout its kernel picks for that size and its
  // primitives made, so that the first forward of that size costs what later ones do. 0: the
  // weights are still packed at load, a size's primitives are made on its first forward.
  int prepare_height = 0, prepare_width = 0;
  // true: the model serves one input size, the first it prepares (the prepare size above, else
  // the first Mast3r::prepare or decode), and then lets go of the DPT heads' plain 3x3
  // convolution weights, which only another size would need (their Winograd layouts are what
  // runs: about 100 MB of the released model). A prepare or decode of another size then throws
  // rasr::InvalidArgument naming both sizes; encode takes any size. For a camera of one
  // resolution: rasr-run, whose one goal fixes the size. The outputs are the same bits.
  bool single_size = false;
};

}  // namespace rasr::backbone
