#include "rasr/io/config.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/io/paths.hpp"

namespace rasr::io {
namespace {

using nlohmann::json;

// Edit distance (insertions, deletions, substitutions, adjacent swaps) of two short keys.
std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[a.size()][b.size()];
}

// A cursor into a JSON document that knows its own path, so every error can say where.
class Node {
 public:
  Node(const json& value, std::string source, std::string path = "")
      : value_(&value), source_(std::move(source)), path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw ConfigError(fmt::format("{}: {}: {}", source_, path_.empty() ? "/" : path_, what));
  }

  const json& raw() const { return *value_; }
  const std::string& path() const { return path_; }
  bool has(const std::string& key) const { return value_->is_object() && value_->contains(key); }

  Node at(const std::string& key) const {
    if (!value_->is_object()) fail("expected an object");
    auto it = value_->find(key);
    if (it == value_->end()) {
      throw ConfigError(fmt::format("{}: {}/{}: missing key", source_, path_, key));
    }
    return Node(*it, source_, path_ + "/" + key);
  }

  Node at(std::size_t index) const { return Node((*value_)[index], source_, path_ + "/" + std::to_string(index)); }

  std::size_t array_size() const {
    if (!value_->is_array()) fail("expected an array");
    return value_->size();
  }

  double number() const {
    if (!value_->is_number()) fail(fmt::format("expected a number, got {}", formats::json_excerpt(*value_)));
    return value_->get<double>();
  }

  double number_or(const std::string& key, double fallback) const { return has(key) ? at(key).number() : fallback; }

  std::string string() const {
    if (!value_->is_string()) fail(fmt::format("expected a string, got {}", formats::json_excerpt(*value_)));
    return value_->get<std::string>();
  }

  bool boolean() const {
    if (!value_->is_boolean()) fail(fmt::format("expected true or false, got {}", formats::json_excerpt(*value_)));
    return value_->get<bool>();
  }

  // Keys of this object must be among `known`. With `others_allowed` (objects that also carry
  // free-form metadata) other keys pass unless they look like a misspelling of a known one, which
  // would otherwise silently fall back to its default.
  void check_keys(std::initializer_list<const char*> known, bool others_allowed) const {
    if (!value_->is_object()) fail("expected an object");
    for (const auto& item : value_->items()) {
      const std::string& key = item.key();
      bool ok = false;
      const char* near = nullptr;
      for (const char* k : known) {
        if (key == k) ok = true;
        else if (key.size() > 3 && edit_distance(key, k) <= (key.size() > 6 ? 2u : 1u)) near = k;
      }
      if (ok) continue;
      if (near) {
        throw ConfigError(fmt::format("{}: {}/{}: unknown key (did you mean '{}'?)", source_, path_, key, near));
      }
      if (!others_allowed) {
        std::string list;
        for (const char* k : known) list += (list.empty() ? "" : ", ") + std::string(k);
        throw ConfigError(fmt::format("{}: {}/{}: unknown key (expected {})", source_, path_, key, list));
      }
    }
  }

  std::vector<double> numbers() const {
    std::vector<double> out(array_size());
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = at(i).number();
    return out;
  }

 private:
  const json* value_;
  std::string source_;
  std::string path_;
};

AffineSnap<double> parse_affine(const Node& node) {
  node.check_keys({"scale", "bias", "step", "offset", "snap_offset"}, false);
  AffineSnap<double> p;
  p.scale = node.at("scale").number();
  p.bias = node.at("bias").number();
  p.step = node.at("step").number();
  // The reference accepts either spelling of the grid offset.
  p.offset = node.has("offset") ? node.at("offset").number() : node.number_or("snap_offset", 0.0);
  try {
    p.validate("params");
  } catch (const ConfigError& e) {
    node.fail(std::string(e.what()).substr(std::string("params: ").size()));
  }
  return p;
}

// Runs a validating constructor and re-throws its message with the file and JSON path.
template <class F>
auto with_context(const Node& node, F&& make) {
  try {
    return make();
  } catch (const ConfigError& e) {
    node.fail(e.what());
  }
}

