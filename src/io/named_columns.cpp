#include "rasr/io/named_columns.hpp"

#include <fmt/format.h>

#include <cmath>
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

bool FeatureColumns::parse(std::vector<double>& values, double& target) const {
  values.resize(columns_.size());
  bool finite = true;
  for (std::size_t j = 0; j < columns_.size(); ++j) {
    const std::string_view cell = csv_->field(columns_[j]);
    double v = std::nan("");
    if (!try_parse_double(cell, v)) v = std::nan("");
    if (!std::isfinite(v)) {
      if (options_.non_finite == NonFinite::fail) {
        throw InputError(csv_->where(columns_[j]) + ": feature '" + names_[j] + "' is not a finite number (\"" +
                         std::string(cell) + "\")" + (options_.fail_hint.empty() ? "" : "; " + options_.fail_hint));
      }
      if (options_.non_finite == NonFinite::mean && options_.means) v = (*options_.means)[j];
      else finite = false;
    }
    values[j] = v;
  }
  target = 0;
  if (target_ && (!try_parse_double(csv_->field(*target_), target) || !std::isfinite(target))) finite = false;
  return finite;
}

}  // namespace rasr::io
