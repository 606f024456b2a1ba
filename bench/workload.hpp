#pragma once
// The backbone benchmarks' shared workload: a preprocessed image of uniform noise in [-1, 1]
// (deterministic per seed), and the backbone calls rasr::Navigator makes per command.
#include <cstddef>
#include <cstdint>
#include <random>

#include <xtensor/xtensor.hpp>

#include "rasr/backbone.hpp"

inline xt::xtensor<float, 4> random_image(int height, int width, std::uint32_t seed) {
  auto image = xt::xtensor<float, 4>::from_shape({1, 3, static_cast<std::size_t>(height), static_cast<std::size_t>(width)});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (float& v : image) v = dist(rng);
  return image;
}

// Both encoders, a->b with local features (the descriptor reads pred1[0] and pred2[0]), b->a
// without: what the navigator runs per pair.
inline void navigation_pair(const rasr::backbone::Mast3r& model, const xt::xtensor<float, 4>& a,
                            const xt::xtensor<float, 4>& b) {
  namespace bb = rasr::backbone;
  const bb::EncodedImage ea = model.encode(a), eb = model.encode(b);
  const bb::DirectionOutputs ab = model.decode(ea, eb, bb::LocalFeatures::compute);
  const bb::DirectionOutputs ba = model.decode(eb, ea, bb::LocalFeatures::skip);
  (void)ab;
  (void)ba;
}