json affine_to_json(const AffineSnap<double>& p) {
  json j = {{"scale", p.scale}, {"bias", p.bias}, {"step", p.step}};
  if (p.offset != 0.0) j["offset"] = p.offset;
  return j;
}

}  // namespace

json read_json_file(const std::filesystem::path& path) {
  return parse_json_text(formats::read_input_file(path, formats::kMaxJsonBytes, ErrorKind::config), path.string());
}

json parse_json_text(std::string_view text, const std::string& source) {
  return formats::parse_json<ConfigError>(text, source);
}

CalibrationConfig parse_calibration_config(const json& document, const std::string& source) {
  const Node root(document, source);
  if (!document.is_object()) root.fail("expected a JSON object");
  CalibrationConfig config;

  root.check_keys({"stacker_candidate", "params", "segment_params", "head_names", "mode", "decoder", "intervals"}, true);
  const Node stacker = root.at("stacker_candidate");
  stacker.check_keys({"name", "gate", "boundaries", "weights"}, false);
  const Gate gate = with_context(stacker.at("gate"), [&] { return Gate::parse(stacker.at("gate").string()); });
  std::vector<double> boundaries = stacker.at("boundaries").numbers();
  const Node weights_node = stacker.at("weights");
  std::vector<std::vector<double>> weights(weights_node.array_size());
  for (std::size_t b = 0; b < weights.size(); ++b) weights[b] = weights_node.at(b).numbers();
  config.stacker = with_context(stacker, [&] { return ConvexStacker<double>(gate, boundaries, weights); });

  const std::size_t buckets = config.stacker.buckets();
  const Node params = root.at("params");
  const bool has_segments = root.has("segment_params");
  typename RegimeCalibrator<double>::Cells cells(buckets);
  for (std::size_t b = 0; b < buckets; ++b) {
    const Node bucket = params.at(std::to_string(b));
    for (int s = 0; s < 2; ++s) {
      const std::string sign = s == 0 ? "pos" : "neg";
      cells[b][s].params = parse_affine(bucket.at(sign));
      const std::string key = fmt::format("{}_{}", b, sign);
      if (has_segments && root.at("segment_params").has(key)) {
        const Node seg = root.at("segment_params").at(key);
        seg.check_keys({"std_cuts", "params"}, false);
        SpreadSegments<double> segments;
        segments.std_cuts = seg.at("std_cuts").numbers();
        const Node seg_params = seg.at("params");
        for (std::size_t i = 0; i < seg_params.array_size(); ++i) segments.params.push_back(parse_affine(seg_params.at(i)));
        with_context(seg, [&] {
          segments.validate("segment");
          return 0;
        });
        cells[b][s].segments = std::move(segments);
      }
    }
  }
  config.regimes = with_context(params, [&] { return RegimeCalibrator<double>(cells); });

  if (root.has("head_names")) {
    const Node names = root.at("head_names");
    for (std::size_t i = 0; i < names.array_size(); ++i) config.head_names.push_back(names.at(i).string());
    if (config.head_names.size() != config.stacker.heads()) {
      names.fail(fmt::format("lists {} heads but the stacker weights have {} columns", config.head_names.size(),
                             config.stacker.heads()));
    }
  }
  if (root.has("mode")) config.mode = root.at("mode").string();
  if (root.has("decoder")) config.decoder = parse_decoder(document.at("decoder"), source + ": /decoder");
  if (root.has("intervals")) config.intervals = parse_intervals(document.at("intervals"), source + ": /intervals", buckets);
  for (const auto& [key, value] : document.items()) {
    if (key != "stacker_candidate" && key != "params" && key != "segment_params" && key != "head_names" && key != "mode" &&
        key != "decoder" && key != "intervals") {
      config.metadata[key] = value;
    }
  }
  if (stacker.has("name")) config.stacker_name = stacker.at("name").string();
  return config;
}

