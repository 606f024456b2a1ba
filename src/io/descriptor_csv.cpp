#include "rasr/io/descriptor_csv.hpp"

#include "rasr/io/csv_writer.hpp"
#include "rasr/io/output_file.hpp"

namespace rasr::io {

std::string descriptor_csv(const descriptor::Descriptor& values) {
  std::string csv = csv_header({"name", "value"}, LineEnd::crlf);
  const auto& names = descriptor::feature_names();
  for (std::size_t i = 0; i < values.size(); ++i) CsvLine<std::string>(csv, LineEnd::crlf).text(names[i]).python(values[i]).end();
  return csv;
}

void write_descriptor_csv(const std::filesystem::path& path, const descriptor::Descriptor& values) {
  write_file(path, descriptor_csv(values));
}

}  // namespace rasr::io
