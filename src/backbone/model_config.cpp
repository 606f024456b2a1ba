// Configuration of the MASt3R backbone: the reference's constructor arguments (from a .pth
// Namespace string or a Hugging Face config.json) plus the sizes its tensors imply. No LibTorch.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "checkpoint_source.hpp"
#include "onednn.hpp"
#include "rasr/backbone/probes.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/file_identity.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/formats/safetensors.hpp"
#include "rasr/formats/tensor.hpp"

namespace rasr::backbone {
namespace detail {
namespace {

using nlohmann::json;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Typed access to the keyword arguments with the reference defaults and key-naming errors.
struct Args {
  const json& j;
  const std::string& origin;

  [[noreturn]] void bad(const std::string& key, const std::string& what) const {
    throw ConfigError(fmt::format("{}: model configuration key '{}' {}", origin, key, what));
  }
  bool has(const std::string& key) const { return j.contains(key) && !j[key].is_null(); }
  int integer(const std::string& key, int fallback) const {
    if (!has(key)) return fallback;
    const json& v = j[key];
    if (!v.is_number_integer() || v.get<std::int64_t>() < std::numeric_limits<int>::min() ||
        v.get<std::int64_t>() > std::numeric_limits<int>::max() ||
        (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<int>::max())))
      bad(key, "must be an integer that fits in 32 bits, found " + formats::json_excerpt(v));
    return v.get<int>();
  }
  std::string string(const std::string& key, const std::string& fallback) const {
    if (!has(key)) return fallback;
    const json& v = j[key];
    if (!v.is_string()) bad(key, "must be a string, found " + formats::json_excerpt(v));
    return v.get<std::string>();
  }
  bool boolean(const std::string& key, bool fallback) const {
    if (!has(key)) return fallback;
    const json& v = j[key];
    if (!v.is_boolean()) bad(key, "must be True or False, found " + formats::json_excerpt(v));
    return v.get<bool>();
  }
  // ('exp', vmin, vmax); `present` says whether the key was given (None counts as absent).
  RangeMode range(const std::string& key, const RangeMode& fallback, bool* present = nullptr) const {
    if (present) *present = has(key);
    if (!has(key)) return fallback;
    const json& v = j[key];
    if (!v.is_array() || v.size() != 3 || !v[0].is_string() || !v[1].is_number() || !v[2].is_number())
      bad(key, "must be (mode, min, max), found " + formats::json_excerpt(v));
    return RangeMode{v[0].get<std::string>(), v[1].get<double>(), v[2].get<double>()};
  }
};

std::string read_text(const std::filesystem::path& path) {
  return formats::read_input_file(path, formats::kMaxJsonBytes, ErrorKind::config);
}

// The header through the file's map; the tensors by positional reads of their own descriptor,
// straight into the parameters: a page of the map that vanished (a file truncated while it
// loads) would raise SIGBUS, a short read is an error naming the file.
class SafetensorsSource final : public WeightSource {
 public:
  explicit SafetensorsSource(const std::filesystem::path& path)
      : file_(path), origin_(path.string()), in_(formats::open_input_file(path, ErrorKind::config)), identity_(in_, origin_) {}
  ~SafetensorsSource() override { std::fclose(in_); }
  SafetensorsSource(const SafetensorsSource&) = delete;
  SafetensorsSource& operator=(const SafetensorsSource&) = delete;
  const std::string& origin() const override { return origin_; }
  bool contains(const std::string& name) const override { return file_.contains(name); }
  std::vector<std::int64_t> shape(const std::string& name) const override {
    if (!file_.contains(name)) throw ConfigError(origin_ + ": missing tensor '" + name + "'");
    return file_.tensor(name).shape;
  }
  void read(const std::string& name, float* out) const override {
    const formats::SafetensorsTensor& t = file_.tensor(name);
    if (t.dtype == formats::DType::float32) return read_bytes(t, out);  // straight into the parameter
    if (t.dtype != formats::DType::float64 && t.dtype != formats::DType::float16 && t.dtype != formats::DType::bfloat16)
      return file_.read_float(name, out);  // its error names the dtype
    auto bytes = std::make_shared<std::vector<unsigned char>>(t.nbytes);  // one tensor, converted and dropped
    read_bytes(t, bytes->data());
    const std::vector<float> values = formats::Tensor(t.dtype, t.shape, std::move(bytes)).to_float32();
    std::memcpy(out, values.data(), values.size() * sizeof(float));
  }
  void check_unchanged() const override { identity_.require_unchanged(); }