HeadingTransform<double> parse_heading_transform(const json& document, const std::string& source) {
  const Node root(document, source);
  if (!document.is_object()) root.fail("expected a JSON object");
  root.check_keys({"scale", "bias", "snap_step", "snap_offset", "wrap"}, true);
  HeadingTransform<double> t;
  // Defaults as in the reference: identity, no snap, wrapped.
  t.scale = root.number_or("scale", 1.0);
  t.bias = root.number_or("bias", 0.0);
  if (root.has("snap_step")) t.snap_step = root.at("snap_step").number();
  t.snap_offset = root.number_or("snap_offset", 0.0);
  if (root.has("wrap")) t.wrap = root.at("wrap").boolean();
  with_context(root, [&] {
    t.validate("heading transform");
    return 0;
  });
  return t;
}

CalibrationConfig load_calibration_config(const std::filesystem::path& path) {
  return parse_calibration_config(read_json_file(path), path.string());
}

HeadingTransform<double> load_heading_transform(const std::filesystem::path& path) {
  return parse_heading_transform(read_json_file(path), path.string());
}

Calibration load_calibration(const std::filesystem::path& config_path, const std::filesystem::path& heading_path) {
  CalibrationConfig config = load_calibration_config(config_path);
  HeadingTransform<double> heading = load_heading_transform(heading_path);
  Calibration calibration(std::move(config.stacker), std::move(config.regimes), heading, std::move(config.head_names));
  calibration.set_decoder(std::move(config.decoder));
  calibration.set_intervals(std::move(config.intervals));
  return calibration;
}

Calibration load_release_calibration() {
  const auto dir = release_dir();
  return load_calibration(dir / "lastmeter_config.json", dir / "heading_transform.json");
}

json to_json(const CalibrationConfig& config) {
  json j = config.metadata;
  j["mode"] = config.mode;
  if (!config.head_names.empty()) j["head_names"] = config.head_names;
  json stacker = {{"gate", config.stacker.gate().name()},
                  {"boundaries", config.stacker.boundaries()},
                  {"weights", config.stacker.weights()}};
  if (!config.stacker_name.empty()) stacker["name"] = config.stacker_name;
  j["stacker_candidate"] = stacker;
  json params = json::object();
  json segments = json::object();
  const auto& cells = config.regimes.cells();
  for (std::size_t b = 0; b < cells.size(); ++b) {
    for (int s = 0; s < 2; ++s) {
      const std::string sign = s == 0 ? "pos" : "neg";
      params[std::to_string(b)][sign] = affine_to_json(cells[b][s].params);
      if (const auto& seg = cells[b][s].segments) {
        json list = json::array();
        for (const auto& p : seg->params) list.push_back(affine_to_json(p));
        segments[fmt::format("{}_{}", b, sign)] = {{"std_cuts", seg->std_cuts}, {"params", list}};
      }
    }
  }
  j["params"] = params;
  if (!segments.empty()) j["segment_params"] = segments;
  if (config.decoder.enabled()) j["decoder"] = to_json(config.decoder);
  if (config.intervals) j["intervals"] = to_json(*config.intervals);
  return j;
}

json to_json(const HeadingTransform<double>& t) {
  json j = {{"scale", t.scale}, {"bias", t.bias}, {"wrap", t.wrap}};
  if (t.snap_step) {
    j["snap_step"] = *t.snap_step;
    j["snap_offset"] = t.snap_offset;
  }
  return j;
}

void save_calibration_config(const std::filesystem::path& path, const CalibrationConfig& config) {
  formats::write_file_atomically(path, to_json(config).dump(2) + "\n");
}

void save_heading_transform(const std::filesystem::path& path, const HeadingTransform<double>& transform,
                            const json& metadata) {
  json j = metadata.is_object() ? metadata : json::object();
  j.update(to_json(transform));
  formats::write_file_atomically(path, j.dump(2) + "\n");
}

// ----------------------------------------------------------------- the "intervals" entry

