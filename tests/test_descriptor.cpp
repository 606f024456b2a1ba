// The 422-value descriptor against the reference fixtures (tests/data/descriptor, mast3r) and
// its NumPy-compatible building blocks against direct definitions.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <xtensor/xbuilder.hpp>

#include "rasr/descriptor.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/formats/npy.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
namespace rd = rasr::descriptor;

namespace {

const fs::path kData = RASR_TEST_DATA;

struct Expected {
  std::vector<std::string> names;
  std::vector<double> values;
};

Expected read_expected(const fs::path& path) {
  rasr::io::CsvReader csv(path);
  const std::size_t name = csv.require_column("name"), value = csv.require_column("value");
  Expected e;
  while (csv.next()) {
    e.names.emplace_back(csv.field(name));
    e.values.push_back(csv.number(value));
  }
  return e;
}

struct Outputs {
  xt::xarray<float> pts1, pts2, conf1, conf2, desc1, desc2;
};

Outputs read_outputs(const fs::path& dir, const std::string& prefix) {
  auto load = [&](const char* name) { return rasr::formats::read_npy_float(dir / (prefix + name + ".npy")); };
  return {load("pred1_pts3d"), load("pred2_pts3d_in_other_view"), load("pred1_conf"),
          load("pred2_conf"),  load("pred1_desc"),                load("pred2_desc")};
}

rd::PairMaps<float> maps_of(const Outputs& o) {
  return rd::pair_maps(o.pts1, o.pts2, o.conf1, o.conf2, o.desc1, o.desc2);
}

void check_against(const rd::Descriptor& got, const Expected& expected, const std::string& what) {
  REQUIRE(expected.values.size() == rd::kFeatureCount);
  std::size_t bad = 0;
  for (std::size_t i = 0; i < rd::kFeatureCount; ++i) {
    const double e = expected.values[i], g = got[i];
    const bool ok = std::isnan(e) ? std::isnan(g) : std::abs(g - e) <= 1e-6 + 1e-5 * std::abs(e);
    if (!ok && bad++ < 10) {
      INFO(what << ": " << expected.names[i] << " got " << g << " expected " << e);
      CHECK(ok);
    }
  }
  INFO(what << ": " << bad << " of 422 values outside |d| <= 1e-6 + 1e-5|x|");
  CHECK(bad == 0);
  // Beyond the tolerance: the float32 arithmetic follows NumPy's exactly, so every value is
  // bit-identical to the reference's.
  std::size_t different = 0;
  for (std::size_t i = 0; i < rd::kFeatureCount; ++i)
    different += (got[i] == expected.values[i] || (std::isnan(got[i]) && std::isnan(expected.values[i]))) ? 0 : 1;
  INFO(what << ": " << different << " values not bit-identical to the reference");
  CHECK(different == 0);
}

// Python's sorted() then NumPy's linear interpolation, written out directly.
double reference_percentile(std::vector<float> v, double q) {
  std::sort(v.begin(), v.end());
  const auto p = rd::detail::percentile_position(v.size(), q);
  return rd::detail::numpy_lerp(v[p.lo], v[p.hi], p.t);
}

}  // namespace

TEST_CASE("descriptor names: 422 unique columns in the fixtures' order", "[descriptor]") {
  const auto& names = rd::feature_names();
  REQUIRE(names.size() == 422);
  CHECK(std::set<std::string>(names.begin(), names.end()).size() == 422);
  CHECK(names.front() == "pts3d_a_c0_mean");
  CHECK(names[143] == "delta_pts3d_ba_norm_max");
  CHECK(names[144 + 13] == "conf_a_ge_10p0_ratio");
  CHECK(names.back() == "desc_b_norm_p90");
  for (const char* file : {"descriptor/pair_48x64.expected.csv", "descriptor/pair_96x128.expected.csv",
                           "mast3r/descriptor.expected.csv"}) {
    const Expected e = read_expected(kData / file);
    REQUIRE(e.names.size() == names.size());
    for (std::size_t i = 0; i < names.size(); ++i) {
      INFO(file << " row " << i + 1);
      CHECK(e.names[i] == names[i]);
    }
  }
}

