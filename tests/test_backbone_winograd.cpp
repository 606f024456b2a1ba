// The DPT heads' Winograd 3x3 convolutions (rasr's own, src/backbone/winograd.hpp, and oneDNN's
// F(4x4) kernel where it has one, onednn::WinogradConv3x3) against a direct convolution computed
// here in double: every shape class (channels that are and are not
// multiples of the vector block, images that are not multiples of the tile, one pixel, a batch),
// the fused input ReLU, residual and output ReLU, the released DPT's layer shapes, and the bits'
// independence from the thread count and from the batch an image is in.
#include <catch2/catch.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "../src/backbone/onednn.hpp"    // white-box: internal to rasr::backbone
#include "../src/backbone/winograd.hpp"
#include "rasr/cpu_features.hpp"
#include "rasr/error.hpp"

namespace {

using rasr::backbone::winograd::Conv3x3;
using rasr::backbone::winograd::Epilogue;

struct Layer {
  int batch, height, width, in, out;
};

struct Data {
  std::vector<float> x, weight, bias, residual;
};

Data make_data(const Layer& l, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  Data d;
  d.x.resize(static_cast<std::size_t>(l.batch) * l.height * l.width * l.in);
  d.weight.resize(static_cast<std::size_t>(l.out) * l.in * 9);
  d.bias.resize(static_cast<std::size_t>(l.out));
  d.residual.resize(static_cast<std::size_t>(l.batch) * l.height * l.width * l.out);
  for (float& v : d.x) v = unit(rng);
  // Variance-preserving weights, as the model's initialisation: outputs of order 1.
  const float scale = 1.0f / std::sqrt(9.0f * static_cast<float>(l.in));
  for (float& v : d.weight) v = unit(rng) * scale;
  for (float& v : d.bias) v = unit(rng);
  for (float& v : d.residual) v = unit(rng);
  return d;
}

// y = relu?(conv(relu?(x)) + bias + residual?) in double, channels-last, zero padding 1.
std::vector<double> direct(const Layer& l, const Data& d, bool relu_input, bool residual, bool relu_output) {
  std::vector<double> y(static_cast<std::size_t>(l.batch) * l.height * l.width * l.out);
  for (int n = 0; n < l.batch; ++n)
    for (int i = 0; i < l.height; ++i)
      for (int j = 0; j < l.width; ++j)
        for (int o = 0; o < l.out; ++o) {
          double s = d.bias[o];
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) {
              const int py = i - 1 + a, px = j - 1 + b;
              if (py < 0 || py >= l.height || px < 0 || px >= l.width) continue;
              const float* xp = &d.x[((static_cast<std::size_t>(n) * l.height + py) * l.width + px) * l.in];
              for (int c = 0; c < l.in; ++c) {
                const double v = relu_input ? std::max(xp[c], 0.0f) : xp[c];
                s += v * d.weight[((static_cast<std::size_t>(o) * l.in + c) * 3 + a) * 3 + b];
              }
            }
          const std::size_t at = ((static_cast<std::size_t>(n) * l.height + i) * l.width + j) * l.out + o;
          if (residual) s += d.residual[at];
          y[at] = relu_output ? std::max(s, 0.0) : s;
        }
  return y;
}

std::vector<float> winograd(const Layer& l, const Data& d, int tile, bool relu_input = false, bool residual = false,
                            bool relu_output = false) {
  const Conv3x3 conv(d.weight.data(), d.bias.data(), l.out, l.in, tile);
  std::vector<float> y(static_cast<std::size_t>(l.batch) * l.height * l.width * l.out, NAN);
  conv(d.x.data(), l.batch, l.height, l.width, y.data(), relu_input,
       Epilogue{residual ? d.residual.data() : nullptr, relu_output});
  return y;
}

