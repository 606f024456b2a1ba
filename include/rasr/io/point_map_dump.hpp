#pragma once
// A pair's backbone outputs as rasr-backbone --dump (and the reference) write them: one .npy per
// array, named DIR/<name>.npy for a dump folder or PREFIX.<name>.npy for a file prefix such as
// tests/data/descriptor/pair_96x128. Batch 0 is direction a->b, batch 1 b->a.
#include <filesystem>
#include <string>

#include "rasr/io/npy.hpp"

namespace rasr::io {

// The array type read_npy_float gives.
using DumpArray = decltype(read_npy_float(std::filesystem::path()));

// The point maps and confidences the descriptor and the geometric heading read.
struct PointMapDump {
  DumpArray pred1_pts3d, pred2_pts3d_in_other_view;  // (2, H, W, 3)
  DumpArray pred1_conf, pred2_conf;                  // (2, H, W)
};

// The file of array `name` in `source` (a folder, else a prefix; a '.' is added after a prefix
// that does not end in one).
std::filesystem::path point_map_file(const std::filesystem::path& source, const std::string& name);

// Reads the four arrays; throws rasr::InputError naming the source and the missing file.
PointMapDump read_point_map_dump(const std::filesystem::path& source);

}  // namespace rasr::io
