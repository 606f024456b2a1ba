#pragma once
// The geometric heading's value types at an API boundary, without Eigen: its options, the
// relative pose in REP-103 body axes and the summary of one estimate that rasr::NavigationTrace
// carries. rasr/geometric_heading.hpp (the estimator, Eigen) includes this header; the
// navigator's public headers include only this one, so a consumer of the shared navigator needs
// no Eigen (tests/check_public_headers.cmake). Vectors are Vector3: brace-initialised
// ({0, 0, 1}), read as x(), y(), z(), converted from an Eigen 3-vector implicitly and to one with
// heading::to_eigen (rasr/geometric_heading.hpp).
#include <array>
#include <cstddef>
#include <type_traits>
#include <utility>

namespace rasr::heading {

// Three doubles, as Eigen::Vector3d stores them.
class Vector3 {
 public:
  constexpr Vector3() = default;
  constexpr Vector3(double x, double y, double z) : v_{x, y, z} {}
  // Any 3-vector that has x(), y() and z() (an Eigen::Vector3d), so that assigning one keeps
  // compiling without this header knowing Eigen.
  template <class V, class = std::enable_if_t<!std::is_same_v<std::decay_t<V>, Vector3>>,
            class = decltype(std::declval<const V&>().z())>
  Vector3(const V& v) : v_{double(v.x()), double(v.y()), double(v.z())} {}  // NOLINT: implicit on purpose

  constexpr double x() const noexcept { return v_[0]; }
  constexpr double y() const noexcept { return v_[1]; }
  constexpr double z() const noexcept { return v_[2]; }
  constexpr double operator[](std::size_t i) const { return v_[i]; }
  double& operator[](std::size_t i) { return v_[i]; }
  constexpr const double* data() const noexcept { return v_.data(); }

  friend constexpr bool operator==(const Vector3& a, const Vector3& b) noexcept {
    return a.v_[0] == b.v_[0] && a.v_[1] == b.v_[1] && a.v_[2] == b.v_[2];
  }
  friend constexpr bool operator!=(const Vector3& a, const Vector3& b) noexcept { return !(a == b); }

 private:
  std::array<double, 3> v_{0.0, 0.0, 0.0};
};

struct GeometricOptions {
  // The camera's vertical axis in its own frame: +y (down) in the OpenCV convention MASt3R
  // uses. For nadir cameras use the optical axis (0, 0, 1).
  Vector3 vertical_axis{0.0, 1.0, 0.0};
  bool with_scale = true;        // the two passes of MASt3R need not share a scale
  double min_confidence = 0.0;   // points whose confidence (either map) is below are dropped
  // Robust refinement: after each fit, points whose residual exceeds
  // max(outlier_sigmas * 1.4826 * median residual, residual_floor * point spread) get weight 0,
  // and the fit is repeated until the inlier set is stable (or robust_iterations refits).
  int robust_iterations = 10;
  double outlier_sigmas = 3.0;
  double residual_floor = 1e-9;
  // The confidence count (DirectionalYaw::consistent), which never changes the fit: a point
  // agrees with the final fit when its residual is at most inlier_tolerance x the target
  // cloud's scale (the RMS distance of its points from their centroid). Unlike the robust
  // loop's median rule, which always keeps at least half the points, this can reject any share,
  // so consistent / valid_points spans [0, 1]: a clean pair gives about 1, a pair whose maps
  // disagree (outliers, an unrelated goal) much less.
  double inlier_tolerance = 0.05;
  // Ensemble weights of the a->b and b->a estimates (circular_mean_deg, must sum to 1).
  double weight_ab = 0.5;
  double weight_ba = 0.5;
};

// The goal camera's pose in the current camera's body frame (relative_pose_rep103).
struct BodyPose {
  double yaw_rad = 0;     // goal's yaw, counter-clockwise
  Vector3 translation;    // goal centre (MASt3R's metric)
  Vector3 direction;      // translation / |translation| (0 if 0)
};

// A GeometricHeading (rasr/geometric_heading.hpp) without its fits' matrices: the numbers a
// trace reports (heading::summary fills it).
struct GeometricSummary {
  struct Direction {
    double yaw_deg = 0;             // DirectionalYaw::yaw_deg
    std::size_t valid_points = 0;   // finite, above min_confidence
    std::size_t inliers = 0;        // after robust refinement
    std::size_t consistent = 0;     // valid points within inlier_tolerance of the final fit
    double scale = 1;               // the fit's similarity scale
    double rms_residual = 0;        // the fit's weighted RMS residual
    Vector3 goal_centre;            // DirectionalYaw::goal_centre
    double horizontal_distance = 0;
  };
  double heading_deg = 0;   // [0, 360)
  double distance_geo = 0;  // signed, MASt3R's metric, uncalibrated
  Direction ab, ba;
};

}  // namespace rasr::heading