// Largest |got - expected| over the largest |expected|: the error in units of the output's size.
double relative_error(const std::vector<float>& got, const std::vector<double>& expected) {
  REQUIRE(got.size() == expected.size());
  double worst = 0, size = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const double e = std::abs(got[i] - expected[i]);
    worst = std::isnan(e) ? INFINITY : std::max(worst, e);
    size = std::max(size, std::abs(expected[i]));
  }
  return worst / size;
}

// Measured bounds (the largest seen over these shapes, about 2x): F(2x2) rounds like the direct
// convolution, F(4x4) about 10x more, growing with the input channels as any dot product's does.
double bound(int tile, int in) { return (tile == 2 ? 2e-7 : 2.5e-6) * std::sqrt(std::max(in, 16) / 16.0); }

}  // namespace

TEST_CASE("winograd: F(2x2) and F(4x4) match the direct convolution on every shape class") {
  const std::vector<Layer> layers = {
      {1, 7, 9, 5, 11},    // channels below and not multiples of the vector block; 7x9 is no multiple of a tile
      {2, 13, 30, 16, 24},  // a batch of two
      {1, 1, 1, 8, 8},      // one pixel: every neighbour is padding
      {1, 2, 3, 9, 17},     // smaller than one 4x4 tile
      {1, 40, 36, 12, 8},   // enough tiles for several chunks
  };
  for (const Layer& l : layers)
    for (int tile : {2, 4}) {
      INFO("tile " << tile << ", batch " << l.batch << ", " << l.height << "x" << l.width << ", " << l.in << " -> "
                   << l.out);
      const Data d = make_data(l, 7);
      const double error = relative_error(winograd(l, d, tile), direct(l, d, false, false, false));
      CHECK(error <= bound(tile, l.in));
      // A wrong transform is off by the output's size, not by rounding.
      CHECK(error < 1e-4);
    }
}

TEST_CASE("winograd: the input ReLU, the residual and the output ReLU ride in the transforms") {
  const Layer l{2, 11, 14, 24, 16};
  const Data d = make_data(l, 11);
  for (int tile : {2, 4})
    for (int mask = 0; mask < 8; ++mask) {
      const bool relu_in = mask & 1, residual = mask & 2, relu_out = mask & 4;
      INFO("tile " << tile << " relu_input " << relu_in << " residual " << residual << " relu_output " << relu_out);
      const auto got = winograd(l, d, tile, relu_in, residual, relu_out);
      CHECK(relative_error(got, direct(l, d, relu_in, residual, relu_out)) <= bound(tile, l.in));
      if (relu_out) CHECK(*std::min_element(got.begin(), got.end()) >= 0.0f);
    }
}

TEST_CASE("winograd: the released DPT's layer shapes, at a quarter of their size") {
  // (in -> out) of layer_rn.0-3, the refinenet residual units, head.0 and head.2 (dpt_feature_dim
  // 256, layer dims 96/192/384/768, last dim 128).
  const std::vector<Layer> layers = {{1, 24, 32, 96, 256},  {1, 12, 16, 192, 256}, {1, 6, 8, 384, 256},
                                     {1, 3, 4, 768, 256},   {1, 24, 32, 256, 256}, {1, 48, 64, 256, 128},
                                     {1, 96, 128, 128, 128}};
  for (const Layer& l : layers)
    for (int tile : {2, 4}) {
      INFO("tile " << tile << ", " << l.height << "x" << l.width << ", " << l.in << " -> " << l.out);
      const Data d = make_data(l, 3);
      CHECK(relative_error(winograd(l, d, tile), direct(l, d, false, false, false)) <= bound(tile, l.in));
    }
}

