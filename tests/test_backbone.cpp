#include <catch2/catch.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>
#include <chrono>
#include <cstring>
#include <thread>

#include <xtensor/xbuilder.hpp>
#include <xtensor/xmanipulation.hpp>
#include <xtensor/xmath.hpp>
#include <xtensor/xreducer.hpp>
#include <xtensor/xview.hpp>

#include "../src/backbone/checkpoint_source.hpp"  // white-box: the checkpoint argument parser
#include "rasr/backbone.hpp"
#include "rasr/backbone/probes.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/formats/safetensors.hpp"
#include "rasr/io/config.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::backbone::Mast3r;
using rasr::backbone::PairOutputs;

namespace {

const fs::path kData = fs::path(RASR_TEST_DATA) / "mast3r";

using Shape = std::vector<std::size_t>;
template <class A>
Shape shape_of(const A& a) {
  return Shape(a.shape().begin(), a.shape().end());
}
template <class A>
std::vector<float> values(const A& a) {
  return std::vector<float>(a.data(), a.data() + a.size());
}
// A zero image of `shape`.
xt::xtensor<float, 4> image(const std::array<std::size_t, 4>& shape) { return xt::zeros<float>(shape); }

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_backbone_" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// Largest |got - expected| over the elements whose expected value is finite.
template <class A, class B>
double max_abs_error(const A& got, const B& expected, std::size_t* compared) {
  REQUIRE(shape_of(got) == shape_of(expected));
  double worst = 0;
  *compared = 0;
  const float *g = got.data(), *x = expected.data();
  for (std::size_t i = 0; i < expected.size(); ++i) {
    if (!std::isfinite(x[i])) continue;
    ++*compared;
    const double e = std::abs(static_cast<double>(g[i]) - x[i]);
    if (!(e <= worst)) worst = std::isnan(e) ? INFINITY : e;
  }
  return worst;
}

void require_matches_reference(const PairOutputs& out) {
  for (const auto& [name, array] : out.named()) {
    INFO(name);
    const auto expected = rasr::formats::read_npy_float(kData / (name + ".npy"));
    std::size_t compared = 0;
    const double err = max_abs_error(array, expected, &compared);
    CHECK(compared > expected.size() / 2);
    CHECK(err <= 1e-4);  // the bound
    // This build agrees to ~1.5e-6; the tighter bound catches subtle slips (a LayerNorm eps of
    // 1e-5 instead of the reference's 1e-6 moves outputs by ~2e-5).
    CHECK(err <= 1e-5);
  }
}

// A copy of the fixture's Hugging Face layout with `edit` applied to its tensors.
template <class Edit>
fs::path edited_checkpoint(const std::string& name, Edit edit) {
  const fs::path dir = temp_dir(name);
  const rasr::formats::SafetensorsFile source(kData / "model.safetensors");
  std::vector<rasr::formats::SafetensorsEntry> tensors;
  for (const std::string& tensor : source.names()) {
    const auto& t = source.tensor(tensor);
    rasr::formats::SafetensorsEntry e{tensor, t.dtype, t.shape, std::vector<std::byte>(t.data, t.data + t.nbytes)};
    if (edit(e)) tensors.push_back(std::move(e));
  }
  rasr::formats::write_safetensors(dir / "model.safetensors", tensors);
  fs::copy_file(kData / "config.json", dir / "config.json");
  return dir;
}

std::string load_error(const fs::path& path) {
  try {
    Mast3r::load(path);
  } catch (const rasr::ConfigError& e) {
    return e.what();
  }
  return "no ConfigError";
}

}  // namespace

TEST_CASE("backbone: both checkpoint layouts load, every size read from the checkpoint") {
  rasr::backbone::set_threads(2);
  for (const fs::path& path : {kData / "model.pth", kData / "model.safetensors", kData}) {
    INFO(path.string());
    const Mast3r model = Mast3r::load(path);
    const auto& c = model.config();
    CHECK(c.patch_size == 16);
    CHECK(c.enc_embed_dim == 32);
    CHECK(c.enc_depth == 2);
    CHECK(c.enc_num_heads == 2);
    CHECK(c.enc_mlp_dim == 128);
    CHECK(c.dec_embed_dim == 16);
    CHECK(c.dec_depth == 10);
    CHECK(c.dec_num_heads == 2);
    CHECK(c.dec_mlp_dim == 64);
    CHECK(c.rope_freq == 100.0);
    CHECK(c.dpt_feature_dim == 32);
    CHECK(c.dpt_layer_dims == std::array<int, 4>{16, 32, 64, 128});
    CHECK(c.dpt_last_dim == 16);
    CHECK(c.local_feat_dim == 24);
    CHECK(c.local_hidden_dim == 192);
    CHECK(c.two_confs);
    CHECK(c.depth_mode.kind == "exp");
    CHECK(std::isinf(c.depth_mode.vmin));
    CHECK(c.depth_mode.vmin < 0);
    CHECK(c.conf_mode.vmin == 1.0);
    CHECK(std::isinf(c.conf_mode.vmax));
    CHECK(c.desc_conf_mode.vmin == 0.0);
    CHECK(c.dpt_hooks() == std::array<int, 4>{0, 5, 7, 10});
  }
}

TEST_CASE("backbone: the architecture check names every difference, and passes the same model") {
  const auto fixture = Mast3r::load(kData / "model.pth").config();
  const auto released = rasr::backbone::Mast3rConfig::released();
  const nlohmann::json expected = rasr::backbone::architecture_json(released);
  CHECK(rasr::backbone::architecture_differences(expected, released).empty());
  CHECK(expected["conf_mode"] == "exp(1,inf)");
  CHECK(expected["dpt_layer_dims"] == nlohmann::json::array({96, 192, 384, 768}));
  // The fixture differs from the released model in 12 of its 19 keys, each named with both values.
  const auto differences = rasr::backbone::architecture_differences(expected, fixture);
  CHECK(differences.size() == 12);
  CHECK(std::count(differences.begin(), differences.end(), "enc_embed_dim: expected 1024, found 32") == 1);
  CHECK(std::count(differences.begin(), differences.end(), "dec_depth: expected 12, found 10") == 1);
  CHECK_THROWS_WITH(rasr::backbone::require_architecture(expected, fixture, "f.pth"),
                    Catch::Contains("f.pth: not the expected MASt3R architecture: ") &&
                        Catch::Contains("enc_depth: expected 24, found 2"));
  // The fixture's own architecture file accepts it; a key short or extra is named.
  const nlohmann::json own = rasr::io::read_json_file(kData / "architecture.json");
  CHECK_NOTHROW(rasr::backbone::require_architecture(own, fixture, "f.pth"));
  nlohmann::json edited = own;
  edited.erase("two_confs");
  edited["img_size"] = 512;
  CHECK(rasr::backbone::architecture_differences(edited, fixture) ==
        std::vector<std::string>{"two_confs: missing from the expected architecture (found true)",
                                 "img_size: not an architecture key (expected 512)"});
}

