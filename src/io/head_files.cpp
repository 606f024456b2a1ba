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
#include "rasr/formats/atomic_file.hpp"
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

namespace {

using Clock = std::chrono::steady_clock;

// How one head takes its inputs from the shared table columns.
struct HeadInput {
  std::vector<Index> columns;  // table column of each of the head's features
  bool leading = false;        // columns are 0..n-1: use the table's left block directly
};

// One table holding every head's features: the first head's order, then any others' extras.
std::vector<std::string> shared_columns(const std::vector<DistanceHead>& heads, std::vector<HeadInput>& inputs) {
  std::vector<std::string> table_names;
  std::unordered_map<std::string, Index> table_index;
  inputs.assign(heads.size(), HeadInput{});
  std::set<std::string> names;
  for (std::size_t h = 0; h < heads.size(); ++h) {
    if (!names.insert(heads[h].name()).second) {
      throw InvalidArgument(fmt::format("two heads are named '{}'; both would write {}", heads[h].name(),
                                        head_output_file(heads[h].name())));
    }
    for (const auto& name : heads[h].feature_names()) {
      auto [it, added] = table_index.emplace(name, static_cast<Index>(table_names.size()));
      if (added) table_names.push_back(name);
      inputs[h].columns.push_back(it->second);
    }
    inputs[h].leading = true;
    for (std::size_t j = 0; j < inputs[h].columns.size(); ++j) {
      if (inputs[h].columns[j] != static_cast<Index>(j)) inputs[h].leading = false;
    }
  }
  return table_names;
}

// What the stages of one run share: the heads and their columns, the reader, the outputs, and
// each worker's scratch. Workspaces outlive the chunks: fresh ones per call re-faulted their
// pages every chunk.
struct HeadRun {
  HeadRun(const std::vector<DistanceHead>& heads_, const std::vector<fs::path>& features, const fs::path& out_dir,
          const HeadRunOptions& options_)
      : heads(heads_),
        options(options_),
        reader(features, shared_columns(heads_, inputs)),
        threads(thread_count(options_.threads)),
        eval_block(std::max<std::size_t>(1, options_.block_rows)),
        chunk(eval_block * threads),
        workspaces(threads),
        gathered(threads),
        preds(heads_.size()),
        thread_parse(threads),
        thread_eval(threads) {
    std::string header;
    for (const auto& m : reader.metadata_columns()) header += csv_field(m) + ",";
    header += "range_pred\r\n";
    for (const auto& head : heads) {
      outputs.push_back(std::make_unique<formats::AtomicFile>(out_dir / head_output_file(head.name())));
      outputs.back()->write(header);
    }
  }

