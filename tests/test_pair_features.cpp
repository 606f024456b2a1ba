// rasr::pair_features: the descriptor and the geometric heading of one pair, as the navigator and
// the split extraction compute them.
#include <catch2/catch.hpp>

#include <cstring>
#include <random>

#include <xtensor/xarray.hpp>
#include <xtensor/xbuilder.hpp>

#include "rasr/pair_features.hpp"

namespace {

// The six arrays of a symmetric backbone output, random but plausible: points in front of the
// camera, confidences >= 1, 24-channel local descriptors.
struct Outputs {
  xt::xarray<float> pred1_pts3d, pred2_pts3d_in_other_view, pred1_conf, pred2_conf, pred1_desc, pred2_desc;
};

Outputs random_outputs(unsigned seed, std::size_t h = 10, std::size_t w = 14) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::uniform_real_distribution<float> conf(1.0f, 6.0f);
  Outputs o;
  o.pred1_pts3d = xt::zeros<float>({std::size_t{2}, h, w, std::size_t{3}});
  o.pred2_pts3d_in_other_view = xt::zeros<float>({std::size_t{2}, h, w, std::size_t{3}});
  o.pred1_conf = xt::zeros<float>({std::size_t{2}, h, w});
  o.pred2_conf = xt::zeros<float>({std::size_t{2}, h, w});
  o.pred1_desc = xt::zeros<float>({std::size_t{2}, h, w, std::size_t{24}});
  o.pred2_desc = xt::zeros<float>({std::size_t{2}, h, w, std::size_t{24}});
  for (auto* a : {&o.pred1_pts3d, &o.pred2_pts3d_in_other_view})
    for (std::size_t i = 0; i < a->size(); ++i) a->data()[i] = g(rng) + (i % 3 == 2 ? 6.0f : 0.0f);
  for (auto* a : {&o.pred1_conf, &o.pred2_conf})
    for (std::size_t i = 0; i < a->size(); ++i) a->data()[i] = conf(rng);
  for (auto* a : {&o.pred1_desc, &o.pred2_desc})
    for (std::size_t i = 0; i < a->size(); ++i) a->data()[i] = g(rng);
  return o;
}

bool same_bits(const rasr::descriptor::Descriptor& a, const rasr::descriptor::Descriptor& b) {
  return std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

}  // namespace

TEST_CASE("pair_features: the descriptor and the geometric heading as computed on their own", "[pair_features]") {
  const Outputs o = random_outputs(3);
  rasr::descriptor::Workspace workspace;
  rasr::PairFeatureOptions options;
  options.descriptor.threads = 2;
  options.geometric = rasr::heading::GeometricOptions{};
  options.geometric->weight_ab = 0.7;
  options.geometric->weight_ba = 0.3;
  const rasr::PairFeatures f = rasr::pair_features(o, options, workspace);

  const auto expected = rasr::descriptor::compute(
      rasr::descriptor::pair_maps(o.pred1_pts3d, o.pred2_pts3d_in_other_view, o.pred1_conf, o.pred2_conf,
                                  o.pred1_desc, o.pred2_desc));
  CHECK(same_bits(f.descriptor, expected));
  const auto geo = rasr::heading::geometric_heading(o.pred1_pts3d, o.pred2_pts3d_in_other_view, o.pred1_conf,
                                                    o.pred2_conf, *options.geometric);
  REQUIRE(f.geometric);
  CHECK_FALSE(f.geometric_error);
  CHECK(f.geometric_failure().empty());
  CHECK(f.geometric->heading_deg == geo.heading_deg);
  CHECK(f.geometric->distance_geo == geo.distance_geo);
  CHECK(f.geometric->ab.inliers == geo.ab.inliers);
  CHECK(std::isfinite(f.geometric->distance_geo));

  // Without geometric options only the descriptor is computed, to the same bits.
  options.geometric.reset();
  const rasr::PairFeatures d = rasr::pair_features(o, options, workspace);
  CHECK(same_bits(d.descriptor, expected));
  CHECK_FALSE(d.geometric);
  CHECK_FALSE(d.geometric_error);
  CHECK(d.geometric_seconds == 0.0);
}

TEST_CASE("pair_features: a failed fit is kept beside the descriptor; misshapen maps throw", "[pair_features]") {
  Outputs o = random_outputs(5);
  // b's pixels carry no confidence in a's pass: the a->b fit has no usable point.
  o.pred2_conf = xt::zeros<float>(o.pred2_conf.shape());
  rasr::descriptor::Workspace workspace;
  rasr::PairFeatureOptions options;
  options.geometric = rasr::heading::GeometricOptions{};
  const rasr::PairFeatures f = rasr::pair_features(o, options, workspace);
  CHECK_FALSE(f.geometric);
  REQUIRE(f.geometric_error);
  CHECK_THAT(f.geometric_failure(), Catch::Contains("a->b") && Catch::Contains("need 3"));
  CHECK_THROWS_AS(std::rethrow_exception(f.geometric_error), rasr::InputError);
  CHECK(same_bits(f.descriptor, rasr::descriptor::compute(rasr::descriptor::pair_maps(
                                    o.pred1_pts3d, o.pred2_pts3d_in_other_view, o.pred1_conf, o.pred2_conf,
                                    o.pred1_desc, o.pred2_desc))));

  Outputs bad = random_outputs(6);
  bad.pred1_conf = xt::zeros<float>({std::size_t{2}, std::size_t{3}, std::size_t{3}});
  CHECK_THROWS_AS(rasr::pair_features(bad, options, workspace), rasr::InvalidArgument);
}