TEST_CASE("backbone: the symmetric forward reproduces the reference outputs") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  for (const fs::path& path : {kData / "model.pth", kData / "model.safetensors"}) {
    INFO(path.string());
    const Mast3r model = Mast3r::load(path);
    const PairOutputs out = model.forward_pair(a, b);
    CHECK(shape_of(out.pred1_pts3d) == Shape{2, 96, 128, 3});
    CHECK(shape_of(out.pred1_desc) == Shape{2, 96, 128, 24});
    CHECK(shape_of(out.pred2_desc_conf) == Shape{2, 96, 128});
    require_matches_reference(out);
  }
}

TEST_CASE("backbone: the DPT's convolutions by Winograd F(4x4), F(2x2) or directly all give the reference outputs") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  CHECK(rasr::backbone::Mast3rConfig().dpt_winograd_tile == 4);  // the default
  const std::map<int, std::string> names{{0, "direct"}, {2, "Winograd F(2x2,3x3)"}, {4, "Winograd F(4x4,3x3)"}};
  std::map<int, PairOutputs> outputs;
  for (const auto& [tile, name] : names) {
    INFO("dpt_winograd_tile " << tile);
    const Mast3r model = Mast3r::load(kData / "model.pth", rasr::backbone::Precision::fp32, tile);
    CHECK_THAT(model.config().summary(), Catch::EndsWith("DPT 3x3 convolutions " + name));
    outputs[tile] = model.forward_pair(a, b);
    require_matches_reference(outputs[tile]);
  }
  // Winograd really ran: its rounding differs from the direct convolution's.
  std::size_t compared = 0;
  CHECK(max_abs_error(outputs[4].pred1_pts3d, outputs[0].pred1_pts3d, &compared) > 0);
  CHECK_THROWS_AS(Mast3r::load(kData / "model.pth", rasr::backbone::Precision::fp32, 3), rasr::InvalidArgument);
  auto config = rasr::backbone::Mast3rConfig::released();
  config.dpt_winograd_tile = -1;
  CHECK_THROWS_AS(Mast3r::random(config), rasr::InvalidArgument);
}

TEST_CASE("backbone: each DPT 3x3 layer by Winograd against LibTorch's direct convolution") {
  rasr::backbone::set_threads(2);
  // The released layer shapes at a 96x128 image (a quarter of the navigation size in each axis).
  const auto config = rasr::backbone::Mast3rConfig::released();
  for (int tile : {2, 4}) {
    const auto layers = rasr::backbone::measure_dpt_convolutions(config, 96, 128, tile, 1);
    REQUIRE(layers.size() == 10);
    for (const auto& c : layers) {
      INFO("tile " << tile << ", " << c.layer);
      CHECK(c.direct_seconds > 0);
      CHECK(c.winograd_seconds > 0);
      // As tests/test_backbone_winograd.cpp bounds it against a double-precision convolution.
      CHECK(c.max_relative_difference <= (tile == 2 ? 5e-6 : 2e-5));
      CHECK(c.max_relative_difference > 0);
    }
  }
  CHECK_THROWS_AS(rasr::backbone::measure_dpt_convolutions(config, 96, 128, 0), rasr::InvalidArgument);
}

TEST_CASE("backbone: the attention probe compares rasr's kernels with oneDNN's, the linear probe hot with cold") {
  rasr::backbone::set_threads(2);
  auto config = rasr::backbone::Mast3rConfig::released();
  const auto attention = rasr::backbone::measure_attention(config, 96, 128, rasr::backbone::Precision::fp32, 1);
  REQUIRE(attention.size() == 3);
  for (const auto& p : attention) {
    INFO(p.what << ": " << p.kernel);
    CHECK(p.queries == 48);
    CHECK(p.keys == 48);
    CHECK(p.head_dim == 64);
    CHECK(p.gflop == Approx(4.0 * 48 * 48 * p.heads * 64 * 1e-9));
    CHECK(p.seconds > 0);
    CHECK(p.onednn_seconds > 0);
    CHECK(p.max_abs_difference < 1e-5);  // both are fp32 attention of the same operands
  }
  // Small layers: the probe's shapes follow the configuration.
  config.enc_embed_dim = 64;
  config.enc_mlp_dim = 128;
  config.dec_embed_dim = 32;
  config.dec_mlp_dim = 96;
  config.local_hidden_dim = 160;
  const auto linears = rasr::backbone::measure_linears(config, 96, 128, 1e5, 1);
  REQUIRE(linears.size() == 10);
  CHECK(linears[2].what == "encoder fc1");
  CHECK(linears[2].in == 64);
  CHECK(linears[2].out == 128);
  CHECK(linears[2].post == "gelu");
  CHECK(linears[3].post == "sum");
  CHECK(linears[9].out == (24 + 1) * 16 * 16);
  for (const auto& p : linears) {
    INFO(p.what);
    CHECK(p.rows == 48);
    CHECK(p.cold_layers >= 2);
    CHECK(p.hot_gflops > 0);
    CHECK(p.cold_gflops > 0);
  }
}

// The elements of batch k of a batch-2 array.
template <class A>
std::vector<float> batch(const A& x, int k) {
  const std::size_t n = x.size() / 2;
  return std::vector<float>(x.data() + k * n, x.data() + (k + 1) * n);
}