 private:
  void read_bytes(const formats::SafetensorsTensor& t, void* out) const {
    identity_.require_unchanged();
    auto* at = static_cast<unsigned char*>(out);
    std::size_t done = 0;
    while (done < t.nbytes) {
      const ssize_t got = ::pread(fileno(in_), at + done, t.nbytes - done, static_cast<off_t>(t.file_offset + done));
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw IoError(origin_, errno, "cannot read tensor '" + t.name + "' of");
      if (got == 0) throw FormatError(fmt::format("{}: tensor '{}' ends early: the file was truncated while it was being read",
                                                  origin_, t.name));
      done += static_cast<std::size_t>(got);
    }
  }

  formats::SafetensorsFile file_;
  std::string origin_;
  std::FILE* in_;
  formats::FileIdentity identity_;
};

bool starts_with_zip_magic(const std::filesystem::path& path) {
  formats::require_regular_file(path, ErrorKind::config);
  std::ifstream in(path, std::ios::binary);
  char magic[4] = {};
  in.read(magic, 4);
  return in.gcount() == 4 && magic[0] == 'P' && magic[1] == 'K';
}

int first_dim(const WeightSource& w, const std::string& name) {
  const auto s = w.shape(name);
  if (s.empty()) throw ConfigError(w.origin() + ": tensor '" + name + "' is a scalar");
  return static_cast<int>(s[0]);
}

}  // namespace

Checkpoint open_checkpoint(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  if (!fs::exists(path)) throw ConfigError(path.string() + ": no such checkpoint file or directory");
  fs::path weights = path, config;
  if (fs::is_directory(path)) {
    weights = path / "model.safetensors";
    config = path / "config.json";
    if (!fs::exists(weights)) {
      throw ConfigError(path.string() +
                        ": directory holds no model.safetensors (expected the Hugging Face layout "
                        "model.safetensors + config.json)");
    }
  } else if (starts_with_zip_magic(path)) {
    return open_torch_checkpoint(path);
  } else {
    config = path.parent_path() / "config.json";
  }
  if (!fs::exists(config))
    throw ConfigError(weights.string() + ": safetensors weights need a config.json beside them (not found: " +
                      config.string() + ")");
  Checkpoint ckpt;
  ckpt.weights = std::make_unique<SafetensorsSource>(weights);
  ckpt.config_origin = config.string();
  ckpt.args = parse_relaxed_json(read_text(config), config.string());
  if (!ckpt.args.is_object()) throw ConfigError(config.string() + ": expected a JSON object");
  return ckpt;
}

Mast3rConfig resolve_config(const json& j, const WeightSource& w, const std::string& origin) {
  const Args args{j, origin};
  if (j.contains("__class__")) {
    if (!j["__class__"].is_string()) throw ConfigError(origin + ": model class " + formats::json_excerpt(j["__class__"]) + " is not a name");
    const std::string cls = j["__class__"].get<std::string>();
    if (cls != "AsymmetricMASt3R")
      throw ConfigError(origin + ": model class '" + cls + "' is not supported (expected AsymmetricMASt3R)");
  }
  Mast3rConfig c;
  // Reference (CroCo / DUSt3R / MASt3R) defaults where a key is absent.
  c.enc_depth = args.integer("enc_depth", 12);
  c.enc_num_heads = args.integer("enc_num_heads", 12);
  c.dec_depth = args.integer("dec_depth", 8);
  c.dec_num_heads = args.integer("dec_num_heads", 16);
  const int config_enc_dim = args.integer("enc_embed_dim", 768);
  const int config_dec_dim = args.integer("dec_embed_dim", 512);
  const int config_patch = args.integer("patch_size", 16);

  const std::string pos_embed = args.string("pos_embed", "cosine");
  if (pos_embed.rfind("RoPE", 0) != 0)
    args.bad("pos_embed", "is '" + pos_embed + "'; only RoPE<freq> (e.g. RoPE100) is supported");
  try {
    c.rope_freq = std::stod(pos_embed.substr(4));
  } catch (...) {
    args.bad("pos_embed", "has no frequency: '" + pos_embed + "'");
  }
  const std::string patch_cls = args.string("patch_embed_cls", "PatchEmbedDust3R");
  if (patch_cls != "PatchEmbedDust3R" && patch_cls != "ManyAR_PatchEmbed")
    args.bad("patch_embed_cls", "is '" + patch_cls + "' (expected PatchEmbedDust3R or ManyAR_PatchEmbed)");
  const std::string head_type = args.string("head_type", "linear");
  if (head_type != "catmlp+dpt") args.bad("head_type", "is '" + head_type + "'; only 'catmlp+dpt' is supported");
  const std::string output_mode = args.string("output_mode", "pts3d");
  if (output_mode.rfind("pts3d+desc", 0) != 0 || output_mode.size() == 10)
    args.bad("output_mode", "is '" + output_mode + "' (expected pts3d+desc<N>)");
  try {
    c.local_feat_dim = std::stoi(output_mode.substr(10));
  } catch (...) {
    args.bad("output_mode", "has no descriptor size: '" + output_mode + "'");
  }
  if (args.has("desc_mode")) {
    const json& dm = j["desc_mode"];
    const std::string mode = dm.is_string() ? dm.get<std::string>() : formats::json_excerpt(dm);
    if (mode.find("norm") == std::string::npos) args.bad("desc_mode", "is " + formats::json_excerpt(dm) + "; only 'norm' is supported");
  }
  if (args.boolean("norm_im2_in_dec", true) == false)
    args.bad("norm_im2_in_dec", "is False; only the normalised memory variant is supported");
  c.two_confs = args.boolean("two_confs", false);
  c.depth_mode = args.range("depth_mode", RangeMode{"exp", -kInf, kInf});
  bool has_conf = false;
  c.conf_mode = args.range("conf_mode", RangeMode{"exp", 1.0, kInf}, &has_conf);
  if (j.contains("conf_mode") && j["conf_mode"].is_null())
    args.bad("conf_mode", "is None; models without confidence are not supported");
  bool has_desc_conf = false;
  c.desc_conf_mode = args.range("desc_conf_mode", c.conf_mode, &has_desc_conf);
  for (const auto& [key, mode] : {std::pair<const char*, const RangeMode*>{"depth_mode", &c.depth_mode}}) {
    if (mode->kind != "exp" && mode->kind != "square" && mode->kind != "linear")
      args.bad(key, "has unknown mode '" + mode->kind + "'");
    if (mode->vmin != -kInf || mode->vmax != kInf)
      args.bad(key, "must be unbounded (-inf, inf), as the reference requires");
  }
  for (const auto& [key, mode] : {std::pair<const char*, const RangeMode*>{"conf_mode", &c.conf_mode},
                                  {"desc_conf_mode", &c.desc_conf_mode}})
    if (mode->kind != "exp" && mode->kind != "sigmoid") args.bad(key, "has unknown mode '" + mode->kind + "'");

  // Widths and head sizes are read from the tensors.
  const auto patch_shape = w.shape("patch_embed.proj.weight");
  if (patch_shape.size() != 4 || patch_shape[1] != 3 || patch_shape[2] != patch_shape[3])
    throw ConfigError(fmt::format("{}: tensor 'patch_embed.proj.weight' has shape {}, expected (dim, 3, p, p)",
                                  w.origin(), format_shape(patch_shape)));
  c.enc_embed_dim = static_cast<int>(patch_shape[0]);
  c.patch_size = static_cast<int>(patch_shape[2]);
  c.dec_embed_dim = first_dim(w, "decoder_embed.weight");
  if (args.has("enc_embed_dim") && config_enc_dim != c.enc_embed_dim)
    args.bad("enc_embed_dim", fmt::format("is {} but tensor 'patch_embed.proj.weight' has {} channels",
                                          config_enc_dim, c.enc_embed_dim));
  if (args.has("dec_embed_dim") && config_dec_dim != c.dec_embed_dim)
    args.bad("dec_embed_dim", fmt::format("is {} but tensor 'decoder_embed.weight' has {} rows", config_dec_dim,
                                          c.dec_embed_dim));
  if (args.has("patch_size") && config_patch != c.patch_size)
    args.bad("patch_size", fmt::format("is {} but tensor 'patch_embed.proj.weight' has {}x{} kernels",
                                       config_patch, c.patch_size, c.patch_size));
  if (c.enc_num_heads <= 0 || c.enc_embed_dim % c.enc_num_heads != 0 || (c.enc_embed_dim / c.enc_num_heads) % 4)
    args.bad("enc_num_heads", fmt::format("({}) must divide enc_embed_dim {} into heads of a multiple of 4 "
                                          "channels (2D RoPE)", c.enc_num_heads, c.enc_embed_dim));
  if (c.dec_num_heads <= 0 || c.dec_embed_dim % c.dec_num_heads != 0 || (c.dec_embed_dim / c.dec_num_heads) % 4)
    args.bad("dec_num_heads", fmt::format("({}) must divide dec_embed_dim {} into heads of a multiple of 4 "
                                          "channels (2D RoPE)", c.dec_num_heads, c.dec_embed_dim));
  if (c.enc_depth < 1) args.bad("enc_depth", "must be at least 1");
  if (c.dec_depth < 1) args.bad("dec_depth", "must be at least 1");
  c.enc_mlp_dim = first_dim(w, "enc_blocks.0.mlp.fc1.weight");
  c.dec_mlp_dim = first_dim(w, "dec_blocks.0.mlp.fc1.weight");
  const std::string dpt = "downstream_head1.dpt.";
  for (int i = 0; i < 4; ++i) c.dpt_layer_dims[i] = first_dim(w, fmt::format("{}act_postprocess.{}.0.weight", dpt, i));
  c.dpt_feature_dim = first_dim(w, dpt + "scratch.layer1_rn.weight");
  c.dpt_last_dim = first_dim(w, dpt + "head.2.weight");
  c.local_hidden_dim = first_dim(w, "downstream_head1.head_local_features.fc1.weight");
  return c;
}

}  // namespace detail

