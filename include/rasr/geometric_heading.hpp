#pragma once
// The geometric heading estimator: the relative rotation of the two cameras from the backbone's
// point maps, by a confidence-weighted Umeyama similarity fit (Eigen), reduced to the yaw about
// the camera's vertical axis; the a->b and b->a estimates are combined with the circular
// ensemble. The same fits give the signed geometric distance distance_geo ("Geometric distance"
// below). rasr/heading_estimators.hpp includes it with the ridge baseline (rasr/ridge_heading.hpp).
//
// Sign convention of the geometric yaw (OpenCV camera frame: x right, y down, z forward):
// yaw is the right-handed rotation angle about the vertical axis (+y, pointing down) that turns
// the current camera a into the goal camera b. Positive yaw means the goal camera looks to the
// right of the current one (clockwise seen from above, like a compass heading). Values are
// degrees, in [-180, 180) for single estimates and in [0, 360) for the ensemble.
//
//   rasr::heading::GeometricHeading geo = rasr::heading::geometric_heading(
//       out.pred1_pts3d, out.pred2_pts3d_in_other_view, out.pred1_conf, out.pred2_conf);
//   double phi = geo.heading_deg;
//   double d = geo.distance_geo;   // signed metres, MASt3R's metric, uncalibrated
//
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <xtensor/xtensor.hpp>
#include <xtensor/xview.hpp>

#include "rasr/array.hpp"
#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/geometric_types.hpp"
#include "rasr/heading.hpp"
#include "rasr/span.hpp"

RASR_EXACT_BEGIN

namespace rasr::heading {

// ---------------------------------------------------------------------------------------------
// Geometric heading
// ---------------------------------------------------------------------------------------------

// dst ~= scale * rotation * src + translation.
template <class Scalar = double>
struct SimilarityFit {
  Eigen::Matrix<Scalar, 3, 3> rotation = Eigen::Matrix<Scalar, 3, 3>::Identity();
  Eigen::Matrix<Scalar, 3, 1> translation = Eigen::Matrix<Scalar, 3, 1>::Zero();
  Scalar scale = 1;
  std::size_t points = 0;     // points with a positive weight in the final fit
  Scalar rms_residual = 0;    // weighted RMS of |dst - fit(src)| over those points
};

// Confidence-weighted Umeyama (1991) similarity (or rigid, with_scale = false) between matched
// 3xN point sets. Weights must be >= 0; points with weight 0 are ignored. Throws
// rasr::InvalidArgument for mismatched sizes or fewer than 3 weighted points.
template <class Scalar>
SimilarityFit<Scalar> weighted_umeyama(const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& src,
                                       const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& dst,
                                       const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& weights,
                                       bool with_scale = true) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  const Eigen::Index n = src.cols();
  if (dst.cols() != n || weights.size() != n) {
    throw InvalidArgument("weighted_umeyama: " + std::to_string(n) + " source points, " + std::to_string(dst.cols()) +
                          " target points and " + std::to_string(weights.size()) + " weights");
  }
  Scalar total = 0;
  std::size_t used = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(weights[i] >= 0) || !std::isfinite(weights[i])) {
      throw InvalidArgument("weighted_umeyama: weight " + std::to_string(i) + " must be finite and >= 0");
    }
    if (weights[i] > 0) {
      total += weights[i];
      ++used;
    }
  }
  if (used < 3 || !(total > 0)) {
    throw InvalidArgument("weighted_umeyama: needs at least 3 points with a positive weight, got " +
                          std::to_string(used));
  }
  const Vec3 mu_src = (src * weights) / total;
  const Vec3 mu_dst = (dst * weights) / total;
  Mat3 cov = Mat3::Zero();
  Scalar var_src = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (weights[i] == 0) continue;
    const Vec3 ps = src.col(i) - mu_src;
    const Vec3 pd = dst.col(i) - mu_dst;
    cov.noalias() += weights[i] * pd * ps.transpose();
    var_src += weights[i] * ps.squaredNorm();
  }
  cov /= total;
  var_src /= total;

  Eigen::JacobiSVD<Mat3> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vec3 d = Vec3::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) d[2] = -1;  // no reflections
  SimilarityFit<Scalar> fit;
  fit.rotation = svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
  fit.scale = with_scale && var_src > 0 ? svd.singularValues().dot(d) / var_src : Scalar(1);
  fit.translation = mu_dst - fit.scale * fit.rotation * mu_src;
  fit.points = used;
  Scalar sq = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (weights[i] == 0) continue;
    sq += weights[i] * (dst.col(i) - (fit.scale * fit.rotation * src.col(i) + fit.translation)).squaredNorm();
  }
  fit.rms_residual = std::sqrt(sq / total);
  return fit;
}