TEST_CASE("backbone: swapping the images swaps the two directions, bit for bit") {
  rasr::backbone::set_threads(2);
  const Mast3r model = Mast3r::load(kData);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const PairOutputs ab = model.forward_pair(a, b), ba = model.forward_pair(b, a);
  const auto named_ab = ab.named(), named_ba = ba.named();
  for (std::size_t k = 0; k < named_ab.size(); ++k) {
    INFO(named_ab[k].first);
    const auto& x = named_ab[k].second;
    const auto& y = named_ba[k].second;
    REQUIRE(shape_of(x) == shape_of(y));
    CHECK(batch(x, 0) == batch(y, 1));
    CHECK(batch(x, 1) == batch(y, 0));
  }
}

TEST_CASE("backbone: the pair forward is its batch-1 pieces, bit for bit, however they are reused") {
  rasr::backbone::set_threads(2);
  const Mast3r model = Mast3r::load(kData);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  // Encode in another order and decode an unrelated direction in between, as a cache would.
  const rasr::backbone::EncodedImage eb = model.encode(b);
  const rasr::backbone::DirectionOutputs bb = model.decode(eb, eb);
  const rasr::backbone::EncodedImage ea = model.encode(a);
  CHECK(ea.height() == 96);
  CHECK(ea.width() == 128);
  CHECK(ea.bytes() == 6 * 8 * (32 + 16) * sizeof(float));  // 48 tokens of 32 + 16 channels
  const rasr::backbone::DirectionOutputs ba = model.decode(eb, ea), ab = model.decode(ea, eb);
  const PairOutputs pieces = PairOutputs::from_directions(ab, ba);
  const PairOutputs whole = model.forward_pair(a, b);
  const auto named_whole = whole.named(), named_pieces = pieces.named();
  for (std::size_t k = 0; k < named_whole.size(); ++k) {
    INFO(named_whole[k].first);
    CHECK(shape_of(named_whole[k].second) == shape_of(named_pieces[k].second));
    CHECK(values(named_whole[k].second) == values(named_pieces[k].second));
  }
  require_matches_reference(pieces);
  // A self-pair's two directions are the same direction.
  const PairOutputs self = model.forward_pair(b, b);
  CHECK(batch(self.pred1_pts3d, 0) == values(bb.pts3d));
  CHECK(batch(self.pred1_pts3d, 1) == values(bb.pts3d));
  CHECK(batch(self.pred2_desc, 1) == values(bb.desc2));

  // Skipping the local features leaves the point maps and confidences bit-identical.
  const rasr::backbone::DirectionOutputs quick = model.decode(ea, eb, rasr::backbone::LocalFeatures::skip);
  CHECK((quick.pts3d == ab.pts3d));
  CHECK((quick.conf == ab.conf));
  CHECK((quick.pts3d_in_other_view == ab.pts3d_in_other_view));
  CHECK((quick.conf2 == ab.conf2));
  CHECK(shape_of(quick.pts3d) == Shape{1, 96, 128, 3});
  CHECK(quick.desc.size() == 0);
  CHECK(quick.desc_conf2.size() == 0);
  const PairOutputs no_desc = PairOutputs::from_directions(quick, quick);
  CHECK(no_desc.pred1_desc.size() == 0);
  CHECK(shape_of(no_desc.pred2_conf) == Shape{2, 96, 128});
  CHECK_THROWS_AS(PairOutputs::from_directions(ab, quick), rasr::InvalidArgument);

  // Unusable pieces are rejected.
  CHECK_THROWS_WITH(model.decode(rasr::backbone::EncodedImage(), ea), Catch::Contains("empty"));
  const rasr::backbone::EncodedImage small = model.encode(image({1, 3, 64, 128}));
  CHECK_THROWS_WITH(model.decode(ea, small), Catch::Contains("96x128") && Catch::Contains("64x128"));
  const Mast3r other = Mast3r::load(kData / "model.pth");
  CHECK_THROWS_WITH(other.decode(ea, eb), Catch::Contains("another model"));
  CHECK_THROWS_WITH(model.encode(image({1, 3, 90, 128})), Catch::Contains("Mast3r::encode") &&
                                                                     Catch::Contains("multiples"));
}

TEST_CASE("backbone: a missing or misshaped tensor is an error naming it") {
  const std::string missing = "dec_blocks2.3.cross_attn.projk.weight";
  const fs::path no_tensor = edited_checkpoint("missing", [&](auto& e) { return e.name != missing; });
  const std::string err1 = load_error(no_tensor);
  CHECK_THAT(err1, Catch::Contains("'" + missing + "'") && Catch::Contains("missing") &&
                       Catch::Contains("model.safetensors"));

  const std::string misshaped = "downstream_head2.dpt.scratch.refinenet3.out_conv.weight";
  const fs::path bad_shape = edited_checkpoint("misshaped", [&](auto& e) {
    if (e.name == misshaped) e.shape = {32, 32};
    return true;
  });
  CHECK_THAT(load_error(bad_shape), Catch::Contains("'" + misshaped + "'") && Catch::Contains("(32, 32)") &&
                                        Catch::Contains("expected (32, 32, 1, 1)"));

  // Widths come from the weights: a too-narrow encoder block is caught at its first tensor.
  const std::string narrow = "enc_blocks.1.attn.qkv.weight";
  const fs::path narrow_dir = edited_checkpoint("narrow", [&](auto& e) {
    if (e.name != narrow) return true;
    e.shape = {48, 32};
    e.bytes.resize(48 * 32 * 4);
    return true;
  });
  CHECK_THAT(load_error(narrow_dir), Catch::Contains("'" + narrow + "'") && Catch::Contains("(48, 32)") &&
                                         Catch::Contains("expected (96, 32)"));

  // A checkpoint without the second decoder reuses the first, as the reference's loader does.
  const fs::path one_decoder =
      edited_checkpoint("one_decoder", [](auto& e) { return e.name.rfind("dec_blocks2.", 0) != 0; });
  CHECK_NOTHROW(Mast3r::load(one_decoder));
}

