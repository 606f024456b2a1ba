#include "rasr/heading/tables.hpp"

#include <algorithm>

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/heading/files.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/named_columns.hpp"
#include "rasr/io/point_map_dump.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::heading {
namespace fs = std::filesystem;

RidgeTableFit fit_ridge_heading_table(const fs::path& features, const RidgeTableOptions& options) {
  HeadingReadOptions read;
  const auto& excluded = options.metadata_columns ? *options.metadata_columns : io::non_feature_columns();
  read.excluded = std::set<std::string>(excluded.begin(), excluded.end());
  read.target_column = options.target_column;
  read.limit = options.limit;
  read.progress = options.progress;
  read.log = options.log;
  const HeadingFeatures t = read_heading_features(features, read);
  if (t.rows.empty()) {
    throw InputError(features.string() + ": no usable rows (every row has a non-finite feature or label)");
  }
  auto y = xt::xtensor<double, 1>::from_shape({t.targets.size()});
  std::copy(t.targets.begin(), t.targets.end(), y.begin());
  return {fit_ridge_heading(t.matrix(), y, t.names, options.alpha, options.target_column), t.rows.size(),
          t.skipped};
}

PointMapSources point_map_sources(const std::vector<std::string>& sources) {
  PointMapSources out;
  out.metadata_names = {"pointmaps"};
  for (const auto& p : sources) {
    out.sources.emplace_back(p);
    out.metadata.push_back({p});
  }
  return out;
}

PointMapSources point_map_manifest(const fs::path& manifest, const std::string& column) {
  io::CsvReader csv(manifest);
  const io::Column source = io::require_column(csv, column);
  const io::PresentColumns meta = io::present_columns(csv, io::heading_metadata_columns());
  PointMapSources out;
  out.metadata_names = meta.names;
  const fs::path base = manifest.parent_path();
  while (csv.next()) {
    const fs::path p(std::string(source.text()));
    out.sources.push_back(p.is_absolute() ? p : base / p);
    out.metadata.push_back(meta.cells());
  }
  return out;
}

GeometricHeading geometric_heading_of_dump(const fs::path& source, const GeometricOptions& options) {
  const io::PointMapDump d = io::read_point_map_dump(source);
  try {
    return geometric_heading(d.pred1_pts3d, d.pred2_pts3d_in_other_view, d.pred1_conf, d.pred2_conf, options);
  } catch (const Error& e) {
    throw InputError(source.string() + ": " + e.what());
  }
}

std::size_t write_geometric_headings(const PointMapSources& sources, const fs::path& out,
                                     const GeometricTableOptions& options) {
  std::vector<std::string> extra_names;
  if (options.diagnostics) extra_names = {"yaw_ab_deg", "yaw_ba_deg", "scale_ab", "scale_ba", "inliers_ab", "inliers_ba"};
  io::CsvFile file(out);
  file.write(io::geometric_headings_header(sources.metadata_names, extra_names));
  io::Progress progress("rasr-heading geometric", sources.sources.size(), "pairs", options.log);
  for (std::size_t i = 0; i < sources.sources.size(); ++i) {
    const auto geo = geometric_heading_of_dump(sources.sources[i], options.geometric);
    std::vector<std::string> extra;
    if (options.diagnostics) {
      extra = {io::heading_value(geo.ab.yaw_deg), io::heading_value(geo.ba.yaw_deg),
               io::heading_value(geo.ab.fit.scale), io::heading_value(geo.ba.fit.scale),
               std::to_string(geo.ab.inliers), std::to_string(geo.ba.inliers)};
    }
    file.write(io::geometric_headings_line(sources.metadata[i], geo.heading_deg, geo.distance_geo, extra));
    if (options.progress) progress.update(i + 1);
  }
  if (options.progress) progress.finish();
  file.commit();
  return sources.sources.size();
}

}  // namespace rasr::heading
