#include "rasr/io/named_columns.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <utility>

#include "rasr/error.hpp"

namespace rasr::io {

double Column::finite() const {
  const double v = number();
  if (!std::isfinite(v)) throw InputError(where() + ": value must be finite");
  return v;
}

Column require_column(const CsvReader& csv, std::string_view name) { return {csv, csv.require_column(name)}; }

std::optional<Column> optional_column(const CsvReader& csv, std::string_view name) {
  if (auto c = csv.column(name)) return Column{csv, *c};
  return std::nullopt;
}

std::vector<std::string> PresentColumns::cells() const {
  std::vector<std::string> out;
  out.reserve(columns.size());
  for (const Column& c : columns) out.emplace_back(c.text());
  return out;
}

PresentColumns present_columns(const CsvReader& csv, const std::vector<std::string>& names) {
  PresentColumns p;
  for (const auto& name : names) {
    if (auto c = optional_column(csv, name)) {
      p.names.push_back(name);
      p.columns.push_back(*c);
    }
  }
  return p;
}

JoinedReaders::JoinedReaders(std::vector<CsvReader*> readers, std::string_view key) : readers_(std::move(readers)) {
  if (readers_.empty()) throw InvalidArgument("io::JoinedReaders: no readers given");
  if (!key.empty()) {
    for (CsvReader* r : readers_) keys_.push_back(require_column(*r, key));
  }
}

bool JoinedReaders::next() {
  CsvReader *ended = nullptr, *going = nullptr;
  for (CsvReader* r : readers_) (r->next() ? going : ended) = r;
  if (!going) return false;
  if (ended)
    throw InputError(fmt::format("{} ends before {}: the files of a job folder must list the same pairs",
                                 ended->path().string(), going->where()));
  for (const Column& c : keys_) {
    const Column& first = keys_.front();
    if (c.text() != first.text())
      throw InputError(fmt::format("{}: {} {} where {} has {}: the files of a job folder must list the same pairs in "
                                   "the same order",
                                   c.where(), c.reader().header()[c.index()], c.text(), first.reader().path().string(),
                                   first.text()));
  }
  return true;
}

FeatureColumns::FeatureColumns(const CsvReader& csv, FeatureColumnsOptions options)
    : csv_(&csv), options_(std::move(options)) {
  const std::string path = csv.path().string();
  if (options_.names) {
    std::vector<std::string> missing;
    for (const auto& name : *options_.names) {
      if (auto c = csv.column(name)) columns_.push_back(*c);
      else missing.push_back(name);
    }
    if (!missing.empty()) {
      std::string list;
      for (std::size_t i = 0; i < missing.size() && i < 5; ++i) list += (i ? ", " : "") + missing[i];
      throw InputError(path + ": " + std::to_string(missing.size()) + " feature columns of " + options_.names_owner +
                       " are missing: " + list + (missing.size() > 5 ? ", ..." : ""));
    }
    names_ = *options_.names;
  } else {
    for (std::size_t c = 0; c < csv.header().size(); ++c) {
      const std::string& name = csv.header()[c];
      if (options_.excluded.count(name) || name == options_.target) continue;
      columns_.push_back(c);
      names_.push_back(name);
    }
    if (columns_.empty()) throw InputError(path + ": no feature columns left after the metadata columns");
  }
  if (!options_.target.empty()) target_ = csv.require_column(options_.target);
  metadata_ = present_columns(csv, options_.metadata);
}

// What stands in for feature j's non-finite cell under the rule; false when the row is skipped.
template <typename T>
bool FeatureColumns::stand_in(std::size_t j, T& v) const {
  switch (options_.non_finite) {
    case NonFinite::fail: {
      const std::string_view cell = csv_->field(columns_[j]);
      throw InputError(csv_->where(columns_[j]) + ": feature '" + names_[j] + "' is not a finite number (\"" +
                       std::string(cell) + "\")" + (options_.fail_hint.empty() ? "" : "; " + options_.fail_hint));
    }
    case NonFinite::zero:
      v = 0;
      return true;
    case NonFinite::mean:
      if (!options_.means) break;
      v = static_cast<T>((*options_.means)[j]);
      return true;
    case NonFinite::skip:
      break;
  }
  v = std::numeric_limits<T>::quiet_NaN();
  return false;
}

bool FeatureColumns::parse(std::vector<double>& values, double& target) const {
  values.resize(columns_.size());
  bool kept = true;
  for (std::size_t j = 0; j < columns_.size(); ++j) {
    if (!feature_cell(csv_->field(columns_[j]), values[j]) && !stand_in(j, values[j])) kept = false;
  }
  target = 0;
  if (target_ && !feature_cell(csv_->field(*target_), target)) kept = false;
  return kept;
}

bool FeatureColumns::parse(float* values) const {
  bool kept = true;
  for (std::size_t j = 0; j < columns_.size(); ++j) {
    if (!float_feature_cell(csv_->field(columns_[j]), values[j]) && !stand_in(j, values[j])) kept = false;
  }
  return kept;
}

}  // namespace rasr::io
