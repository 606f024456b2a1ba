#include "rasr/io/heading_predictions.hpp"

#include "rasr/io/dataset.hpp"
#include "rasr/io/format.hpp"

namespace rasr::io {

std::string heading_value(double phi) {
  char buf[80];
  return std::string(buf, format_fixed(buf, phi, 6));
}

std::string heading_predictions_header(const std::vector<std::string>& metadata_names,
                                       const std::vector<std::string>& extra_names) {
  std::string line;
  for (const auto& name : metadata_names) line += name + ",";
  line += heading_column();
  for (const auto& name : extra_names) line += "," + name;
  return line + "\r\n";
}

std::string heading_predictions_line(const std::vector<std::string>& metadata, double phi,
                                     const std::vector<std::string>& extra) {
  std::string line;
  for (const auto& v : metadata) line += csv_field(v) + ",";
  line += heading_value(phi);
  for (const auto& v : extra) line += "," + v;
  return line + "\r\n";
}

namespace {
std::vector<std::string> with_first(std::string first, const std::vector<std::string>& rest) {
  std::vector<std::string> out{std::move(first)};
  out.insert(out.end(), rest.begin(), rest.end());
  return out;
}
}  // namespace

std::string geometric_headings_header(const std::vector<std::string>& metadata_names,
                                      const std::vector<std::string>& extra_names) {
  return heading_predictions_header(metadata_names, with_first(distance_geo_column(), extra_names));
}

std::string geometric_headings_line(const std::vector<std::string>& metadata, double phi, double distance_geo,
                                    const std::vector<std::string>& extra) {
  return heading_predictions_line(metadata, phi, with_first(heading_value(distance_geo), extra));
}

}  // namespace rasr::io
