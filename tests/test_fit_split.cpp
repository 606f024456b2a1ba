#include <catch2/catch.hpp>

#include <set>

#include "rasr/fit/split.hpp"

using namespace rasr::fit;

TEST_CASE("scene split is disjoint, complete, seeded") {
  std::vector<std::uint32_t> scene;
  for (std::uint32_t s = 0; s < 50; ++s)
    for (int j = 0; j < 3 + static_cast<int>(s % 4); ++j) scene.push_back(s);
  const SceneSplit a = split_by_scene(scene, 0.3, 5);
  REQUIRE(a.first.size() + a.second.size() == scene.size());
  REQUIRE(a.second_scenes.size() == 15);
  std::set<std::uint32_t> first_scenes, second_scenes;
  for (auto i : a.first) first_scenes.insert(scene[i]);
  for (auto i : a.second) second_scenes.insert(scene[i]);
  for (auto s : first_scenes) REQUIRE(second_scenes.count(s) == 0);
  REQUIRE(second_scenes == std::set<std::uint32_t>(a.second_scenes.begin(), a.second_scenes.end()));
  REQUIRE(std::is_sorted(a.first.begin(), a.first.end()));
  const SceneSplit b = split_by_scene(scene, 0.3, 5);
  REQUIRE(a.second == b.second);
  const SceneSplit c = split_by_scene(scene, 0.3, 6);
  REQUIRE(a.second_scenes != c.second_scenes);
}

TEST_CASE("scene split keeps both parts non-empty and checks its arguments") {
  const std::vector<std::uint32_t> two = {0, 0, 1, 1};
  const SceneSplit s = split_by_scene(two, 0.01, 1);
  REQUIRE(s.second_scenes.size() == 1);
  REQUIRE(s.first.size() == 2);
  REQUIRE_THROWS_WITH(split_by_scene({0, 0, 0}, 0.5, 1), Catch::Contains("at least two scenes"));
  REQUIRE_THROWS_AS(split_by_scene(two, 1.0, 1), rasr::InvalidArgument);
  REQUIRE_THROWS_AS(split_by_scene(two, 0.0, 1), rasr::InvalidArgument);
}
