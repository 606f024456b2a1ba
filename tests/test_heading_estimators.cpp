// Geometric (Umeyama yaw) and ridge sin/cos heading estimators.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include <xtensor/xarray.hpp>
#include <xtensor/xbuilder.hpp>

#include "log_capture.hpp"
#include "rasr/array.hpp"
#include "rasr/heading/tables.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/heading/ridge.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/heading/files.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/format.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/io/point_map_dump.hpp"
#include "build_paths.hpp"

namespace rh = rasr::heading;

namespace {

constexpr double kPi = 3.141592653589793238462643383279502884;

Eigen::Matrix3d yaw_rotation(double degrees) {
  return Eigen::AngleAxisd(degrees * kPi / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

double angle_gap(double a, double b) { return std::abs(rasr::wrap180(a - b)); }

// A symmetric backbone output for cameras a and b where b's frame maps to a's by
// x_a = R x_b + t (R a yaw of `yaw_deg`), with per-direction scales like MASt3R's two passes.
struct SyntheticPair {
  xt::xarray<float> pred1_pts3d, pred2_pts3d_in_other_view, pred1_conf, pred2_conf;
};

SyntheticPair make_pair(double yaw_deg, int h, int w, unsigned seed, double noise = 0.0, double outlier_share = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> lateral(-4.0, 4.0), depth(3.0, 12.0), unit(0.0, 1.0), conf(1.0, 8.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Matrix3d r = yaw_rotation(yaw_deg);
  const Eigen::Vector3d t(1.5, -0.4, 2.0);
  const double scale_ab = 0.8, scale_ba = 1.3;  // each pass has its own metric scale
  const std::int64_t n = static_cast<std::int64_t>(h) * w;
  SyntheticPair p;
  const std::size_t hs = static_cast<std::size_t>(h), ws = static_cast<std::size_t>(w);
  p.pred1_pts3d = xt::zeros<float>({std::size_t{2}, hs, ws, std::size_t{3}});
  p.pred2_pts3d_in_other_view = xt::zeros<float>({std::size_t{2}, hs, ws, std::size_t{3}});
  p.pred1_conf = xt::zeros<float>({std::size_t{2}, hs, ws});
  p.pred2_conf = xt::zeros<float>({std::size_t{2}, hs, ws});
  for (std::int64_t i = 0; i < n; ++i) {
    for (int direction = 0; direction < 2; ++direction) {
      // direction 0: pixels of b (src in b's frame, dst in a's); direction 1: pixels of a.
      const Eigen::Vector3d src(lateral(rng), lateral(rng), depth(rng));
      Eigen::Vector3d dst = direction == 0 ? Eigen::Vector3d(scale_ab * (r * src + t))
                                           : Eigen::Vector3d(scale_ba * (r.transpose() * (src - t)));
      if (noise > 0) dst += Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)) * noise;
      if (outlier_share > 0 && unit(rng) < outlier_share) dst = Eigen::Vector3d(lateral(rng), lateral(rng), depth(rng)) * 3.0;
      // pred1_pts3d[1] is b in b's frame, pred2_pts3d_in_other_view[0] is b in a's frame;
      // pred1_pts3d[0] is a in a's frame, pred2_pts3d_in_other_view[1] is a in b's frame.
      const std::int64_t src_batch = direction == 0 ? 1 : 0, dst_batch = direction == 0 ? 0 : 1;
      for (int c = 0; c < 3; ++c) {
        p.pred1_pts3d.data()[static_cast<std::size_t>((src_batch * n + i) * 3 + c)] = static_cast<float>(src[c]);
        p.pred2_pts3d_in_other_view.data()[static_cast<std::size_t>((dst_batch * n + i) * 3 + c)] = static_cast<float>(dst[c]);
      }
      p.pred1_conf.data()[static_cast<std::size_t>(src_batch * n + i)] = static_cast<float>(conf(rng));
      p.pred2_conf.data()[static_cast<std::size_t>(dst_batch * n + i)] = static_cast<float>(conf(rng));
    }
  }
  return p;
}

// Antithetic noise: pixels 2k and 2k+1 share src and confidences, dst gets +e and -e, so the
// noise cancels in the weighted cross-covariance.
SyntheticPair make_antithetic_pair(double yaw_deg, int h, int w, unsigned seed, double noise) {
  SyntheticPair p = make_pair(yaw_deg, h, w, seed);
  std::mt19937_64 rng(seed + 99);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::Matrix3d r = yaw_rotation(yaw_deg);
  const Eigen::Vector3d t(1.5, -0.4, 2.0);
  const std::int64_t n = static_cast<std::int64_t>(h) * w;
  for (int direction = 0; direction < 2; ++direction) {
    const std::int64_t src_batch = direction == 0 ? 1 : 0, dst_batch = direction == 0 ? 0 : 1;
    for (std::int64_t i = 0; i < n; i += 2) {
      Eigen::Vector3d src;
      for (int c = 0; c < 3; ++c) src[c] = p.pred1_pts3d.data()[static_cast<std::size_t>((src_batch * n + i) * 3 + c)];
      const Eigen::Vector3d dst = direction == 0 ? Eigen::Vector3d(0.8 * (r * src + t))
                                                 : Eigen::Vector3d(1.3 * (r.transpose() * (src - t)));
      const Eigen::Vector3d e = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * noise;
      for (int k = 0; k < 2; ++k) {
        const std::int64_t j = i + k;
        for (int c = 0; c < 3; ++c) {
          p.pred1_pts3d.data()[static_cast<std::size_t>((src_batch * n + j) * 3 + c)] = static_cast<float>(src[c]);
          // Stored in double precision would be needed for exact cancellation; float rounding of
          // dst +- e is the only residual error left.
          p.pred2_pts3d_in_other_view.data()[static_cast<std::size_t>((dst_batch * n + j) * 3 + c)] =
              static_cast<float>(k == 0 ? dst[c] + e[c] : dst[c] - e[c]);
        }
        p.pred1_conf.data()[static_cast<std::size_t>(src_batch * n + j)] = p.pred1_conf.data()[static_cast<std::size_t>(src_batch * n + i)];
        p.pred2_conf.data()[static_cast<std::size_t>(dst_batch * n + j)] = p.pred2_conf.data()[static_cast<std::size_t>(dst_batch * n + i)];
      }
    }
  }
  return p;
}

rh::GeometricHeading run(const SyntheticPair& p, const rh::GeometricOptions& options = {}) {
  return rh::geometric_heading(p.pred1_pts3d, p.pred2_pts3d_in_other_view, p.pred1_conf, p.pred2_conf, options);
}

}  // namespace

TEST_CASE("twist angle about the vertical axis is exact for pure yaws", "[heading][geometric]") {
  for (double deg : {-179.5, -90.0, -33.25, 0.0, 1e-4, 12.5, 90.0, 135.0, 179.75}) {
    CHECK(angle_gap(rh::twist_angle_deg<double>(yaw_rotation(deg), Eigen::Vector3d::UnitY()), deg) < 1e-10);
  }
  // Rotations about other axes have no twist about y.
  const Eigen::Matrix3d pitch = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  CHECK(std::abs(rh::twist_angle_deg<double>(pitch, Eigen::Vector3d::UnitY())) < 1e-12);
  // The optical axis can be chosen for nadir cameras.
  const Eigen::Matrix3d roll = Eigen::AngleAxisd(40.0 * kPi / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  CHECK(std::abs(rh::twist_angle_deg<double>(roll, Eigen::Vector3d::UnitZ()) - 40.0) < 1e-10);
}

TEST_CASE("weighted Umeyama recovers a general similarity", "[heading][geometric]") {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 3);
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  const Eigen::Vector3d t(-2, 5, 1);
  const double s = 2.25;
  Eigen::Matrix<double, 3, Eigen::Dynamic> src(3, 50), dst(3, 50);
  Eigen::VectorXd w(50);
  for (int i = 0; i < 50; ++i) {
    src.col(i) = Eigen::Vector3d(g(rng), g(rng), g(rng));
    dst.col(i) = s * r * src.col(i) + t;
    w[i] = 0.1 + i;
  }
  // A point with zero weight may be anything.
  dst.col(3) = Eigen::Vector3d(1e6, -1e6, 3);
  w[3] = 0;
  const auto fit = rh::weighted_umeyama<double>(src, dst, w, true);
  CHECK((fit.rotation - r).norm() < 1e-12);
  CHECK(fit.scale == Approx(s).epsilon(1e-12));
  CHECK((fit.translation - t).norm() < 1e-10);
  CHECK(fit.points == 49);
  CHECK(fit.rms_residual < 1e-10);
  CHECK(fit.rotation.determinant() == Approx(1.0));

  const auto rigid = rh::weighted_umeyama<double>(src, dst, w, false);
  CHECK(rigid.scale == 1.0);
  CHECK((rigid.rotation - r).norm() < 1e-10);  // the rotation does not depend on the scale

  Eigen::VectorXd few = Eigen::VectorXd::Zero(50);
  few[0] = few[1] = 1;
  CHECK_THROWS_AS(rh::weighted_umeyama<double>(src, dst, few), rasr::InvalidArgument);
  Eigen::VectorXd negative = w;
  negative[5] = -1;
  CHECK_THROWS_WITH(rh::weighted_umeyama<double>(src, dst, negative), Catch::Contains("weight 5"));
}

TEST_CASE("geometric heading recovers the yaw of synthetic point maps to 1e-6 degrees", "[heading][geometric]") {
  for (double yaw : {-170.0, -61.5, -4.0, 0.0, 3.3, 47.0, 120.0, 178.0}) {
    const auto pair = make_pair(yaw, 24, 32, 11u + static_cast<unsigned>(yaw + 500));
    const auto geo = run(pair);
    INFO("yaw " << yaw);
    CHECK(angle_gap(geo.ab.yaw_deg, yaw) < 1e-6);
    CHECK(angle_gap(geo.ba.yaw_deg, yaw) < 1e-6);
    CHECK(angle_gap(geo.heading_deg, yaw) < 1e-6);
    CHECK(geo.heading_deg >= 0.0);
    CHECK(geo.heading_deg < 360.0);
    CHECK(geo.ab.fit.scale == Approx(0.8).epsilon(1e-6));
    CHECK(geo.ba.fit.scale == Approx(1.3).epsilon(1e-6));
    CHECK(geo.ab.valid_points == 24u * 32u);
  }
}

TEST_CASE("the yaw sign: a goal camera turned right is positive", "[heading][geometric]") {
  // b's forward axis (0, 0, 1) seen from a: (sin 30, 0, cos 30) has x > 0, i.e. to the right.
  const Eigen::Matrix3d r = yaw_rotation(30.0);
  CHECK(r(0, 2) > 0);
  const auto geo = run(make_pair(30.0, 8, 8, 3));
  CHECK(geo.heading_deg == Approx(30.0).margin(1e-6));
  const auto left = run(make_pair(-30.0, 8, 8, 3));
  CHECK(left.heading_deg == Approx(330.0).margin(1e-6));  // the ensemble is in [0, 360)
}

// A symmetric output as MASt3R's two passes give it for cameras a and b with x_a = R x_b + t
// (metric): the a->b pass holds a's pixels in a's frame and b's in a's frame at scale s_ab, the
// b->a pass b's pixels in b's frame and a's in b's frame at scale s_ba. `t_ba` (default t) lets
// the b->a pass see another translation, so the two directions disagree.
SyntheticPair make_posed_pair(const Eigen::Matrix3d& r, const Eigen::Vector3d& t, double s_ab, double s_ba,
                              unsigned seed, const Eigen::Vector3d* t_ba = nullptr) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> lateral(-4.0, 4.0), depth(3.0, 12.0), conf(1.0, 8.0);
  const std::size_t h = 12, w = 16, n = h * w;
  SyntheticPair p;
  p.pred1_pts3d = xt::zeros<float>({std::size_t{2}, h, w, std::size_t{3}});
  p.pred2_pts3d_in_other_view = xt::zeros<float>({std::size_t{2}, h, w, std::size_t{3}});
  p.pred1_conf = xt::zeros<float>({std::size_t{2}, h, w});
  p.pred2_conf = xt::zeros<float>({std::size_t{2}, h, w});
  const Eigen::Vector3d t2 = t_ba ? *t_ba : t;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d xa(lateral(rng), lateral(rng), depth(rng)), xb(lateral(rng), lateral(rng), depth(rng));
    const Eigen::Vector3d rows[4] = {s_ab * xa, s_ba * xb, s_ab * (r * xb + t), s_ba * (r.transpose() * (xa - t2))};
    for (int c = 0; c < 3; ++c) {
      p.pred1_pts3d.data()[i * 3 + c] = static_cast<float>(rows[0][c]);
      p.pred1_pts3d.data()[(n + i) * 3 + c] = static_cast<float>(rows[1][c]);
      p.pred2_pts3d_in_other_view.data()[i * 3 + c] = static_cast<float>(rows[2][c]);
      p.pred2_pts3d_in_other_view.data()[(n + i) * 3 + c] = static_cast<float>(rows[3][c]);
    }
    for (auto* conf_map : {&p.pred1_conf, &p.pred2_conf})
      for (std::size_t b = 0; b < 2; ++b) conf_map->data()[b * n + i] = static_cast<float>(conf(rng));
  }
  return p;
}