namespace {

Interval parse_interval(const Node& node) {
  if (node.array_size() != 2) node.fail("expected [lo, hi]");
  const Interval i{node.at(0).number(), node.at(1).number()};
  if (!(std::isfinite(i.lo) && std::isfinite(i.hi) && i.lo <= i.hi)) {
    node.fail(fmt::format("expected finite lo <= hi, got [{}, {}]", i.lo, i.hi));
  }
  return i;
}

ErrorBounds parse_bounds(const Node& node) {
  ErrorBounds b;
  b.distance_m = parse_interval(node.at("distance_m"));
  b.heading_deg = parse_interval(node.at("heading_deg"));
  const double rows = node.number_or("rows", 0.0);
  if (!(rows >= 0 && rows == std::floor(rows))) node.fail(fmt::format("rows must be a count, got {}", rows));
  b.rows = static_cast<std::size_t>(rows);
  return b;
}

json bounds_to_json(const ErrorBounds& b) {
  return {{"distance_m", {b.distance_m.lo, b.distance_m.hi}},
          {"heading_deg", {b.heading_deg.lo, b.heading_deg.hi}},
          {"rows", b.rows}};
}

}  // namespace

CommandIntervals parse_intervals(const json& j, const std::string& where, std::size_t buckets) {
  const Node root(j, where);
  if (!j.is_object()) root.fail("expected a JSON object");
  root.check_keys({"method", "coverage", "min_rows", "global", "buckets", "regimes"}, true);
  CommandIntervals out;
  if (root.has("method") && root.at("method").string() != "split_conformal") {
    root.at("method").fail("unknown method (expected split_conformal)");
  }
  out.coverage = root.at("coverage").number();
  if (!(out.coverage > 0 && out.coverage < 1)) root.at("coverage").fail("must be in (0, 1)");
  const double min_rows = root.number_or("min_rows", 0.0);
  if (!(min_rows >= 0 && min_rows == std::floor(min_rows))) root.at("min_rows").fail("must be a count");
  out.min_rows = static_cast<std::size_t>(min_rows);
  out.global = parse_bounds(root.at("global"));
  out.buckets.assign(buckets, std::nullopt);
  auto bucket_of = [&](const Node& n) {
    const double b = n.at("bucket").number();
    if (!(b >= 0 && b == std::floor(b) && b < static_cast<double>(buckets))) {
      n.at("bucket").fail(fmt::format("must be a bucket index below {}", buckets));
    }
    return static_cast<std::size_t>(b);
  };
  if (root.has("buckets")) {
    const Node list = root.at("buckets");
    for (std::size_t i = 0; i < list.array_size(); ++i) {
      const Node e = list.at(i);
      e.check_keys({"bucket", "distance_m", "heading_deg", "rows"}, false);
      out.buckets[bucket_of(e)] = parse_bounds(e);
    }
  }
  if (root.has("regimes")) {
    const Node list = root.at("regimes");
    for (std::size_t i = 0; i < list.array_size(); ++i) {
      const Node e = list.at(i);
      e.check_keys({"bucket", "sign", "segment", "distance_m", "heading_deg", "rows"}, false);
      RegimeBounds r;
      r.bucket = bucket_of(e);
      const std::string sign = e.at("sign").string();
      if (sign != "pos" && sign != "neg") e.at("sign").fail("expected \"pos\" or \"neg\"");
      r.positive = sign == "pos";
      if (e.has("segment") && !e.at("segment").raw().is_null()) {
        const double seg = e.at("segment").number();
        if (!(seg >= 0 && seg == std::floor(seg))) e.at("segment").fail("must be a segment index or null");
        r.segment = static_cast<std::size_t>(seg);
      }
      r.bounds = parse_bounds(e);
      out.regimes.push_back(r);
    }
  }
  return out;
}

