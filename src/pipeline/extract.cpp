// rasr::pipeline::extract: the feature table (and geometric heading) of a split, with the
// encoder cache and symmetric reuse. See include/rasr/pipeline/extract.hpp.
#include "rasr/pipeline/extract.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "encoder_cache.hpp"
#include "rasr/backbone.hpp"
#include "rasr/calibration.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/manifest.hpp"
#include "rasr/io/ordered_table.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/io/shard_identity.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/pair_features.hpp"

namespace rasr::pipeline {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;


// "<stage>:<error kind>:<first line of the message>", the reference's failure_reason form.
std::string failure_reason(const char* stage, const std::exception& e) {
  const auto* error = dynamic_cast<const Error*>(&e);
  const char* kind = error ? class_name(error->kind()) : "RuntimeError";
  std::string message = e.what();
  message = message.substr(0, message.find('\n'));
  return fmt::format("{}:{}:{}", stage, kind, message);
}

// One row of the shard: its metadata, and once prepared its resolved images or its failure.
struct Job {
  io::FeatureRow row;        // metadata filled; result fields set when computed
  fs::path json_path;        // JSON walk only: labels and images are read from it
  bool from_json = false;
  fs::path path_a, path_b;   // resolved
  std::string failure;       // set when the record stage failed
};

// The one context of an extraction, filled stage by stage (extract() below lists the stages).
struct Run {
  explicit Run(const ExtractOptions& o) : options(o), cache(o.cache_mb << 20) {}
  Run(const Run&) = delete;
  Run& operator=(const Run&) = delete;