TEST_CASE("geometric distance: the sign is the goal's side of the current view", "[heading][geometric][distance]") {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  // Forward-looking camera: forward is +z; the goal ahead is +, behind -, beside (z = 0) +.
  CHECK(rh::forward_axis(up).isApprox(Eigen::Vector3d::UnitZ()));
  CHECK(rh::geometric_signed_distance(Eigen::Vector3d(3.0, 1.0, 4.0), up) == Approx(5.0));
  CHECK(rh::geometric_signed_distance(Eigen::Vector3d(3.0, 1.0, -4.0), up) == Approx(-5.0));
  CHECK(rh::geometric_signed_distance(Eigen::Vector3d(-2.0, 0.0, 0.0), up) == Approx(2.0));
  // Nadir camera (vertical = optical axis): forward is the image's up, -y.
  const Eigen::Vector3d nadir = Eigen::Vector3d::UnitZ();
  CHECK(rh::forward_axis(nadir).isApprox(-Eigen::Vector3d::UnitY()));
  CHECK(rh::geometric_signed_distance(Eigen::Vector3d(0.0, 6.0, 30.0), nadir) == Approx(-6.0));
  CHECK(rh::geometric_signed_distance(Eigen::Vector3d(0.0, -6.0, 30.0), nadir) == Approx(6.0));
  // A pitched forward camera still looks ahead along its horizontal forward axis.
  const Eigen::Vector3d pitched = Eigen::Vector3d(0.0, 1.0, 0.3).normalized();
  CHECK(rh::forward_axis(pitched).dot(pitched) == Approx(0.0).margin(1e-12));
  CHECK(rh::forward_axis(pitched).z() > 0.9);
  CHECK(rh::sign_by_goal_side(0.0, -3.0) == 0.0);
  CHECK(std::isnan(rh::sign_by_goal_side(std::nan(""), 1.0)));
}