json to_json(const CommandIntervals& in) {
  json j = {{"method", "split_conformal"}, {"coverage", in.coverage}, {"min_rows", in.min_rows},
            {"global", bounds_to_json(in.global)}};
  json buckets = json::array();
  for (std::size_t b = 0; b < in.buckets.size(); ++b) {
    if (!in.buckets[b]) continue;
    json e = bounds_to_json(*in.buckets[b]);
    e["bucket"] = b;
    buckets.push_back(e);
  }
  j["buckets"] = buckets;
  json regimes = json::array();
  for (const RegimeBounds& r : in.regimes) {
    json e = bounds_to_json(r.bounds);
    e["bucket"] = r.bucket;
    e["sign"] = r.positive ? "pos" : "neg";
    e["segment"] = r.segment ? json(*r.segment) : json(nullptr);
    regimes.push_back(e);
  }
  j["regimes"] = regimes;
  return j;
}

// ------------------------------------------------------------------- the "decoder" entry

json to_json(const ProtocolDecoder<double>& d) {
  json j;
  j["kind"] = "protocol_manifold";
  j["heading_weight"] = d.heading_weight;
  j["distance_weight"] = d.distance_weight;
  j["max_cost"] = std::isfinite(d.max_cost) ? json(d.max_cost) : json(nullptr);
  j["relative"] = d.relative;
  j["angle_floor"] = d.angle_floor;
  j["distance_floor"] = d.distance_floor;
  j["k_min"] = d.manifold.k_min;
  j["k_max"] = d.manifold.k_max;
  j["heading_step_deg"] = d.manifold.heading_step;
  j["range_step_m"] = d.manifold.range_step;
  return j;
}

json to_json(const DecoderChoice& choice) {
  if (!choice.enabled()) return json{{"kind", "grid_snap"}};
  return to_json(choice.protocol);
}

DecoderChoice parse_decoder(const json& j, const std::string& where) {
  if (!j.is_object()) throw ConfigError(where + ": expected an object with a \"kind\"");
  DecoderChoice choice;
  auto kind = j.find("kind");
  if (kind == j.end() || !kind->is_string()) throw ConfigError(where + "/kind: missing (grid_snap or protocol_manifold)");
  const std::string k = kind->get<std::string>();
  if (k == "grid_snap") {
    if (j.size() != 1) throw ConfigError(where + ": grid_snap takes no other keys");
    return choice;
  }
  if (k != "protocol_manifold") throw ConfigError(where + "/kind: unknown decoder '" + k + "' (grid_snap or protocol_manifold)");
  choice.kind = DecoderChoice::Kind::protocol_manifold;
  auto& d = choice.protocol;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& key = it.key();
    const std::string at = where + "/" + key;
    auto number = [&]() {
      if (!it->is_number()) throw ConfigError(at + ": expected a number");
      return it->get<double>();
    };
    auto integer = [&]() {
      // get<int> would silently truncate a 64-bit value.
      if (!it->is_number_integer() || (it->is_number_unsigned() && it->get<std::uint64_t>() > 1000000) ||
          it->get<std::int64_t>() < -1000000 || it->get<std::int64_t>() > 1000000)
        throw ConfigError(at + ": expected an integer from -1000000 to 1000000");
      return it->get<int>();
    };
    if (key == "kind") continue;
    if (key == "heading_weight") d.heading_weight = number();
    else if (key == "distance_weight") d.distance_weight = number();
    else if (key == "max_cost") d.max_cost = it->is_null() ? std::numeric_limits<double>::infinity() : number();
    else if (key == "relative") {
      if (!it->is_boolean()) throw ConfigError(at + ": expected true or false");
      d.relative = it->get<bool>();
    } else if (key == "angle_floor") d.angle_floor = number();
    else if (key == "distance_floor") d.distance_floor = number();
    else if (key == "k_min") d.manifold.k_min = integer();
    else if (key == "k_max") d.manifold.k_max = integer();
    else if (key == "heading_step_deg") d.manifold.heading_step = number();
    else if (key == "range_step_m") d.manifold.range_step = number();
    else if (key == "fit_metrics" || key == "name") continue;  // provenance, informational
    else throw ConfigError(at + ": unknown key");
  }
  d.validate(where);
  return choice;
}