TEST_CASE("winograd: the same bits on 1 or 2 threads, and alone or in a batch") {
  const Layer pair{2, 64, 96, 32, 24};  // 384 4x4 tiles per image: two chunks each
  const Data d = make_data(pair, 5);
  const int before = omp_get_max_threads();
  for (int tile : {2, 4}) {
    INFO("tile " << tile);
    omp_set_num_threads(1);
    const auto one = winograd(pair, d, tile, true, true, false);
    omp_set_num_threads(2);
    const auto two = winograd(pair, d, tile, true, true, false);
    CHECK(std::memcmp(one.data(), two.data(), sizeof(float) * one.size()) == 0);
    // The second image alone: the same bits as in the batch.
    const Layer single{1, pair.height, pair.width, pair.in, pair.out};
    Data second = d;
    const std::size_t in_image = static_cast<std::size_t>(pair.height) * pair.width * pair.in;
    const std::size_t out_image = static_cast<std::size_t>(pair.height) * pair.width * pair.out;
    second.x.erase(second.x.begin(), second.x.begin() + static_cast<std::ptrdiff_t>(in_image));
    second.residual.erase(second.residual.begin(), second.residual.begin() + static_cast<std::ptrdiff_t>(out_image));
    const auto alone = winograd(single, second, tile, true, true, false);
    CHECK(std::memcmp(alone.data(), two.data() + out_image, sizeof(float) * out_image) == 0);
  }
  // The products' one-thread setting stays inside the convolution's parallel region.
  CHECK(omp_get_max_threads() == 2);
  omp_set_num_threads(before);
}

TEST_CASE("winograd: unusable tiles, channel counts and images are errors") {
  const std::vector<float> w(9 * 4, 0.1f);
  CHECK_THROWS_AS(Conv3x3(w.data(), nullptr, 2, 2, 3), rasr::InvalidArgument);
  CHECK_THROWS_AS(Conv3x3(w.data(), nullptr, 0, 2, 4), rasr::InvalidArgument);
  const Conv3x3 conv(w.data(), nullptr, 2, 2, 4);
  std::vector<float> x(8, 1.0f), y(8);
  CHECK_THROWS_AS(conv(x.data(), 1, 0, 2, y.data()), rasr::InvalidArgument);
  CHECK_THROWS_AS(Conv3x3()(x.data(), 1, 2, 2, y.data()), rasr::InvalidArgument);
  CHECK(Conv3x3().empty());
  CHECK(conv.in() == 2);
  CHECK(conv.out() == 2);
  CHECK(conv.tile() == 4);
}

TEST_CASE("winograd: oneDNN's own F(4x4) kernel, where it has one, with the residual and the ReLU") {
  using rasr::backbone::onednn::WinogradConv3x3;
  // The released DPT's channel counts at reduced maps, a batch of two, and channels oneDNN's
  // kernel does not block (5 -> 11).
  const std::vector<Layer> layers = {{1, 24, 32, 96, 256}, {2, 16, 20, 256, 256}, {1, 48, 64, 128, 128},
                                     {1, 9, 13, 5, 11}};
  std::size_t used = 0;
  for (const Layer& l : layers) {
    INFO(l.batch << " x " << l.height << "x" << l.width << ", " << l.in << " -> " << l.out);
    const Data d = make_data(l, 13);
    const WinogradConv3x3 conv(d.weight.data(), d.bias.data(), l.out, l.in);
    std::vector<float> y(static_cast<std::size_t>(l.batch) * l.height * l.width * l.out, NAN);
    if (!conv.available(l.batch, l.height, l.width)) {
      CHECK(conv.implementation(l.batch, l.height, l.width).find("wino_4x3") == std::string::npos);
      CHECK_THROWS_AS(conv(d.x.data(), l.batch, l.height, l.width, y.data(), nullptr, false), rasr::InvalidArgument);
      continue;
    }
    ++used;
    CHECK(conv.implementation(l.batch, l.height, l.width).find("wino_4x3") != std::string::npos);
    for (int mask = 0; mask < 4; ++mask) {
      const bool residual = mask & 1, relu = mask & 2;
      INFO("residual " << residual << " relu " << relu);
      conv(d.x.data(), l.batch, l.height, l.width, y.data(), residual ? d.residual.data() : nullptr, relu);
      // Measured at 1.4-2.0e-6 of the output's size on the released layers: as accurate as rasr's.
      CHECK(relative_error(y, direct(l, d, false, residual, relu)) <= bound(4, l.in));
    }
  }
  // oneDNN 2.6 has the kernel for AVX-512: where rasr runs there, the model must be using it.
  const auto cpu = rasr::CpuFeatures::detect();
  if (cpu.os_avx512 && cpu.avx512f && cpu.avx512bw && cpu.avx512vl && cpu.avx512dq)
    CHECK(used == 3);
  else
    CHECK(used == 0);
  CHECK(WinogradConv3x3().empty());
}

