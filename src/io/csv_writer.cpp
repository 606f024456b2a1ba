#include "rasr/io/csv_writer.hpp"

#include <fmt/format.h>

namespace rasr::io {

std::string shortest_float(double value) { return fmt::format("{}", value); }

std::string general_float(float value, int precision) { return fmt::format("{:.{}g}", value, precision); }

std::string csv_header(const std::vector<std::string>& columns, LineEnd end) {
  std::string line;
  CsvLine<std::string>(line, end).texts(columns).end();
  return line;
}

}  // namespace rasr::io
