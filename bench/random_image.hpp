#pragma once
// The benchmarks' input: a preprocessed image of uniform noise in [-1, 1], deterministic per seed.
#include <cstddef>
#include <cstdint>
#include <random>

#include <xtensor/xtensor.hpp>

inline xt::xtensor<float, 4> random_image(int height, int width, std::uint32_t seed) {
  auto image = xt::xtensor<float, 4>::from_shape({1, 3, static_cast<std::size_t>(height), static_cast<std::size_t>(width)});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (float& v : image) v = dist(rng);
  return image;
}