Mast3rConfig Mast3rConfig::released() { return Mast3rConfig{}; }

std::array<int, 4> Mast3rConfig::dpt_hooks() const {
  const int l = dec_depth;
  return {0, l * 2 / 4, l * 3 / 4, l};
}

double Mast3rConfig::pair_gflop(int height, int width, int local_views) const {
  const double nh = height / patch_size, nw = width / patch_size, n = nh * nw;
  const double ed = enc_embed_dim, dd = dec_embed_dim, F = dpt_feature_dim;
  const auto& L = dpt_layer_dims;
  double mac = 0;
  // Encoder, both images: patch embedding, blocks (linears + attention scores and mixing).
  mac += 2 * n * 3.0 * patch_size * patch_size * ed;
  mac += 2 * enc_depth * (n * (4 * ed * ed + 2 * ed * enc_mlp_dim) + 2 * n * n * ed);
  // Decoder embedding once per image; two decoders on a batch of two.
  mac += 2 * n * ed * dd;
  mac += 4 * dec_depth * (n * (8 * dd * dd + 2 * dd * dec_mlp_dim) + 4 * n * n * dd);
  // Per head and sample (2 x 2): DPT adapter and local-feature MLP.
  const double h4 = std::ceil(nh / 2), w4 = std::ceil(nw / 2), s4 = h4 * w4;
  double head = 0;
  head += n * ed * L[0] + n * L[0] * L[0] * 16;      // act 1: 1x1 + 4x4 stride-4 transpose
  head += n * dd * L[1] + n * L[1] * L[1] * 4;       // act 2: 1x1 + 2x2 transpose
  head += n * dd * L[2];                             // act 3: 1x1
  head += n * dd * L[3] + s4 * L[3] * L[3] * 9;      // act 4: 1x1 + 3x3 stride 2
  head += 9 * F * (16 * n * L[0] + 4 * n * L[1] + n * L[2] + s4 * L[3]);  // layer_rn
  const double conv3 = 9 * F * F;
  head += 2 * s4 * conv3 + 4 * s4 * F * F;           // refinenet4: one residual unit, out_conv
  head += 4 * n * conv3 + 4 * n * F * F;             // refinenet3
  head += 4 * 4 * n * conv3 + 16 * n * F * F;        // refinenet2
  head += 4 * 16 * n * conv3 + 64 * n * F * F;       // refinenet1
  const double half = F / 2;
  head += 64 * n * 9 * F * half + 256 * n * (9 * half * dpt_last_dim + dpt_last_dim * 4.0);
  const double idim = ed + dd;
  const double local = n * (idim * local_hidden_dim +
                            local_hidden_dim * (local_feat_dim + (two_confs ? 1 : 0)) * patch_size * patch_size);
  mac += 4 * head + local_views * local;
  return 2 * mac * 1e-9;
}