TEST_CASE("geometric distance: the same sign at every scale from 0.2 to 5", "[heading][geometric][distance]") {
  // Poses all around the current view, goal ahead or behind; MASt3R's metric scaled by s (both
  // passes, or one pass only): the sign never changes, the magnitude scales with the a->b pass.
  std::mt19937_64 rng(91);
  std::uniform_real_distribution<double> bearing(-3.0, 3.0), range(0.5, 130.0), yaw(-180.0, 180.0);
  const std::vector<double> scales = {0.2, 0.35, 0.5, 0.75, 1.0, 1.4, 2.0, 3.0, 4.2, 5.0};
  for (int pose = 0; pose < 24; ++pose) {
    const double beta = bearing(rng), m = range(rng), turn = yaw(rng);
    if (std::abs(std::cos(beta)) < 0.05) continue;  // within a few degrees of beside: noise-free but ill-posed
    const Eigen::Vector3d t(m * std::sin(beta), 1.5, m * std::cos(beta));
    const double expected = std::cos(beta) < 0 ? -m : m;
    for (double s : scales) {
      CAPTURE(pose, beta, m, turn, s);
      const auto both = run(make_posed_pair(yaw_rotation(turn), t, s, s, 7u + static_cast<unsigned>(pose)));
      CHECK(both.distance_geo == Approx(s * expected).epsilon(1e-4));
      const auto one = run(make_posed_pair(yaw_rotation(turn), t, s, 1.0 / s, 8u + static_cast<unsigned>(pose)));
      CHECK((one.distance_geo < 0) == (expected < 0));
      CHECK(std::abs(one.distance_geo) == Approx(s * m).epsilon(1e-4));
    }
  }
}

TEST_CASE("geometric distance: a known pose gives its distance and sign, both directions", "[heading][geometric][distance]") {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  for (double range : {3.5, -3.5, 12.0, -27.5, 0.5}) {
    // The label pair: k = -2 range, heading 4k; the goal camera sits |range| away horizontally,
    // 1.25 m lower (down is +y), ahead of the current view for a positive range and behind it
    // for a negative one, and looks along the label heading.
    const double k = -2.0 * range, yaw = rasr::wrap180(4.0 * k);
    const double bearing = 0.6;  // direction of the offset in the horizontal plane (radians)
    const double side = range < 0 ? -1.0 : 1.0;
    const Eigen::Vector3d t(std::abs(range) * std::sin(bearing), 1.25, side * std::abs(range) * std::cos(bearing));
    const double s_ab = 1.0, s_ba = 1.7;  // a->b is metric; the other pass has its own scale
    const auto pair = make_posed_pair(yaw_rotation(yaw), t, s_ab, s_ba, 21u);
    INFO("range " << range);
    for (const auto& w : {std::pair<double, double>{0.5, 0.5}, {1.0, 0.0}, {0.0, 1.0}}) {
      rh::GeometricOptions options;
      options.weight_ab = w.first;
      options.weight_ba = w.second;
      const auto geo = run(pair, options);
      INFO("weights " << w.first << " " << w.second);
      CHECK((geo.ab.goal_centre - s_ab * t).norm() < 1e-4);
      CHECK((geo.ba.goal_centre - s_ab * t).norm() < 1e-4);
      CHECK(geo.ab.horizontal_distance == Approx(std::abs(range)).margin(1e-4));
      CHECK(geo.ba.horizontal_distance == Approx(std::abs(range)).margin(1e-4));
      CHECK(geo.distance_geo == Approx(range).margin(1e-4));
    }
    // A pitched camera frame with the vertical axis given explicitly gives the same length.
    const Eigen::Matrix3d tilt = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
    CHECK(rh::horizontal_length<double>(tilt * t, tilt * up) == Approx(std::abs(range)).epsilon(1e-12));
  }
}

TEST_CASE("geometric distance: directions combine with the heading's weights; a self-pair gives 0",
          "[heading][geometric][distance]") {
  // The b->a pass sees the goal 8 m away, the a->b pass 4 m: the weighted mean, signed once.
  const Eigen::Vector3d t_ab(0.0, 0.5, 4.0), t_ba(0.0, 0.5, 8.0);
  const double yaw = rasr::wrap180(-8.0 * 5.0);  // the label heading of +5 m (k = -10); the goal ahead
  const auto pair = make_posed_pair(yaw_rotation(yaw), t_ab, 1.0, 0.9, 33u, &t_ba);
  rh::GeometricOptions options;
  options.weight_ab = 0.75;
  options.weight_ba = 0.25;
  const auto geo = run(pair, options);
  CHECK(geo.ab.horizontal_distance == Approx(4.0).margin(1e-4));
  CHECK(geo.ba.horizontal_distance == Approx(8.0).margin(1e-4));
  CHECK(geo.distance_geo == Approx(0.75 * 4.0 + 0.25 * 8.0).margin(1e-4));

  // Same view: identity pose, both passes on one scale.
  const auto self = run(make_posed_pair(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 1.0, 1.0, 5u));
  CHECK(std::abs(self.distance_geo) < 1e-5);
  CHECK(self.ab.goal_centre.norm() < 1e-5);
  CHECK(self.ba.goal_centre.norm() < 1e-5);
}