TEST_CASE("winograd: oneDNN's kernel in bands of rows gives the whole map's bits") {
  using rasr::backbone::onednn::WinogradConv3x3;
  constexpr std::size_t MiB = std::size_t(1) << 20;
  // Heights that split into whole and partial bands, odd sizes, and the released DPT's head.0
  // (192x256, 256 -> 128) and refinenet (96x128, 256 -> 256) layers, each with band limits that
  // cut it into 2 to 24 bands (oneDNN picks other blockings for some band shapes: those maps
  // stay whole, and the last check asks for the bands the model's layers get).
  struct Case {
    Layer layer;
    std::vector<std::size_t> limits;
  };
  const std::vector<Case> cases = {{{1, 48, 64, 128, 128}, {1 * MiB, 4 * MiB}},
                                   {{1, 45, 37, 96, 256}, {1 * MiB, 16 * MiB}},
                                   {{1, 192, 256, 128, 128}, {4 * MiB, 64 * MiB}},
                                   {{1, 192, 256, 256, 128}, {16 * MiB, WinogradConv3x3::kBandBytes}},
                                   {{1, 96, 128, 256, 256}, {WinogradConv3x3::kBandBytes}}};
  const auto cpu = rasr::CpuFeatures::detect();
  const bool avx512 = cpu.os_avx512 && cpu.avx512f && cpu.avx512bw && cpu.avx512vl && cpu.avx512dq;
  for (const Case& c : cases) {
    const Layer& l = c.layer;
    const Data d = make_data(l, 29);
    const WinogradConv3x3 whole(d.weight.data(), d.bias.data(), l.out, l.in, 0);
    if (!whole.available(l.batch, l.height, l.width)) {
      CHECK_FALSE(avx512);
      continue;
    }
    CHECK(whole.bands(l.batch, l.height, l.width) == 1);
    for (const std::size_t limit : c.limits) {
      const WinogradConv3x3 banded(d.weight.data(), d.bias.data(), l.out, l.in, limit);
      const std::size_t bands = banded.bands(l.batch, l.height, l.width);
      INFO(l.height << "x" << l.width << ", " << l.in << " -> " << l.out << ", limit " << limit << ": " << bands
                    << " bands");
      CHECK(bands > 1);
      for (int mask = 0; mask < 4; ++mask) {
        const bool residual = mask & 1, relu = mask & 2;
        INFO("residual " << residual << " relu " << relu);
        const std::size_t n = static_cast<std::size_t>(l.height) * l.width * l.out;
        std::vector<float> a(n, NAN), b(n, -1.0f);
        whole(d.x.data(), 1, l.height, l.width, a.data(), residual ? d.residual.data() : nullptr, relu);
        banded(d.x.data(), 1, l.height, l.width, b.data(), residual ? d.residual.data() : nullptr, relu);
        CHECK(std::memcmp(a.data(), b.data(), n * sizeof(float)) == 0);
      }
    }
    // A batch of two is never banded (its maps are not one stretch of rows).
    const WinogradConv3x3 batched(d.weight.data(), d.bias.data(), l.out, l.in, MiB);
    CHECK(batched.bands(2, l.height, l.width) == 1);
  }
}

