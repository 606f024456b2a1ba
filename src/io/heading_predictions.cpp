#include "rasr/io/heading_predictions.hpp"

#include "rasr/formats/atomic_file.hpp"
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
  line += "heading_pred";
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

void write_heading_predictions(const std::filesystem::path& out, const std::vector<std::string>& metadata_names,
                               const std::vector<std::vector<std::string>>& metadata,
                               const std::vector<double>& heading, const std::vector<std::string>& extra_names,
                               const std::vector<std::vector<std::string>>& extra) {
  formats::AtomicFile file(out);
  file.write(heading_predictions_header(metadata_names, extra_names));
  static const std::vector<std::string> none;
  for (std::size_t i = 0; i < heading.size(); ++i)
    file.write(heading_predictions_line(metadata[i], heading[i], extra.empty() ? none : extra[i]));
  file.commit();
}

}  // namespace rasr::io
