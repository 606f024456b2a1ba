#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "rasr/descriptor.hpp"
#include "rasr/io/descriptor_csv.hpp"
#include "rasr/io/point_map_dump.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {
const fs::path kData = RASR_TEST_DATA;

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Bit for bit: the point maps hold NaN where the reference masked a pixel.
bool same_bits(const rasr::io::DumpArray& a, const rasr::io::DumpArray& b) {
  return a.shape() == b.shape() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

rasr::descriptor::Descriptor descriptor_of(const rasr::io::BackboneDump& d) {
  return rasr::descriptor::compute(rasr::descriptor::pair_maps(d.pred1_pts3d, d.pred2_pts3d_in_other_view, d.pred1_conf,
                                                               d.pred2_conf, d.pred1_desc, d.pred2_desc),
                                   {1});
}
}  // namespace

TEST_CASE("descriptor_csv: a dump read by prefix or folder gives the reference's descriptor.csv byte for byte") {
  for (const std::string pair : {"pair_48x64", "pair_96x128"}) {
    const rasr::io::BackboneDump d = rasr::io::read_backbone_dump(kData / "descriptor" / pair);
    REQUIRE(d.pred1_desc.size() > 0);
    CHECK(rasr::io::descriptor_csv(descriptor_of(d)) == read(kData / "descriptor" / (pair + ".expected.csv")));
  }
  // A dump written by write_dump_array reads back as a folder, to the same bytes.
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_descriptor_csv_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const rasr::io::BackboneDump d = rasr::io::read_backbone_dump(kData / "descriptor" / "pair_48x64.");
  for (const auto& [name, array] : {std::pair{"pred1_pts3d", &d.pred1_pts3d}, {"pred2_pts3d_in_other_view", &d.pred2_pts3d_in_other_view},
                                    {"pred1_conf", &d.pred1_conf}, {"pred2_conf", &d.pred2_conf}})
    rasr::io::write_dump_array(dir, name, *array);
  const rasr::io::BackboneDump again = rasr::io::read_backbone_dump(dir);
  CHECK(same_bits(again.pred1_pts3d, d.pred1_pts3d));
  CHECK(same_bits(again.pred2_conf, d.pred2_conf));
  // Without descriptor arrays their columns are NaN, the others as before.
  CHECK(again.pred1_desc.size() == 0);
  const auto without = descriptor_of(again), with = descriptor_of(d);
  const auto& names = rasr::descriptor::feature_names();
  std::size_t nan = 0;
  for (std::size_t i = 0; i < without.size(); ++i) {
    if (names[i].rfind("desc", 0) == 0) {
      nan += std::isnan(without[i]);
    } else {
      CHECK(std::memcmp(&without[i], &with[i], sizeof(double)) == 0);
    }
  }
  CHECK(nan == 250);
  rasr::io::write_descriptor_csv(dir / "descriptor.csv", with);
  CHECK(read(dir / "descriptor.csv") == read(kData / "descriptor" / "pair_48x64.expected.csv"));
  CHECK_THROWS_WITH(rasr::io::read_backbone_dump(dir / "none"), Catch::Contains("none.pred1_pts3d.npy"));
  fs::remove_all(dir);
}