TEST_CASE("geometric heading ignores confident gross outliers", "[heading][geometric]") {
  for (double yaw : {-95.0, 22.0, 160.0}) {
    const auto pair = make_pair(yaw, 32, 32, 5u + static_cast<unsigned>(yaw + 200), 0.0, 0.15);
    const auto geo = run(pair);
    INFO("yaw " << yaw);
    CHECK(angle_gap(geo.heading_deg, yaw) < 1e-6);
    CHECK(geo.ab.inliers < geo.ab.valid_points);
    CHECK(geo.ab.inliers > geo.ab.valid_points * 3 / 4);
    // Without the robust refinement the outliers pull the estimate away.
    rh::GeometricOptions plain;
    plain.robust_iterations = 0;
    CHECK(angle_gap(run(pair, plain).heading_deg, yaw) > 1e-3);
  }
}

TEST_CASE("geometric heading with zero-mean noise", "[heading][geometric]") {
  // Antithetic noise (each src appears twice, with +e and -e) cancels in the cross-covariance:
  // only float32 storage rounding remains.
  const auto sym = make_antithetic_pair(-37.0, 32, 32, 21, 0.05);
  CHECK(angle_gap(run(sym).heading_deg, -37.0) < 1e-6);
  // Gaussian noise of 2 cm on points 3-12 m away: the estimate stays within a few hundredths.
  const auto noisy = make_pair(71.0, 48, 64, 9, 0.02);
  const auto geo = run(noisy);
  CHECK(angle_gap(geo.heading_deg, 71.0) < 0.05);
  CHECK(angle_gap(geo.heading_deg, 71.0) > 0.0);
  // Noise and 10 % outliers together.
  const auto both = make_pair(-140.0, 48, 64, 13, 0.02, 0.10);
  CHECK(angle_gap(run(both).heading_deg, -140.0) < 0.05);
}

TEST_CASE("geometric heading skips non-finite and unconfident points", "[heading][geometric]") {
  auto pair = make_pair(65.0, 16, 16, 17);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  // Corrupt some b-pixels of the a->b direction in different ways.
  pair.pred2_pts3d_in_other_view.data()[0] = nan;
  pair.pred2_pts3d_in_other_view.data()[4] = inf;
  pair.pred1_conf.data()[256 + 7] = nan;  // conf of b (batch 1), pixel 7
  // Low-confidence garbage is removed by min_confidence.
  for (std::size_t i = 20; i < 60; ++i) {
    pair.pred2_conf.data()[i] = 0.5f;
    for (int c = 0; c < 3; ++c) pair.pred2_pts3d_in_other_view.data()[i * 3 + c] = 100.0f + static_cast<float>(i);
  }
  rh::GeometricOptions options;
  options.min_confidence = 1.0;
  options.robust_iterations = 0;  // the confidence threshold alone must do it
  const auto geo = run(pair, options);
  CHECK(geo.ab.valid_points == 256u - 3u - 40u);
  CHECK(geo.ba.valid_points == 256u);
  CHECK(angle_gap(geo.heading_deg, 65.0) < 1e-6);
}

TEST_CASE("geometric heading: unusable inputs are clear errors", "[heading][geometric]") {
  auto pair = make_pair(10.0, 4, 4, 1);
  const xt::xarray<float> bad = xt::zeros<float>({2, 4, 4});
  CHECK_THROWS_WITH(rh::geometric_heading(bad, pair.pred2_pts3d_in_other_view, pair.pred1_conf, pair.pred2_conf),
                    Catch::Contains("pred1_pts3d") && Catch::Contains("(2, H, W, 3)"));
  const xt::xarray<float> small = xt::zeros<float>({2, 2, 2});
  CHECK_THROWS_AS(rh::geometric_heading(pair.pred1_pts3d, pair.pred2_pts3d_in_other_view, small, pair.pred2_conf),
                  rasr::InvalidArgument);
  pair.pred1_pts3d.fill(std::numeric_limits<float>::quiet_NaN());
  CHECK_THROWS_WITH(run(pair), Catch::Contains("a->b") && Catch::Contains("only 0 of 16 points"));
  CHECK_THROWS_AS(run(pair), rasr::InputError);
}

// ----- ridge sin/cos baseline -------------------------------------------------------------

namespace {

struct Table {
  xt::xtensor<double, 2> x;
  xt::xtensor<double, 1> heading;
  std::vector<std::string> names;
};

// Features that hold sin and cos of the heading linearly (plus distractors and a constant), so
// an unregularised fit must reproduce the headings exactly.
Table make_table(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(-720.0, 720.0), any(-5.0, 5.0);
  Table t;
  t.names = {"f_sin", "f_cos", "noise_a", "constant", "noise_b"};
  t.x = xt::xtensor<double, 2>::from_shape({n, 5});
  t.heading = xt::xtensor<double, 1>::from_shape({n});
  for (std::size_t i = 0; i < n; ++i) {
    const double h = angle(rng);
    t.heading(i) = h;
    t.x(i, 0) = 3.0 * std::sin(h * kPi / 180.0) + 1.0;
    t.x(i, 1) = -2.0 * std::cos(h * kPi / 180.0) + 4.0;
    t.x(i, 2) = any(rng);
    t.x(i, 3) = 7.5;
    t.x(i, 4) = any(rng) * 100.0;
  }
  return t;
}

}  // namespace

TEST_CASE("ridge baseline: an exactly linear problem is solved exactly", "[heading][ridge]") {
  const Table t = make_table(300, 3);
  // A tiny penalty: the constant column standardises to zeros, which alpha = 0 cannot solve.
  const auto model = rh::fit_ridge_heading(t.x, t.heading, t.names, 1e-10);
  REQUIRE(model.sin_weights.size() == 6);
  CHECK_THROWS_WITH(rh::fit_ridge_heading(t.x, t.heading, t.names, 0.0), Catch::Contains("singular"));
  CHECK(model.stdev[3] == 0.0);  // the constant column is kept; its scale counts as 1
  CHECK(model.effective_std(3) == 1.0);
  CHECK(model.mean[3] == Approx(7.5));
  std::vector<double> row(5);
  for (std::size_t i = 0; i < 300; ++i) {
    for (std::size_t j = 0; j < 5; ++j) row[j] = t.x(i, j);
    const double pred = model.predict(rasr::Span<double>(row));
    CHECK(pred >= 0.0);
    CHECK(pred < 360.0);
    CHECK(angle_gap(pred, t.heading(i)) < 1e-8);
  }
  const auto batch = rh::predict_ridge_heading(model, t.x);
  for (std::size_t i = 0; i < 300; ++i) {
    for (std::size_t j = 0; j < 5; ++j) row[j] = t.x(i, j);
    CHECK(batch(i) == Approx(model.predict(rasr::Span<double>(row))).margin(1e-9));
  }
}