TEST_CASE("backbone: configuration errors name the file and key") {
  const std::string config = read_text(kData / "config.json");
  const auto with_config = [&](const std::string& name, const std::string& from, const std::string& to) {
    const fs::path dir = temp_dir(name);
    fs::copy_file(kData / "model.safetensors", dir / "model.safetensors");
    std::string text = config;
    const auto at = text.find(from);
    REQUIRE(at != std::string::npos);
    text.replace(at, from.size(), to);
    write_text(dir / "config.json", text);
    return dir;
  };
  CHECK_THAT(load_error(with_config("head", "\"catmlp+dpt\"", "\"linear\"")),
             Catch::Contains("config.json") && Catch::Contains("'head_type'") && Catch::Contains("linear"));
  CHECK_THAT(load_error(with_config("heads", "\"enc_num_heads\": 2", "\"enc_num_heads\": 3")),
             Catch::Contains("'enc_num_heads'"));
  CHECK_THAT(load_error(with_config("dim", "\"enc_embed_dim\": 32", "\"enc_embed_dim\": 64")),
             Catch::Contains("'enc_embed_dim'") && Catch::Contains("patch_embed.proj.weight"));
  CHECK_THAT(load_error(with_config("syntax", "\"exp\",\n    -Infinity", "\"exp\",\n    -Infinit")),
             Catch::Contains("config.json") && Catch::Contains("offset"));
  CHECK_THAT(load_error(with_config("rope", "\"RoPE100\"", "\"cosine\"")), Catch::Contains("'pos_embed'"));

  const fs::path no_config = temp_dir("no_config");
  fs::copy_file(kData / "model.safetensors", no_config / "model.safetensors");
  CHECK_THAT(load_error(no_config / "model.safetensors"), Catch::Contains("config.json"));
  CHECK_THAT(load_error(kData / "absent.pth"), Catch::Contains("absent.pth"));
}

TEST_CASE("backbone: unusable images are rejected with their shapes") {
  const Mast3r model = Mast3r::load(kData);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  CHECK_THROWS_WITH(model.forward_pair(a, image({1, 3, 90, 128})), Catch::Contains("multiples"));
  CHECK_THROWS_WITH(model.forward_pair(a, image({1, 3, 128, 96})), Catch::Contains("differ"));
  CHECK_THROWS_WITH(model.forward_pair(image({1, 1, 96, 128}), a), Catch::Contains("(1, 1, 96, 128)"));
  CHECK_THROWS_AS(model.forward_pair(a, image({1, 3, 90, 128})), rasr::InvalidArgument);
}

TEST_CASE("rasr-backbone: dumps every output, the inputs and the descriptor") {
  const fs::path out = temp_dir("tool");
  const std::string cmd = std::string(RASR_BIN_DIR) + "/rasr-backbone --quiet --threads 2 --backbone " +
                          (kData / "model.pth").string() + " --current " + (kData / "image_a.input.npy").string() +
                          " --goal " + (kData / "image_b.input.npy").string() + " --out " + out.string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  PairOutputs dumped;
  dumped.pred1_pts3d = rasr::formats::read_npy_float(out / "pred1_pts3d.npy");
  dumped.pred1_conf = rasr::formats::read_npy_float(out / "pred1_conf.npy");
  dumped.pred1_desc = rasr::formats::read_npy_float(out / "pred1_desc.npy");
  dumped.pred1_desc_conf = rasr::formats::read_npy_float(out / "pred1_desc_conf.npy");
  dumped.pred2_pts3d_in_other_view = rasr::formats::read_npy_float(out / "pred2_pts3d_in_other_view.npy");
  dumped.pred2_conf = rasr::formats::read_npy_float(out / "pred2_conf.npy");
  dumped.pred2_desc = rasr::formats::read_npy_float(out / "pred2_desc.npy");
  dumped.pred2_desc_conf = rasr::formats::read_npy_float(out / "pred2_desc_conf.npy");
  require_matches_reference(dumped);
  CHECK((rasr::formats::read_npy_float(out / "input_a.npy") == rasr::formats::read_npy_float(kData / "image_a.input.npy")));
  CHECK((rasr::formats::read_npy_float(out / "input_b.npy") == rasr::formats::read_npy_float(kData / "image_b.input.npy")));

  // descriptor.csv: the reference's 422 names in order, values within the fixture tolerance.
  std::ifstream got(out / "descriptor.csv"), want(kData / "descriptor.expected.csv");
  std::string g, w;
  std::size_t rows = 0;
  while (std::getline(want, w)) {
    REQUIRE(std::getline(got, g));
    const auto gc = g.find(','), wc = w.find(',');
    REQUIRE(g.substr(0, gc) == w.substr(0, wc));
    if (rows++ == 0) continue;  // header
    INFO(w);
    const double expected = std::stod(w.substr(wc + 1)), value = std::stod(g.substr(gc + 1));
    if (std::isnan(expected)) {
      CHECK(std::isnan(value));
    } else {
      CHECK(std::abs(value - expected) <= 1e-6 + 1e-5 * std::abs(expected));
    }
  }
  CHECK(rows == 423);
  CHECK_FALSE(std::getline(got, g));
  // rasr-descriptor on the dump writes the same bytes (both go through io's descriptor.csv writer).
  const std::string again = std::string(RASR_BIN_DIR) + "/rasr-descriptor --outputs " + out.string() + " --out " +
                            (out / "again.csv").string() + " 2>/dev/null";
  REQUIRE(std::system(again.c_str()) == 0);
  CHECK(read_text(out / "again.csv") == read_text(out / "descriptor.csv"));

  // A failing run (bad checkpoint) exits non-zero and names the problem.
  const std::string bad = std::string(RASR_BIN_DIR) + "/rasr-backbone --quiet --backbone " +
                          (kData / "image_a.png").string() + " --current " + (kData / "image_a.input.npy").string() +
                          " --goal " + (kData / "image_b.input.npy").string() + " --out " +
                          (out / "bad").string() + " 2>/dev/null";
  CHECK(std::system(bad.c_str()) != 0);
  CHECK_FALSE(fs::exists(out / "bad" / "pred1_pts3d.npy"));

  // --dpt-conv direct: LibTorch's direct convolution in the DPT heads, the same reference outputs
  // with other rounding; an unknown algorithm is a usage error.
  const std::string direct = std::string(RASR_BIN_DIR) + "/rasr-backbone --quiet --threads 2 --dpt-conv direct" +
                             " --backbone " + (kData / "model.pth").string() + " --current " +
                             (kData / "image_a.input.npy").string() + " --goal " +
                             (kData / "image_b.input.npy").string() + " --out " + (out / "direct").string();
  REQUIRE(std::system(direct.c_str()) == 0);
  const auto direct_pts = rasr::formats::read_npy_float(out / "direct" / "pred1_pts3d.npy");
  std::size_t compared = 0;
  CHECK(max_abs_error(direct_pts, rasr::formats::read_npy_float(kData / "pred1_pts3d.npy"), &compared) <= 1e-5);
  CHECK(max_abs_error(direct_pts, dumped.pred1_pts3d, &compared) > 0);
  const int usage = std::system((direct + " --dpt-conv winograd3 2>/dev/null").c_str());
  CHECK((WIFEXITED(usage) && WEXITSTATUS(usage) == 2));
}

