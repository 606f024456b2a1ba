#pragma once
// The parts of the descriptor's column names (rasr/descriptor.hpp: feature_names() spells them
// out) and the percentiles and thresholds the columns stand for: one table, read by the names
// and by the kernels alike.

namespace rasr::descriptor::detail {

inline constexpr const char* kPointArrays[4] = {"pts3d_a", "pts3d_b", "pts3d_b_in_a",
                                                "delta_pts3d_ba"};
inline constexpr const char* kPointStats[9] = {"mean", "std", "p05", "p25", "p50",
                                               "p75",  "p95", "min", "max"};
inline constexpr double kPointPercentiles[5] = {5, 25, 50, 75, 95};
inline constexpr const char* kConfStats[9] = {"mean", "std", "p10", "p25", "p50",
                                              "p75",  "p90", "min", "max"};
inline constexpr double kConfPercentiles[5] = {10, 25, 50, 75, 90};
inline constexpr double kConfThresholds[5] = {1, 2, 3, 5, 10};
inline constexpr const char* kConfThresholdNames[5] = {"1p0", "2p0", "3p0", "5p0", "10p0"};
inline constexpr const char* kDescStats[5] = {"mean", "std", "p10", "p50", "p90"};
inline constexpr double kDescPercentiles[3] = {10, 50, 90};

}  // namespace rasr::descriptor::detail
