#pragma once
// A pair's backbone outputs as rasr-backbone --out (and the reference) write them: one .npy per
// array, named DIR/<name>.npy for a dump folder or PREFIX.<name>.npy for a file prefix such as
// tests/data/descriptor/pair_96x128. Batch 0 is direction a->b, batch 1 b->a. The one reader
// and writer of dumps: rasr-backbone writes them, rasr-descriptor and rasr-heading read them.
#include <filesystem>
#include <string>

#include "rasr/formats/npy.hpp"

namespace rasr::io {

// The array type read_npy_float gives.
using DumpArray = decltype(formats::read_npy_float(std::filesystem::path()));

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

// The point maps and, when their files exist, the descriptors (else empty, shape (0,): the
// descriptor's columns of them are NaN).
struct BackboneDump : PointMapDump {
  DumpArray pred1_desc, pred2_desc;  // (2, H, W, D)
};
BackboneDump read_backbone_dump(const std::filesystem::path& source);

// Writes array `name` of a dump folder `dir` (created if needed), atomically.
template <class E>
void write_dump_array(const std::filesystem::path& dir, const std::string& name, const xt::xexpression<E>& array) {
  formats::write_npy(dir / (name + ".npy"), array);
}

}  // namespace rasr::io