TEST_CASE("rasr-backbone: preprocesses image files as the reference does") {
  const fs::path out = temp_dir("tool_png");
  const std::string cmd = std::string(RASR_BIN_DIR) + "/rasr-backbone --quiet --threads 2 --image-size 128" +
                          " --backbone " + kData.string() + " --current " + (kData / "image_a.png").string() +
                          " --goal " + (kData / "image_b.png").string() + " --out " + out.string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  for (const char* view : {"a", "b"}) {
    INFO(view);
    const auto got = rasr::formats::read_npy_float(out / (std::string("input_") + view + ".npy"));
    const auto want = rasr::formats::read_npy_float(kData / (std::string("image_") + view + ".input.npy"));
    REQUIRE(shape_of(got) == shape_of(want));
    const double worst = xt::amax(xt::abs(xt::cast<double>(got) - xt::cast<double>(want)))();
    CHECK(worst <= 1.0 / 127.5 + 1e-6);  // within one 8-bit level
  }
  CHECK(shape_of(rasr::formats::read_npy_float(out / "pred2_desc.npy")) == Shape{2, 96, 128, 24});
}

TEST_CASE("backbone: precision names and the bf16 CPU check") {
  using rasr::backbone::CpuFeatures;
  using rasr::backbone::Precision;
  CHECK(rasr::backbone::parse_precision("fp32") == Precision::fp32);
  CHECK(rasr::backbone::parse_precision("bf16") == Precision::bf16);
  CHECK(std::string(rasr::backbone::to_string(Precision::bf16)) == "bf16");
  CHECK_THROWS_WITH(rasr::backbone::parse_precision("fp16"), Catch::Contains("'fp16'") && Catch::Contains("bf16"));

  CpuFeatures cpu;  // nothing
  CHECK_NOTHROW(rasr::backbone::require_precision(Precision::fp32, cpu));
  CHECK_THROWS_AS(rasr::backbone::require_precision(Precision::bf16, cpu), rasr::ConfigError);
  cpu.avx512f = cpu.avx512bw = cpu.avx512vl = cpu.avx512dq = cpu.os_avx512 = true;  // AVX-512, no bf16
  CHECK_THROWS_WITH(rasr::backbone::require_precision(Precision::bf16, cpu),
                    Catch::Contains("AVX512-BF16") && Catch::Contains("not emulated") && Catch::Contains("avx512bw"));
  CpuFeatures with_bf16 = cpu, with_amx = cpu, no_os = cpu;
  with_bf16.avx512_bf16 = true;
  with_amx.amx_bf16 = true;
  no_os.avx512_bf16 = true;
  no_os.os_avx512 = false;  // registers not saved by the OS: unusable
  CHECK_NOTHROW(rasr::backbone::require_precision(Precision::bf16, with_bf16));
  CHECK_NOTHROW(rasr::backbone::require_precision(Precision::bf16, with_amx));
  CHECK_THROWS_AS(rasr::backbone::require_precision(Precision::bf16, no_os), rasr::ConfigError);
}

TEST_CASE("backbone: the DPT 3x3 convolutions and whether oneDNN offers Winograd for them") {
  const auto config = rasr::backbone::Mast3rConfig::released();
  const auto probes = rasr::backbone::probe_dpt_convolutions(config, 384, 512);
  REQUIRE(probes.size() == 10);
  CHECK(probes[0].layer == "layer_rn.0");
  CHECK((probes[0].in == 96 && probes[0].out == 256 && probes[0].height == 96 && probes[0].width == 128));
  CHECK((probes[3].in == 768 && probes[3].height == 12 && probes[3].width == 16));
  CHECK((probes[4].layer == "refinenet4 residual units" && probes[4].count == 2 && probes[4].height == 12));
  CHECK((probes[7].layer == "refinenet1 residual units" && probes[7].count == 4 && probes[7].height == 96));
  CHECK((probes[8].layer == "head.0" && probes[8].out == 128 && probes[8].height == 192 && probes[8].width == 256));
  CHECK((probes[9].layer == "head.2" && probes[9].in == 128 && probes[9].out == 128 && probes[9].height == 384));
  // Per navigation pair the DPT runs four times (two heads, two directions); its 3x3 stride-1
  // convolutions are 694.9 of the pair's DPT convolution GFLOP (the 1x1 and stride-2 ones are
  // the rest), all that Winograd could cut.
  double gflop = 0;
  for (const auto& c : probes) gflop += 4 * 2.0 * 9 * c.in * c.out * c.height * c.width * c.count * 1e-9;
  CHECK(gflop == Approx(694.879).epsilon(1e-5));
  // Debian's oneDNN 2.6 has f32 Winograd kernels for AVX-512 only.
  const auto cpu = rasr::backbone::CpuFeatures::detect();
  for (const auto& c : probes) {
    INFO(c.layer);
    CHECK_FALSE(c.direct.empty());
    if (!cpu.avx512f) CHECK(c.winograd.empty());
    if (!c.winograd.empty()) CHECK(c.winograd.find("wino") != std::string::npos);
  }
  CHECK_THROWS_AS(rasr::backbone::probe_dpt_convolutions(config, 380, 512), rasr::InvalidArgument);
}