TEST_CASE("ridge baseline solves the penalised normal equations, bias unpenalised", "[heading][ridge]") {
  const Table t = make_table(120, 8);
  const double alpha = 25.0;
  const auto model = rh::fit_ridge_heading(t.x, t.heading, t.names, alpha);
  // Independent check: the gradient of |X w - y|^2 + alpha |w[:-1]|^2 vanishes, with X the
  // standardised design (population std, constant columns unscaled) and a ones column last.
  const std::size_t n = 120, p = 5;
  for (int target = 0; target < 2; ++target) {
    const auto& w = target == 0 ? model.sin_weights : model.cos_weights;
    std::vector<double> residual(n);
    for (std::size_t i = 0; i < n; ++i) {
      double pred = w[p];
      for (std::size_t j = 0; j < p; ++j) pred += (t.x(i, j) - model.mean[j]) / model.effective_std(j) * w[j];
      const double y = target == 0 ? std::sin(t.heading(i) * kPi / 180.0) : std::cos(t.heading(i) * kPi / 180.0);
      residual[i] = pred - y;
    }
    for (std::size_t j = 0; j <= p; ++j) {
      double grad = j < p ? alpha * w[j] : 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        const double xij = j < p ? (t.x(i, j) - model.mean[j]) / model.effective_std(j) : 1.0;
        grad += xij * residual[i];
      }
      INFO("target " << target << " column " << j);
      CHECK(std::abs(grad) < 1e-9);
    }
  }
  // The population mean/std of each column.
  double mean0 = 0;
  for (std::size_t i = 0; i < n; ++i) mean0 += t.x(i, 0);
  CHECK(model.mean[0] == Approx(mean0 / n).epsilon(1e-14));

  // A huge penalty leaves only the (unpenalised) bias: the mean of sin and cos.
  const auto flat = rh::fit_ridge_heading(t.x, t.heading, t.names, 1e12);
  double ms = 0, mc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ms += std::sin(t.heading(i) * kPi / 180.0) / n;
    mc += std::cos(t.heading(i) * kPi / 180.0) / n;
  }
  CHECK(flat.sin_weights[p] == Approx(ms).margin(1e-12));
  CHECK(flat.cos_weights[p] == Approx(mc).margin(1e-12));
  CHECK(std::abs(flat.sin_weights[0]) < 1e-9);
}

TEST_CASE("ridge baseline: predictions wrap into [0, 360)", "[heading][ridge]") {
  rh::RidgeHeadingModel m;
  m.feature_names = {"x"};
  m.mean = {0.0};
  m.stdev = {1.0};
  // sin = x, cos = 1: heading = atan2(x, 1).
  m.sin_weights = {1.0, 0.0};
  m.cos_weights = {0.0, 1.0};
  const double tiny_negative[] = {-1e-17};
  const double h = m.predict(rasr::Span<double>(tiny_negative));
  CHECK(h >= 0.0);
  CHECK(h < 360.0);
  const double minus_one[] = {-1.0};
  CHECK(m.predict(rasr::Span<double>(minus_one)) == Approx(315.0));
  const double plus_one[] = {1.0};
  CHECK(m.predict(rasr::Span<double>(plus_one)) == Approx(45.0));
  const double two[] = {1.0, 2.0};
  CHECK_THROWS_WITH(m.predict(rasr::Span<double>(two)), Catch::Contains("expected 1 features"));
}

TEST_CASE("ridge baseline: the release's JSON format round-trips and is validated", "[heading][ridge]") {
  const Table t = make_table(50, 4);
  auto model = rh::fit_ridge_heading(t.x, t.heading, t.names, 0.01);
  const auto j = rasr::io::to_json(model);
  CHECK(j.at("model_type") == "public_heading_ridge_sincos");
  CHECK(j.at("feature_names").size() == 5);
  CHECK(j.at("sin_weights").size() == 6);
  CHECK(j.at("rows") == 50);
  CHECK(j.at("ridge_alpha") == 0.01);
  CHECK(j.at("target_column") == "heading_num");
  const auto back = rasr::io::parse_ridge_heading_model(nlohmann::json::parse(j.dump()), "m.json");
  CHECK(back.sin_weights == model.sin_weights);
  CHECK(back.cos_weights == model.cos_weights);
  CHECK(back.stdev == model.stdev);
  CHECK(back.feature_names == model.feature_names);
  // Keys the model does not know are kept and written back.
  auto with_extra = j;
  with_extra["provenance"] = {{"script", "heading_baseline.py"}, {"seed", 7}};
  const auto kept = rasr::io::to_json(rasr::io::parse_ridge_heading_model(with_extra, "m.json"));
  CHECK(kept == with_extra);

  auto broken = j;
  broken["sin_weights"].erase(broken["sin_weights"].size() - 1);
  CHECK_THROWS_WITH(rasr::io::parse_ridge_heading_model(broken, "m.json"),
                    Catch::Contains("m.json") && Catch::Contains("sin_weights has 5 values, expected 6"));
  broken = j;
  broken["model_type"] = "something_else";
  CHECK_THROWS_WITH(rasr::io::parse_ridge_heading_model(broken, "m.json"), Catch::Contains("/model_type"));
  broken = j;
  broken.erase("cos_weights");
  CHECK_THROWS_WITH(rasr::io::parse_ridge_heading_model(broken, "m.json"), Catch::Contains("/cos_weights is missing"));
  broken = j;
  broken["mean"][2] = "x";
  CHECK_THROWS_WITH(rasr::io::parse_ridge_heading_model(broken, "m.json"), Catch::Contains("/mean/2"));

  auto bad_x = t.x;
  bad_x(3, 2) = std::nan("");
  CHECK_THROWS_WITH(rh::fit_ridge_heading(bad_x, t.heading, t.names), Catch::Contains("row 3") && Catch::Contains("noise_a"));
}

// ----- rasr-heading, the tool ---------------------------------------------------------------

