#include "rasr/io/head_files.hpp"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <map>
#include <memory>
#include <set>
#include <unordered_map>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/io/dataset.hpp"  // csv_field: quoting as Python's csv writer
#include "rasr/io/feature_table.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/parallel.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
using namespace rasr::heads;

namespace {

// Reads tensors from a state dict and remembers which keys were used, so that leftovers (a
// layer this code does not know) are reported instead of silently ignored.
class StateReader {
 public:
  explicit StateReader(const formats::Value& state) : state_(state) { state.dict(); }

  bool has(const std::string& key) const { return state_.contains(key); }

  const formats::Value& get(const std::string& key) {
    used_.insert(key);
    return state_.at(key);
  }

  std::vector<float> tensor(const std::string& key, std::initializer_list<std::int64_t> shape) {
    return get(key).array(shape).to_float32();
  }

  Linear<float> linear(const std::string& prefix) {
    const formats::Tensor& w = get(prefix + ".weight").array({-1, -1});
    const std::int64_t out = w.shape()[0], in = w.shape()[1];
    const std::vector<float> wv = w.to_float32();
    const std::vector<float> bv = tensor(prefix + ".bias", {out});
    return Linear<float>::from_torch(wv.data(), out, in, bv.data());
  }

  LayerNorm<float> layer_norm(const std::string& prefix, std::int64_t dim = -1) {
    const formats::Tensor& w = get(prefix + ".weight").array({dim});
    LayerNorm<float> ln;
    const std::vector<float> wv = w.to_float32();
    const std::vector<float> bv = tensor(prefix + ".bias", {w.shape()[0]});
    ln.weight = Eigen::Map<const RowVector<float>>(wv.data(), static_cast<Index>(wv.size()));
    ln.bias = Eigen::Map<const RowVector<float>>(bv.data(), static_cast<Index>(bv.size()));
    return ln;
  }

  std::size_t dim_of(const std::string& key) { return state_.at(key).array().dim(); }

  // Module indices N of "<prefix>.N.weight" keys, ascending.
  std::vector<int> module_indices(const std::string& prefix) const {
    std::set<int> found;
    const std::string head = prefix + ".";
    for (const auto& [key, value] : state_.dict()) {
      if (key.rfind(head, 0) != 0) continue;
      const std::string rest = key.substr(head.size());
      const auto dot = rest.find('.');
      if (dot == std::string::npos || dot == 0) continue;
      const std::string num = rest.substr(0, dot);
      if (num.find_first_not_of("0123456789") != std::string::npos) continue;
      found.insert(std::stoi(num));
    }
    return {found.begin(), found.end()};
  }

  // Counts "<prefix>.<i>.<probe>" for i = 0, 1, ... while present.
  int count_blocks(const std::string& prefix, const std::string& probe) const {
    int n = 0;
    while (has(fmt::format("{}.{}.{}", prefix, n, probe))) ++n;
    return n;
  }

  void require_all_used() const {
    std::vector<std::string> unused;
    for (const auto& [key, value] : state_.dict()) {
      if (!used_.count(key)) unused.push_back(key);
    }
    if (!unused.empty()) {
      std::string list;
      for (std::size_t i = 0; i < unused.size() && i < 8; ++i) list += (i ? ", " : "") + unused[i];
      throw ConfigError(fmt::format("{}: {} unexpected key{} for this head family: {}", state_.where(),
                                    unused.size(), unused.size() == 1 ? "" : "s", list));
    }
  }

  const formats::Value& value() const { return state_; }