  const ExtractOptions& options;
  ExtractSummary summary;
  // list_pairs, select_shard: the split's pairs, the rows of this shard, its identity.
  fs::path image_root;
  std::vector<Job> all;
  std::vector<std::size_t> rows;  // indices into `all`
  std::optional<io::ShardIdentity> identity;
  // load_model
  std::optional<backbone::Mast3r> loaded;
  const backbone::Mast3r* model = nullptr;
  image::PreprocessOptions prep;
  // open_tables (the writers before the ordered tables that refer to them), plan
  std::unique_ptr<io::FeatureTableWriter> feature_table;
  std::unique_ptr<io::OrderedTable> features;
  std::unique_ptr<io::TableWriter> heading_table;
  std::unique_ptr<io::OrderedTable> heading;  // null: no heading table
  std::vector<std::size_t> todo;                  // indices into `all`, manifest order
  // compute_rows
  detail::EncoderCache cache;
  descriptor::Workspace workspace;
  std::optional<io::Progress> progress;
  std::unordered_set<std::string> unreadable;  // cache keys of images that failed to load
};

void prepare(Job& job, const fs::path& image_root) {
  const char* stage = "record";
  try {
    if (job.from_json) {
      const io::PairLabels labels = io::read_pair_json(job.json_path);
      job.row.image_a = labels.image_a;
      job.row.image_b = labels.image_b;
      job.row.heading_num = labels.heading_num;
      job.row.range_num = labels.range_num;
    }
    job.path_a = io::require_image(image_root, job.row.image_a);
    job.path_b = io::require_image(image_root, job.row.image_b);
  } catch (const std::exception& e) {
    job.failure = failure_reason(stage, e);
  }
}

std::vector<std::string> heading_metadata(const io::FeatureRow& row) {
  return {std::to_string(row.manifest_index), row.scene_id, row.pair_id, row.json_rel_path, row.image_a, row.image_b};
}

// The features of one ordered pair's outputs (rasr::pair_features, as the navigator computes
// them), written to both tables.
void finish(Run& run, Job& job, const backbone::PairOutputs* outputs, const char* failed_stage = nullptr,
            const std::exception* error = nullptr) {
  io::FeatureRow& row = job.row;
  double phi = std::numeric_limits<double>::quiet_NaN(), distance_geo = phi;
  if (outputs) {
    PairFeatureOptions options;
    options.descriptor.threads = run.options.descriptor_threads;
    if (run.heading) options.geometric = run.options.geometric;
    try {
      const PairFeatures f = pair_features(*outputs, options, run.workspace);
      row.features.assign(f.descriptor.begin(), f.descriptor.end());
      row.is_valid = true;
      if (f.geometric) {
        phi = f.geometric->heading_deg;
        distance_geo = f.geometric->distance_geo;
      } else if (f.geometric_error) {
        ++run.summary.heading_failed;
        io::log(run.options.log, LogLevel::warning,
                fmt::format("{}: manifest_index {}: no geometric heading: {}", run.options.progress_label,
                            row.manifest_index, f.geometric_failure()));
      }
    } catch (const std::exception& e) {
      row.is_valid = false;
      row.features.clear();
      row.failure_reason = failure_reason("stats", e);
    }
  } else {
    row.is_valid = false;
    row.features.clear();
    row.failure_reason = error ? failure_reason(failed_stage, *error) : job.failure;
  }
  if (row.is_valid) {
    ++run.summary.valid;
  } else {
    ++run.summary.failed;
    run.summary.failed_indices.push_back(row.manifest_index);
    io::log(run.options.log, LogLevel::warning,
            fmt::format("{}: manifest_index {} ({}): {}", run.options.progress_label, row.manifest_index,
                        row.json_rel_path, row.failure_reason));
  }
  if (is_self_pair(row.image_a, row.image_b)) ++run.summary.self_pairs;
  run.features->put(row.manifest_index, io::feature_table_line(row, run.feature_table->feature_count()));
  if (run.heading)
    run.heading->put(row.manifest_index, io::geometric_headings_line(heading_metadata(row), phi, distance_geo));
  ++run.summary.written;
}

// Every row finished so far to disk (a block of the table, or its .pending file).
void sync(Run& run) {
  run.features->flush();
  if (run.heading) run.heading->flush();
}

// The per-pair path: forward_pair on the two images, as rasr-extract always did.
void run_plain(Run& run, Job& job) {
  if (!job.failure.empty()) return finish(run, job, nullptr);
  const char* stage = "prepare";
  try {
    const xt::xtensor<float, 4> input_a = image::load_image(job.path_a, run.prep);
    const xt::xtensor<float, 4> input_b = image::load_image(job.path_b, run.prep);
    stage = "forward";
    const auto start = Clock::now();
    const backbone::PairOutputs outputs = run.model->forward_pair(input_a, input_b);
    job.row.pair_wall_seconds = seconds_since(start);
    run.summary.encoder_runs += 2;
    run.summary.direction_runs += 2;
    finish(run, job, &outputs);
  } catch (const std::exception& e) {
    finish(run, job, nullptr, stage, &e);
  }
}

std::string cache_key(const fs::path& path, int image_size) { return fmt::format("{}@{}", path.string(), image_size); }

// Encoded image of `path`, from the cache or computed (and cached). Empty when the image cannot
// be loaded or encoded: the caller then takes the per-pair path, which reports the error as it
// always did.
backbone::EncodedImage encoded(Run& run, const fs::path& path, double& seconds) {
  const std::string key = cache_key(path, run.options.image_size);
  if (backbone::EncodedImage hit = run.cache.find(key); !hit.empty()) {
    ++run.summary.encoder_cache_hits;
    return hit;
  }
  if (run.unreadable.count(key)) return {};
  xt::xtensor<float, 4> input;
  try {
    input = image::load_image(path, run.prep);
  } catch (const std::exception&) {
    run.unreadable.insert(key);
    return {};
  }
  const auto start = Clock::now();
  backbone::EncodedImage out;
  try {
    out = run.model->encode(input);
  } catch (const std::exception&) {  // e.g. a DependencyError: the per-pair path records it on each row
    run.unreadable.insert(key);
    return {};
  }
  seconds += seconds_since(start);
  ++run.summary.encoder_runs;
  run.cache.insert(key, out);
  return out;
}

// One unordered pair {x, y}: both directions decoded once, serving every row of `jobs` (rows
// (x, y) and (y, x), repeats included).
void run_group(Run& run, const fs::path& x, const fs::path& y, const std::vector<Job*>& jobs) {
  double seconds = 0;
  const backbone::EncodedImage ex = encoded(run, x, seconds);
  const backbone::EncodedImage ey = x == y ? ex : encoded(run, y, seconds);
  // An unreadable image, or two working sizes: the per-pair path gives each row its usual error.
  if (ex.empty() || ey.empty() || ex.height() != ey.height() || ex.width() != ey.width()) {
    for (Job* job : jobs) run_plain(run, *job);
    return;
  }
  std::optional<backbone::PairOutputs> xy, yx;
  const char* stage = "forward";
  try {
    const auto start = Clock::now();
    const backbone::DirectionOutputs dxy = run.model->decode(ex, ey);
    const backbone::DirectionOutputs dyx = x == y ? dxy : run.model->decode(ey, ex);
    seconds += seconds_since(start);
    run.summary.direction_runs += x == y ? 1 : 2;
    bool want_xy = false, want_yx = false;
    for (const Job* job : jobs) (job->path_a == x ? want_xy : want_yx) = true;
    if (want_xy) xy = backbone::PairOutputs::from_directions(dxy, dyx);
    if (want_yx) yx = backbone::PairOutputs::from_directions(dyx, dxy);
  } catch (const std::exception& e) {
    for (Job* job : jobs) finish(run, *job, nullptr, stage, &e);
    return;
  }
  // The backbone time of the group, shared by the rows it serves.
  const double share = seconds / static_cast<double>(jobs.size());
  for (Job* job : jobs) {
    job->row.pair_wall_seconds = share;
    finish(run, *job, job->path_a == x ? &*xy : &*yx);
  }
}

// The rows of one scene, reused as much as the cache allows: rows are grouped by unordered pair
// of images; images are numbered in order of first appearance and cut into tiles of half the
// cache's capacity, and groups are taken tile pair by tile pair, so that every image of the two
// tiles in use stays cached (one tile: each image is encoded once).
void run_scene(Run& run, std::vector<Job*>& jobs) {
  std::unordered_map<std::string, std::size_t> image_number;
  const auto number = [&](const fs::path& p) {
    return image_number.emplace(p.string(), image_number.size()).first->second;
  };
  std::map<std::pair<std::size_t, std::size_t>, std::vector<Job*>> groups;
  for (Job* job : jobs) {
    if (!job->failure.empty()) {
      finish(run, *job, nullptr);
      continue;
    }
    const std::size_t a = number(job->path_a), b = number(job->path_b);
    groups[{std::min(a, b), std::max(a, b)}].push_back(job);
  }
  // Bytes of one entry: the largest seen, else the analytic bound of a square working size.
  const backbone::Mast3rConfig& c = run.model->config();
  const std::size_t side = static_cast<std::size_t>(run.options.image_size / c.patch_size);
  const std::size_t bound = side * side * static_cast<std::size_t>(c.enc_embed_dim + c.dec_embed_dim) * sizeof(float);
  const std::size_t entry = std::max<std::size_t>(1, run.cache.largest_entry() ? run.cache.largest_entry() : bound);
  const std::size_t tile = std::max<std::size_t>(1, run.cache.capacity() / entry / 2);
  std::vector<std::pair<std::size_t, std::size_t>> order;
  for (const auto& g : groups) order.push_back(g.first);
  std::stable_sort(order.begin(), order.end(), [&](const auto& p, const auto& q) {
    return std::make_pair(p.first / tile, p.second / tile) < std::make_pair(q.first / tile, q.second / tile);
  });
  for (const auto& key : order) {
    const std::vector<Job*>& group = groups[key];
    const Job& first = *group.front();
    const bool forward = number(first.path_a) == key.first;
    run_group(run, forward ? first.path_a : first.path_b, forward ? first.path_b : first.path_a, group);
    if (run.features->unsynced() >= run.options.flush_every) sync(run);
    if (run.progress) run.progress->update(run.summary.written);
  }
}

// Stage 1: the pairs, from the manifest or the JSON walk (whose JSONs are read when their
// scene comes up), and where their images resolve.
void list_pairs(Run& run) {
  const ExtractOptions& options = run.options;
  if (options.manifest) {
    if (options.image_root) {
      run.image_root = *options.image_root;
    } else {
      if (options.data_root.empty())
        throw InvalidArgument("pipeline::extract: a manifest needs the data root or the image root");
      run.image_root = io::find_layout(options.data_root, options.split).image_root;
    }
    for (io::PairRecord& r : io::read_manifest(*options.manifest)) {
      Job job;
      job.row.manifest_index = r.manifest_index;
      job.row.scene_id = std::move(r.scene_id);
      job.row.pair_id = std::move(r.pair_id);
      job.row.json_rel_path = std::move(r.json_rel_path);
      job.row.image_a = std::move(r.image_a);
      job.row.image_b = std::move(r.image_b);
      job.row.heading_num = r.heading_num;
      job.row.range_num = r.range_num;
      run.all.push_back(std::move(job));
    }
  } else {
    const io::DatasetLayout layout = io::find_layout(options.data_root, options.split, options.image_root);
    run.image_root = layout.image_root;
    for (io::PairFile& pair : io::list_pairs(layout.split_root)) {
      Job job;
      job.from_json = true;
      job.json_path = std::move(pair.json_path);
      job.row.manifest_index = pair.manifest_index;
      job.row.scene_id = std::move(pair.scene_id);
      job.row.pair_id = std::move(pair.pair_id);
      job.row.json_rel_path = std::move(pair.json_rel_path);
      run.all.push_back(std::move(job));
    }
  }
  run.summary.total_pairs = run.all.size();
}

// Stage 2: this shard's rows (whole scenes), cut to the limit, and the shard's identity, so that
// rasr-merge can prove the set of shards complete.
void select_shard(Run& run) {
  const ExtractOptions& options = run.options;
  if (options.num_shards > 1) {
    io::PairListDigest digest;
    for (const Job& job : run.all)
      digest.add(job.row.manifest_index, job.row.scene_id, job.row.pair_id, job.row.json_rel_path);
    run.identity = io::ShardIdentity{options.num_shards, options.shard_id, run.all.size(), 0, digest.hex()};
  }
  std::vector<std::string> scenes;
  scenes.reserve(run.all.size());
  for (const Job& job : run.all) scenes.push_back(job.row.scene_id);
  run.rows = io::scene_shard_rows(scenes, options.shard_id, options.num_shards);
  run.summary.shard_rows = run.rows.size();
  if (run.identity) run.identity->shard_rows = run.rows.size();
  if (options.limit && run.rows.size() > options.limit) run.rows.resize(options.limit);
}

// Stage 3: the model, before any output is touched, so that a bad checkpoint fails first.
void load_model(Run& run, const backbone::Mast3r* model) {
  if (!model) {
    run.loaded.emplace(
        backbone::Mast3r::load(run.options.checkpoint, run.options.backbone));
    model = &*run.loaded;
  }
  run.model = model;
  run.prep.size = run.options.image_size;
  run.prep.patch_size = model->config().patch_size;
}

// Stage 4: the feature table and the heading table, new or resumed.
void open_tables(Run& run) {
  const ExtractOptions& options = run.options;
  const auto& names = descriptor::feature_names();
  run.feature_table = std::make_unique<io::FeatureTableWriter>(
      options.out, std::vector<std::string>(names.begin(), names.end()), options.resume);
  run.features = std::make_unique<io::OrderedTable>(*run.feature_table, options.resume);
  if (options.heading_out) {
    run.heading_table = std::make_unique<io::TableWriter>(
        *options.heading_out, io::geometric_headings_header(io::heading_metadata_columns()), options.resume);
    run.heading = std::make_unique<io::OrderedTable>(*run.heading_table, options.resume);
  }
  run.summary.already = run.feature_table->existing().size();
}

// Stage 5: this run's rows, those missing from either table, in manifest order; and the order in
// which each table expects its rows.
void plan(Run& run) {
  std::vector<std::size_t> feature_order, heading_order;
  for (std::size_t r : run.rows) {
    const std::size_t index = run.all[r].row.manifest_index;
    if (!run.features->has(index) || (run.heading && !run.heading->has(index))) run.todo.push_back(r);
    // Rows waiting in a .pending file are not computed again but still go into the table.
    if (!run.feature_table->has(index)) feature_order.push_back(index);
    if (run.heading && !run.heading_table->has(index)) heading_order.push_back(index);
  }
  run.features->expect(std::move(feature_order));
  if (run.heading) run.heading->expect(std::move(heading_order));
  const ExtractOptions& options = run.options;
  io::log(options.log, LogLevel::info,
          fmt::format("{}: {} pairs, shard {}/{} = {} rows (scenes kept whole), {} to do, {}", options.progress_label,
                      run.all.size(), options.shard_id, options.num_shards, run.summary.shard_rows, run.todo.size(),
                      options.reuse ? fmt::format("encoder cache {} MiB", options.cache_mb) : std::string("no reuse")));
}

// Stage 6: the rows to do, scene by scene in order of first appearance.
void compute_rows(Run& run) {
  const ExtractOptions& options = run.options;
  if (options.progress) run.progress.emplace(options.progress_label, run.todo.size(), "pairs", options.log);
  std::unordered_map<std::string, std::vector<Job*>> by_scene;
  std::vector<std::string> scene_order;
  for (std::size_t r : run.todo) {
    auto [it, fresh] = by_scene.try_emplace(run.all[r].row.scene_id);
    if (fresh) scene_order.push_back(it->first);
    it->second.push_back(&run.all[r]);
  }
  for (const std::string& scene : scene_order) {
    std::vector<Job*>& jobs = by_scene[scene];
    for (Job* job : jobs) prepare(*job, run.image_root);
    if (options.reuse) {
      run_scene(run, jobs);
    } else {
      for (Job* job : jobs) {
        run_plain(run, *job);
        if (run.features->unsynced() >= options.flush_every) sync(run);
        if (run.progress) run.progress->update(run.summary.written);
      }
    }
    if (run.progress) run.progress->update(run.summary.written);
    for (Job* job : jobs) *job = Job{};  // the scene's rows are written or waiting on disk
  }
}

// Stage 7: the tables renamed into place, the shard identities beside them, the summary.
void commit(Run& run) {
  sync(run);
  run.features->commit();
  if (run.heading) run.heading->commit();
  if (run.identity) {
    io::write_shard_identity(run.options.out, *run.identity);
    if (run.options.heading_out) io::write_shard_identity(*run.options.heading_out, *run.identity);
  }
  if (run.progress) run.progress->finish();
  std::sort(run.summary.failed_indices.begin(), run.summary.failed_indices.end());
  run.summary.cache_peak_bytes = run.cache.peak_bytes();
}

}  // namespace

// A dependency's exception that escapes the per-pair handling (the tables, the cache) leaves as a
// rasr::DependencyError naming the output (rasr/dependency_error.hpp).
ExtractSummary extract(const ExtractOptions& options, const backbone::Mast3r* model) try {
  const auto start = Clock::now();
  if (options.flush_every == 0) throw InvalidArgument("pipeline::extract: flush_every must be positive");
  Run run(options);
  list_pairs(run);
  select_shard(run);
  // This call's threads, on this thread only (the process-wide count stays the caller's).
  const backbone::ThreadScope threads(options.threads);
  load_model(run, model);
  open_tables(run);
  plan(run);
  compute_rows(run);
  commit(run);
  run.summary.seconds = seconds_since(start);
  run.summary.peak_rss_bytes = io::peak_rss_bytes();
  return std::move(run.summary);
} catch (...) {
  rethrow_as_error("pipeline::extract: " + options.out.string());
}

}  // namespace rasr::pipeline
