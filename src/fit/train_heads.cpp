// Head training with LibTorch (CPU). The only LibTorch translation unit of rasr::fit.
#include "rasr/fit/train_heads.hpp"

#include <fmt/format.h>
#include <torch/torch.h>

#include <cmath>
#include <unordered_map>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/split.hpp"
#include "rasr/fit/table.hpp"
#include "rasr/heads.hpp"
#include "rasr/formats/checkpoint_writer.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::fit {
namespace {

namespace nn = torch::nn;
using formats::Value;

constexpr double kRangeScale = 132.0;

// ---- data -------------------------------------------------------------------------------------

using FeatureTable = io::TrainingTable;

// ---- models (module and parameter names as the released PyTorch modules) ----------------------

nn::Sequential residual_net(int dim, double dropout) {
  return nn::Sequential(nn::LayerNorm(nn::LayerNormOptions({dim})), nn::Linear(dim, 2 * dim),
                        nn::GELU(), nn::Dropout(dropout), nn::Linear(2 * dim, dim), nn::Dropout(dropout));
}

struct ResidualBlockImpl : nn::Module {
  nn::Sequential net{nullptr};
  ResidualBlockImpl(int dim, double dropout) { net = register_module("net", residual_net(dim, dropout)); }
  torch::Tensor forward(const torch::Tensor& x) { return x + net->forward(x); }
};
TORCH_MODULE(ResidualBlock);

// proj -> residual blocks -> LayerNorm: the trunk of the hierarchical and specialist families.
struct Trunk {
  nn::Linear proj{nullptr};
  nn::ModuleList blocks{nullptr};
  nn::LayerNorm norm{nullptr};
  void build(nn::Module& m, int inputs, int hidden, int depth, double dropout) {
    proj = m.register_module("proj", nn::Linear(inputs, hidden));
    blocks = m.register_module("blocks", nn::ModuleList());
    for (int i = 0; i < depth; ++i) blocks->push_back(ResidualBlock(hidden, dropout));
    norm = m.register_module("norm", nn::LayerNorm(nn::LayerNormOptions({hidden})));
  }
  torch::Tensor forward(torch::Tensor x) {
    x = proj->forward(x);
    for (auto& b : *blocks) x = b->as<ResidualBlockImpl>()->forward(x);
    return norm->forward(x);
  }
};

// What every trainable head provides: the training loss on a batch and the distance prediction.
struct HeadNet : nn::Module {
  virtual torch::Tensor loss(const torch::Tensor& x, const torch::Tensor& d, const torch::Tensor& h) = 0;
  virtual torch::Tensor predict(const torch::Tensor& x) = 0;
  // Called once after training, before predictions and export.
  virtual void finalize() {}
};

torch::Tensor huber(const torch::Tensor& a, const torch::Tensor& b) { return torch::smooth_l1_loss(a, b); }

// Index of the bucket of each value among edges (searchsorted right, clamped to [0, K-1]).
torch::Tensor bucket_index(const torch::Tensor& v, const torch::Tensor& inner_edges, std::int64_t k) {
  return torch::clamp(torch::searchsorted(inner_edges, v.contiguous(), false, true), 0, k - 1);
}

struct HierarchicalNet : HeadNet {
  Trunk trunk;
  nn::Linear distance_bucket{nullptr}, distance_residual{nullptr}, heading_bucket{nullptr}, heading_residual{nullptr};
  torch::Tensor centers, inner_edges;
  HierarchicalNet(int inputs, int hidden, int depth, double dropout) {
    trunk.build(*this, inputs, hidden, depth, dropout);
    const auto& edges = heads::hierarchical_distance_edges();
    const int k = static_cast<int>(edges.size()) - 1;
    distance_bucket = register_module("distance_bucket", nn::Linear(hidden, k));
    distance_residual = register_module("distance_residual", nn::Linear(hidden, k));
    heading_bucket = register_module("heading_bucket", nn::Linear(hidden, 16));
    heading_residual = register_module("heading_residual", nn::Linear(hidden, 16));
    std::vector<float> c(k), inner;
    for (int i = 0; i < k; ++i) c[i] = 0.5f * (static_cast<float>(edges[i]) + static_cast<float>(edges[i + 1]));
    for (int i = 1; i < k; ++i) inner.push_back(static_cast<float>(edges[i]));
    centers = torch::tensor(c);
    inner_edges = torch::tensor(inner);
  }
  torch::Tensor expected(const torch::Tensor& hidden, torch::Tensor* logits = nullptr) {
    const torch::Tensor l = distance_bucket->forward(hidden);
    if (logits) *logits = l;
    return (torch::softmax(l, -1) * (centers.unsqueeze(0) + distance_residual->forward(hidden))).sum(-1);
  }
  torch::Tensor loss(const torch::Tensor& x, const torch::Tensor& d, const torch::Tensor& h) override {
    const torch::Tensor hidden = trunk.forward(x);
    torch::Tensor logits;
    const torch::Tensor pred = expected(hidden, &logits);
    const torch::Tensor target = bucket_index(d, inner_edges, centers.size(0));
    const torch::Tensor heading_target =
        torch::clamp(torch::floor(torch::remainder(h, 360.0) / 22.5).to(torch::kLong), 0, 15);
    return torch::cross_entropy_loss(logits, target) + huber(pred / kRangeScale, d / kRangeScale) * 10.0 +
           0.1 * torch::cross_entropy_loss(heading_bucket->forward(hidden), heading_target) +
           0.0 * heading_residual->forward(hidden).sum();
  }
  torch::Tensor predict(const torch::Tensor& x) override { return expected(trunk.forward(x)); }
};

// Trained on d / 132 (well-scaled gradients); finalize() folds the 132 into the last Linear, so
// the exported module outputs metres as the released specialist does.
struct SpecialistNet : HeadNet {
  Trunk trunk;
  nn::Linear head{nullptr};
  bool in_metres = false;
  SpecialistNet(int inputs, int hidden, int depth, double dropout) {
    trunk.build(*this, inputs, hidden, depth, dropout);
    head = register_module("head", nn::Linear(hidden, 1));
  }
  torch::Tensor raw(const torch::Tensor& x) { return head->forward(trunk.forward(x)).squeeze(-1); }
  torch::Tensor predict(const torch::Tensor& x) override { return in_metres ? raw(x) : raw(x) * kRangeScale; }
  torch::Tensor loss(const torch::Tensor& x, const torch::Tensor& d, const torch::Tensor&) override {
    return huber(raw(x), d / kRangeScale) * 10.0;
  }
  void finalize() override {
    torch::NoGradGuard no_grad;
    head->weight.mul_(kRangeScale);
    head->bias.mul_(kRangeScale);
    in_metres = true;
  }
};

struct BucketHybridNet : HeadNet {
  nn::Sequential backbone{nullptr};
  nn::Linear out{nullptr};
  torch::Tensor centers, inner_edges;
  std::vector<double> edges;
  BucketHybridNet(int inputs, int hidden, int depth, double dropout, int buckets) {
    backbone = nn::Sequential();
    int dim = inputs;
    for (int i = 0; i < std::max(depth, 1); ++i) {
      backbone->push_back(nn::Linear(dim, hidden));
      backbone->push_back(nn::LayerNorm(nn::LayerNormOptions({hidden})));
      backbone->push_back(nn::SiLU());
      if (dropout > 0) backbone->push_back(nn::Dropout(dropout));
      dim = hidden;
    }
    register_module("backbone", backbone);
    out = register_module("out", nn::Linear(dim, 3 + buckets));
    std::vector<float> c, inner;
    for (int i = 0; i <= buckets; ++i) edges.push_back(-kRangeScale + 2.0 * kRangeScale * i / buckets);
    for (int i = 0; i < buckets; ++i) c.push_back(static_cast<float>(0.5 * (edges[i] + edges[i + 1])));
    for (int i = 1; i < buckets; ++i) inner.push_back(static_cast<float>(edges[i]));
    centers = torch::tensor(c);
    inner_edges = torch::tensor(inner);
  }
  torch::Tensor predict(const torch::Tensor& x) override {
    const torch::Tensor p = out->forward(backbone->forward(x));
    const torch::Tensor idx = torch::argmax(p.slice(1, 3, 3 + centers.size(0)), 1);
    return centers.index_select(0, idx) + p.select(1, 2) * kRangeScale;
  }
  torch::Tensor loss(const torch::Tensor& x, const torch::Tensor& d, const torch::Tensor& h) override {
    const torch::Tensor p = out->forward(backbone->forward(x));
    const torch::Tensor target = bucket_index(d, inner_edges, centers.size(0));
    const torch::Tensor offset = (d - centers.index_select(0, target)) / kRangeScale;
    const torch::Tensor rad = h * (M_PI / 180.0);
    return torch::cross_entropy_loss(p.slice(1, 3, 3 + centers.size(0)), target) +
           huber(p.select(1, 2), offset) * 10.0 + 0.1 * torch::mse_loss(p.select(1, 0), torch::sin(rad)) +
           0.1 * torch::mse_loss(p.select(1, 1), torch::cos(rad));
  }
};

struct PublicMlpNet : HeadNet {
  nn::Sequential network{nullptr};
  double target_scale;
  PublicMlpNet(int inputs, int hidden, double dropout, double scale) : target_scale(scale) {
    network = register_module(
        "network", nn::Sequential(nn::LayerNorm(nn::LayerNormOptions({inputs})), nn::Linear(inputs, hidden), nn::GELU(),
                                  nn::Dropout(dropout), nn::Linear(hidden, hidden / 2), nn::GELU(),
                                  nn::Dropout(dropout), nn::Linear(hidden / 2, 1)));
  }
  torch::Tensor predict(const torch::Tensor& x) override { return network->forward(x).squeeze(-1) * target_scale; }
  torch::Tensor loss(const torch::Tensor& x, const torch::Tensor& d, const torch::Tensor&) override {
    return huber(network->forward(x).squeeze(-1), d / target_scale);
  }
};

Value state_dict(nn::Module& m) {
  Value state = Value::from_dict({}, Value::Kind::ordered_dict);
  for (const auto& p : m.named_parameters(true)) {
    const torch::Tensor t = p.value().detach().to(torch::kFloat32).contiguous();
    std::vector<std::int64_t> shape(t.sizes().begin(), t.sizes().end());
    std::vector<float> data(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    state.set(p.key(), Value::from_tensor(formats::Tensor::from_values(std::move(shape), data)));
  }
  return state;
}

struct HeadSpec {
  std::string name, family;
  int hidden, depth;
  std::uint64_t seed_offset;
};

// What every head's training shares: the table, its scene-disjoint split, the training rows'
// standardisation and the tensors built from them.
struct TrainingSet {
  FeatureTable table;
  std::size_t n = 0, f = 0;
  std::vector<std::int64_t> train_rows, holdout_rows;
  std::vector<float> mean32, std32;  // float32, so training sees exactly what the evaluators compute
  torch::Tensor x, d, h, train_index;
  double max_abs = 1.0;  // the public MLP's target scale
};

// Scene-disjoint validation split (optional); invalid rows never train.
void split_rows(TrainingSet& t, const std::filesystem::path& features_csv, const HeadTrainingOptions& options) {
  std::vector<char> is_holdout(t.n, 0);
  if (options.holdout_fraction > 0) {
    const SceneSplit split = split_by_scene(t.table.scene, options.holdout_fraction, options.split_seed);
    for (std::size_t i : split.second) is_holdout[i] = 1;
  }
  for (std::size_t i = 0; i < t.n; ++i) {
    if (is_holdout[i]) t.holdout_rows.push_back(static_cast<std::int64_t>(i));
    else if (t.table.valid[i]) t.train_rows.push_back(static_cast<std::int64_t>(i));
  }
  if (t.train_rows.size() < 2) throw InputError(features_csv.string() + ": fewer than two valid training rows");
}

// Standardisation from the training rows (float64 accumulation, population std).
void standardise(TrainingSet& t) {
  const std::size_t f = t.f;
  const auto& x = t.table.x;
  std::vector<double> mean(f, 0.0), stddev(f, 0.0);
  for (std::int64_t i : t.train_rows)
    for (std::size_t j = 0; j < f; ++j) mean[j] += x[static_cast<std::size_t>(i) * f + j];
  for (double& m : mean) m /= static_cast<double>(t.train_rows.size());
  for (std::int64_t i : t.train_rows)
    for (std::size_t j = 0; j < f; ++j) {
      const double e = x[static_cast<std::size_t>(i) * f + j] - mean[j];
      stddev[j] += e * e;
    }
  for (double& s : stddev) {
    s = std::sqrt(s / static_cast<double>(t.train_rows.size()));
    if (s < 1e-6) s = 1.0;
  }
  t.mean32.assign(mean.begin(), mean.end());
  t.std32.assign(stddev.begin(), stddev.end());
}

// The standardised inputs, labels and training index as tensors.
void build_tensors(TrainingSet& t) {
  const auto rows = static_cast<std::int64_t>(t.n), cols = static_cast<std::int64_t>(t.f);
  FeatureTable& table = t.table;
  const torch::Tensor raw = torch::from_blob(table.x.data(), {rows, cols}, torch::kFloat32);
  t.x = (raw - torch::tensor(t.mean32).unsqueeze(0)) / torch::tensor(t.std32).unsqueeze(0);
  // Invalid rows evaluate as all-zero raw features, as the reference does.
  torch::Tensor valid_mask = torch::from_blob(table.valid.data(), {rows}, torch::kInt8).to(torch::kBool);
  t.x = torch::where(valid_mask.unsqueeze(1), t.x,
                     ((torch::zeros({1, cols}) - torch::tensor(t.mean32).unsqueeze(0)) /
                      torch::tensor(t.std32).unsqueeze(0)).expand_as(t.x));
  t.d = torch::from_blob(table.range.data(), {rows}, torch::kFloat32).clone();
  t.h = torch::from_blob(table.heading.data(), {rows}, torch::kFloat32).clone();
  t.train_index = torch::tensor(t.train_rows, torch::kLong);
  for (std::int64_t i : t.train_rows) t.max_abs = std::max(t.max_abs, std::abs(static_cast<double>(table.range[i])));
}

TrainingSet training_set(const std::filesystem::path& features_csv, const HeadTrainingOptions& options) {
  TrainingSet t;
  t.table = io::read_training_table(features_csv, options.feature_names, options.progress, options.log);
  t.n = t.table.rows();
  t.f = t.table.names.size();
  split_rows(t, features_csv, options);
  standardise(t);
  build_tensors(t);
  return t;
}

std::shared_ptr<HeadNet> make_net(const HeadSpec& spec, const TrainingSet& t, const HeadTrainingOptions& options) {
  const int f = static_cast<int>(t.f);
  if (spec.family == "hierarchical") return std::make_shared<HierarchicalNet>(f, spec.hidden, spec.depth, options.dropout);
  if (spec.family == "specialist") return std::make_shared<SpecialistNet>(f, spec.hidden, spec.depth, options.dropout);
  if (spec.family == "bucket_hybrid") {
    return std::make_shared<BucketHybridNet>(f, spec.hidden, spec.depth, options.dropout, 15);
  }
  return std::make_shared<PublicMlpNet>(f, spec.hidden, options.dropout, t.max_abs);
}

// AdamW over shuffled batches of the training rows; the mean loss of each epoch.
std::vector<double> train_net(HeadNet& net, const HeadSpec& spec, const TrainingSet& t,
                              const HeadTrainingOptions& options) {
  torch::optim::AdamW optimizer(net.parameters(), torch::optim::AdamWOptions(options.learning_rate)
                                                      .weight_decay(options.weight_decay));
  const std::int64_t rows = t.train_index.size(0);
  const std::int64_t batches = (rows + options.batch_size - 1) / options.batch_size;
  io::Progress bar("training " + spec.name, static_cast<std::uint64_t>(options.epochs * batches), "batches",
                   options.log);
  std::vector<double> epoch_loss;
  net.train();
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    const torch::Tensor order = t.train_index.index_select(0, torch::randperm(rows, torch::kLong));
    double total = 0;
    for (std::int64_t b = 0; b < batches; ++b) {
      const torch::Tensor idx = order.slice(0, b * options.batch_size, std::min(rows, (b + 1) * options.batch_size));
      optimizer.zero_grad();
      const torch::Tensor loss = net.loss(t.x.index_select(0, idx), t.d.index_select(0, idx), t.h.index_select(0, idx));
      loss.backward();
      optimizer.step();
      total += loss.item<double>();
      if (options.progress) bar.update(static_cast<std::uint64_t>(epoch * batches + b + 1));
    }
    epoch_loss.push_back(total / static_cast<double>(batches));
  }
  if (options.progress) bar.finish();
  return epoch_loss;
}

// The released layout of a head's checkpoint.
Value released_checkpoint(HeadNet& net, const HeadSpec& spec, const TrainingSet& t, const HeadTrainingOptions& options,
                          const std::vector<double>& epoch_loss) {
  Value ckpt = Value::from_dict();
  ckpt.set("model_state_dict", state_dict(net));
  ckpt.set("feature_names", Value::from_strings(t.table.names));
  const std::vector<double> mean_list(t.mean32.begin(), t.mean32.end()), std_list(t.std32.begin(), t.std32.end());
  if (spec.family == "public_mlp") {
    ckpt.set("head_name", Value::from_string(spec.name));
    ckpt.set("feature_dim", Value::from_int(static_cast<std::int64_t>(t.f)));
    ckpt.set("hidden_dim", Value::from_int(spec.hidden));
    ckpt.set("dropout", Value::from_float(options.dropout));
    ckpt.set("target_column", Value::from_string("range_num"));
    ckpt.set("feature_mean", Value::from_floats(mean_list));
    ckpt.set("feature_std", Value::from_floats(std_list));
    ckpt.set("target_scale", Value::from_float(t.max_abs));
    ckpt.set("losses", Value::from_floats(epoch_loss));
    return ckpt;
  }
  ckpt.set("mean", Value::from_floats(mean_list));
  ckpt.set("std", Value::from_floats(std_list));
  Value args = Value::from_dict();
  args.set("hidden_dim", Value::from_int(spec.hidden));
  args.set(spec.family == "specialist" ? "n_blocks" : "depth", Value::from_int(spec.depth));
  args.set("dropout", Value::from_float(options.dropout));
  const char* architecture = spec.family == "specialist"      ? "distance_specialist"
                             : spec.family == "bucket_hybrid" ? "bucket_hybrid_head"
                                                              : "hierarchical_distance_head";
  args.set("architecture", Value::from_string(architecture));
  args.set("epochs", Value::from_int(options.epochs));
  args.set("seed", Value::from_int(static_cast<std::int64_t>(options.seed + spec.seed_offset)));
  ckpt.set("args", args);
  if (spec.family == "bucket_hybrid") {
    const auto& net_c = static_cast<BucketHybridNet&>(net);
    std::vector<double> centers;
    for (std::int64_t i = 0; i < net_c.centers.size(0); ++i) centers.push_back(net_c.centers[i].item<float>());
    auto vector_1d = [](const std::vector<double>& v) {
      return Value::from_ndarray(formats::Tensor::from_values({static_cast<std::int64_t>(v.size())}, v));
    };
    ckpt.set("bucket_centers", vector_1d(centers));
    ckpt.set("bucket_edges", vector_1d(net_c.edges));
  }
  return ckpt;
}

// One head trained, scored, saved (with its predictions) and summarised.
nlohmann::json train_head(const HeadSpec& spec, const TrainingSet& t, const std::filesystem::path& out_dir,
                          const HeadTrainingOptions& options) {
  torch::manual_seed(options.seed + spec.seed_offset);
  const std::shared_ptr<HeadNet> net = make_net(spec, t, options);
  const std::vector<double> epoch_loss = train_net(*net, spec, t, options);
  net->eval();
  net->finalize();
  torch::NoGradGuard no_grad;
  const torch::Tensor pred = net->predict(t.x).contiguous();
  const float* p = pred.data_ptr<float>();
  double train_err = 0, holdout_err = 0;
  for (std::int64_t i : t.train_rows) train_err += relative_distance_error(p[i], t.table.range[i]);
  for (std::int64_t i : t.holdout_rows) holdout_err += relative_distance_error(p[i], t.table.range[i]);

  const std::filesystem::path file = out_dir / (spec.name + ".pt");
  formats::save_torch_checkpoint(file, released_checkpoint(*net, spec, t, options, epoch_loss));
  if (options.write_predictions) {
    io::write_head_predictions(out_dir / ("predictions_" + spec.name + ".csv"), p, t.n);
  }
  return {{"head", spec.name},
          {"family", spec.family},
          {"checkpoint", file.string()},
          {"train_rows", t.train_rows.size()},
          {"holdout_rows", t.holdout_rows.size()},
          {"epochs", options.epochs},
          {"first_epoch_loss", epoch_loss.front()},
          {"last_epoch_loss", epoch_loss.back()},
          {"train_distance_rel_error", train_err / static_cast<double>(t.train_rows.size())},
          {"holdout_distance_rel_error",
           t.holdout_rows.empty() ? nlohmann::json() : nlohmann::json(holdout_err / t.holdout_rows.size())}};
}

}  // namespace