// The twist angle (degrees, [-180, 180)) of `rotation` about the unit `axis`: the
// swing-twist decomposition's right-handed angle. Exact for a rotation about the axis itself.
template <class Scalar>
Scalar twist_angle_deg(const Eigen::Matrix<Scalar, 3, 3>& rotation, const Eigen::Matrix<Scalar, 3, 1>& axis) {
  const Eigen::Quaternion<Scalar> q(rotation);
  const Scalar along = q.vec().dot(axis.normalized());
  constexpr Scalar kDegrees = Scalar(180) / Scalar(3.141592653589793238462643383279502884);
  return wrap180(Scalar(2) * std::atan2(along, q.w()) * kDegrees);
}

// GeometricOptions: rasr/geometric_types.hpp (Eigen-free, for the navigator's API).

// The Eigen form of a Vector3 (rasr/geometric_types.hpp): the same three doubles.
inline Eigen::Vector3d to_eigen(const Vector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

// One direction's estimate.
struct DirectionalYaw {
  double yaw_deg = 0;             // yaw of the goal camera b relative to a, [-180, 180)
  SimilarityFit<double> fit;      // src -> dst of that direction
  std::size_t valid_points = 0;   // finite, above min_confidence
  std::size_t inliers = 0;        // after robust refinement
  std::size_t consistent = 0;     // valid points within inlier_tolerance of the final fit
  // The goal camera's centre in the current view's frame (pts3d_a's units: the a->b pass's
  // metric), by this direction's fit, and its length across the vertical axis.
  Eigen::Vector3d goal_centre = Eigen::Vector3d::Zero();
  double horizontal_distance = 0;
};

struct GeometricHeading {
  double heading_deg = 0;  // circular ensemble of the two directions, [0, 360)
  // Signed geometric distance (MASt3R's metric, uncalibrated): the ensemble of the directions'
  // horizontal distances, + when the goal camera lies ahead of the current view, - behind
  // (sign_by_goal_side).
  double distance_geo = 0;
  DirectionalYaw ab;       // from b's pixels: pts3d_b (b frame) -> pts3d_b_in_a (a frame)
  DirectionalYaw ba;       // from a's pixels: pts3d_a (a frame) -> pts3d_a_in_b (b frame)
};

// ---------------------------------------------------------------------------------------------
// Geometric distance (distance_geo: the proxy of the paper's Table 1 "Raw MASt3R, no
// calibration" and "Global scale calibration" rows)
// ---------------------------------------------------------------------------------------------
//
// The goal camera's centre c in the current view's frame comes from either direction's fit
// (dst ~= s R src + t):
//   a->b (src in b's frame, dst in a's): c = t, the image of b's origin;
//   b->a (src in a's frame, dst in b's): c = -R^T t / s, the preimage of b's origin.
// Both are in the units of pts3d_a and pts3d_b_in_a (the a->b pass: MASt3R's metric). The drone
// flies horizontally, so the distance is |c| across the vertical axis: |c - (c.v) v|. The two
// directions' lengths are combined with the heading ensemble's weights (weight_ab, weight_ba),
// as a weighted mean. The sign comes from the geometry alone: + when the goal camera lies ahead of
// the current view, - when it lies behind, judged by the same weighted mean of the two centres'
// components along the current view's horizontal forward axis (forward_axis: the optical axis
// +z without its vertical part; for a camera looking along the vertical, a nadir mount, the
// image's up -y). A component of exactly 0 counts as ahead, and a length of 0 gives 0. Neither
// phi nor the label manifold enters, and scaling the point maps by any factor scales both the
// length and the component, so the sign does not depend on MASt3R's scale.

// The current view's horizontal forward axis, for the unit vertical axis `vertical`.
inline Eigen::Vector3d forward_axis(const Eigen::Vector3d& vertical) {
  Eigen::Vector3d f = Eigen::Vector3d::UnitZ() - vertical.z() * vertical;
  if (f.norm() < 0.1) f = -Eigen::Vector3d::UnitY() + vertical.y() * vertical;  // nadir: image up
  return f.normalized();
}

// `magnitude` signed by the goal's side: - when `forward_offset` (the goal centre's component
// along forward_axis) is negative, else +; 0 stays 0 and NaN stays NaN.
inline double sign_by_goal_side(double magnitude, double forward_offset) noexcept {
  if (!(magnitude > 0)) return magnitude == 0 ? 0.0 : magnitude;
  return forward_offset < 0 ? -magnitude : magnitude;
}

// The signed geometric distance of one goal-camera centre `c` in the current view's frame.
inline double geometric_signed_distance(const Eigen::Vector3d& c, const Eigen::Vector3d& vertical) {
  const Eigen::Vector3d v = vertical.normalized();
  return sign_by_goal_side((c - c.dot(v) * v).norm(), c.dot(forward_axis(v)));
}

// The length of `c` across the unit axis `axis`.
template <class Scalar>
Scalar horizontal_length(const Eigen::Matrix<Scalar, 3, 1>& c, const Eigen::Matrix<Scalar, 3, 1>& axis) {
  return (c - c.dot(axis) * axis).norm();
}

// Camera b's centre in a's frame from the a->b fit (b's frame -> a's) and the b->a fit (a's -> b's).
template <class Scalar>
Eigen::Matrix<Scalar, 3, 1> goal_centre_from_ab(const SimilarityFit<Scalar>& ab) {
  return ab.translation;
}
template <class Scalar>
Eigen::Matrix<Scalar, 3, 1> goal_centre_from_ba(const SimilarityFit<Scalar>& ba) {
  return -(ba.rotation.transpose() * ba.translation) / ba.scale;
}

// ---------------------------------------------------------------------------------------------
// REP-103 body axes (ROS: x forward, y left, z up; yaw counter-clockwise seen from above, radians)
// ---------------------------------------------------------------------------------------------
//
// The camera frame is OpenCV's (x right, y down, z forward). With the unit vertical axis v
// (pointing down, GeometricOptions::vertical_axis), body up is -v, body forward is
// forward_axis(v) and body left is up x forward; for the default forward camera that is
// x_body = z_cam, y_body = -x_cam, z_body = -y_cam.

// The rotation taking camera-frame vectors to body-frame ones (rows: forward, left, up).
inline Eigen::Matrix3d camera_to_rep103(const Eigen::Vector3d& vertical_axis) {
  const Eigen::Vector3d v = vertical_axis.normalized();
  const Eigen::Vector3d up = -v, forward = forward_axis(v), left = up.cross(forward);
  Eigen::Matrix3d m;
  m.row(0) = forward.transpose();
  m.row(1) = left.transpose();
  m.row(2) = up.transpose();
  return m;
}

// A clockwise-positive angle in degrees (the geometric yaw's and the command heading's sense)
// as a REP-103 yaw: counter-clockwise positive, radians, in [-pi, pi).
inline double rep103_yaw_rad(double clockwise_deg) {
  constexpr double kPi = 3.141592653589793238462643383279502884;
  const double r = -wrap180(clockwise_deg) * kPi / 180.0;  // in (-pi, pi]
  return r >= kPi ? r - 2 * kPi : r;
}

// BodyPose, the goal camera's pose in the current camera's body frame: rasr/geometric_types.hpp.

// From the a->b fit (goal frame -> current frame: p_a = s R p_b + t, so R is the goal camera's
// orientation and t its centre in the current camera's frame).
inline BodyPose relative_pose_rep103(const SimilarityFit<double>& ab, const Eigen::Vector3d& vertical_axis) {
  const Eigen::Matrix3d m = camera_to_rep103(vertical_axis);
  const Eigen::Matrix3d r = m * ab.rotation * m.transpose();
  const Eigen::Vector3d translation = m * ab.translation;
  BodyPose p;
  p.yaw_rad = std::atan2(r(1, 0), r(0, 0));
  p.translation = translation;
  const double n = translation.norm();
  if (n > 0) p.direction = Eigen::Vector3d(translation / n);
  return p;
}

// Robust weighted similarity between matched float point maps (n points, xyz interleaved) with
// per-point confidences of the source and the target. The weight is sqrt(conf_src * conf_dst)
// (null confidences count as 1); non-finite points or confidences are skipped. `what` names the
// data in error messages. Throws rasr::InputError when fewer than 3 usable points remain.
template <class T>
SimilarityFit<double> fit_point_maps(const T* src_xyz, const T* dst_xyz, const T* conf_src, const T* conf_dst,
                                     std::size_t n, const GeometricOptions& options, const std::string& what,
                                     std::size_t* valid_points = nullptr, std::size_t* inliers = nullptr,
                                     std::size_t* consistent = nullptr) {
  std::vector<Eigen::Index> keep;
  keep.reserve(n);
  std::vector<double> w;
  w.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    bool finite = true;
    for (int c = 0; c < 3; ++c) finite = finite && std::isfinite(src_xyz[3 * i + c]) && std::isfinite(dst_xyz[3 * i + c]);
    const double cs = conf_src ? static_cast<double>(conf_src[i]) : 1.0;
    const double cd = conf_dst ? static_cast<double>(conf_dst[i]) : 1.0;
    if (!finite || !std::isfinite(cs) || !std::isfinite(cd)) continue;
    if (cs < options.min_confidence || cd < options.min_confidence || cs < 0 || cd < 0) continue;
    const double weight = std::sqrt(cs * cd);
    if (!(weight > 0) || !std::isfinite(weight)) continue;
    keep.push_back(static_cast<Eigen::Index>(i));
    w.push_back(weight);
  }
  if (keep.size() < 3) {
    throw InputError(what + ": only " + std::to_string(keep.size()) + " of " + std::to_string(n) +
                     " points are finite and confident enough for a rotation fit (need 3)");
  }
  const Eigen::Index m = static_cast<Eigen::Index>(keep.size());
  Eigen::Matrix<double, 3, Eigen::Dynamic> src(3, m), dst(3, m);
  Eigen::VectorXd base(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    const std::size_t i = static_cast<std::size_t>(keep[static_cast<std::size_t>(j)]);
    for (int c = 0; c < 3; ++c) {
      src(c, j) = static_cast<double>(src_xyz[3 * i + c]);
      dst(c, j) = static_cast<double>(dst_xyz[3 * i + c]);
    }
    base[j] = w[static_cast<std::size_t>(j)];
  }
  if (valid_points) *valid_points = keep.size();

  // Scale of the target cloud, for the residual floor.
  const Eigen::Vector3d centre = dst.rowwise().mean();
  const double spread = std::sqrt((dst.colwise() - centre).colwise().squaredNorm().mean());

  Eigen::VectorXd weights = base;
  SimilarityFit<double> fit;
  try {
    fit = weighted_umeyama<double>(src, dst, weights, options.with_scale);
    std::vector<bool> inlier(static_cast<std::size_t>(m), true);
    std::vector<double> residual(static_cast<std::size_t>(m));
    for (int iteration = 0; iteration < options.robust_iterations; ++iteration) {
      for (Eigen::Index j = 0; j < m; ++j) {
        residual[static_cast<std::size_t>(j)] =
            (dst.col(j) - (fit.scale * fit.rotation * src.col(j) + fit.translation)).norm();
      }
      std::vector<double> sorted = residual;
      const auto mid = sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2);
      std::nth_element(sorted.begin(), mid, sorted.end());
      const double threshold =
          std::max(options.outlier_sigmas * 1.4826 * *mid, options.residual_floor * std::max(spread, 1e-300));
      bool changed = false;
      for (Eigen::Index j = 0; j < m; ++j) {
        const bool keep_point = residual[static_cast<std::size_t>(j)] <= threshold;
        if (keep_point != inlier[static_cast<std::size_t>(j)]) changed = true;
        inlier[static_cast<std::size_t>(j)] = keep_point;
        weights[j] = keep_point ? base[j] : 0.0;
      }
      if (!changed) break;
      fit = weighted_umeyama<double>(src, dst, weights, options.with_scale);
    }
  } catch (const InvalidArgument& e) {
    throw InputError(what + ": " + e.what());
  }
  if (inliers) *inliers = fit.points;
  if (consistent) {
    const double tolerance = options.inlier_tolerance * spread;
    std::size_t count = 0;
    for (Eigen::Index j = 0; j < m; ++j) {
      if ((dst.col(j) - (fit.scale * fit.rotation * src.col(j) + fit.translation)).norm() <= tolerance) ++count;
    }
    *consistent = count;
  }
  return fit;
}

