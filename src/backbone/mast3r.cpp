// The MASt3R model on ATen: its weights loaded into the layers (layers.hpp: encoder with 2D RoPE,
// the two cross-attending decoders, DPT and local-feature heads), and the symmetric pair forward
// as batch-1 encoder and per-direction decoder calls, with encode/decode reuse. Process-wide
// settings: runtime.cpp; the stage profiler: profile.cpp.
#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include <cmath>
#include <cstring>

#include "layers.hpp"
#include "onednn.hpp"
#include "rasr/formats/checkpoint_writer.hpp"
#include "rasr/formats/value.hpp"
#include "profile.hpp"
#include "runtime.hpp"
#include "rasr/array.hpp"
#include "rasr/backbone.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone {

using namespace layers;

namespace {
thread_local const std::function<bool()>* stop_check = nullptr;
}  // namespace

void layers::check_stop(const char* where) {
  if (stop_check && *stop_check && (*stop_check)()) throw Cancelled(std::string("backbone::Mast3r::") + where + ": stopped");
}

StopScope::StopScope(std::function<bool()> should_stop) : previous_(stop_check), should_stop_(std::move(should_stop)) {
  stop_check = &should_stop_;
}
StopScope::~StopScope() { stop_check = previous_; }

// The token grid (batch 1) the load prepares: its products' weights packed into the layouts that
// grid's kernels use and, with `full`, every primitive of a forward on it, the DPT heads' too.
// nh = 0: nothing prepared (write_random_checkpoint wants the weights only).
struct Prepare {
  std::int64_t nh = 0, nw = 0;
  bool full = false;

  // Options' size (checked), or, for the weights alone, the released model's usual 512 x 384.
  static Prepare of(const Options& o, int patch_size) {
    if (o.prepare_height == 0 && o.prepare_width == 0) return {384 / 16, 512 / 16, false};
    if (o.prepare_height <= 0 || o.prepare_width <= 0 || o.prepare_height % patch_size || o.prepare_width % patch_size)
      throw InvalidArgument(fmt::format("backbone::Mast3r::load: prepare size {}x{} is not a positive multiple of the "
                                        "patch size {}", o.prepare_height, o.prepare_width, patch_size));
    return {o.prepare_height / patch_size, o.prepare_width / patch_size, true};
  }
};

struct Mast3r::Impl {
  Mast3rConfig config;
  std::string source;
  std::shared_ptr<const memory::Arena> arena;  // the packed weights' memory (the layers hold it too)
  Linear patch_embed;  // the stride-p convolution as a matmul on flattened patches: (enc_dim, 3 p p)
  std::vector<EncoderBlock> encoder;
  Norm enc_norm;
  Linear decoder_embed;
  std::vector<DecoderBlock> decoder1, decoder2;
  Norm dec_norm;
  Head head1, head2;
  // The forwards' scratch (onednn::Scratch), one set per concurrent caller, kept for the model's
  // life so that no forward maps its scratchpads and blocked copies again.
  mutable std::mutex scratch_mutex;
  mutable std::vector<std::unique_ptr<onednn::Scratch>> scratch_sets;
  class ScratchLease {
   public:
    explicit ScratchLease(const Impl& impl) : impl_(impl) {
      {
        std::lock_guard<std::mutex> lock(impl_.scratch_mutex);
        if (!impl_.scratch_sets.empty()) {
          set_ = std::move(impl_.scratch_sets.back());
          impl_.scratch_sets.pop_back();
        }
      }
      if (!set_) set_ = std::make_unique<onednn::Scratch>();
      scope_ = std::make_unique<onednn::ScratchScope>(*set_);
    }
    ~ScratchLease() {
      scope_.reset();
      std::lock_guard<std::mutex> lock(impl_.scratch_mutex);
      impl_.scratch_sets.push_back(std::move(set_));
    }
    ScratchLease(const ScratchLease&) = delete;
    ScratchLease& operator=(const ScratchLease&) = delete;

   private:
    const Impl& impl_;
    std::unique_ptr<onednn::Scratch> set_;
    std::unique_ptr<onednn::ScratchScope> scope_;
  };

  Options options;  // as loaded
  std::shared_ptr<const std::atomic<std::size_t>> plain_bytes;  // ParameterSource::releasable_bytes
  // Options::single_size: the one token grid the decoders serve once fixed (0 until then).
  bool single_size = false;
  mutable std::mutex grid_mutex;
  mutable std::int64_t fixed_nh = 0, fixed_nw = 0;

