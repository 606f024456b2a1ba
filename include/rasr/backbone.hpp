#pragma once
// The frozen MASt3R backbone (ViT encoder with 2D RoPE, two cross-attending decoders, per view a
// DPT point-map head and a local-feature MLP head) on LibTorch, CPU, behind a torch-free API.
//
//   auto model = rasr::backbone::Mast3r::load("MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth");
//   rasr::backbone::PairOutputs out = model.forward_pair(image_a, image_b);  // (1,3,H,W) each
//   out.pred1_pts3d  // xt::xtensor<float, 4> (2,H,W,3): batch 0 is direction a->b, 1 is b->a
//
// The same computation in reusable pieces, for a split where images recur across pairs:
//   rasr::backbone::EncodedImage ea = model.encode(image_a), eb = model.encode(image_b);
//   rasr::backbone::DirectionOutputs ab = model.decode(ea, eb), ba = model.decode(eb, ea);
//   PairOutputs::from_directions(ab, ba)  // bit-identical to forward_pair(image_a, image_b)
// The canonical computation is batch-1 encoder calls and batch-1 decoder + head calls per
// direction, so an image or a direction gives the same bits whether computed alone or reused.
//
// Inputs are preprocessed images, (x/255 - 0.5)/0.5 in RGB, H and W multiples of the patch size.
//
// Process-wide state: none is changed by loading or running a model. keep_freed_memory() (below)
// is the opt-in allocator tuning the tools turn on; LibTorch's own intra-op pool (OpenMP) is
// per process, and only ThreadScope's per-thread count is set for a call (see ThreadScope).
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/array.hpp"
#include "rasr/backbone/options.hpp"
#include "rasr/cpu_features.hpp"
#include "rasr/export.hpp"

namespace rasr::backbone {

// A post-processing mode as the reference spells it, e.g. ('exp', 1, inf).
struct RangeMode {
  std::string kind;  // depth: "exp", "square" or "linear"; confidences: "exp" or "sigmoid"
  double vmin = -std::numeric_limits<double>::infinity();
  double vmax = std::numeric_limits<double>::infinity();
};

// Precision (fp32, bf16) and Options, what a caller chooses at load: rasr/backbone/options.hpp.
const char* to_string(Precision precision) noexcept;
// "fp32" or "bf16"; throws rasr::InvalidArgument naming the text otherwise.
Precision parse_precision(const std::string& text);
// The names of Mast3rConfig::dpt_winograd_tile's values, as the tools' --dpt-conv spells them:
// "direct" (0), "winograd2" (2), "winograd4" (4). Both throw rasr::InvalidArgument otherwise,
// naming the value.
std::string dpt_conv_name(int tile);
int parse_dpt_conv(const std::string& text);

// The x86 features bf16 inference depends on (rasr/cpu_features.hpp, shared with the tools).
using rasr::CpuFeatures;
// Throws rasr::ConfigError when `precision` cannot run natively on `cpu` (bf16 without
// AVX512-BF16 or AMX-BF16), saying what is missing.
void require_precision(Precision precision, const CpuFeatures& cpu = CpuFeatures::detect());

// Every size of the network. load() fills it from the checkpoint's configuration (head counts,
// depths, modes) and its tensors (widths, MLP and DPT sizes).
struct RASR_API Mast3rConfig {
  int patch_size = 16;
  int enc_embed_dim = 1024, enc_depth = 24, enc_num_heads = 16, enc_mlp_dim = 4096;
  int dec_embed_dim = 768, dec_depth = 12, dec_num_heads = 12, dec_mlp_dim = 3072;
  double rope_freq = 100.0;  // "RoPE100"
  int dpt_feature_dim = 256;
  std::array<int, 4> dpt_layer_dims{96, 192, 384, 768};
  int dpt_last_dim = 128;
  int local_feat_dim = 24;      // descriptor width ("pts3d+desc24")
  int local_hidden_dim = 7168;  // 4 x (enc_embed_dim + dec_embed_dim)
  bool two_confs = true;        // a separate desc_conf channel
  RangeMode depth_mode{"exp"};
  RangeMode conf_mode{"exp", 1.0};
  RangeMode desc_conf_mode{"exp", 0.0};
  Precision precision = Precision::fp32;  // not a property of the checkpoint: chosen at load
  // How the DPT heads' 3x3 stride-1 convolutions run (in fp32 either way): Winograd F(4x4, 3x3)
  // (4, the default: 4x fewer multiplications; oneDNN's own kernel for the layers and map sizes
  // where it has one, as on AVX-512, rasr's on oneDNN matmuls elsewhere), F(2x2, 3x3) (2: 2.25x), or
  // LibTorch's direct convolution (0). Not a property of the checkpoint; outputs differ from the
  // direct convolution's by float rounding only (tests/test_backbone.cpp bounds it).
  int dpt_winograd_tile = 4;