TEST_CASE("winograd: a band at a time into a 1x1 product gives the two whole layers' bits (the DPT's last layers)") {
  using rasr::backbone::onednn::PackedLinear;
  using rasr::backbone::onednn::WinogradConv3x3;
  const Layer l{1, 192, 256, 128, 128};
  const Data d = make_data(l, 31);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(-0.1f, 0.1f);
  std::vector<float> w4(4 * 128), b4(4);
  for (float& v : w4) v = unit(rng);
  for (float& v : b4) v = unit(rng);
  const PackedLinear head4(w4.data(), b4.data(), 4, 128);
  const WinogradConv3x3 whole(d.weight.data(), d.bias.data(), l.out, l.in, 0);
  if (!whole.available(1, l.height, l.width)) return;  // no oneDNN Winograd on this CPU
  const std::size_t pixels = static_cast<std::size_t>(l.height) * l.width;
  std::vector<float> mid(pixels * l.out), expected(pixels * 4, NAN), got(pixels * 4, -1.0f);
  whole(d.x.data(), 1, l.height, l.width, mid.data(), nullptr, true);
  head4(mid.data(), static_cast<std::int64_t>(pixels), expected.data());

  const WinogradConv3x3 banded(d.weight.data(), d.bias.data(), l.out, l.in, std::size_t(4) << 20);
  const auto bands = banded.band_rows(l.height, l.width);
  REQUIRE(bands.size() > 1);
  std::int64_t next = 0;
  for (std::size_t i = 0; i < bands.size(); ++i) {
    const auto& b = bands[i];
    CHECK(b.row == next);  // the bands tile the map in order
    next = b.row + b.rows;
    // Each reads its own rows and one more on each side inside the map.
    CHECK(b.input_row == std::max<std::int64_t>(0, b.row - 1));
    CHECK(b.input_row + b.input_rows == std::min<std::int64_t>(l.height, b.row + b.rows + 1));
    // From a copy of its input rows alone: nothing outside them is read.
    const std::size_t row_floats = static_cast<std::size_t>(l.width) * l.in;
    const std::vector<float> input(d.x.begin() + b.input_row * row_floats,
                                   d.x.begin() + (b.input_row + b.input_rows) * row_floats);
    std::vector<float> band(static_cast<std::size_t>(b.rows) * l.width * l.out);
    banded.band(input.data(), l.height, l.width, i, band.data(), true);
    head4(band.data(), b.rows * l.width, got.data() + b.row * l.width * 4);
  }
  CHECK(next == l.height);
  CHECK(std::memcmp(expected.data(), got.data(), got.size() * sizeof(float)) == 0);
  std::vector<float> scratch(16);
  CHECK_THROWS_AS(banded.band(d.x.data(), l.height, l.width, bands.size(), scratch.data(), true), rasr::InvalidArgument);
  const auto one = whole.band_rows(l.height, l.width);
  REQUIRE(one.size() == 1);
  CHECK((one[0].row == 0 && one[0].rows == l.height && one[0].input_row == 0 && one[0].input_rows == l.height));
}