  // A decode or prepare on an nh x nw grid. With single_size the first grid is prepared and
  // becomes the only one (the plain weights other grids would need go); another throws. Forwards
  // of that grid wait here until it is prepared, so none runs while weights are let go.
  void use_grid(std::int64_t nh, std::int64_t nw, bool already_prepared = false) const {
    if (!single_size) return;
    std::lock_guard<std::mutex> lock(grid_mutex);
    if (fixed_nh == 0) {
      if (!already_prepared) prepare_grid(nh, nw, true);  // a prepared load has let them go already
      fixed_nh = nh;
      fixed_nw = nw;
    } else if (nh != fixed_nh || nw != fixed_nw) {
      const std::int64_t ps = config.patch_size;
      throw InvalidArgument(fmt::format("backbone::Mast3r: this model serves one input size (Options::single_size), "
                                        "{}x{}; asked for {}x{}", fixed_nh * ps, fixed_nw * ps, nh * ps, nw * ps));
    }
  }

  // Every preparation of a forward on an nh x nw token grid (Mast3r::prepare). `release`: each
  // head lets its plain weights go as soon as it is prepared (single_size), so that one head's
  // copies and the other's preparation are never in memory together.
  void prepare_grid(std::int64_t nh, std::int64_t nw, bool release = false) const {
    const std::int64_t tokens = nh * nw;
    patch_embed.prepare(tokens);
    for (const auto& block : encoder) block.prepare(tokens);
    decoder_embed.prepare(tokens);
    for (std::size_t i = 0; i < decoder1.size(); ++i) {
      decoder1[i].prepare(tokens);
      decoder2[i].prepare(tokens);
    }
    for (const Head* head : {&head1, &head2}) {
      head->prepare(nh, nw);
      if (release) head->release_plain(nh, nw);
    }
  }

  // In bf16 the encoder's and decoders' matmuls; norms, heads and post-processing stay fp32.
  // Each layer is rounded and packed (`grid`, see Prepare) as soon as it is read, so that the
  // plain copies never add up: the weights are in memory once, in the kernels' layouts.
  // single_size with a full grid: each head lets its plain weights go once prepared, before the
  // next is read (each head's are in an arena of their own), so that they never add up.
  void load(ParameterSource& p, const Prepare& grid = {}, bool single = false) {
    const Mast3rConfig& c = config;
    const bool bf16 = c.precision == Precision::bf16;
    const std::int64_t tokens = grid.nh * grid.nw;
    auto rounded = [bf16, tokens](auto& layer) {
      if (bf16) layer.to_bf16();
      if (tokens) layer.prepare(tokens);
    };
    // The heads' local-feature MLPs first: their plain copies (51 and 175 MiB each in fp32) are the
    // largest a load reads; read while the arena is still small, they never add to a full one.
    // Their pool buffers go once both are packed.
    const std::pair<Head*, const char*> heads[] = {{&head1, "downstream_head1"}, {&head2, "downstream_head2"}};
    for (const auto& [head, name] : heads) head->load_local(p, name, c, tokens);
    p.trim_pool();
    const std::int64_t ps = c.patch_size;
    patch_embed.set(p.get_packed("patch_embed.proj.weight", {c.enc_embed_dim, 3, ps, ps}, Init::weight).view({c.enc_embed_dim, -1}),
                    p.get("patch_embed.proj.bias", {c.enc_embed_dim}, Init::bias));
    rounded(patch_embed);
    encoder.resize(c.enc_depth);
    for (int i = 0; i < c.enc_depth; ++i) {
      encoder[i].load(p, fmt::format("enc_blocks.{}", i), c);
      rounded(encoder[i]);
    }
    enc_norm.load(p, "enc_norm", c.enc_embed_dim);
    decoder_embed.load(p, "decoder_embed", c.dec_embed_dim, c.enc_embed_dim);
    rounded(decoder_embed);
    decoder1.resize(c.dec_depth);
    decoder2.resize(c.dec_depth);
    for (int i = 0; i < c.dec_depth; ++i) {
      decoder1[i].load(p, fmt::format("dec_blocks.{}", i), c);
      rounded(decoder1[i]);
      decoder2[i].load(p, fmt::format("dec_blocks2.{}", i), c);
      rounded(decoder2[i]);
    }
    dec_norm.load(p, "dec_norm", c.dec_embed_dim);
    for (const auto& [head, name] : heads) {
      p.next_releasable_arena();
      head->load_dpt(p, name, c);
      const Dpt& dpt = head->dpt;
      if (grid.full) {
        dpt.prepare(grid.nh, grid.nw);
        if (single) dpt.release_plain(grid.nh, grid.nw);
      } else if (tokens) {
        dpt.prepare_token_products(tokens);
      }
    }
  }


