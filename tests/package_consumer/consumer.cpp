// Calls into each exported rasr component and prints one line per component; the install test
// checks every line. No environment variable: the installed models are found from the package.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/calibration.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/convex_weights.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/heading/ridge.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/paths.hpp"
#include "rasr/navigator/navigator.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/version.hpp"

static_assert(RASR_VERSION_NUMBER >= 100, "rasr/version.hpp's macros are usable in #if and constants");

int main() {
  std::printf("version: %s (header %s)\n", rasr::version(), RASR_VERSION_STRING);
  try {
    // io (and the header-only core): the bundled release calibration, row 1 of the fixture.
    const rasr::Calibration calibration = rasr::io::load_release_calibration();
    double c[4] = {93.292949, 92.855721, 93.686470, 92.996151};
    const rasr::Command cmd = calibration.command(rasr::Span<double>(c), 172.049531);
    std::printf("io: %.6f %.6f from %s\n", cmd.heading_deg, cmd.distance_m, rasr::io::models_dir().string().c_str());

    // formats: the bundled release head's torch.save checkpoint, read without LibTorch.
    const rasr::formats::Value head_c =
        rasr::formats::load_torch_checkpoint(rasr::io::release_dir() / "distance_head_c.pt");
    std::printf("formats: %zu arrays in distance_head_c.pt\n", rasr::formats::list_arrays(head_c).size());

    // image: Pillow's bicubic resize of a 4x2 gradient.
    rasr::image::RgbImage img(4, 2);
    for (std::size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = static_cast<std::uint8_t>(i * 10);
    const rasr::image::RgbImage small = rasr::image::resize(img, 2, 1, rasr::image::Filter::bicubic);
    const xt::xtensor<float, 4> input = rasr::image::normalize(small);  // xtensor at the boundary
    std::printf("image: %dx%d, normalized %s\n", small.width, small.height, rasr::format_shape(input.shape()).c_str());

    // descriptor (header-only): maps of one's own, handed over as xt::adapt views.
    std::vector<float> points(4 * 4 * 3, 2.0f), conf(4 * 4, 3.0f);
    const auto p3 = rasr::descriptor::map_view(points.data(), 4, 4, 3);
    const auto c1 = rasr::descriptor::map_view(conf.data(), 4, 4, 1);
    const rasr::descriptor::Descriptor d = rasr::descriptor::compute(rasr::descriptor::PairMaps<float>{p3, p3, p3, c1, c1, {}, {}});
    std::printf("descriptor: %s %g\n", rasr::descriptor::feature_names()[18].c_str(), d[18]);

    // heading: the ridge fit (BLAS) recovers a heading that is a linear function of one feature.
    auto x = xt::xtensor<double, 2>::from_shape({8, 1});
    auto y = xt::xtensor<double, 1>::from_shape({8});
    for (std::size_t i = 0; i < 8; ++i) {
      x(i, 0) = static_cast<double>(i);
      y(i) = 10.0 * static_cast<double>(i);
    }
    const auto ridge = rasr::heading::fit_ridge_heading(x, y, {"f"}, 1e-9);
    std::printf("heading: %zu features\n", ridge.features());

    // backbone: the released network's analytic size.
    std::printf("backbone: %.0f GFLOP per 512x384 pair\n",
                rasr::backbone::Mast3rConfig::released().pair_gflop(384, 512));

    // fit: both convex-weight solvers (NLopt, GLPK) on rows where head 1 is exact.
    rasr::fit::WeightProblem p;
    p.heads = 2;
    for (int i = 1; i <= 20; ++i) {
      double row[2] = {2.0 * i, 1.0 * i};
      p.add(rasr::Span<double>(row), 1.0 * i);
    }
    const auto exact = rasr::fit::fit_weights_exact(p);
    const auto slsqp = rasr::fit::fit_weights_slsqp(p);
    std::printf("fit: exact w1 %.3f slsqp w1 %.3f\n", exact.weights[1], slsqp.weights[1]);

    // navigator: a configuration that names a missing backbone is refused with the file named.
    rasr::NavigatorConfig config;
    config.backbone = "no_such_backbone.pth";
    try {
      rasr::Navigator nav(config);
      std::printf("navigator: unexpectedly loaded\n");
      return 1;
    } catch (const rasr::Error& e) {
      std::printf("navigator: refused (%s)\n", std::string(e.what()).find("no_such_backbone") != std::string::npos
                                                   ? "names the file"
                                                   : e.what());
    }
  } catch (const rasr::Error& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
  return 0;
}