namespace {

namespace fs = std::filesystem;

struct ToolRun {
  int rc = 0;
  std::string output;
};

ToolRun heading_tool(const std::string& args) {
  const fs::path log = fs::temp_directory_path() / ("rasr_test_heading_tool_" + std::to_string(::getpid()) + ".log");
  ToolRun r;
  r.rc = std::system((std::string(RASR_BIN_DIR) + "/rasr-heading --quiet " + args + " > '" + log.string() + "' 2>&1").c_str());
  std::ifstream in(log);
  r.output.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return r;
}

std::string fixed6(double v) {
  char buf[rasr::io::kFixedChars];
  return std::string(buf, rasr::io::format_fixed(buf, v, 6));
}

// A labelled feature table as rasr-extract writes it: metadata, labels, then features; row 5
// has a non-finite feature and is skipped by fit (as the reference does).
void write_labelled_csv(const fs::path& path, const Table& t, std::size_t rows) {
  std::string csv = "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num,is_valid,"
                    "failure_reason,pair_wall_seconds";
  for (const auto& n : t.names) csv += "," + n;
  csv += "\r\n";
  for (std::size_t i = 0; i < rows; ++i) {
    csv += std::to_string(i) + ",s,p" + std::to_string(i) + ",s/p.json,a" + std::to_string(i) + ".jpg,b.jpg," +
           fmt::format("{}", t.heading(i)) + ",0,True,,0.5";
    for (std::size_t j = 0; j < 5; ++j) csv += "," + (i == 5 && j == 2 ? std::string("nan") : fmt::format("{}", t.x(i, j)));
    csv += "\r\n";
  }
  std::ofstream(path, std::ios::binary) << csv;
}

// A fresh temporary folder holding train.csv: the first 80 rows of `t` (row 5 non-finite).
fs::path labelled_table_folder(const std::string& name, const Table& t) {
  const fs::path dir = fs::temp_directory_path() / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  write_labelled_csv(dir / "train.csv", t, 80);
  return dir;
}

// `model` equals the in-memory fit on the first 80 rows of `t` without row 5.
void check_fit_without_row5(const rh::RidgeHeadingModel& model, const Table& t, double alpha) {
  auto x = xt::xtensor<double, 2>::from_shape({79, 5});
  auto y = xt::xtensor<double, 1>::from_shape({79});
  for (std::size_t i = 0, k = 0; i < 80; ++i) {
    if (i == 5) continue;
    for (std::size_t j = 0; j < 5; ++j) x(k, j) = t.x(i, j);
    y(k++) = t.heading(i);
  }
  const auto direct = rh::fit_ridge_heading(x, y, t.names, alpha);
  REQUIRE(model.sin_weights.size() == 6);
  for (std::size_t j = 0; j < 6; ++j) {
    CHECK(model.sin_weights[j] == Approx(direct.sin_weights[j]).margin(1e-12));
    CHECK(model.cos_weights[j] == Approx(direct.cos_weights[j]).margin(1e-12));
  }
}

void write_dump(const fs::path& source, const SyntheticPair& pair) {
  rasr::formats::write_npy(rasr::io::point_map_file(source, "pred1_pts3d"), pair.pred1_pts3d);
  rasr::formats::write_npy(rasr::io::point_map_file(source, "pred2_pts3d_in_other_view"), pair.pred2_pts3d_in_other_view);
  rasr::formats::write_npy(rasr::io::point_map_file(source, "pred1_conf"), pair.pred1_conf);
  rasr::formats::write_npy(rasr::io::point_map_file(source, "pred2_conf"), pair.pred2_conf);
}

}  // namespace

TEST_CASE("rasr-heading fit and predict reproduce the library model", "[heading][tool]") {
  const Table t = make_table(80, 12);
  const fs::path dir = labelled_table_folder("rasr_test_heading_tool", t);

  auto fit = heading_tool("fit --features '" + (dir / "train.csv").string() + "' --out '" + (dir / "m.json").string() +
                          "' --ridge-alpha 0.5");
  INFO(fit.output);
  REQUIRE(fit.rc == 0);
  CHECK_THAT(fit.output, Catch::Contains("\"rows\": 79") && Catch::Contains("\"skipped_rows\": 1"));
  std::ifstream in(dir / "m.json");
  const auto model = rasr::io::parse_ridge_heading_model(nlohmann::json::parse(in), "m.json");
  CHECK(model.feature_names == t.names);  // metadata and label columns are not features
  CHECK(model.rows == 79);
  check_fit_without_row5(model, t, 0.5);

  // predict: heading_pred = %.6f of the model's prediction, metadata carried over.
  const std::string features = "'" + (dir / "train.csv").string() + "'";
  auto pred = heading_tool("predict --features " + features + " --model '" + (dir / "m.json").string() + "' --out '" +
                           (dir / "h.csv").string() + "'");
  INFO(pred.output);
  REQUIRE(pred.rc == 0);
  rasr::io::CsvReader out(dir / "h.csv");
  CHECK(out.header() == std::vector<std::string>{"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a",
                                                 "image_b", "heading_pred"});
  std::size_t rows = 0;
  while (out.next()) {
    const std::size_t i = static_cast<std::size_t>(std::stoul(std::string(out.field(0))));
    CHECK(i != 5);
    std::vector<double> row(5);
    for (std::size_t j = 0; j < 5; ++j) row[j] = t.x(i, j);
    CHECK(std::string(out.field(6)) == fixed6(model.predict(rasr::Span<double>(row))));
    ++rows;
  }
  CHECK(rows == 79);

  // --non-finite mean keeps every row (aligned with the distance heads); fail names the cell.
  REQUIRE(heading_tool("predict --features " + features + " --model '" + (dir / "m.json").string() +
                       "' --non-finite mean --out '" + (dir / "h_all.csv").string() + "'")
              .rc == 0);
  std::size_t all = 0;
  for (rasr::io::CsvReader r(dir / "h_all.csv"); r.next();) ++all;
  CHECK(all == 80);
  const auto failed = heading_tool("predict --features " + features + " --model '" + (dir / "m.json").string() +
                                   "' --non-finite fail --out '" + (dir / "h.csv").string() + "'");
  CHECK(failed.rc != 0);
  CHECK_THAT(failed.output, Catch::Contains("train.csv") && Catch::Contains("row 6") && Catch::Contains("noise_a"));
  // The earlier output is untouched by the failed run.
  std::size_t kept = 0;
  for (rasr::io::CsvReader r(dir / "h.csv"); r.next();) ++kept;
  CHECK(kept == 79);

  // A model whose features the table lacks.
  auto j = rasr::io::to_json(model);
  j["feature_names"][1] = "f_missing";
  std::ofstream(dir / "bad.json") << j.dump();
  const auto missing = heading_tool("predict --features " + features + " --model '" + (dir / "bad.json").string() +
                                    "' --out '" + (dir / "x.csv").string() + "'");
  CHECK(missing.rc != 0);
  CHECK_THAT(missing.output, Catch::Contains("f_missing"));
  CHECK_FALSE(fs::exists(dir / "x.csv"));
}