TEST_CASE("descriptor matches the reference on the fixture pairs", "[descriptor]") {
  rd::Workspace reused;  // carried across pairs of different sizes
  for (const std::string pair : {"pair_96x128", "pair_48x64"}) {
    const Outputs o = read_outputs(kData / "descriptor", pair + ".");
    const Expected e = read_expected(kData / "descriptor" / (pair + ".expected.csv"));
    const rd::Descriptor one = rd::compute(maps_of(o), {1});
    check_against(one, e, pair);
    // Threads change the schedule only, never a bit of the result.
    const rd::Descriptor two = rd::compute(maps_of(o), {3}, reused);
    for (std::size_t i = 0; i < rd::kFeatureCount; ++i) {
      INFO(pair << " " << rd::feature_names()[i]);
      CHECK((std::isnan(one[i]) ? std::isnan(two[i]) : one[i] == two[i]));
    }
  }
}

TEST_CASE("descriptor of the fixture model's outputs matches descriptor.expected.csv", "[descriptor]") {
  const Outputs o = read_outputs(kData / "mast3r", "");
  check_against(rd::compute(maps_of(o), {2}), read_expected(kData / "mast3r" / "descriptor.expected.csv"),
                "mast3r");
}

TEST_CASE("descriptor blocks: each gives its columns of the reference descriptor", "[descriptor]") {
  for (const auto& [dir, prefix] : {std::pair<std::string, std::string>{"descriptor", "pair_96x128."}, {"mast3r", ""}}) {
    const Outputs o = read_outputs(kData / dir, prefix);
    const auto maps = maps_of(o);
    rd::Workspace workspace;
    const auto points = rd::point_statistics(maps, {2}, workspace);
    const auto confidences = rd::confidence_statistics(maps, {1}, workspace);
    const auto descriptors = rd::descriptor_statistics(maps, {3}, workspace);
    rd::Descriptor joined;
    std::copy(descriptors.begin(), descriptors.end(),
              std::copy(confidences.begin(), confidences.end(), std::copy(points.begin(), points.end(), joined.begin())));
    const std::string expected = prefix.empty() ? "descriptor.expected.csv" : prefix + "expected.csv";
    check_against(joined, read_expected(kData / dir / expected), dir + "/" + prefix + " by blocks");
  }
  // Without descriptor maps the descriptor block is all NaN; the other blocks do not read them.
  const Outputs o = read_outputs(kData / "descriptor", "pair_48x64.");
  rd::PairMaps<float> maps = maps_of(o);
  rd::Workspace workspace;
  const auto with = rd::point_statistics(maps, {1}, workspace);
  maps.desc_a.reset();
  maps.desc_b.reset();
  const auto none = rd::descriptor_statistics(maps, {2}, workspace);
  CHECK(std::all_of(none.begin(), none.end(), [](double v) { return std::isnan(v); }));
  const auto without = rd::point_statistics(maps, {1}, workspace);
  for (std::size_t i = 0; i < with.size(); ++i)
    CHECK((std::isnan(with[i]) ? std::isnan(without[i]) : with[i] == without[i]));
}

