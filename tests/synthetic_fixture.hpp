#pragma once
// The synthetic calibration table the fit tests run on: a fresh folder holding a rasr-synth
// table (rasr::fit::write_synthetic_csv) as synth.csv.
#include <cstddef>
#include <cstdint>
#include <filesystem>

#include "rasr/fit/synthetic.hpp"
#include "rasr/fit/table_io.hpp"

namespace rasr_test {

// `dir` emptied and recreated, with synth.csv of `rows` rows over `scenes` scenes; returns its path.
inline std::filesystem::path synthetic_csv(const std::filesystem::path& dir, std::size_t rows, std::size_t scenes,
                                           std::uint64_t seed) {
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  rasr::fit::SyntheticConfig synth;
  synth.rows = rows;
  synth.scenes = scenes;
  synth.seed = seed;
  rasr::fit::write_synthetic_csv(dir / "synth.csv", rasr::fit::SyntheticGenerator(synth));
  return dir / "synth.csv";
}

}  // namespace rasr_test