std::string Mast3rConfig::summary() const {
  return fmt::format(
      "MASt3R: patch {}, encoder {}d x {} blocks x {} heads (mlp {}), decoders {}d x {} blocks x {} heads "
      "(mlp {}), RoPE{}, DPT feature {} layers {}/{}/{}/{} last {}, local features {}+{} (hidden {}), "
      "depth {} conf {}({},{}) desc_conf {}({},{}), precision {}, DPT 3x3 convolutions {}",
      patch_size, enc_embed_dim, enc_depth, enc_num_heads, enc_mlp_dim, dec_embed_dim, dec_depth, dec_num_heads,
      dec_mlp_dim, rope_freq, dpt_feature_dim, dpt_layer_dims[0], dpt_layer_dims[1], dpt_layer_dims[2],
      dpt_layer_dims[3], dpt_last_dim, local_feat_dim, two_confs ? 1 : 0, local_hidden_dim, depth_mode.kind,
      conf_mode.kind, conf_mode.vmin, conf_mode.vmax, desc_conf_mode.kind, desc_conf_mode.vmin,
      desc_conf_mode.vmax, to_string(precision),
      dpt_winograd_tile ? fmt::format("Winograd F({0}x{0},3x3)", dpt_winograd_tile) : std::string("direct"));
}