TEST_CASE("mean and std are NumPy's float32 pairwise results", "[descriptor]") {
  // 1e8 + 1 + ... in float32: a sequential sum loses every small term, pairwise keeps them.
  std::vector<float> v(1000, 1.0f);
  v[0] = 1e8f;
  const float pairwise = rd::detail::pairwise_sum(v.data(), v.size());
  float sequential = 0.0f;
  for (float x : v) sequential += x;
  CHECK(sequential == 1e8f);
  CHECK(pairwise != sequential);
  // The blocked structure, spelled out for n = 1000: halves of 496 and 504, down to <= 128.
  std::vector<float> r(2000);
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(3.0f, 2.0f);
  for (auto& x : r) x = normal(rng);
  auto block = [](const float* a, std::size_t n) {  // n in [8, 128]
    float acc[8];
    for (int j = 0; j < 8; ++j) acc[j] = a[j];
    std::size_t i = 8;
    for (; i + 8 <= n; i += 8)
      for (int j = 0; j < 8; ++j) acc[j] += a[i + j];
    float s = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    for (; i < n; ++i) s += a[i];
    return s;
  };
  // 200 -> 96 + 104 (both leaves).
  CHECK(rd::detail::pairwise_sum(r.data(), 200) == block(r.data(), 96) + block(r.data() + 96, 104));
  CHECK(rd::detail::pairwise_sum(r.data(), 5) == (((r[0] + r[1]) + r[2]) + r[3]) + r[4]);
  const float mean = rd::detail::numpy_mean(r.data(), r.size());
  CHECK(mean == static_cast<float>(static_cast<double>(rd::detail::pairwise_sum(r.data(), r.size())) / 2000.0));
  // Past NumPy's 8192-element buffer the blocks' pairwise sums accumulate in order.
  std::vector<float> big(10000);
  for (auto& x : big) x = normal(rng);
  const float blocked = rd::detail::pairwise_sum(big.data(), 8192) + rd::detail::pairwise_sum(big.data() + 8192, 1808);
  CHECK(rd::detail::numpy_mean(big.data(), big.size()) == static_cast<float>(static_cast<double>(blocked) / 10000.0));
  CHECK(blocked != rd::detail::pairwise_sum(big.data(), big.size()));
  double var = 0;
  for (float x : r) var += (static_cast<double>(x) - mean) * (static_cast<double>(x) - mean);
  CHECK(rd::detail::numpy_std(r.data(), r.size(), mean) == Approx(std::sqrt(var / 2000.0)).epsilon(1e-6));
}

TEST_CASE("percentiles use NumPy's linear method", "[descriptor]") {
  // np.percentile(np.arange(1, 11, dtype=np.float32), [5, 25, 50, 95]) = 1.45, 3.25, 5.5, 9.55
  std::vector<float> v;
  for (int i = 10; i >= 1; --i) v.push_back(static_cast<float>(i));
  CHECK(reference_percentile(v, 5) == Approx(1.45).margin(1e-12));
  CHECK(reference_percentile(v, 25) == 3.25);
  CHECK(reference_percentile(v, 50) == 5.5);
  CHECK(reference_percentile(v, 95) == Approx(9.55).margin(1e-12));
  // The float32 difference of _lerp: b - a rounds before the float64 blend.
  const float a = -1e-8f, b = 1.0f;
  CHECK(rd::detail::numpy_lerp(a, b, 0.25) == static_cast<double>(a) + 0.25);
  CHECK(rd::detail::numpy_lerp(a, b, 0.25) != static_cast<double>(a) + (1.0 - static_cast<double>(a)) * 0.25);
  CHECK(rd::detail::numpy_lerp(a, b, 0.75) == 1.0 - 0.25);  // from the upper end when t >= 0.5
  auto p = rd::detail::percentile_position(1, 50);
  CHECK(p.lo == 0);
  CHECK(p.hi == 0);
  p = rd::detail::percentile_position(21, 95);
  CHECK(p.lo == 19);
  CHECK(p.hi == 20);
}

TEST_CASE("radix selection equals sorting", "[descriptor]") {
  std::mt19937 rng(42);
  rd::detail::SeriesScratch ws;
  auto check = [&](std::vector<float> v, const char* what) {
    std::vector<float> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    const std::size_t n = v.size();
    std::vector<std::size_t> ranks = {0, n / 10, n / 10 + 1, n / 2, n / 2 + 1, n - 2, n - 1};
    std::sort(ranks.begin(), ranks.end());
    std::vector<float> got(ranks.size());
    rd::detail::select_ranks(v.data(), n, ranks.data(), ranks.size(), got.data(), ws);
    for (std::size_t i = 0; i < ranks.size(); ++i) {
      INFO(what << " n=" << n << " rank " << ranks[i]);
      CHECK(got[i] == sorted[ranks[i]]);
    }
    // The workspace is left clean for the next series.
    CHECK(std::all_of(ws.counts.begin(), ws.counts.end(), [](auto c) { return c == 0; }));
    CHECK(std::all_of(ws.counts2.begin(), ws.counts2.end(), [](auto c) { return c == 0; }));
    CHECK(std::all_of(ws.slot.begin(), ws.slot.end(), [](auto c) { return c == 0xff; }));
  };
  std::normal_distribution<float> normal(0.0f, 0.3f);
  std::vector<float> v(50000);
  for (auto& x : v) x = normal(rng);
  check(v, "normal");
  for (auto& x : v) x = 1.0f + std::abs(normal(rng)) * 1e-4f;  // one crowded upper bin
  check(v, "crowded");
  std::uniform_int_distribution<int> small(-3, 3);
  for (auto& x : v) x = static_cast<float>(small(rng));  // heavy ties
  check(v, "ties");
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = i % 2 ? 0.0f : -0.0f;
  check(v, "signed zeros");
  check(std::vector<float>(300, 2.5f), "constant");
  check({3.0f, -1.0f, 2.0f}, "tiny");
}