 private:
  const formats::Value& state_;
  std::set<std::string> used_;
};

// A size recorded in the checkpoint ("args" or, for the from-scratch layout, the top level) must
// agree with the weights; `at_least_one` mirrors the reference's max(depth, 1).
void check_arg(const formats::Value& checkpoint, const char* key, std::int64_t from_weights,
               bool top_level = false, bool at_least_one = false) {
  const formats::Value* args = top_level ? &checkpoint : checkpoint.find("args");
  if (!args || !args->is_dict()) return;
  const formats::Value* v = args->find(key);
  if (!v || v->is_none()) return;
  const std::int64_t said = at_least_one ? std::max<std::int64_t>(v->as_int(), 1) : v->as_int();
  if (said != from_weights) {
    throw ConfigError(fmt::format("{}: says {}, but the weights hold {}", v->where(), v->as_int(),
                                  from_weights));
  }
}

std::vector<ResidualBlock<float>> residual_blocks(StateReader& s, int count, std::int64_t width) {
  std::vector<ResidualBlock<float>> blocks;
  for (int i = 0; i < count; ++i) {
    const std::string p = fmt::format("blocks.{}.net", i);
    ResidualBlock<float> b;
    b.norm = s.layer_norm(p + ".0", width);
    b.up = s.linear(p + ".1");
    b.down = s.linear(p + ".4");
    blocks.push_back(std::move(b));
  }
  return blocks;
}

RowVector<float> row_vector(const std::vector<float>& v) {
  return Eigen::Map<const RowVector<float>>(v.data(), static_cast<Index>(v.size()));
}

std::vector<float> float_list(const formats::Value& v, std::size_t expected) {
  std::vector<float> out = v.to_floats();
  if (out.size() != expected) {
    throw ConfigError(fmt::format("{}: has {} values, the checkpoint lists {} features", v.where(),
                                  out.size(), expected));
  }
  return out;
}

// Wraps layer-chaining failures of the evaluator types into errors about the file.
template <class Head>
Head validated(Head head, const formats::Value& state) {
  try {
    head.validate();
  } catch (const InvalidArgument& e) {
    throw ConfigError(fmt::format("{}: {}", state.where(), e.what()));
  }
  return head;
}

// The proj -> residual blocks -> LayerNorm trunk of both residual families; `depth_arg` is the
// args key that records the block count.
template <class Head>
void read_residual_trunk(StateReader& s, const formats::Value& ckpt, const char* depth_arg, Head& h) {
  h.proj = s.linear("proj");
  const std::int64_t w = h.proj.out();
  const int depth = s.count_blocks("blocks", "net.0.weight");
  check_arg(ckpt, depth_arg, depth);
  check_arg(ckpt, "hidden_dim", w);
  h.blocks = residual_blocks(s, depth, w);
  h.norm = s.layer_norm("norm", w);
}

HeadModel<float> hierarchical(StateReader& s, const formats::Value& ckpt) {
  HierarchicalBucketResidualHead<float> h;
  read_residual_trunk(s, ckpt, "depth", h);
  h.distance_bucket = s.linear("distance_bucket");
  h.distance_residual = s.linear("distance_residual");
  // The heading outputs are part of the trained module but not of the distance prediction.
  for (const char* unused : {"heading_bucket", "heading_residual"}) {
    if (s.has(std::string(unused) + ".weight")) (void)s.linear(unused);
  }
  const auto& edges = hierarchical_distance_edges();
  if (h.distance_bucket.out() != static_cast<Index>(edges.size()) - 1) {
    throw ConfigError(fmt::format("{}/distance_bucket.weight: {} buckets, the hierarchical family has {}",
                                  s.value().where(), h.distance_bucket.out(), edges.size() - 1));
  }
  h.centers.resize(static_cast<Index>(edges.size()) - 1);
  for (std::size_t i = 0; i + 1 < edges.size(); ++i) {
    // float32 midpoints, as the reference computes them from float32 edges.
    h.centers[static_cast<Index>(i)] =
        0.5f * (static_cast<float>(edges[i]) + static_cast<float>(edges[i + 1]));
  }
  return validated(std::move(h), s.value());
}

HeadModel<float> direct(StateReader& s, const formats::Value& ckpt) {
  DirectResidualRegressionHead<float> h;
  if (!s.has("head.weight")) {
    throw ConfigError(fmt::format(
        "{}: no known head family: expected distance_bucket.weight (hierarchical), out.weight "
        "(bucket hybrid), head.weight (direct regression) or network.0.weight (public MLP)",
        s.value().where()));
  }
  read_residual_trunk(s, ckpt, "n_blocks", h);
  h.head = s.linear("head");
  return validated(std::move(h), s.value());
}

HeadModel<float> bucket_hybrid(StateReader& s, const formats::Value& ckpt) {
  BucketHybridHead<float> h;
  // backbone = [Linear, LayerNorm, SiLU, (Dropout)] x depth: Sequential indices depend on
  // whether dropout modules exist, so pair each 2-D weight with the 1-D weight after it.
  const std::vector<int> idx = s.module_indices("backbone");
  for (std::size_t i = 0; i < idx.size(); ++i) {
    const std::string lin = fmt::format("backbone.{}", idx[i]);
    if (s.dim_of(lin + ".weight") != 2 || i + 1 >= idx.size()) {
      throw ConfigError(fmt::format("{}/{}.weight: expected a Linear followed by a LayerNorm",
                                    s.value().where(), lin));
    }
    typename BucketHybridHead<float>::Stage stage;
    stage.linear = s.linear(lin);
    stage.norm = s.layer_norm(fmt::format("backbone.{}", idx[++i]), stage.linear.out());
    h.stages.push_back(std::move(stage));
  }
  check_arg(ckpt, "depth", static_cast<std::int64_t>(h.stages.size()), false, true);
  if (!h.stages.empty()) check_arg(ckpt, "hidden_dim", h.stages.front().linear.out());
  h.out = s.linear("out");
  const formats::Value& centers = ckpt.at("bucket_centers");
  h.centers = row_vector(centers.to_floats());
  if (h.out.out() != 3 + h.centers.size()) {
    throw ConfigError(fmt::format("{}: {} centres, but out.weight gives {} outputs (needs 3 + K)",
                                  centers.where(), h.centers.size(), h.out.out()));
  }
  return validated(std::move(h), s.value());
}

HeadModel<float> public_mlp(StateReader& s, const formats::Value& ckpt) {
  PublicMlpHead<float> h;
  const std::vector<int> idx = s.module_indices("network");
  if (idx.empty() || s.dim_of(fmt::format("network.{}.weight", idx[0])) != 1) {
    throw ConfigError(fmt::format("{}: public MLP must start with network.0 (LayerNorm)", s.value().where()));
  }
  h.input_norm = s.layer_norm(fmt::format("network.{}", idx[0]));
  for (std::size_t i = 1; i < idx.size(); ++i) {
    const std::string lin = fmt::format("network.{}", idx[i]);
    if (s.dim_of(lin + ".weight") != 2) {
      throw ConfigError(fmt::format("{}/{}.weight: expected a Linear layer", s.value().where(), lin));
    }
    h.layers.push_back(s.linear(lin));
  }
  if (!h.layers.empty()) check_arg(ckpt, "hidden_dim", h.layers.front().out(), true);
  h.target_scale = static_cast<float>(ckpt.at("target_scale").as_double());
  return validated(std::move(h), s.value());
}

}  // namespace