nlohmann::json architecture_json(const Mast3rConfig& c) {
  auto mode = [](const RangeMode& m) { return fmt::format("{}({},{})", m.kind, m.vmin, m.vmax); };
  return {{"patch_size", c.patch_size},
          {"enc_embed_dim", c.enc_embed_dim},
          {"enc_depth", c.enc_depth},
          {"enc_num_heads", c.enc_num_heads},
          {"enc_mlp_dim", c.enc_mlp_dim},
          {"dec_embed_dim", c.dec_embed_dim},
          {"dec_depth", c.dec_depth},
          {"dec_num_heads", c.dec_num_heads},
          {"dec_mlp_dim", c.dec_mlp_dim},
          {"rope_freq", c.rope_freq},
          {"dpt_feature_dim", c.dpt_feature_dim},
          {"dpt_layer_dims", c.dpt_layer_dims},
          {"dpt_last_dim", c.dpt_last_dim},
          {"local_feat_dim", c.local_feat_dim},
          {"local_hidden_dim", c.local_hidden_dim},
          {"two_confs", c.two_confs},
          {"depth_mode", mode(c.depth_mode)},
          {"conf_mode", mode(c.conf_mode)},
          {"desc_conf_mode", mode(c.desc_conf_mode)}};
}

std::vector<std::string> architecture_differences(const nlohmann::json& expected, const Mast3rConfig& found) {
  if (!expected.is_object()) return {"expected architecture is not a JSON object: " + formats::json_excerpt(expected)};
  const nlohmann::json actual = architecture_json(found);
  std::vector<std::string> out;
  for (const auto& [key, value] : actual.items()) {
    if (!expected.contains(key))
      out.push_back(fmt::format("{}: missing from the expected architecture (found {})", key, formats::json_excerpt(value)));
    else if (expected[key] != value)
      out.push_back(fmt::format("{}: expected {}, found {}", key, formats::json_excerpt(expected[key]), formats::json_excerpt(value)));
  }
  for (const auto& [key, value] : expected.items())
    if (!actual.contains(key)) out.push_back(fmt::format("{}: not an architecture key (expected {})", key, formats::json_excerpt(value)));
  return out;
}

void require_architecture(const nlohmann::json& expected, const Mast3rConfig& found, const std::string& origin) {
  const std::vector<std::string> differences = architecture_differences(expected, found);
  if (!differences.empty())
    throw ConfigError(fmt::format("{}: not the expected MASt3R architecture: {}", origin, fmt::join(differences, "; ")));
}

std::vector<std::pair<std::string, ConstArrayView<float>>> PairOutputs::named() const {
  auto view = [](const auto& array) { return const_view(array, "PairOutputs"); };
  return {{"pred1_pts3d", view(pred1_pts3d)},
          {"pred1_conf", view(pred1_conf)},
          {"pred1_desc", view(pred1_desc)},
          {"pred1_desc_conf", view(pred1_desc_conf)},
          {"pred2_pts3d_in_other_view", view(pred2_pts3d_in_other_view)},
          {"pred2_conf", view(pred2_conf)},
          {"pred2_desc", view(pred2_desc)},
          {"pred2_desc_conf", view(pred2_desc_conf)}};
}