TEST_CASE("non-finite values are left out; empty series give NaN", "[descriptor]") {
  const std::size_t h = 20, w = 30, n = h * w;
  std::vector<float> pts(n * 3), pts_b(n * 3), conf(n, std::numeric_limits<float>::quiet_NaN()),
      conf_b(n), desc(n * 24, 0.5f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  for (auto& x : pts) x = u(rng);
  for (auto& x : pts_b) x = u(rng);
  for (std::size_t i = 0; i < n; ++i) conf_b[i] = 1.0f + static_cast<float>(i % 10);
  pts[0] = std::numeric_limits<float>::infinity();          // c0 of pixel 0
  pts[4] = std::numeric_limits<float>::quiet_NaN();          // c1 of pixel 1
  const rd::PairMaps<float> m{rd::map_view(pts.data(), h, w, 3),    rd::map_view(pts_b.data(), h, w, 3),
                              rd::map_view(pts_b.data(), h, w, 3),  rd::map_view(conf.data(), h, w, 1),
                              rd::map_view(conf_b.data(), h, w, 1), rd::map_view(desc.data(), h, w, 24),
                              std::nullopt};  // desc_b absent
  const rd::Descriptor d = rd::compute(m);
  const auto& names = rd::feature_names();
  auto at = [&](const std::string& name) {
    return d[std::find(names.begin(), names.end(), name) - names.begin()];
  };
  // pts3d_a c0 without pixel 0: its min and max are those of the remaining values.
  std::vector<float> c0, norm;
  for (std::size_t i = 1; i < n; ++i) c0.push_back(pts[3 * i]);
  for (std::size_t i = 2; i < n; ++i)
    norm.push_back(std::sqrt((pts[3 * i] * pts[3 * i] + pts[3 * i + 1] * pts[3 * i + 1]) +
                             pts[3 * i + 2] * pts[3 * i + 2]));
  CHECK(at("pts3d_a_c0_min") == *std::min_element(c0.begin(), c0.end()));
  CHECK(at("pts3d_a_c0_mean") == rd::detail::numpy_mean(c0.data(), c0.size()));
  CHECK(at("pts3d_a_c0_p25") == reference_percentile(c0, 25));
  CHECK(at("pts3d_a_norm_p95") == reference_percentile(norm, 95));
  CHECK(at("pts3d_a_norm_max") == *std::max_element(norm.begin(), norm.end()));
  CHECK(std::isnan(at("conf_a_mean")));
  CHECK(std::isnan(at("conf_a_p90")));
  CHECK(at("conf_a_ge_1p0_ratio") == 0.0);  // shares of an empty series are 0, not NaN
  CHECK(at("conf_b_ge_3p0_ratio") == 0.8);
  CHECK(at("conf_b_ge_10p0_ratio") == 0.1);
  CHECK(at("conf_b_p50") == 5.5);
  CHECK(at("desc_a_c7_p90") == 0.5);
  CHECK(at("desc_a_norm_mean") == rd::detail::numpy_mean(std::vector<float>(1, std::sqrt(24 * 0.25f)).data(), 1));
  CHECK(std::isnan(at("desc_b_c0_mean")));
  CHECK(std::isnan(at("desc_b_norm_p90")));
  float delta_max = -std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i < n; ++i) delta_max = std::max(delta_max, pts_b[3 * i + 2] - pts[3 * i + 2]);
  CHECK(at("delta_pts3d_ba_c2_max") == delta_max);
}