DistanceHead distance_head_from_checkpoint(const formats::Value& ckpt, const std::string& name) {
  const formats::Value& state_value = ckpt.at("model_state_dict");
  StateReader state(state_value);
  const bool from_scratch = ckpt.contains("feature_mean") || state.has("network.0.weight");
  HeadModel<float> model = [&]() -> HeadModel<float> {
    if (from_scratch) return public_mlp(state, ckpt);
    if (state.has("distance_bucket.weight")) return hierarchical(state, ckpt);
    if (state.has("out.weight")) return bucket_hybrid(state, ckpt);
    return direct(state, ckpt);
  }();
  state.require_all_used();

  std::vector<std::string> names = ckpt.at("feature_names").to_strings();
  const formats::Value& mean = ckpt.at(from_scratch ? "feature_mean" : "mean");
  const formats::Value& stddev = ckpt.at(from_scratch ? "feature_std" : "std");
  const std::size_t n = names.size();
  const Index inputs = std::visit([](const auto& m) { return m.input_dim(); }, model);
  if (static_cast<Index>(n) != inputs) {
    throw ConfigError(fmt::format("{}: lists {} features, but the first layer takes {} inputs",
                                  ckpt.at("feature_names").where(), n, inputs));
  }
  if (const formats::Value* dim = ckpt.find("feature_dim"); dim && !dim->is_none() &&
                                                    dim->as_int() != static_cast<std::int64_t>(n)) {
    throw ConfigError(fmt::format("{}: says {}, the checkpoint lists {} features", dim->where(),
                                  dim->as_int(), n));
  }
  return DistanceHead(name, std::move(names), row_vector(float_list(mean, n)),
                      row_vector(float_list(stddev, n)), std::move(model));
}

DistanceHead load_distance_head(const fs::path& path) {
  return distance_head_from_checkpoint(formats::load_torch_checkpoint(path), head_name(path));
}

std::string head_name(const fs::path& checkpoint) {
  std::string stem = checkpoint.stem().string();
  const std::string prefix = "distance_head_";
  if (stem.size() > prefix.size() && stem.rfind(prefix, 0) == 0) stem = stem.substr(prefix.size());
  return stem;
}

std::string head_output_file(const std::string& name) { return "distance_head_" + name + ".csv"; }

std::vector<fs::path> resolve_head_files(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw ConfigError(dir.string() + ": models directory not found");
  std::vector<fs::path> released, any;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file() || entry.path().extension() != ".pt") continue;
    any.push_back(entry.path());
    if (entry.path().filename().string().rfind("distance_head_", 0) == 0) released.push_back(entry.path());
  }
  std::vector<fs::path>& chosen = released.empty() ? any : released;
  if (chosen.empty()) throw ConfigError(dir.string() + ": no head checkpoints (*.pt) in the models directory");
  std::sort(chosen.begin(), chosen.end());
  return chosen;
}

}  // namespace rasr::io