namespace {

// Stacks two batch-1 arrays of one shape into a batch of 2. A copy: the pair's outputs are one
// contiguous (2, ...) array each, as the reference's are.
template <std::size_t N>
xt::xtensor<float, N> stack_batches(const xt::xtensor<float, N>& first, const xt::xtensor<float, N>& second,
                                    const char* name) {
  if (first.shape() != second.shape() || first.shape()[0] != 1)
    throw InvalidArgument(fmt::format("backbone::PairOutputs::from_directions: {} has shapes {} and {}, expected one "
                                      "batch-1 shape", name, format_shape(first.shape()), format_shape(second.shape())));
  auto shape = first.shape();
  shape[0] = 2;
  auto out = xt::xtensor<float, N>::from_shape(shape);
  std::copy_n(second.data(), second.size(), std::copy_n(first.data(), first.size(), out.data()));
  return out;
}

}  // namespace

PairOutputs PairOutputs::from_directions(const DirectionOutputs& ab, const DirectionOutputs& ba) {
  PairOutputs out;
  out.pred1_pts3d = stack_batches(ab.pts3d, ba.pts3d, "pts3d");
  out.pred1_conf = stack_batches(ab.conf, ba.conf, "conf");
  out.pred2_pts3d_in_other_view = stack_batches(ab.pts3d_in_other_view, ba.pts3d_in_other_view,
                                                "pts3d_in_other_view");
  out.pred2_conf = stack_batches(ab.conf2, ba.conf2, "conf2");
  // Directions decoded with LocalFeatures::skip carry no descriptors; neither does the pair.
  if (ab.desc.size() || ba.desc.size()) {
    out.pred1_desc = stack_batches(ab.desc, ba.desc, "desc");
    out.pred1_desc_conf = stack_batches(ab.desc_conf, ba.desc_conf, "desc_conf");
    out.pred2_desc = stack_batches(ab.desc2, ba.desc2, "desc2");
    out.pred2_desc_conf = stack_batches(ab.desc_conf2, ba.desc_conf2, "desc_conf2");
  }
  return out;
}

std::vector<ConvProbe> probe_dpt_convolutions(const Mast3rConfig& config, int height, int width) try {
  const int ps = config.patch_size;
  if (height <= 0 || width <= 0 || height % ps || width % ps)
    throw InvalidArgument(fmt::format("backbone::probe_dpt_convolutions: {}x{} is not a positive multiple of the patch size {}",
                                      height, width, ps));
  const int nh = height / ps, nw = width / ps, F = config.dpt_feature_dim;
  const auto& L = config.dpt_layer_dims;
  // The maps Dpt::operator() convolves: act 1-4 at 4x, 2x, 1x and half the token grid (a
  // stride-2 3x3 with padding 1 rounds up), the fusion path up to 8x, head.2 at the image size.
  const int hs[4] = {4 * nh, 2 * nh, nh, (nh + 1) / 2}, ws[4] = {4 * nw, 2 * nw, nw, (nw + 1) / 2};
  std::vector<ConvProbe> out;
  for (int i = 0; i < 4; ++i) out.push_back({fmt::format("layer_rn.{}", i), L[i], F, hs[i], ws[i], 1, "", ""});
  for (int i = 3; i >= 0; --i) {
    const int convs = i == 3 ? 2 : 4;  // refinenet4 has no skip input, so one residual unit
    out.push_back({fmt::format("refinenet{} residual units", i + 1), F, F, hs[i], ws[i], convs, "", ""});
  }
  out.push_back({"head.0", F, F / 2, 8 * nh, 8 * nw, 1, "", ""});
  out.push_back({"head.2", F / 2, config.dpt_last_dim, height, width, 1, "", ""});
  for (auto& c : out) {
    c.winograd = onednn::conv3x3_implementation(c.in, c.out, c.height, c.width, true);
    c.direct = onednn::conv3x3_implementation(c.in, c.out, c.height, c.width, false);
  }
  return out;
} catch (...) {  // oneDNN's dnnl::error, std::bad_alloc
  rethrow_as_error(fmt::format("backbone::probe_dpt_convolutions: {}x{}", height, width));
}

}  // namespace rasr::backbone