  // The released ViT-L/16 encoder + ViT-B decoder configuration.
  static Mast3rConfig released();
  // Decoder layers the DPT head reads: 0 (the encoder output), L/2, 3L/4 and L.
  std::array<int, 4> dpt_hooks() const;
  // Multiply-add work of one symmetric pair forward at HxW, counted analytically (2 FLOPs per
  // multiply-add over every matmul and convolution), in GFLOP. `local_views`: how many of the
  // four head outputs run the local-feature MLP (4 in forward_pair, 2 on the navigation path).
  double pair_gflop(int height, int width, int local_views = 4) const;
  std::string summary() const;
};

// The architecture as a flat JSON object, one key per Mast3rConfig field but precision (range
// modes as text, "exp(1,inf)"): what `rasr-backbone --check` prints and compares.
nlohmann::json architecture_json(const Mast3rConfig& config);
// "key: expected X, found Y" for each key of `expected` (an architecture_json object, e.g. read
// from a file) that `found` does not match, plus the keys either side lacks; empty when equal.
std::vector<std::string> architecture_differences(const nlohmann::json& expected, const Mast3rConfig& found);

// Direction x->y of the symmetric forward: view1 = x through decoder 1 and head 1, view2 = y
// through decoder 2 and head 2. Shapes (1,H,W,3) for points, (1,H,W) for confidences, (1,H,W,D)
// for descriptors.
struct DirectionOutputs {
  xt::xtensor<float, 4> pts3d, desc;                 // head 1: x in its own frame
  xt::xtensor<float, 3> conf, desc_conf;
  xt::xtensor<float, 4> pts3d_in_other_view, desc2;  // head 2: y in x's frame
  xt::xtensor<float, 3> conf2, desc_conf2;
};

// skip: the local-feature MLP is not run and the desc/desc_conf arrays stay empty (size 0) (pts3d and conf
// are bit-identical to compute; the geometric heading needs only those).
enum class LocalFeatures { compute, skip };

// Encoder output of one image at one working size (tokens after enc_norm, and their
// decoder_embed projection). Immutable and cheap to copy: copies share the tensors.
class EncodedImage {
 public:
  EncodedImage();
  bool empty() const noexcept;
  int height() const noexcept;  // of the input image, pixels
  int width() const noexcept;
  std::size_t bytes() const noexcept;  // memory held by the tensors

 private:
  friend class Mast3r;
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

// Outputs of the symmetrised batch view1 = [a, b], view2 = [b, a]: batch 0 is direction a->b,
// batch 1 is b->a. Shapes: pts3d (2,H,W,3), conf and desc_conf (2,H,W), desc (2,H,W,D).
struct PairOutputs {
  xt::xtensor<float, 4> pred1_pts3d, pred1_desc;
  xt::xtensor<float, 3> pred1_conf, pred1_desc_conf;
  xt::xtensor<float, 4> pred2_pts3d_in_other_view, pred2_desc;
  xt::xtensor<float, 3> pred2_conf, pred2_desc_conf;

  // (fixture name, read-only view of the array) for each output, in a fixed order; the views
  // point into this object.
  std::vector<std::pair<std::string, ConstArrayView<float>>> named() const;