  // images (B, 3, H, W) -> normalised tokens (B, N, enc_dim)
  Tensor encode(const Tensor& images, const Rope& rope) const {
    const std::int64_t b = images.size(0), ps = config.patch_size;
    const std::int64_t nh = images.size(2) / ps, nw = images.size(3) / ps;
    Tensor patches = images.view({b, 3, nh, ps, nw, ps}).permute({0, 2, 4, 1, 3, 5}).reshape({b, nh * nw, -1});
    Tensor x = patch_embed(patches).to(at::kFloat);  // the residual stream stays fp32 in bf16
    for (const auto& block : encoder) {
      check_stop("encode");
      x = block(x, rope);
    }
    return enc_norm(x);
  }

  // One head on one decoder's outputs: pts3d, conf, desc, desc_conf as (B, H, W[, C]).
  // Without `local_features` desc and desc_conf are left undefined.
  std::array<Tensor, 4> run_head(const Head& head, const std::array<Tensor, 4>& tokens, std::int64_t nh,
                                 std::int64_t nw, bool local_features) const {
    const Mast3rConfig& c = config;
    const std::int64_t b = tokens[0].size(0), ps = c.patch_size;
    Tensor fmap;
    {
      profiling::Region region("dpt");
      fmap = head.dpt(tokens, nh, nw).permute({0, 2, 3, 1});  // (B, H, W, 4)
    }
    Tensor pts3d, conf;
    {
      profiling::Region region("postprocess");
      pts3d = dense_depth(fmap.narrow(-1, 0, 3), c.depth_mode);
      conf = dense_conf(fmap.select(-1, 3), c.conf_mode);
    }
    if (!local_features) return {pts3d, conf, {}, {}};
    const std::int64_t channels = c.local_feat_dim + (c.two_confs ? 1 : 0);
    Tensor local;
    {
      profiling::Region region("local_mlp");
      // Local features: the MLP's per-patch outputs pixel-shuffled into (B, H, W, C).
      check_stop("decode");
      local = head.local(at::cat({tokens[0], tokens[3]}, -1))
                  .view({b, nh, nw, channels, ps, ps})
                  .permute({0, 1, 4, 2, 5, 3})
                  .reshape({b, nh * ps, nw * ps, channels});
    }
    profiling::Region region("postprocess");
    Tensor desc = local.narrow(-1, 0, c.local_feat_dim);
    desc = desc / desc.norm(2, {-1}, true);
    Tensor desc_conf = c.two_confs ? dense_conf(local.select(-1, c.local_feat_dim), c.desc_conf_mode) : conf.clone();
    return {pts3d, conf, desc, desc_conf};
  }

  // The per-image part of the forward, batch 1: tokens after enc_norm and their decoder_embed.
  std::pair<Tensor, Tensor> encode_one(const Tensor& image) const {
    const Mast3rConfig& c = config;
    const std::int64_t nh = image.size(2) / c.patch_size, nw = image.size(3) / c.patch_size;
    profiling::Region region("encoder");
    const Rope enc_rope(nh, nw, c.enc_embed_dim / c.enc_num_heads, c.rope_freq);
    Tensor enc = encode(image, enc_rope);
    Tensor embedded = decoder_embed(enc).to(at::kFloat);
    return {std::move(enc), std::move(embedded)};
  }

