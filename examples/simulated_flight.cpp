// A closed loop: a simulated UAV flies toward the place a goal image was taken by repeatedly
// asking rasr::Navigator for the next command.
//
//   simulated_flight BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE] [MAX_STEPS]
//
// The simulation (no real camera or flight controller here):
//  - the world is a procedurally textured ground plane (512 m x 512 m, 0.25 m per pixel);
//  - the camera looks straight down and sees 80 m x 60 m (320 x 240 pixels), image "up" being
//    the UAV's heading;
//  - a small synthetic image set is rendered once, at the poses of a lattice (x, y in
//    {-40, -20, 0, 20, 40} m, heading in {0, 90, 180, 270} degrees): 100 images. The fake
//    camera returns, at each step, the lattice image nearest to the UAV's true pose (position
//    distance plus 0.2 m per degree of heading difference), as a coarse image database would;
//  - the goal image is the lattice image of the goal pose, set once (Navigator::set_goal), so
//    each step encodes only the current view;
//  - a command (heading_deg, distance_m) turns the UAV by heading_deg and then flies
//    distance_m metres along the new heading (rasr/command.hpp states the convention: positive
//    heading turns right, negative distance flies backwards).
// The loop stops when the camera returns the goal image (arrived), when a command says "stay"
// (distance 0), or after MAX_STEPS steps. With the random-weight test model the commands are
// meaningless, so the flight shows the mechanics, not the accuracy; with the released model
// and real imagery the same loop closes on the goal.
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/navigator/opencv.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMetresPerPixel = 0.25;
constexpr int kGround = 2048;                 // ground texture, pixels per side
constexpr int kViewWidth = 320, kViewHeight = 240;

struct Pose {
  double x = 0, y = 0;  // metres east, north of the world centre
  double heading = 0;   // degrees clockwise from north
};

double wrap180(double deg) { return std::remainder(deg, 360.0) == 180.0 ? -180.0 : std::remainder(deg, 360.0); }

// Smooth multi-scale noise plus a few landmarks, deterministic.
cv::Mat make_ground() {
  cv::RNG rng(2026);
  cv::Mat ground(kGround, kGround, CV_32FC3, cv::Scalar(0, 0, 0));
  for (int scale : {256, 64, 16, 4}) {
    cv::Mat coarse(kGround / scale, kGround / scale, CV_32FC3);
    rng.fill(coarse, cv::RNG::UNIFORM, 0.0, 255.0);
    cv::Mat up;
    cv::resize(coarse, up, ground.size(), 0, 0, cv::INTER_CUBIC);
    ground += up * (scale >= 64 ? 0.35 : 0.15);
  }
  cv::Mat out;
  ground.convertTo(out, CV_8UC3);
  for (int i = 0; i < 400; ++i) {
    const cv::Point c(rng.uniform(0, kGround), rng.uniform(0, kGround));
    const cv::Scalar colour(rng.uniform(0, 255), rng.uniform(0, 255), rng.uniform(0, 255));
    if (i % 2) cv::circle(out, c, rng.uniform(8, 40), colour, cv::FILLED);
    else cv::rectangle(out, c, c + cv::Point(rng.uniform(10, 80), rng.uniform(10, 80)), colour, cv::FILLED);
  }
  return out;
}

// The nadir view at `pose`, image up = heading.
cv::Mat render(const cv::Mat& ground, const Pose& pose) {
  const double cx = kGround / 2.0 + pose.x / kMetresPerPixel, cy = kGround / 2.0 - pose.y / kMetresPerPixel;
  const double c = std::cos(pose.heading * kPi / 180), s = std::sin(pose.heading * kPi / 180);
  const double w2 = kViewWidth / 2.0, h2 = kViewHeight / 2.0;
  // View pixel (u, v) -> ground pixel: right = (c, s), forward = (s, -c) in (column, row).
  const cv::Matx23d view_to_ground(c, -s, cx - w2 * c + h2 * s, s, c, cy - w2 * s - h2 * c);
  cv::Mat view;
  cv::warpAffine(ground, view, cv::Mat(view_to_ground), cv::Size(kViewWidth, kViewHeight),
                 cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT);
  return view;
}