TEST_CASE("rasr-heading geometric reads rasr-backbone dumps", "[heading][tool]") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_heading_geometric_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const auto pair = make_pair(-75.0, 12, 16, 31, 0.0, 0.1);
  fs::create_directories(dir / "dump");
  write_dump(dir / "dump", pair);
  const auto r = heading_tool("geometric --pointmaps '" + (dir / "dump").string() + "' --diagnostics --out '" +
                              (dir / "h.csv").string() + "'");
  INFO(r.output);
  REQUIRE(r.rc == 0);
  rasr::io::CsvReader out(dir / "h.csv");
  REQUIRE(out.next());
  CHECK(std::string(out.field(*out.column("heading_pred"))) == fixed6(run(pair).heading_deg));
  CHECK(std::string(out.field(*out.column("heading_pred"))) == "285.000000");
  CHECK(std::string(out.field(*out.column("yaw_ab_deg"))) == "-75.000000");

  const auto missing = heading_tool("geometric --pointmaps '" + (dir / "nowhere").string() + "' --out '" +
                                    (dir / "h2.csv").string() + "'");
  CHECK(missing.rc != 0);
  CHECK_THAT(missing.output, Catch::Contains("nowhere") && Catch::Contains("pred1_pts3d.npy"));
}

// ----- rasr::heading's file runs (rasr/heading/tables.hpp), the library under the tool -------

TEST_CASE("fit_ridge_heading_table fits the table's usable rows", "[heading][tables]") {
  const Table t = make_table(80, 12);
  const fs::path dir = labelled_table_folder("rasr_test_heading_tables_fit", t);
  rh::RidgeTableOptions o;
  o.alpha = 0.5;
  o.progress = false;
  const auto fit = rh::fit_ridge_heading_table(dir / "train.csv", o);
  CHECK(fit.rows == 79);
  CHECK(fit.skipped == 1);
  CHECK(fit.model.feature_names == t.names);
  check_fit_without_row5(fit.model, t, 0.5);

  // Given metadata columns replace the defaults: noise_b is then not a feature.
  auto metadata = rasr::io::non_feature_columns();
  metadata.push_back("noise_b");
  o.metadata_columns = metadata;
  CHECK(rh::fit_ridge_heading_table(dir / "train.csv", o).model.feature_names ==
        std::vector<std::string>{"f_sin", "f_cos", "noise_a", "constant"});

  // No usable row: every label is missing.
  o.metadata_columns.reset();
  o.target_column = "failure_reason";
  CHECK_THROWS_AS(rh::fit_ridge_heading_table(dir / "train.csv", o), rasr::InputError);
  CHECK_THROWS_WITH(rh::fit_ridge_heading_table(dir / "train.csv", o),
                    Catch::Contains("train.csv") && Catch::Contains("no usable rows"));
}

TEST_CASE("write_geometric_headings: a manifest's dumps to heading_predictions.csv", "[heading][tables]") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_heading_tables_geometric_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "dumps" / "one");
  write_dump(dir / "dumps" / "one", make_pair(-75.0, 12, 16, 31));
  fs::create_directories(dir / "prefixed");
  write_dump(dir / "prefixed" / "two", make_pair(40.0, 12, 16, 7));  // files two.pred1_pts3d.npy ...
  fs::create_directories(dir / "lists");
  // One source relative to the manifest's folder, one absolute; an unknown column is not carried.
  std::ofstream(dir / "lists" / "pairs.csv", std::ios::binary)
      << "other,pair_id,maps,scene_id\r\nx,p1,../dumps/one,s1\r\ny,\"p,2\"," << (dir / "prefixed" / "two").string()
      << ",s2\r\n";
  const auto sources = rh::point_map_manifest(dir / "lists" / "pairs.csv", "maps");
  REQUIRE(sources.sources.size() == 2);
  CHECK(sources.sources[0] == dir / "lists" / "../dumps/one");
  CHECK(sources.sources[1] == dir / "prefixed" / "two");
  CHECK(sources.metadata_names == std::vector<std::string>{"scene_id", "pair_id"});  // the file's order is not kept
  CHECK(sources.metadata[1] == std::vector<std::string>{"s2", "p,2"});

  rh::GeometricTableOptions o;
  o.diagnostics = true;
  o.progress = false;
  CHECK(rh::write_geometric_headings(sources, dir / "h.csv", o) == 2);
  // Yaw -75 gives phi 285 and yaw 40 gives 40 (the synthetic pairs are exact); quoting and CRLF
  // as Python's csv module writes them.
  const std::string text = [&] {
    std::ifstream in(dir / "h.csv", std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }();
  // distance_geo follows heading_pred (the pose fit's signed distance, checked in its own tests).
  const auto one = rh::geometric_heading_of_dump(dir / "dumps" / "one", {});
  CHECK_THAT(text, Catch::StartsWith("scene_id,pair_id,heading_pred,distance_geo,yaw_ab_deg,yaw_ba_deg,scale_ab,"
                                     "scale_ba,inliers_ab,inliers_ba\r\ns1,p1,285.000000," +
                                     rasr::io::heading_value(one.distance_geo) + ",-75.000000,"));
  CHECK(one.distance_geo != 0.0);
  CHECK_THAT(text, Catch::Contains("\r\ns2,\"p,2\",40.000000,"));
  CHECK_THAT(text, Catch::Contains(",40.000000,40.000000,"));

  // Sources given one by one carry themselves in a pointmaps column.
  const auto given = rh::point_map_sources({(dir / "dumps" / "one").string()});
  CHECK(given.metadata_names == std::vector<std::string>{"pointmaps"});
  CHECK(given.metadata[0] == std::vector<std::string>{(dir / "dumps" / "one").string()});
  CHECK(rh::geometric_heading_of_dump(given.sources[0], {}).heading_deg == Approx(285.0).margin(1e-6));

  // A missing dump names the source and the file; nothing is written.
  const auto missing = rh::point_map_sources({(dir / "nowhere").string()});
  CHECK_THROWS_WITH(rh::write_geometric_headings(missing, dir / "h2.csv", o),
                    Catch::Contains("nowhere") && Catch::Contains("pred1_pts3d.npy") && Catch::Contains("not found"));
  CHECK_FALSE(fs::exists(dir / "h2.csv"));
}

TEST_CASE("point_map_file: a dump folder or a file prefix", "[heading][tables]") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_point_map_file_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  CHECK(rasr::io::point_map_file(dir, "pred1_conf") == dir / "pred1_conf.npy");
  CHECK(rasr::io::point_map_file(dir / "pair_96x128", "pred1_conf") == dir / "pair_96x128.pred1_conf.npy");
  CHECK(rasr::io::point_map_file(fs::path(dir.string() + "/p."), "pred1_conf") == dir / "p.pred1_conf.npy");
}