  // Direction x->y, batch 1: x through decoder 1 and head 1, y through decoder 2 and head 2,
  // each decoder layer cross-attending to the other's previous layer.
  DirectionOutputs decode_direction(const Tensor& enc_x, const Tensor& emb_x, const Tensor& enc_y,
                                    const Tensor& emb_y, std::int64_t nh, std::int64_t nw,
                                    LocalFeatures local) const {
    const Mast3rConfig& c = config;
    Tensor f1 = emb_x, f2 = emb_y;
    const auto hooks = c.dpt_hooks();
    std::array<Tensor, 4> tokens1{enc_x, {}, {}, {}}, tokens2{enc_y, {}, {}, {}};
    std::optional<profiling::Region> region(std::in_place, "decoder");
    const Rope dec_rope(nh, nw, c.dec_embed_dim / c.dec_num_heads, c.rope_freq);
    for (int layer = 1; layer <= c.dec_depth; ++layer) {
      check_stop("decode");
      Tensor next1 = decoder1[layer - 1](f1, f2, dec_rope);
      Tensor next2 = decoder2[layer - 1](f2, f1, dec_rope);
      f1 = std::move(next1);
      f2 = std::move(next2);
      if (layer == c.dec_depth) {
        f1 = dec_norm(f1);
        f2 = dec_norm(f2);
      }
      for (int h = 1; h < 4; ++h)
        if (hooks[h] == layer) {
          tokens1[h] = f1;
          tokens2[h] = f2;
        }
    }
    for (int h = 1; h < 4; ++h)
      if (hooks[h] == 0) {  // only for dec_depth < 2
        tokens1[h] = enc_x;
        tokens2[h] = enc_y;
      }
    region.reset();
    const bool with_local = local == LocalFeatures::compute;
    check_stop("decode");
    const auto r1 = run_head(head1, tokens1, nh, nw, with_local);
    check_stop("decode");
    const auto r2 = run_head(head2, tokens2, nh, nw, with_local);
    profiling::Region post("postprocess");
    DirectionOutputs out;
    out.pts3d = to_xtensor<4>(r1[0]);
    out.conf = to_xtensor<3>(r1[1]);
    out.pts3d_in_other_view = to_xtensor<4>(r2[0]);
    out.conf2 = to_xtensor<3>(r2[1]);
    if (with_local) {
      out.desc = to_xtensor<4>(r1[2]);
      out.desc_conf = to_xtensor<3>(r1[3]);
      out.desc2 = to_xtensor<4>(r2[2]);
      out.desc_conf2 = to_xtensor<3>(r2[3]);
    }
    return out;
  }
};