// LibTorch's errors (c10::Error) and allocation failures leave as rasr::DependencyError naming the table.
nlohmann::json train_heads_from_csv(const std::filesystem::path& features_csv, const std::filesystem::path& out_dir,
                                    const HeadTrainingOptions& options) try {
  if (options.epochs < 1 || options.batch_size < 1)
    throw InvalidArgument("fit::train_heads_from_csv: epochs and batch size must be >= 1");
  const TrainingSet t = training_set(features_csv, options);
  const std::vector<HeadSpec> specs = {
      {"distance_head_a", "hierarchical", options.hidden_dim, options.depth, 1},
      {"distance_head_b", "specialist", options.hidden_dim, options.depth, 2},
      {"distance_head_c", "bucket_hybrid", options.hidden_dim, options.depth, 3},
      {"distance_head_d", "specialist", std::max(8, options.hidden_dim / 2), options.depth + 1, 4},
      {"public_mlp", "public_mlp", 2 * options.hidden_dim, 0, 5},
  };
  nlohmann::json summary = nlohmann::json::array();
  std::filesystem::create_directories(out_dir);
  for (const auto& spec : specs) summary.push_back(train_head(spec, t, out_dir, options));
  return summary;
} catch (...) {
  rethrow_as_error(features_csv.string() + ": fit::train_heads_from_csv");
}

}  // namespace rasr::fit
