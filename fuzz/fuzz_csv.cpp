// CSV tables: the reader itself, the feature-table and training-table readers, result.txt's
// reader and the head/heading files that rasr-calibrate aligns (the same input serves as every
// head file and as the heading file).
#include <cmath>

#include "fuzz_common.hpp"
#include "rasr/calibration.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/result_txt.hpp"

namespace {

const rasr::Calibration& calibration() {
  static const rasr::Calibration c = rasr::io::load_release_calibration();
  return c;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = rasr::fuzz::scratch_file("fuzz.csv", data, size);
  rasr::fuzz::expect_rasr_errors_only([&] {
    rasr::io::CsvReader csv(path);
    double sum = 0;
    while (csv.next()) {
      for (std::size_t i = 0; i < csv.fields(); ++i) {
        double v = 0;
        if (rasr::io::try_parse_double(csv.field(i), v)) sum += v;
      }
      if (csv.where().empty()) __builtin_trap();
    }
    (void)sum;
  });
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto block = rasr::io::read_feature_table(path, {"f0", "f1"});
    for (rasr::heads::Index r = 0; r < block.rows(); ++r)
      for (rasr::heads::Index c = 0; c < block.values.cols(); ++c)
        if (!std::isfinite(block.values(r, c))) __builtin_trap();  // the reader's contract: finite
  });
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto table = rasr::io::read_training_table(path, std::vector<std::string>{"f0", "f1"}, false);
    if (table.x.size() != table.rows() * 2 || table.heading.size() != table.rows()) __builtin_trap();
    for (const float v : table.x)
      if (!std::isfinite(v)) __builtin_trap();  // the reader's contract: what inference reads
    for (std::size_t r = 0; r < table.rows(); ++r)
      if (!std::isfinite(table.range[r]) || !std::isfinite(table.heading[r])) __builtin_trap();
  });
  rasr::fuzz::expect_rasr_errors_only([&] {
    for (const auto& label : rasr::io::load_result_txt(path))
      if (!std::isfinite(label.heading_deg) || !std::isfinite(label.distance_m)) __builtin_trap();
  });
  rasr::fuzz::expect_rasr_errors_only([&] {
    rasr::batch::CalibrateFilesOptions options;
    options.head_csvs.assign(calibration().heads(), path);
    options.heading_csv = path;
    options.out_dir = rasr::fuzz::scratch_dir();
    options.write_zip = false;
    options.progress = false;
    rasr::batch::calibrate_files(calibration(), options);
  });
  return 0;
}