Mast3r::Mast3r(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Mast3r::Mast3r(Mast3r&&) noexcept = default;
Mast3r& Mast3r::operator=(Mast3r&&) noexcept = default;
Mast3r::~Mast3r() = default;

// Each public member below turns a dependency's exception (c10::Error, std::bad_alloc) into a
// rasr::DependencyError that names the member and its input (rasr/dependency_error.hpp).
Mast3r Mast3r::load(const std::filesystem::path& path, Precision precision, int dpt_winograd_tile) {
  return load(path, Options{precision, dpt_winograd_tile});
}

Mast3r Mast3r::load(const std::filesystem::path& path, const Options& options) try {
  const Precision precision = options.precision;
  const int dpt_winograd_tile = options.dpt_winograd_tile;
  detail::check_precision(precision);
  detail::check_dpt_winograd_tile(dpt_winograd_tile);
  detail::prepare_runtime();
  detail::Checkpoint ckpt = detail::open_checkpoint(path);
  auto impl = std::make_unique<Impl>();
  impl->config = detail::resolve_config(ckpt.args, *ckpt.weights, ckpt.config_origin);
  impl->config.precision = precision;
  impl->config.dpt_winograd_tile = dpt_winograd_tile;
  impl->source = ckpt.weights->origin();
  c10::InferenceMode guard;
  const Prepare grid = Prepare::of(options, impl->config.patch_size);
  // The packed weights go to the model's own arena of huge-page blocks (weight_memory.hpp).
  auto packed = std::make_shared<memory::Arena>();
  impl->arena = packed;
  memory::ArenaScope arena(std::move(packed));
  ParameterSource params(*ckpt.weights);
  params.releasable_apart = options.single_size;
  impl->load(params, grid, options.single_size);
  impl->plain_bytes = params.releasable_bytes();
  ckpt.weights->check_unchanged();
  impl->options = options;
  impl->single_size = options.single_size;
  if (grid.full) impl->use_grid(grid.nh, grid.nw, true);
  return Mast3r(std::move(impl));
} catch (...) {
  rethrow_as_error(path.string() + ": backbone::Mast3r::load");
}

std::size_t preparation_count() noexcept { return onednn::preparations(); }

void write_random_checkpoint(const std::filesystem::path& path, const Mast3rConfig& config, std::uint64_t seed) try {
  formats::Dict state;
  {
    Mast3rConfig c = config;
    c.precision = Precision::fp32;
    c.dpt_winograd_tile = 0;  // nothing to pack: only the weights are wanted
    Mast3r::Impl impl;
    impl.config = c;
    c10::InferenceMode guard;
    ParameterSource params(seed);
    params.record = [&](const std::string& name, const Tensor& t) {
      auto bytes = std::make_shared<std::vector<unsigned char>>(static_cast<std::size_t>(t.nbytes()));
      std::memcpy(bytes->data(), t.contiguous().data_ptr<float>(), bytes->size());
      const formats::Tensor tensor(formats::DType::float32, t.sizes().vec(), bytes);
      state.insert(name, formats::Value::from_tensor(tensor));
      // The reference's DPT registers each scratch.layer_rn[i] a second time as layer<i+1>_rn.
      const std::string scratch = ".scratch.layer_rn.";
      if (const auto at = name.find(scratch); at != std::string::npos) {
        const int i = name[at + scratch.size()] - '0';
        state.insert(fmt::format("{}.scratch.layer{}_rn{}", name.substr(0, at), i + 1, name.substr(at + scratch.size() + 1)),
                     formats::Value::from_tensor(tensor));
      }
    };
    impl.load(params);
  }
  const auto range = [](const RangeMode& m) {
    auto bound = [](double v) { return std::isinf(v) ? (v > 0 ? std::string("inf") : std::string("-inf")) : fmt::format("{}", v); };
    return fmt::format("('{}', {}, {})", m.kind, bound(m.vmin), bound(m.vmax));
  };
  const Mast3rConfig& c = config;
  const std::string model = fmt::format(
      "AsymmetricMASt3R(enc_depth={}, dec_depth={}, enc_embed_dim={}, dec_embed_dim={}, enc_num_heads={}, "
      "dec_num_heads={}, pos_embed='RoPE{}', patch_embed_cls='ManyAR_PatchEmbed', img_size=(512, 512), "
      "head_type='catmlp+dpt', output_mode='pts3d+desc{}', depth_mode={}, conf_mode={}, two_confs={}, "
      "desc_conf_mode={}, patch_size={})",
      c.enc_depth, c.dec_depth, c.enc_embed_dim, c.dec_embed_dim, c.enc_num_heads, c.dec_num_heads, c.rope_freq,
      c.local_feat_dim, range(c.depth_mode), range(c.conf_mode), c.two_confs ? "True" : "False",
      range(c.desc_conf_mode), c.patch_size);
  formats::Dict args;
  args.insert("model", formats::Value::from_string(model));
  formats::Dict root;
  root.insert("args", formats::Value::from_dict(std::move(args), formats::Value::Kind::argparse_namespace));
  root.insert("model", formats::Value::from_dict(std::move(state), formats::Value::Kind::ordered_dict));
  formats::save_torch_checkpoint(path, formats::Value::from_dict(std::move(root)));
} catch (...) {
  rethrow_as_error(fmt::format("{}: backbone::write_random_checkpoint", path.string()));
}

Mast3r Mast3r::random(const Mast3rConfig& config, std::uint64_t seed) try {
  detail::check_precision(config.precision);
  detail::check_dpt_winograd_tile(config.dpt_winograd_tile);
  detail::prepare_runtime();
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  impl->source = fmt::format("random weights (seed {})", seed);
  impl->options = Options{config.precision, config.dpt_winograd_tile};
  c10::InferenceMode guard;
  auto packed = std::make_shared<memory::Arena>();
  impl->arena = packed;
  memory::ArenaScope arena(std::move(packed));
  ParameterSource params(seed);
  impl->load(params, Prepare::of(Options{}, config.patch_size));
  impl->plain_bytes = params.releasable_bytes();
  return Mast3r(std::move(impl));
} catch (...) {
  rethrow_as_error(fmt::format("backbone::Mast3r::random(seed {})", seed));
}

const Mast3rConfig& Mast3r::config() const noexcept { return impl_->config; }
const std::string& Mast3r::source() const noexcept { return impl_->source; }
std::size_t Mast3r::packed_weight_bytes() const noexcept { return impl_->arena ? impl_->arena->allocated_bytes() : 0; }

std::size_t Mast3r::plain_weight_bytes() const noexcept { return impl_->plain_bytes ? impl_->plain_bytes->load() : 0; }

Options Mast3r::options() const {
  Options o = impl_->options;
  if (impl_->single_size) {
    std::lock_guard<std::mutex> lock(impl_->grid_mutex);
    o.prepare_height = static_cast<int>(impl_->fixed_nh * impl_->config.patch_size);
    o.prepare_width = static_cast<int>(impl_->fixed_nw * impl_->config.patch_size);
  }
  return o;
}

struct EncodedImage::Impl {
  const void* model = nullptr;  // the Mast3r::Impl that encoded it
  Tensor tokens, embedded;      // (1, N, enc_dim) after enc_norm; decoder_embed of it (1, N, dec_dim)
  int height = 0, width = 0;
};

EncodedImage::EncodedImage() = default;
bool EncodedImage::empty() const noexcept { return !impl_; }
int EncodedImage::height() const noexcept { return impl_ ? impl_->height : 0; }
int EncodedImage::width() const noexcept { return impl_ ? impl_->width : 0; }
std::size_t EncodedImage::bytes() const noexcept {
  if (!impl_) return 0;
  return static_cast<std::size_t>(impl_->tokens.nbytes() + impl_->embedded.nbytes());
}

void Mast3r::prepare(int height, int width) const try {
  const int ps = impl_->config.patch_size;
  if (height <= 0 || width <= 0 || height % ps || width % ps)
    throw InvalidArgument(fmt::format("backbone::Mast3r::prepare: {}x{} is not a positive multiple of the patch size {}",
                                      height, width, ps));
  c10::InferenceMode guard;
  if (impl_->single_size)
    impl_->use_grid(height / ps, width / ps);
  else
    impl_->prepare_grid(height / ps, width / ps);
} catch (...) {
  rethrow_as_error(fmt::format("backbone::Mast3r::prepare: {}x{}", height, width));
}

EncodedImage Mast3r::encode(const xt::xtensor<float, 4>& image) const try {
  c10::InferenceMode guard;
  const Impl::ScratchLease scratch(*impl_);
  const Tensor input = from_image(image, "backbone::Mast3r::encode: image", impl_->config.patch_size);
  auto impl = std::make_shared<EncodedImage::Impl>();
  impl->model = impl_.get();
  std::tie(impl->tokens, impl->embedded) = impl_->encode_one(input);
  impl->height = static_cast<int>(input.size(2));
  impl->width = static_cast<int>(input.size(3));
  EncodedImage out;
  out.impl_ = std::move(impl);
  return out;
} catch (...) {
  rethrow_as_error(fmt::format("backbone::Mast3r::encode: image {}", format_shape(image.shape())));
}

DirectionOutputs Mast3r::decode(const EncodedImage& x, const EncodedImage& y, LocalFeatures local) const try {
  if (x.empty() || y.empty()) throw InvalidArgument("backbone::Mast3r::decode: an encoded image is empty");
  if (x.impl_->model != impl_.get() || y.impl_->model != impl_.get())
    throw InvalidArgument("backbone::Mast3r::decode: an image was encoded by another model");
  if (x.height() != y.height() || x.width() != y.width())
    throw InvalidArgument(fmt::format("backbone::Mast3r::decode: images {}x{} and {}x{} differ in size; the decoders need "
                                      "equal sizes", x.height(), x.width(), y.height(), y.width()));
  c10::InferenceMode guard;
  const int ps = impl_->config.patch_size;
  impl_->use_grid(x.height() / ps, x.width() / ps);
  const Impl::ScratchLease scratch(*impl_);
  return impl_->decode_direction(x.impl_->tokens, x.impl_->embedded, y.impl_->tokens, y.impl_->embedded,
                                 x.height() / ps, x.width() / ps, local);
} catch (...) {
  rethrow_as_error(fmt::format("backbone::Mast3r::decode: images {}x{} and {}x{}", x.height(), x.width(), y.height(),
                               y.width()));
}

PairOutputs Mast3r::forward_pair(const xt::xtensor<float, 4>& image_a,
                                 const xt::xtensor<float, 4>& image_b) const try {
  {
    const int ps = impl_->config.patch_size;
    const Tensor a = from_image(image_a, "backbone::Mast3r::forward_pair: image a", ps),
                 b = from_image(image_b, "backbone::Mast3r::forward_pair: image b", ps);
    if (a.sizes() != b.sizes())
      throw InvalidArgument(fmt::format("backbone::Mast3r::forward_pair: images a {} and b {} differ in size; the symmetric "
                                        "batch needs equal sizes", format_shape(image_a.shape()), format_shape(image_b.shape())));
  }
  const EncodedImage a = encode(image_a), b = encode(image_b);
  return PairOutputs::from_directions(decode(a, b), decode(b, a));
} catch (...) {
  rethrow_as_error(fmt::format("backbone::Mast3r::forward_pair: images {} and {}", format_shape(image_a.shape()),
                               format_shape(image_b.shape())));
}

}  // namespace rasr::backbone