TEST_CASE("the heading file runs send their progress to the given log sink, nothing to stderr", "[heading][tables]") {
  const Table t = make_table(80, 12);
  const fs::path dir = labelled_table_folder("rasr_test_heading_tables_log", t);
  fs::create_directories(dir / "one");
  write_dump(dir / "one", make_pair(-75.0, 12, 16, 31));
  rasr_test::LogCapture log;
  log.run([&] {
    rh::RidgeTableOptions fit;
    fit.log = log.sink();
    const auto model = rh::fit_ridge_heading_table(dir / "train.csv", fit).model;
    rh::predict_ridge_headings(model, dir / "train.csv", dir / "pred.csv", rh::NonFinite::skip, 0, true,
                                     log.sink());
    rh::GeometricTableOptions geometric;
    geometric.log = log.sink();
    rh::write_geometric_headings(rh::point_map_sources({(dir / "one").string()}), dir / "geo.csv", geometric);
  });
  // The fit's read and the prediction each name the table; the geometric run counts pairs.
  CHECK(std::count_if(log.given.begin(), log.given.end(),
                      [](const std::string& l) { return l.rfind("rasr-heading: train.csv: ", 0) == 0; }) >= 2);
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "rasr-heading geometric: 1 pairs"));
  CHECK(log.defaults.empty());
  CHECK(log.stderr_text.empty());
  fs::remove_all(dir);
}

TEST_CASE("consistent points: the scale-tied rule can reject a majority, so the fraction spans [0, 1]",
          "[heading][geometric][inliers]") {
  auto fraction = [](const rh::GeometricHeading& g) {
    return static_cast<double>(g.ab.consistent + g.ba.consistent) /
           static_cast<double>(g.ab.valid_points + g.ba.valid_points);
  };
  // A clean pair: every point agrees with the fit.
  CHECK(fraction(run(make_pair(30.0, 32, 32, 3))) == 1.0);
  // 30 % outliers. Where the robust fit of a direction converged (its yaw exact), exactly the
  // outliers are rejected (about 30 %); where it did not (the median rule keeps the outliers,
  // the yaw is off), hardly any point agrees with the fit: the count tells the two apart.
  bool converged_pair = false;
  for (unsigned seed : {4u, 11u, 12u, 13u}) {
    const auto g = run(make_pair(30.0, 32, 32, seed, 0.0, 0.30));
    for (const rh::DirectionalYaw* d : {&g.ab, &g.ba}) {
      const double share = static_cast<double>(d->consistent) / static_cast<double>(d->valid_points);
      INFO("seed " << seed << ": yaw " << d->yaw_deg << ", consistent " << share << ", kept " << d->inliers);
      if (angle_gap(d->yaw_deg, 30.0) < 1e-6) CHECK(share == Approx(0.70).margin(0.05));
      else CHECK(share < 0.05);
    }
    if (angle_gap(g.ab.yaw_deg, 30.0) < 1e-6 && angle_gap(g.ba.yaw_deg, 30.0) < 1e-6) {
      converged_pair = true;
      CHECK(fraction(g) >= 0.5);  // ok at the default min_inlier_fraction
    }
  }
  CHECK(converged_pair);
  // 70 % outliers and an unrelated goal: a majority rejected (degraded at the default 0.5),
  // although the robust loop's median rule keeps at least half the points.
  const auto most = run(make_pair(30.0, 32, 32, 5, 0.0, 0.70));
  CHECK(fraction(most) < 0.5);
  CHECK(most.ab.inliers * 2 >= most.ab.valid_points);
  CHECK(fraction(run(make_pair(30.0, 32, 32, 6, 0.0, 1.0))) < 0.2);
  // The fit itself does not depend on the tolerance: the same heading, another count.
  rh::GeometricOptions loose;
  loose.inlier_tolerance = 1e6;
  const auto l = run(make_pair(30.0, 32, 32, 5, 0.0, 0.70), loose);
  CHECK(l.heading_deg == most.heading_deg);
  CHECK(l.ab.consistent == l.ab.valid_points);
}

TEST_CASE("REP-103 body axes: the relative pose of synthetic cameras, and the yaw helper", "[heading][geometric][rep103]") {
  // Forward camera: body x = camera z, body y = -camera x, body z = -camera y. A goal camera
  // turned by yaw_deg to the right (the geometric yaw's sense) about the camera's down axis is a
  // REP-103 yaw of -yaw_deg in radians; its centre t maps to (t.z, -t.x, -t.y).
  for (double yaw : {-120.0, -30.0, 0.0, 45.0, 170.0}) {
    rh::SimilarityFit<double> ab;
    ab.rotation = yaw_rotation(yaw);
    ab.translation = Eigen::Vector3d(1.5, -0.4, 2.0);
    const rh::BodyPose p = rh::relative_pose_rep103(ab, Eigen::Vector3d(0, 1, 0));
    INFO("yaw " << yaw);
    CHECK(p.yaw_rad == Approx(-yaw * kPi / 180.0).margin(1e-12));
    CHECK(p.yaw_rad == Approx(rh::rep103_yaw_rad(yaw)).margin(1e-12));
    CHECK(p.translation.x() == Approx(2.0));
    CHECK(p.translation.y() == Approx(-1.5));
    CHECK(p.translation.z() == Approx(0.4));
    CHECK(rh::to_eigen(p.direction).norm() == Approx(1.0));
  }
  // The geometric estimate of a synthetic pair carries the same yaw through the fit.
  const auto geo = run(make_pair(40.0, 32, 32, 8));
  CHECK(rh::relative_pose_rep103(geo.ab.fit, Eigen::Vector3d(0, 1, 0)).yaw_rad == Approx(-40.0 * kPi / 180.0).margin(1e-6));
  // Nadir camera (vertical = optical axis): forward is the image's up (-y), left is -x, up is -z.
  const Eigen::Matrix3d m = rh::camera_to_rep103(Eigen::Vector3d(0, 0, 1));
  CHECK((m * Eigen::Vector3d(0, -1, 0) - Eigen::Vector3d(1, 0, 0)).norm() < 1e-12);
  CHECK((m * Eigen::Vector3d(-1, 0, 0) - Eigen::Vector3d(0, 1, 0)).norm() < 1e-12);
  CHECK((m * Eigen::Vector3d(0, 0, -1) - Eigen::Vector3d(0, 0, 1)).norm() < 1e-12);
  CHECK(m.determinant() == Approx(1.0));
  // The helper's range: [-pi, pi), counter-clockwise positive.
  CHECK(rh::rep103_yaw_rad(90.0) == Approx(-kPi / 2));
  CHECK(rh::rep103_yaw_rad(-90.0) == Approx(kPi / 2));
  CHECK(rh::rep103_yaw_rad(-180.0) == Approx(-kPi));
  CHECK(rh::rep103_yaw_rad(180.0) == Approx(-kPi));
}