  // Batch 0 = ab, batch 1 = ba (both of one shape). Throws rasr::InvalidArgument when they differ.
  static PairOutputs from_directions(const DirectionOutputs& ab, const DirectionOutputs& ba);
};

class RASR_API Mast3r {
 public:
  // Loads a checkpoint, detecting its layout:
  //  - the original torch.save file (.pth): {'args': Namespace(model="AsymmetricMASt3R(...)"),
  //    'model': state_dict};
  //  - Hugging Face: a directory holding model.safetensors and config.json, or the
  //    .safetensors file itself with config.json beside it.
  // Throws rasr::ConfigError naming the file and key for an unusable configuration, and naming
  // the tensor (with expected and found shapes) for a missing or misshaped weight.
  // Options::precision bf16 first checks the CPU (require_precision). dpt_winograd_tile: as in
  // Mast3rConfig (0, 2 or 4; otherwise rasr::InvalidArgument).
  static Mast3r load(const std::filesystem::path& path, const Options& options = {});
  static Mast3r load(const std::filesystem::path& path, Precision precision, int dpt_winograd_tile = 4);
  // A model of `config` with random weights (benchmarks); deterministic for a given seed (the
  // fp32 weights are drawn first, then rounded for config.precision bf16).
  static Mast3r random(const Mast3rConfig& config, std::uint64_t seed = 0);

  Mast3r(Mast3r&&) noexcept;
  Mast3r& operator=(Mast3r&&) noexcept;
  ~Mast3r();

  const Mast3rConfig& config() const noexcept;
  // Where the weights came from (path), for messages.
  const std::string& source() const noexcept;
  // Bytes of the weights held in the layouts the kernels run (the model's arena): with
  // plain_weight_bytes, what the model adds to a process's memory before any input.
  std::size_t packed_weight_bytes() const noexcept;
  // Bytes of the plain copies the DPT heads' stride-1 convolutions keep for sizes not prepared
  // yet; a single_size model lets the 3x3 ones go once its size is fixed (Options::single_size).
  std::size_t plain_weight_bytes() const noexcept;
  // The options it was loaded with; for a single_size model, prepare_height/width are the size
  // it serves (0 until the first prepare or decode fixes it).
  Options options() const;
  // Makes every preparation a forward of a height x width image would make (weights re-ordered
  // into its kernels' layouts, primitives), as Options::prepare_height/width does at load, so
  // that the first forward of that size costs what later ones do; a prepared size costs
  // nothing. The Navigator calls it for each goal's size. Throws rasr::InvalidArgument for a
  // size that is not a positive multiple of the patch size, or another size than a single_size
  // model serves. Safe beside running forwards.
  void prepare(int height, int width) const;

  // Symmetric pair inference: from_directions(decode(encode(a), encode(b)),
  // decode(encode(b), encode(a))), each image encoded once. Images are (1,3,H,W), of the same
  // size. No autograd. Throws rasr::InvalidArgument for unusable shapes.
  PairOutputs forward_pair(const xt::xtensor<float, 4>& image_a, const xt::xtensor<float, 4>& image_b) const;

  // The encoder on one image, (1,3,H,W), read in place. Throws rasr::InvalidArgument for bad
  // shapes.
  EncodedImage encode(const xt::xtensor<float, 4>& image) const;
  // Direction x->y (decoders and heads, batch 1). Throws rasr::InvalidArgument when x and y are
  // empty, of different sizes, were encoded by another model, or are of another size than a
  // single_size model serves.
  DirectionOutputs decode(const EncodedImage& x, const EncodedImage& y,
                          LocalFeatures local = LocalFeatures::compute) const;