TEST_CASE("backbone: bf16 runs where the CPU has it, close to the fp32 reference; fp32 is the default") {
  using rasr::backbone::Precision;
  rasr::backbone::set_threads(2);
  CHECK(Mast3r::load(kData).config().precision == Precision::fp32);
  if (!rasr::backbone::CpuFeatures::detect().bf16()) {
    CHECK_THROWS_AS(Mast3r::load(kData, Precision::bf16), rasr::ConfigError);
    return;
  }
  const Mast3r model = Mast3r::load(kData / "model.pth", Precision::bf16);
  CHECK(model.config().precision == Precision::bf16);
  CHECK_THAT(model.config().summary(), Catch::Contains("precision bf16"));
  const PairOutputs out = model.forward_pair(rasr::formats::read_npy_float(kData / "image_a.input.npy"),
                                             rasr::formats::read_npy_float(kData / "image_b.input.npy"));
  for (const auto& [name, array] : out.named()) {
    INFO(name);
    const auto expected = rasr::formats::read_npy_float(kData / (name + ".npy"));
    REQUIRE(shape_of(array) == shape_of(expected));
    // Per-pixel relative error of the value (vector for points and descriptors).
    const std::size_t channels = expected.dimension() == 4 ? expected.shape()[3] : 1;
    std::vector<double> rel;
    double worst_abs = 0;
    for (std::size_t i = 0; i < expected.size(); i += channels) {
      double num = 0, den = 0;
      for (std::size_t c = 0; c < channels; ++c) {
        const double e = expected.data()[i + c], d = array.data()[i + c] - e;
        num += d * d;
        den += e * e;
        worst_abs = std::max(worst_abs, std::abs(d));
      }
      if (std::isfinite(den) && den > 0) rel.push_back(std::sqrt(num / den));
    }
    std::sort(rel.begin(), rel.end());
    REQUIRE(rel.size() > expected.size() / channels / 2);
    CHECK(worst_abs > 1e-5);  // bf16 really ran: fp32 matches the reference to ~1.5e-6
    CHECK(rel[rel.size() / 2] < 2e-2);
  }
}

namespace {
// "<class>: <message>" of the rasr::Error `call` throws; "no error" when it returns.
template <class F>
std::string error_of(F&& call) {
  try {
    call();
  } catch (const rasr::Error& e) {
    return std::string(rasr::class_name(e.kind())) + ": " + e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("backbone: LibTorch's errors leave each member as DependencyError, naming the member and its input") {
  const auto fixture = Mast3r::load(kData / "model.pth").config();
  // 32 encoder channels do not split into 3 heads: LibTorch's view() refuses them (a c10::Error).
  auto bad_encoder = fixture;
  bad_encoder.enc_num_heads = 3;
  const Mast3r enc = Mast3r::random(bad_encoder);
  const auto x = image({1, 3, 32, 48});
  const std::string encode = error_of([&] { enc.encode(x); });
  CHECK_THAT(encode, Catch::StartsWith("DependencyError: backbone::Mast3r::encode: image (1, 3, 32, 48): "
                                       "LibTorch (c10::Error): ") &&
                         Catch::Contains("must match the size of tensor b"));
  // forward_pair encodes first: the member that failed is named, the original text kept (up to
  // LibTorch's backtrace on the lines after the first).
  const auto first_line = [](const std::string& text) { return text.substr(0, text.find('\n')); };
  CHECK(first_line(error_of([&] { enc.forward_pair(x, x); })) == first_line(encode));

  auto bad_decoder = fixture;
  bad_decoder.dec_num_heads = 3;  // 16 decoder channels
  const Mast3r dec = Mast3r::random(bad_decoder);
  const rasr::backbone::EncodedImage e = dec.encode(x);
  CHECK_THAT(error_of([&] { dec.decode(e, e); }),
             Catch::StartsWith("DependencyError: backbone::Mast3r::decode: images 32x48 and 32x48: ") &&
                 Catch::Contains("is invalid for input of size"));

  // A negative size: LibTorch refuses to create the weight while the model is built.
  auto negative = fixture;
  negative.enc_mlp_dim = -1;
  CHECK_THAT(error_of([&] { Mast3r::random(negative, 7); }),
             Catch::StartsWith("DependencyError: backbone::Mast3r::random(seed 7): LibTorch (c10::Error): ") &&
                 Catch::Contains("negative dimension"));
  // rasr's own errors pass unchanged.
  CHECK_THAT(error_of([&] { enc.encode(image({1, 3, 30, 48})); }),
             Catch::StartsWith("InvalidArgument: backbone::Mast3r::encode: image is 30x48"));
}

namespace {
bool same_bits(const PairOutputs& x, const PairOutputs& y) {
  const auto a = x.named(), b = y.named();
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].first != b[i].first || shape_of(a[i].second) != shape_of(b[i].second)) return false;
    if (std::memcmp(a[i].second.data(), b[i].second.data(), a[i].second.size() * sizeof(float)) != 0) return false;
  }
  return true;
}
}  // namespace