TEST_CASE("winograd: a 1x1 product a band of rows at a time gives the whole map's bits (refinenet1's out_conv)") {
  // The DPT multiplies refinenet1's upsampled map by its 1x1 out_conv in bands of 8 MiB of rows
  // (layers.hpp): each band's product must be the whole product's rows. The released shape
  // (256 channels, 192x256, bands of 32 rows) and the test model's (96x128, 64 and 32 rows).
  using rasr::backbone::onednn::PackedLinear;
  struct Shape {
    std::int64_t channels, height, width, band;
  };
  for (const Shape s : {Shape{256, 192, 256, 32}, Shape{256, 96, 128, 64}}) {
    INFO(s.height << "x" << s.width << ", bands of " << s.band);
    std::mt19937 rng(static_cast<unsigned>(s.height));
    std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
    std::vector<float> w(static_cast<std::size_t>(s.channels * s.channels)), b(static_cast<std::size_t>(s.channels));
    for (float& v : w) v = unit(rng) / 16.0f;
    for (float& v : b) v = unit(rng);
    const std::int64_t pixels = s.height * s.width;
    std::vector<float> x(static_cast<std::size_t>(pixels * s.channels));
    for (float& v : x) v = unit(rng);
    const PackedLinear product(w.data(), b.data(), s.channels, s.channels);
    std::vector<float> whole(x.size(), NAN), banded(x.size(), -1.0f);
    product(x.data(), pixels, whole.data());
    for (std::int64_t row = 0; row < s.height; row += s.band) {
      const std::int64_t rows = std::min(s.band, s.height - row), at = row * s.width * s.channels;
      product(x.data() + at, rows * s.width, banded.data() + at);
    }
    CHECK(std::memcmp(whole.data(), banded.data(), whole.size() * sizeof(float)) == 0);
  }
}

TEST_CASE("winograd: a scratch set serves every call of a thread's scope, with the same bits") {
  // Inside a ScratchScope the convolution's scratchpad and blocked copies come from the set's
  // buffers, which grow to the largest call and are then reused (the same memory each call);
  // outside one each call allocates its own. The outputs are the same either way.
  using rasr::backbone::onednn::PackedLinear;
  using rasr::backbone::onednn::Scratch;
  using rasr::backbone::onednn::ScratchScope;
  using rasr::backbone::onednn::WinogradConv3x3;
  const std::vector<Layer> layers = {{1, 48, 64, 128, 128}, {1, 24, 32, 96, 256}};
  Scratch scratch;
  CHECK(scratch.bytes() == 0);
  std::vector<std::vector<float>> alone, scoped, again;
  std::vector<Data> data;
  std::vector<WinogradConv3x3> convs;
  for (const Layer& l : layers) {
    data.push_back(make_data(l, 17));
    convs.emplace_back(data.back().weight.data(), data.back().bias.data(), l.out, l.in);
  }
  auto run = [&](std::vector<std::vector<float>>& out) {
    for (std::size_t i = 0; i < layers.size(); ++i) {
      const Layer& l = layers[i];
      out.emplace_back(static_cast<std::size_t>(l.height) * l.width * l.out, NAN);
      if (convs[i].available(1, l.height, l.width))
        convs[i](data[i].x.data(), 1, l.height, l.width, out.back().data(), data[i].residual.data(), true);
      // A product's scratchpad comes from the set as well.
      const PackedLinear product(data[i].weight.data(), data[i].bias.data(), l.out, l.in);
      std::vector<float> y(static_cast<std::size_t>(l.height) * l.width * l.out);
      product(data[i].x.data(), static_cast<std::int64_t>(l.height) * l.width, y.data());
      out.push_back(y);
    }
  };
  run(alone);
  {
    const ScratchScope scope(scratch);
    run(scoped);
  }
  const std::size_t grown = scratch.bytes();
  const void* first = scratch.get(0, 1);
  {
    const ScratchScope scope(scratch);
    const ScratchScope inner(scratch);  // nested: the outer set stays in use
    run(again);
  }
  CHECK(scratch.bytes() == grown);        // nothing larger was needed the second time
  CHECK(scratch.get(0, 1) == first);      // nor re-mapped
  const auto cpu = rasr::CpuFeatures::detect();
  if (cpu.os_avx512 && cpu.avx512f) CHECK(grown > 0);  // oneDNN's Winograd ran and used the set
  REQUIRE(alone.size() == scoped.size());
  for (std::size_t i = 0; i < alone.size(); ++i) {
    CHECK(std::memcmp(alone[i].data(), scoped[i].data(), alone[i].size() * sizeof(float)) == 0);
    CHECK(std::memcmp(alone[i].data(), again[i].data(), alone[i].size() * sizeof(float)) == 0);
  }
}