namespace detail {
// The elements of a (2, H, W, 3) (rank 4) or (2, H, W) (rank 3) array, checked.
template <class E>
const float* pair_array_data(const E& a, std::size_t rank, const char* name) {
  static_assert(std::is_same<typename E::value_type, float>::value, "geometric_heading: float32 arrays");
  const auto& s = a.shape();
  if (a.dimension() != rank || s[0] != 2 || (rank == 4 && s[3] != 3))
    throw InvalidArgument(std::string("geometric_heading: ") + name + " has shape " + format_shape(s) +
                          ", expected " + (rank == 4 ? "(2, H, W, 3)" : "(2, H, W)"));
  return contiguous_data(a, std::string("geometric_heading: ") + name);
}
}  // namespace detail

// The geometric heading of one pair from the symmetric backbone outputs (batch 0 = a->b,
// batch 1 = b->a; row-major xtensor containers or adaptors, e.g. rasr::backbone::PairOutputs'
// or a .npy's xt::xarray<float>): pred1_pts3d and pred2_pts3d_in_other_view (2,H,W,3),
// pred1_conf and pred2_conf (2,H,W).
//   a->b estimate: pts3d_b = pred1_pts3d[1] -> pts3d_b_in_a = pred2_pts3d_in_other_view[0],
//                  weights from pred1_conf[1] and pred2_conf[0]; yaw = twist(R).
//   b->a estimate: pts3d_a = pred1_pts3d[0] -> pts3d_a_in_b = pred2_pts3d_in_other_view[1],
//                  weights from pred1_conf[0] and pred2_conf[1]; yaw = -twist(R).
template <class Points, class Confidences>
GeometricHeading geometric_heading(const Points& pred1_pts3d, const Points& pred2_pts3d_in_other_view,
                                   const Confidences& pred1_conf, const Confidences& pred2_conf,
                                   const GeometricOptions& options = {}) {
  const float* p1 = detail::pair_array_data(pred1_pts3d, 4, "pred1_pts3d");
  const float* p2 = detail::pair_array_data(pred2_pts3d_in_other_view, 4, "pred2_pts3d_in_other_view");
  const float* c1 = detail::pair_array_data(pred1_conf, 3, "pred1_conf");
  const float* c2 = detail::pair_array_data(pred2_conf, 3, "pred2_conf");
  const std::size_t h = pred1_pts3d.shape()[1], w = pred1_pts3d.shape()[2];
  auto same_size = [&](const auto& a) {
    return static_cast<std::size_t>(a.shape()[1]) == h && static_cast<std::size_t>(a.shape()[2]) == w;
  };
  if (!same_size(pred2_pts3d_in_other_view) || !same_size(pred1_conf) || !same_size(pred2_conf))
    throw InvalidArgument("geometric_heading: point maps and confidences differ in height/width");
  const std::size_t n = h * w;
  const Eigen::Vector3d axis = to_eigen(options.vertical_axis).normalized();

  GeometricHeading out;
  out.ab.fit = fit_point_maps(p1 + 3 * n, p2, c1 + n, c2, n, options, "geometric heading (a->b: pts3d_b -> pts3d_b_in_a)",
                              &out.ab.valid_points, &out.ab.inliers, &out.ab.consistent);
  out.ab.yaw_deg = twist_angle_deg<double>(out.ab.fit.rotation, axis);
  out.ba.fit = fit_point_maps(p1, p2 + 3 * n, c1, c2 + n, n, options, "geometric heading (b->a: pts3d_a -> pts3d_a_in_b)",
                              &out.ba.valid_points, &out.ba.inliers, &out.ba.consistent);
  out.ba.yaw_deg = wrap180(-twist_angle_deg<double>(out.ba.fit.rotation, axis));
  const double yaws[2] = {out.ab.yaw_deg, out.ba.yaw_deg};
  const double weights[2] = {options.weight_ab, options.weight_ba};
  out.heading_deg = circular_mean_deg<double>(Span<double>(yaws), Span<double>(weights));
  out.ab.goal_centre = goal_centre_from_ab(out.ab.fit);
  out.ba.goal_centre = goal_centre_from_ba(out.ba.fit);
  out.ab.horizontal_distance = horizontal_length<double>(out.ab.goal_centre, axis);
  out.ba.horizontal_distance = horizontal_length<double>(out.ba.goal_centre, axis);
  const Eigen::Vector3d forward = forward_axis(axis);
  out.distance_geo = sign_by_goal_side(
      options.weight_ab * out.ab.horizontal_distance + options.weight_ba * out.ba.horizontal_distance,
      options.weight_ab * out.ab.goal_centre.dot(forward) + options.weight_ba * out.ba.goal_centre.dot(forward));
  return out;
}

// The numbers of `g` without its fits' matrices (what rasr::NavigationTrace::geometric holds).
inline GeometricSummary summary(const GeometricHeading& g) {
  const auto direction = [](const DirectionalYaw& d) {
    GeometricSummary::Direction out;
    out.yaw_deg = d.yaw_deg;
    out.valid_points = d.valid_points;
    out.inliers = d.inliers;
    out.consistent = d.consistent;
    out.scale = d.fit.scale;
    out.rms_residual = d.fit.rms_residual;
    out.goal_centre = d.goal_centre;
    out.horizontal_distance = d.horizontal_distance;
    return out;
  };
  GeometricSummary s;
  s.heading_deg = g.heading_deg;
  s.distance_geo = g.distance_geo;
  s.ab = direction(g.ab);
  s.ba = direction(g.ba);
  return s;
}

}  // namespace rasr::heading

RASR_EXACT_END