TEST_CASE("backbone: the DPT's last layers in bands of rows give the whole layers' outputs") {
  // The released DPT widths (256 features, 128 in the head) on the fixture's small encoder and
  // decoder, at 192x256: oneDNN's Winograd (AVX-512) runs head.2's full-size map in bands and
  // head.4 on each band as it is made. Checked against the direct convolutions (no bands) and,
  // prepared at load, for its preparations and bits.
  rasr::backbone::set_threads(2);
  auto config = Mast3r::load(kData / "model.pth").config();
  config.dpt_feature_dim = 256;
  config.dpt_last_dim = 128;
  const xt::xtensor<float, 4> a = 0.5f * xt::ones<float>({1, 3, 192, 256}) +
                                  0.4f * xt::sin(xt::arange<float>(0, 3 * 192 * 256).reshape({1, 3, 192, 256}) * 0.013f);
  const xt::xtensor<float, 4> b = xt::flip(a, 3);
  config.dpt_winograd_tile = 0;
  const PairOutputs direct = Mast3r::random(config, 11).forward_pair(a, b);
  config.dpt_winograd_tile = 4;
  const PairOutputs banded = Mast3r::random(config, 11).forward_pair(a, b);
  const auto want = direct.named(), got = banded.named();
  REQUIRE(want.size() == got.size());
  for (std::size_t k = 0; k < want.size(); ++k) {
    INFO(want[k].first);
    REQUIRE(shape_of(got[k].second) == shape_of(want[k].second));
    double worst = 0, scale = 0;
    for (std::size_t i = 0; i < want[k].second.size(); ++i) {
      worst = std::max(worst, std::abs(double(got[k].second.data()[i]) - want[k].second.data()[i]));
      scale = std::max(scale, std::abs(double(want[k].second.data()[i])));
    }
    CHECK(worst <= 1e-4 * scale);  // Winograd's rounding against the direct convolution's
  }
  rasr::backbone::Options options{rasr::backbone::Precision::fp32, 4, 192, 256};
  // Mast3r::random prepares the released grid; a loaded model prepares what it is told.
  const auto path = std::filesystem::temp_directory_path() / "rasr_test_banded_dpt.pth";
  rasr::backbone::write_random_checkpoint(path, config, 11);
  const Mast3r prepared = Mast3r::load(path, options);
  std::filesystem::remove(path);
  const std::size_t before = rasr::backbone::preparation_count();
  const PairOutputs again = prepared.forward_pair(a, b);
  CHECK(rasr::backbone::preparation_count() == before);
  CHECK(same_bits(again, banded));
}

TEST_CASE("backbone: a checkpoint truncated or deleted after the load leaves the model whole") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const PairOutputs want = Mast3r::load(kData / "model.pth").forward_pair(a, b);
  const fs::path copy = temp_dir("rasr_test_backbone_truncated") / "model.pth";
  fs::copy_file(kData / "model.pth", copy, fs::copy_options::overwrite_existing);
  const Mast3r model = Mast3r::load(copy);
  fs::resize_file(copy, 0);  // a mapped page would now raise SIGBUS
  CHECK(same_bits(model.forward_pair(a, b), want));
  fs::remove(copy);
  CHECK(same_bits(model.forward_pair(a, b), want));
  // The Hugging Face layout: the .safetensors file is mapped for its header only while loading.
  const fs::path dir = temp_dir("rasr_test_backbone_truncated_hf");
  fs::copy_file(kData / "model.safetensors", dir / "model.safetensors", fs::copy_options::overwrite_existing);
  fs::copy_file(kData / "config.json", dir / "config.json", fs::copy_options::overwrite_existing);
  const Mast3r hf = Mast3r::load(dir);
  fs::resize_file(dir / "model.safetensors", 0);
  CHECK(same_bits(hf.forward_pair(a, b), want));
}

TEST_CASE("backbone: a checkpoint truncated during the load is an error naming it, or loaded whole") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const PairOutputs want = Mast3r::load(kData / "model.pth").forward_pair(a, b);
  const fs::path copy = temp_dir("rasr_test_backbone_truncating") / "model.pth";
  const auto size = fs::file_size(kData / "model.pth");
  int refused = 0, loaded = 0;
  for (int delay_us : {0, 500, 2000, 10000, 50000, 200000, 1000000, 3000000}) {
    INFO("truncated after " << delay_us << " us");
    fs::copy_file(kData / "model.pth", copy, fs::copy_options::overwrite_existing);
    std::thread cut([&] {
      std::this_thread::sleep_for(std::chrono::microseconds(delay_us));
      fs::resize_file(copy, size / 3);
    });
    try {
      const Mast3r model = Mast3r::load(copy);
      cut.join();
      ++loaded;
      CHECK(same_bits(model.forward_pair(a, b), want));  // it finished before the cut
    } catch (const rasr::Error& e) {
      cut.join();
      ++refused;
      CHECK_THAT(e.what(), Catch::Contains(copy.string()));
    }
  }
  CHECK(refused + loaded == 8);
  WARN(refused << " of 8 loads refused, " << loaded << " finished before the cut");
}

TEST_CASE("backbone: a size prepared at load makes no preparation on its first forward, and the same bits") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const int height = static_cast<int>(a.shape()[2]), width = static_cast<int>(a.shape()[3]);
  std::vector<rasr::backbone::Precision> precisions{rasr::backbone::Precision::fp32};
  if (rasr::CpuFeatures::detect().bf16()) precisions.push_back(rasr::backbone::Precision::bf16);
  for (const auto precision : precisions)
    for (int tile : {4, 2, 0}) {
      INFO(rasr::backbone::to_string(precision) << ", dpt_winograd_tile " << tile);
      const PairOutputs want = Mast3r::load(kData / "model.pth", precision, tile).forward_pair(a, b);
      rasr::backbone::Options options{precision, tile, height, width};
      const Mast3r model = Mast3r::load(kData / "model.pth", options);
      const std::size_t before = rasr::backbone::preparation_count();
      const PairOutputs got = model.forward_pair(a, b);
      CHECK(rasr::backbone::preparation_count() == before);
      CHECK(same_bits(got, want));
      // Another size still works: its preparations happen on its first call.
      const auto small = xt::xtensor<float, 4>(xt::view(a, xt::all(), xt::all(), xt::range(0, height / 2), xt::all()));
      (void)model.encode(small);
      CHECK(rasr::backbone::preparation_count() > before);
    }
  rasr::backbone::Options odd{rasr::backbone::Precision::fp32, 4, height + 1, width};
  CHECK_THROWS_AS(Mast3r::load(kData / "model.pth", odd), rasr::InvalidArgument);
}

TEST_CASE("backbone: write_random_checkpoint writes Mast3r::random's weights as a .pth that loads back") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const rasr::backbone::Mast3rConfig config = Mast3r::load(kData / "model.pth").config();
  const fs::path path = temp_dir("rasr_test_backbone_random") / "random.pth";
  rasr::backbone::write_random_checkpoint(path, config, 7);
  const Mast3r loaded = Mast3r::load(path);
  CHECK(rasr::backbone::architecture_differences(rasr::backbone::architecture_json(config), loaded.config()).empty());
  CHECK(same_bits(loaded.forward_pair(a, b), Mast3r::random(config, 7).forward_pair(a, b)));
  CHECK_FALSE(same_bits(loaded.forward_pair(a, b), Mast3r::random(config, 8).forward_pair(a, b)));
}

