#pragma once
// Scene-disjoint, seeded splits of a labelled table: every scene goes wholly to one part, so a
// method fitted on one part is scored on scenes it never saw.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/fit/synthetic.hpp"  // SplitMix

namespace rasr::fit {

struct SceneSplit {
  std::vector<std::size_t> first;   // row indices, ascending
  std::vector<std::size_t> second;  // row indices, ascending
  std::vector<std::uint32_t> second_scenes;  // scene indices assigned to `second`, ascending
};

// Assigns round(fraction * scenes) of the scenes present (at least one, and at most all but one
// when there are two or more) to `second`, chosen by a seeded Fisher-Yates shuffle of the scene
// indices. `scene` holds one scene index per row.
inline SceneSplit split_by_scene(const std::vector<std::uint32_t>& scene, double fraction, std::uint64_t seed) {
  if (!(fraction > 0.0 && fraction < 1.0)) throw InvalidArgument("split fraction must be in (0, 1)");
  std::uint32_t max_scene = 0;
  for (std::uint32_t s : scene) max_scene = std::max(max_scene, s);
  std::vector<char> present(scene.empty() ? 0 : max_scene + 1, 0);
  for (std::uint32_t s : scene) present[s] = 1;
  std::vector<std::uint32_t> scenes;
  for (std::uint32_t s = 0; s < present.size(); ++s)
    if (present[s]) scenes.push_back(s);
  if (scenes.size() < 2) throw InvalidArgument("a scene-disjoint split needs at least two scenes, found " +
                                               std::to_string(scenes.size()));
  SplitMix rng = SplitMix::stream(seed, 7);
  for (std::size_t i = scenes.size() - 1; i > 0; --i) std::swap(scenes[i], scenes[rng.below(i + 1)]);
  std::size_t take = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(scenes.size())));
  take = std::clamp<std::size_t>(take, 1, scenes.size() - 1);
  std::vector<char> in_second(present.size(), 0);
  SceneSplit split;
  for (std::size_t i = 0; i < take; ++i) {
    in_second[scenes[i]] = 1;
    split.second_scenes.push_back(scenes[i]);
  }
  std::sort(split.second_scenes.begin(), split.second_scenes.end());
  for (std::size_t i = 0; i < scene.size(); ++i) (in_second[scene[i]] ? split.second : split.first).push_back(i);
  return split;
}

}  // namespace rasr::fit