// ------------------------------------------------------------ the ridge heading baseline

json to_json(const heading::RidgeHeadingModel& m) {
  json j = m.metadata_json.empty() ? json::object() : json::parse(m.metadata_json);
  if (!j.is_object()) j = json::object();
  j["model_type"] = heading::RidgeHeadingModel::kModelType;
  j["target_column"] = m.target_column;
  j["feature_names"] = m.feature_names;
  j["mean"] = m.mean;
  j["std"] = m.stdev;
  j["sin_weights"] = m.sin_weights;
  j["cos_weights"] = m.cos_weights;
  j["ridge_alpha"] = m.ridge_alpha;
  j["rows"] = m.rows;
  return j;
}

heading::RidgeHeadingModel parse_ridge_heading_model(const json& j, const std::string& source) {
  using heading::RidgeHeadingModel;
  constexpr const char* kModelType = RidgeHeadingModel::kModelType;
  if (!j.is_object()) throw ConfigError(source + ": expected a JSON object");
  auto type = j.find("model_type");
  if (type == j.end() || !type->is_string() || type->get<std::string>() != kModelType) {
    throw ConfigError(source + ": /model_type must be \"" + std::string(kModelType) + "\"" +
                      (type != j.end() ? ", found " + formats::json_excerpt(*type) : ", missing"));
  }
  RidgeHeadingModel m;
  auto numbers = [&](const char* key) {
    auto it = j.find(key);
    if (it == j.end()) throw ConfigError(source + ": /" + key + " is missing");
    if (!it->is_array()) throw ConfigError(source + ": /" + key + " must be an array of numbers");
    std::vector<double> out;
    out.reserve(it->size());
    for (std::size_t i = 0; i < it->size(); ++i) {
      if (!(*it)[i].is_number()) throw ConfigError(source + ": /" + key + "/" + std::to_string(i) + " is not a number");
      out.push_back((*it)[i].get<double>());
    }
    return out;
  };
  auto names = j.find("feature_names");
  if (names == j.end() || !names->is_array()) throw ConfigError(source + ": /feature_names must be an array of strings");
  for (std::size_t i = 0; i < names->size(); ++i) {
    if (!(*names)[i].is_string()) throw ConfigError(source + ": /feature_names/" + std::to_string(i) + " is not a string");
    m.feature_names.push_back((*names)[i].get<std::string>());
  }
  m.mean = numbers("mean");
  m.stdev = numbers("std");
  m.sin_weights = numbers("sin_weights");
  m.cos_weights = numbers("cos_weights");
  if (auto it = j.find("ridge_alpha"); it != j.end() && it->is_number()) m.ridge_alpha = it->get<double>();
  if (auto it = j.find("target_column"); it != j.end() && it->is_string()) m.target_column = it->get<std::string>();
  if (auto it = j.find("rows"); it != j.end() && it->is_number_integer()) m.rows = it->get<std::size_t>();
  json metadata = json::object();
  for (auto it = j.begin(); it != j.end(); ++it) {
    static const char* known[] = {"model_type", "feature_names", "mean", "std", "sin_weights",
                                  "cos_weights", "ridge_alpha", "target_column", "rows"};
    if (std::find_if(std::begin(known), std::end(known), [&](const char* k) { return it.key() == k; }) ==
        std::end(known)) {
      metadata[it.key()] = it.value();
    }
  }
  if (!metadata.empty()) m.metadata_json = metadata.dump();
  m.validate(source);
  return m;
}

heading::RidgeHeadingModel load_ridge_heading_model(const std::filesystem::path& path) {
  return parse_ridge_heading_model(read_json_file(path), path.string());
}

void save_ridge_heading_model(const std::filesystem::path& path, const heading::RidgeHeadingModel& model) {
  formats::write_file_atomically(path, to_json(model).dump(2) + "\n");
}

}  // namespace rasr::io