TEST_CASE("backbone: the DPT head's upsampling by bands of rows has LibTorch's bits") {
  // The head's own shape (128 channels from 192x256 to 384x512, in the model's bands of about
  // 40 rows) and the classes around it: other widths, odd sizes, one-row bands, one band.
  rasr::backbone::set_threads(2);
  struct Shape {
    int channels, height, width, band;
  };
  for (const Shape s : {Shape{128, 192, 256, 41}, Shape{256, 24, 32, 7}, Shape{16, 5, 9, 1}, Shape{32, 7, 3, 14},
                        Shape{64, 1, 6, 2}}) {
    INFO(s.channels << " channels, " << s.height << "x" << s.width << ", bands of " << s.band);
    const bool exact = rasr::backbone::banded_upsample_matches_libtorch(s.channels, s.height, s.width, s.band);
#if defined(__x86_64__)
    // Where Debian's LibTorch runs its AVX2 kernels, the arithmetic rasr reproduces: the bands
    // must agree (elsewhere the model checks at load and upsamples whole where they do not).
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) CHECK(exact);
#else
    (void)exact;
#endif
  }
  CHECK_THROWS_AS(rasr::backbone::banded_upsample_matches_libtorch(16, 4, 4, 0), rasr::InvalidArgument);
}

TEST_CASE("backbone: Mast3r::prepare after the load is the load's preparation") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const int height = static_cast<int>(a.shape()[2]), width = static_cast<int>(a.shape()[3]);
  const rasr::backbone::Options at_load{rasr::backbone::Precision::fp32, 4, height, width};
  const PairOutputs want = Mast3r::load(kData / "model.pth", at_load).forward_pair(a, b);
  const Mast3r model = Mast3r::load(kData / "model.pth");
  std::size_t before = rasr::backbone::preparation_count();
  model.prepare(height, width);
  CHECK(rasr::backbone::preparation_count() > before);  // the DPT's layers, at least
  before = rasr::backbone::preparation_count();
  model.prepare(height, width);  // prepared already: nothing more
  const PairOutputs got = model.forward_pair(a, b);
  CHECK(rasr::backbone::preparation_count() == before);
  CHECK(same_bits(got, want));
  CHECK_THROWS_AS(model.prepare(height + 1, width), rasr::InvalidArgument);
  CHECK_THROWS_AS(model.prepare(0, width), rasr::InvalidArgument);
}

TEST_CASE("backbone: a single_size model lets its 3x3 plain weights go at its size, with the same bits") {
  rasr::backbone::set_threads(2);
  const xt::xtensor<float, 4> a = rasr::formats::read_npy_float(kData / "image_a.input.npy");
  const xt::xtensor<float, 4> b = rasr::formats::read_npy_float(kData / "image_b.input.npy");
  const int height = static_cast<int>(a.shape()[2]), width = static_cast<int>(a.shape()[3]);
  const Mast3r flexible = Mast3r::load(kData / "model.pth");
  const PairOutputs want = flexible.forward_pair(a, b);
  // Any size's model keeps the 3x3 copies (the 1x1 ones go once packed and re-ordered).
  const std::size_t kept = flexible.plain_weight_bytes();
  CHECK(kept > 0);

  rasr::backbone::Options single;
  single.single_size = true;
  const Mast3r model = Mast3r::load(kData / "model.pth", single);
  CHECK(model.plain_weight_bytes() >= kept);  // nothing fixed yet
  CHECK(model.options().single_size);
  CHECK(model.options().prepare_height == 0);
  // Two first decodes at once: one fixes the size, the other waits for it.
  std::optional<rasr::backbone::DirectionOutputs> ab, ba;
  {
    const auto ea = model.encode(a), eb = model.encode(b);
    std::thread other([&] { ba = model.decode(eb, ea); });
    ab = model.decode(ea, eb);
    other.join();
  }
  CHECK(same_bits(PairOutputs::from_directions(*ab, *ba), want));
  CHECK(model.plain_weight_bytes() == 0);
  CHECK(model.options().prepare_height == height);
  CHECK(model.options().prepare_width == width);
  CHECK(same_bits(model.forward_pair(a, b), want));  // and again, from the released state

  // Another size: prepare and decode refuse it, naming both sizes; encode takes it.
  const int ps = model.config().patch_size;
  const xt::xtensor<float, 4> taller = xt::zeros<float>({std::size_t(1), std::size_t(3),
                                                         static_cast<std::size_t>(height + ps), static_cast<std::size_t>(width)});
  const std::string sizes = std::to_string(height) + "x" + std::to_string(width),
                    other = std::to_string(height + ps) + "x" + std::to_string(width);
  CHECK_THROWS_WITH(model.prepare(height + ps, width),
                    Catch::Contains(sizes) && Catch::Contains(other) && Catch::Contains("single_size"));
  const auto tall = model.encode(taller);
  CHECK_THROWS_AS(model.decode(tall, tall), rasr::InvalidArgument);
  CHECK_NOTHROW(model.prepare(height, width));  // its own size: nothing to do

  // Fixed at load by the prepare size: released before any input.
  rasr::backbone::Options at_load = single;
  at_load.prepare_height = height;
  at_load.prepare_width = width;
  const Mast3r prepared = Mast3r::load(kData / "model.pth", at_load);
  CHECK(prepared.plain_weight_bytes() == 0);
  const std::size_t before = rasr::backbone::preparation_count();
  CHECK(same_bits(prepared.forward_pair(a, b), want));
  CHECK(rasr::backbone::preparation_count() == before);

  // The direct convolutions run from the plain weights: those stay.
  rasr::backbone::Options direct = single;
  direct.dpt_winograd_tile = 0;
  const Mast3r by_direct = Mast3r::load(kData / "model.pth", direct);
  (void)by_direct.forward_pair(a, b);
  CHECK(by_direct.plain_weight_bytes() > 0);
}