double pose_gap(const Pose& a, const Pose& b) {
  return std::hypot(a.x - b.x, a.y - b.y) + 0.2 * std::abs(wrap180(a.heading - b.heading));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::string_view(argv[1]) == "--help") {
    std::printf("usage: %s BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE] [MAX_STEPS]\nA closed loop on synthetic views: fly by the commands until arrival or MAX_STEPS.\n", argv[0]);
    return 0;
  }
  if (argc < 6 || argc > 8) {
    std::fprintf(stderr, "usage: %s BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE] [MAX_STEPS]\n", argv[0]);
    return 2;
  }
  try {
    rasr::NavigatorConfig config;
    config.backbone = argv[1];
    config.heads = {argv[2], argv[3], argv[4], argv[5]};
    if (argc >= 7) config.image_size = std::atoi(argv[6]);
    config.geometric.vertical_axis = {0.0, 0.0, 1.0};  // a nadir camera: yaw about the optical axis
    const int max_steps = argc >= 8 ? std::atoi(argv[7]) : 12;
    rasr::Navigator nav(config);

    // The synthetic image set: one rendered view per lattice pose.
    const cv::Mat ground = make_ground();
    std::vector<Pose> lattice;
    std::vector<cv::Mat> views;
    for (int ix = -2; ix <= 2; ++ix) {
      for (int iy = -2; iy <= 2; ++iy) {
        for (int ih = 0; ih < 4; ++ih) {
          lattice.push_back({20.0 * ix, 20.0 * iy, 90.0 * ih});
          views.push_back(render(ground, lattice.back()));
        }
      }
    }
    auto camera = [&](const Pose& pose) {
      std::size_t best = 0;
      for (std::size_t i = 1; i < lattice.size(); ++i) {
        if (pose_gap(pose, lattice[i]) < pose_gap(pose, lattice[best])) best = i;
      }
      return best;
    };

    const Pose goal{40.0, 20.0, 90.0};
    const std::size_t goal_view = camera(goal);
    rasr::set_goal(nav, views[goal_view]);  // encoded once for the whole flight
    Pose uav{-40.0, -40.0, 0.0};
    std::printf("goal pose (%.1f, %.1f, %.0f deg); start (%.1f, %.1f, %.0f deg); %zu synthetic views\n", goal.x,
                goal.y, goal.heading, uav.x, uav.y, uav.heading, views.size());
    for (int step = 1; step <= max_steps; ++step) {
      const std::size_t seen = camera(uav);
      if (seen == goal_view) {
        std::printf("step %d: the camera sees the goal view - arrived at (%.1f, %.1f)\n", step, uav.x, uav.y);
        return 0;
      }
      rasr::NavigationTrace trace;
      const rasr::Command cmd = rasr::navigate(nav, views[seen], &trace);
      uav.heading = std::fmod(uav.heading + cmd.heading_deg + 360.0, 360.0);
      uav.x += cmd.distance_m * std::sin(uav.heading * kPi / 180);
      uav.y += cmd.distance_m * std::cos(uav.heading * kPi / 180);
      std::printf("step %d: command heading %+.1f deg, distance %+.1f m (%s) -> pose (%.1f, %.1f, %.0f deg), %.2f s\n",
                  step, cmd.heading_deg, cmd.distance_m, rasr::status_name(cmd.status), uav.x, uav.y, uav.heading,
                  trace.timings.total);
      if (cmd.distance_m == 0.0 && cmd.heading_deg == 0.0) {
        std::printf("the navigator says stay: stopping %.1f m from the goal\n", std::hypot(uav.x - goal.x, uav.y - goal.y));
        return 0;
      }
    }
    std::printf("no arrival within %d steps; %.1f m from the goal\n", max_steps,
                std::hypot(uav.x - goal.x, uav.y - goal.y));
  } catch (const std::exception& e) {  // rasr::Error (every library failure) included
    std::fprintf(stderr, "simulated_flight: %s\n", e.what());
    return 1;
  }
  return 0;
}
