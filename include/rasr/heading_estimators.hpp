#pragma once
// Heading estimators that produce phi, the value the heading transform (rasr/heading.hpp) turns
// into the commanded heading:
//
//  1. Geometric: the relative rotation of the two cameras from the backbone's point maps, by a
//     confidence-weighted Umeyama similarity fit (Eigen), reduced to the yaw about the camera's
//     vertical axis; the a->b and b->a estimates are combined with the circular ensemble. The
//     same fits give the signed geometric distance distance_geo ("Geometric distance" below).
//  2. The public from-scratch baseline of the RASR release: ridge regression of sin and cos of
//     the heading on the standardised pair descriptor, stored in the release's JSON format
//     (model_type "public_heading_ridge_sincos"). The model and its per-row prediction are
//     here; its fit and batch prediction use BLAS and are compiled into rasr::heading
//     (rasr/heading/ridge.hpp), its JSON file is read and written by rasr::io (io/config.hpp).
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
//   auto model = rasr::heading::fit_ridge_heading(x, heading_deg, names);  // heading/ridge.hpp
//   double phi2 = model.predict(descriptor_values);                       // [0, 360)
//
// One estimator per header: rasr/geometric_heading.hpp and rasr/ridge_heading.hpp; this header
// includes both.
#include "rasr/geometric_heading.hpp"
#include "rasr/ridge_heading.hpp"