  const std::vector<DistanceHead>& heads;
  const HeadRunOptions& options;
  std::vector<HeadInput> inputs;  // before reader: shared_columns() fills it
  FeatureTableReader reader;
  const unsigned threads;
  const std::size_t eval_block, chunk;
  std::vector<std::unique_ptr<formats::AtomicFile>> outputs;
  std::vector<rasr::heads::Workspace<float>> workspaces;
  std::vector<Matrix<float>> gathered;
  std::vector<Vector<float>> preds;  // per head, the chunk's predictions
  std::vector<double> thread_parse, thread_eval;
  double read_seconds = 0;
  std::string text;
  HeadRunReport report;
};

// Stage 1: the next chunk as text. Reading and splitting the CSV is sequential (one thread,
// ahead of the others).
bool read_chunk(HeadRun& run, RawFeatureBlock& raw) {
  const auto t0 = Clock::now();
  std::size_t want = run.chunk;
  if (run.options.limit) {
    const std::uint64_t left = run.options.limit - std::min(run.options.limit, run.reader.rows_read());
    want = static_cast<std::size_t>(std::min<std::uint64_t>(want, left));
  }
  const bool got = want > 0 && run.reader.read_raw(want, raw);
  run.read_seconds += seconds_since(t0);
  return got;
}

// Stage 2: each worker converts a block of rows to numbers and evaluates every head on it while
// the numbers are in cache. The blocks are predict()'s (eval_block rows from the chunk's
// start), so the results are the same bits.
void evaluate_chunk(HeadRun& run, RawFeatureBlock& raw, FeatureBlock& block) {
  raw.prepare(block);
  const std::size_t rows = raw.rows();
  for (auto& p : run.preds) p.resize(static_cast<Index>(rows));
  const std::size_t blocks = (rows + run.eval_block - 1) / run.eval_block;
  parallel_for(blocks, run.threads, [&](std::size_t b, unsigned t) {
    const std::size_t r0 = b * run.eval_block, n = std::min(run.eval_block, rows - r0);
    const auto t0 = Clock::now();
    raw.convert(r0, r0 + n, block);
    const auto t1 = Clock::now();
    const auto values = block.values.middleRows(static_cast<Index>(r0), static_cast<Index>(n));
    for (std::size_t h = 0; h < run.heads.size(); ++h) {
      float* out = run.preds[h].data() + r0;
      if (run.inputs[h].leading) {
        run.heads[h].predict_block(values.leftCols(run.heads[h].input_dim()), out, run.workspaces[t]);
      } else {
        run.gathered[t] = values(Eigen::all, run.inputs[h].columns);
        run.heads[h].predict_block(run.gathered[t], out, run.workspaces[t]);
      }
    }
    run.thread_parse[t] += std::chrono::duration<double>(t1 - t0).count();
    run.thread_eval[t] += seconds_since(t1);
  });
}

// Stage 3: the chunk's rows appended to every head's file.
void write_chunk(HeadRun& run, const FeatureBlock& block) {
  const auto t0 = Clock::now();
  const auto& meta = run.reader.metadata_columns();
  const Index rows = block.rows();
  for (std::size_t h = 0; h < run.heads.size(); ++h) {
    run.text.clear();
    for (Index r = 0; r < rows; ++r) {
      for (std::size_t m = 0; m < meta.size(); ++m) {
        run.text += csv_field(block.meta(r, m));
        run.text += ',';
      }
      append_fixed(run.text, static_cast<double>(run.preds[h][r]), 6);
      run.text += "\r\n";
    }
    run.outputs[h]->write(run.text);
  }
  run.report.eval_seconds += seconds_since(t0);
  run.report.rows += static_cast<std::uint64_t>(rows);
}

// Rows are estimated from the bytes the first chunk took.
std::unique_ptr<Progress> start_progress(const HeadRun& run) {
  const double per_row =
      static_cast<double>(run.reader.bytes_read()) / std::max<double>(1, static_cast<double>(run.reader.rows_read()));
  std::uint64_t total = static_cast<std::uint64_t>(static_cast<double>(run.reader.total_bytes()) / per_row + 0.5);
  if (run.options.limit) total = std::min(total, run.options.limit);
  return std::make_unique<Progress>("rasr-heads", total, "rows", run.options.log);
}

}  // namespace

HeadRunReport run_heads(const std::vector<DistanceHead>& heads, const std::vector<fs::path>& features,
                        const fs::path& out_dir, const HeadRunOptions& options) {
  const auto start = Clock::now();
  if (heads.empty()) throw InvalidArgument("io::run_heads: no heads given");
  if (features.empty()) throw InvalidArgument("io::run_heads: no feature files given");
  HeadRun run(heads, features, out_dir, options);
  std::unique_ptr<Progress> progress;
  RawFeatureBlock raw_current, raw_next;
  FeatureBlock current;
  bool have = read_chunk(run, raw_current);
  while (have) {
    if (!progress && options.progress) progress = start_progress(run);
    // The next chunk is read while this one is converted and evaluated: reading is sequential,
    // so it overlaps both (on one thread, one after the other).
    parallel_for(2, run.threads >= 2 ? 2 : 1, [&](std::size_t task, unsigned) {
      if (task == 0) evaluate_chunk(run, raw_current, current);
      else have = read_chunk(run, raw_next);
    });
    write_chunk(run, current);
    if (progress) progress->update(run.report.rows);
    std::swap(raw_current, raw_next);
  }
  for (auto& out : run.outputs) {
    out->commit();
    run.report.outputs.push_back(out->target());
  }
  if (progress) progress->finish();
  HeadRunReport report = std::move(run.report);
  report.read_seconds = run.read_seconds;
  report.parse_seconds = run.thread_parse[0];
  report.eval_seconds += run.thread_eval[0];
  report.seconds = seconds_since(start);
  return report;
}

}  // namespace rasr::io