 private:
  struct Impl;
  friend void write_random_checkpoint(const std::filesystem::path&, const Mast3rConfig&, std::uint64_t);
  explicit Mast3r(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Process-wide count of the backbone's preparations so far: weight re-orders into a kernel's
// layout, Winograd weight transforms and oneDNN primitive creations. A forward of a size that
// Options::prepare_height/width prepared leaves it unchanged (what tests check).
std::size_t preparation_count() noexcept;

// For benchmarks and tests: writes a torch.save checkpoint (the original .pth layout that load
// reads) of `config`'s architecture holding Mast3r::random(config, seed)'s fp32 weights.
void write_random_checkpoint(const std::filesystem::path& path, const Mast3rConfig& config, std::uint64_t seed = 0);

// Throws rasr::ConfigError naming `origin` and every difference (architecture_differences) when
// `found` is not the `expected` architecture (architecture_json(Mast3rConfig::released()) for the
// released MASt3R). With Mast3r::load, which reads every tensor (CRC-checked in a .pth, so a
// truncated or corrupt file throws), this is what `rasr-backbone --check` and
// scripts/fetch-models.sh verify a download with.
void require_architecture(const nlohmann::json& expected, const Mast3rConfig& found, const std::string& origin);

// Opt-in, process-wide, once: tells glibc malloc to keep freed memory (mallopt M_MMAP_MAX 0,
// M_TRIM_THRESHOLD 2 GiB, M_TOP_PAD 64 MiB) so that the backbone's large activation buffers are
// reused instead of being mapped and page-faulted in again by every op (for softmax,
// upsampling and elementwise ops the first touch of fresh pages costs more than their
// arithmetic), and reserves the heap's next 1.5 GiB with MADV_HUGEPAGE (address space only:
// nothing is touched), so that the first pair's activations fault in
// 2 MiB pages where transparent huge pages are in `madvise` mode. The rasr-* tools and
// benchmarks call it first; a host program decides for itself, since it changes the whole
// process's allocator (without it, each op's buffers are mapped and faulted in on every call,
// not only the first). Does nothing when RASR_KEEP_MALLOC is set to anything but 0 (the
// environment's veto of the tools' choice). Returns true when the tuning is in effect.
bool keep_freed_memory();

// Intra-op threads used by LibTorch; n <= 0 means all CPUs this process may run on
// (rasr::available_cpus()). Process-wide: for a tool's main(); a library caller scopes its count
// with ThreadScope instead.
void set_threads(int n);
int threads();

// While alive, the calling thread's LibTorch and oneDNN work runs on n intra-op threads (n <= 0:
// rasr::available_cpus()); the destructor restores the previous counts. LibTorch and oneDNN run on OpenMP,
// whose count is per calling thread: other threads (another Navigator's calls) are not affected.
// OpenBLAS, which a few LibTorch ops still reach, has one process-wide count: it is set for the
// scope and restored after, so concurrent scopes with different counts share it (their results
// may then differ in the last bits from a lone call).
class ThreadScope {
 public:
  explicit ThreadScope(int n);
  ~ThreadScope();
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  int previous_ = 0;
  int previous_blas_ = 0;
};

// Cooperative stop of a running forward. While a StopScope is alive, encode() and decode() on
// the same thread ask `should_stop` between transformer blocks (encoder and decoder), before
// each head, between a DPT head's fusion stages and before the local-feature MLP, and throw
// backbone::Cancelled when it says yes; the latency of a stop is thus one such step. Scopes nest (the inner one is asked); an empty function never stops.
class Cancelled : public Error {
 public:
  explicit Cancelled(const std::string& what) : Error(what) {}
};
class StopScope {
 public:
  explicit StopScope(std::function<bool()> should_stop);
  ~StopScope();
  StopScope(const StopScope&) = delete;
  StopScope& operator=(const StopScope&) = delete;

 private:
  const std::function<bool()>* previous_;
  std::function<bool()> should_stop_;
};

// The code attention runs on this CPU for `config` (its head sizes and precision), for reports:
// the two products' kernels ("rasr avx512", "rasr avx512-bf16" or "oneDNN matmul"; per stack when
// the encoder's and the decoder's differ) and the softmax's exp ("avx512", "avx2" or "portable").
std::string attention_kernel(const Mast3rConfig& config);

}  // namespace rasr::backbone
