#include "rasr/io/heading_predictions.hpp"

#include <cmath>

#include "rasr/io/csv.hpp"
#include "rasr/io/csv_writer.hpp"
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
  CsvLine<std::string>(line, LineEnd::crlf).texts(metadata_names).text(heading_column()).texts(extra_names).end();
  return line;
}

std::string heading_predictions_line(const std::vector<std::string>& metadata, double phi,
                                     const std::vector<std::string>& extra) {
  std::string text;
  CsvLine<std::string> line(text, LineEnd::crlf);
  line.texts(metadata).fixed(phi, 6);
  for (const auto& v : extra) line.raw(v);
  line.end();
  return text;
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

// A copy of a heading CSV in which a heading_pred that is not finite becomes 0 (what a submission
// must hold for a pair without an estimate; only with --allow-invalid).
void write_packaged_heading_predictions(const std::filesystem::path& heading, const std::filesystem::path& out) {
  CsvReader csv(heading);
  const std::size_t value = csv.require_column("heading_pred");
  CsvFile file(out);
  std::string lines = csv_header(csv.header(), LineEnd::crlf);
  while (csv.next()) {
    CsvLine<std::string> line(lines, LineEnd::crlf);
    for (std::size_t i = 0; i < csv.fields(); ++i) {
      double phi = 0;
      if (i == value && (!try_parse_double(csv.field(i), phi) || !std::isfinite(phi))) {
        line.raw("0.000000");
      } else {
        line.text(csv.field(i));
      }
    }
    line.end();
    file.write_if_large(lines);
  }
  file.write_all(lines);
  file.commit();
}

}  // namespace rasr::io