TEST_CASE("descriptor rejects maps of mismatched size, naming them", "[descriptor]") {
  std::vector<float> p(12 * 3), c(12), small(6);
  const auto pts = rd::map_view(p.data(), 3, 4, 3), conf = rd::map_view(c.data(), 3, 4, 1);
  const rd::PairMaps<float> bad_conf{pts, pts, pts, conf, rd::map_view(small.data(), 2, 3, 1)};
  CHECK_THROWS_WITH(rd::compute(bad_conf), Catch::Contains("conf_b") && Catch::Contains("3x4"));
  const rd::PairMaps<float> bad_desc{pts, pts, pts, conf, conf, std::nullopt, rd::map_view(small.data(), 3, 2, 1)};
  CHECK_THROWS_WITH(rd::compute(bad_desc), Catch::Contains("desc_b"));
  rasr::descriptor::Workspace ws;
  CHECK_THROWS_AS(rd::point_statistics(bad_conf, {}, ws), rasr::InvalidArgument);  // each block checks too
  CHECK_THROWS_AS(rd::descriptor_statistics(bad_desc, {}, ws), rasr::InvalidArgument);
  const xt::xarray<float> flat = xt::zeros<float>({2, 12});
  CHECK_THROWS_WITH(rd::batch_view(flat, 0, true, "pred1_pts3d"),
                    Catch::Contains("pred1_pts3d") && Catch::Contains("(2, 12)"));
  // Only contiguous row-major arrays are viewed in place: anything else is refused, not misread.
  const xt::xarray<float, xt::layout_type::column_major> column_major = xt::zeros<float>({2, 3, 4, 3});
  CHECK_THROWS_WITH(rd::batch_view(column_major, 0, true, "pred1_pts3d"),
                    Catch::Contains("pred1_pts3d") && Catch::Contains("row-major"));
}

TEST_CASE("descriptor channels: the first 24 are used, missing ones are NaN", "[descriptor]") {
  const std::size_t h = 4, w = 5, n = h * w;
  std::vector<float> pts(n * 3, 1.0f), conf(n, 2.0f), wide(n * 30), narrow(n * 2);
  for (std::size_t i = 0; i < wide.size(); ++i) wide[i] = (i % 30) < 24 ? 0.5f : 100.0f;
  for (std::size_t i = 0; i < narrow.size(); ++i) narrow[i] = i % 2 ? 3.0f : 4.0f;
  const auto p = rd::map_view(pts.data(), h, w, 3), c = rd::map_view(conf.data(), h, w, 1);
  const rd::PairMaps<float> m{p, p, p, c, c, rd::map_view(wide.data(), h, w, 30), rd::map_view(narrow.data(), h, w, 2)};
  const rd::Descriptor d = rd::compute(m, {2});
  const auto& names = rd::feature_names();
  auto at = [&](const std::string& name) {
    return d[std::find(names.begin(), names.end(), name) - names.begin()];
  };
  CHECK(at("desc_a_c23_p50") == 0.5);
  CHECK(at("desc_a_norm_mean") == Approx(std::sqrt(24 * 0.25)).epsilon(1e-7));  // channels 24+ ignored
  CHECK(at("desc_b_c0_mean") == 4.0);
  CHECK(at("desc_b_c1_p90") == 3.0);
  CHECK(std::isnan(at("desc_b_c2_mean")));
  CHECK(std::isnan(at("desc_b_c23_p10")));
  CHECK(at("desc_b_norm_p10") == Approx(5.0).epsilon(1e-7));
  CHECK(at("delta_pts3d_ba_norm_max") == 0.0);
  CHECK(at("pts3d_a_norm_std") < 1e-6);  // float32 rounding of the mean, as in NumPy
}

TEST_CASE("descriptor of float64 maps is that of their float32 values", "[descriptor]") {
  const Outputs o = read_outputs(kData / "descriptor", "pair_48x64.");
  auto widen = [](const xt::xarray<float>& a) { return xt::xarray<double>(xt::cast<double>(a)); };
  const rd::Descriptor from_double = rd::compute(rd::pair_maps(widen(o.pts1), widen(o.pts2), widen(o.conf1),
                                                               widen(o.conf2), widen(o.desc1), widen(o.desc2)));
  const rd::Descriptor from_float = rd::compute(maps_of(o));
  for (std::size_t i = 0; i < rd::kFeatureCount; ++i) {
    INFO(rd::feature_names()[i]);
    CHECK((std::isnan(from_float[i]) ? std::isnan(from_double[i]) : from_float[i] == from_double[i]));
  }
}
