#include "rasr/io/point_map_dump.hpp"

#include "rasr/error.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

fs::path point_map_file(const fs::path& source, const std::string& name) {
  if (fs::is_directory(source)) return source / (name + ".npy");
  std::string prefix = source.string();
  if (!prefix.empty() && prefix.back() != '.') prefix += '.';
  return fs::path(prefix + name + ".npy");
}

namespace {

DumpArray read_array(const fs::path& source, const char* name) {
  const fs::path file = point_map_file(source, name);
  if (!fs::exists(file)) {
    throw InputError(source.string() + ": " + file.string() +
                     " not found (expected a rasr-backbone --out folder or a PREFIX of PREFIX.pred1_pts3d.npy)");
  }
  return formats::read_npy_float(file);
}

DumpArray read_optional_array(const fs::path& source, const char* name) {
  const fs::path file = point_map_file(source, name);
  if (!fs::exists(file)) return DumpArray::from_shape({0});
  return formats::read_npy_float(file);
}

}  // namespace

PointMapDump read_point_map_dump(const fs::path& source) {
  PointMapDump dump;
  dump.pred1_pts3d = read_array(source, "pred1_pts3d");
  dump.pred2_pts3d_in_other_view = read_array(source, "pred2_pts3d_in_other_view");
  dump.pred1_conf = read_array(source, "pred1_conf");
  dump.pred2_conf = read_array(source, "pred2_conf");
  return dump;
}

BackboneDump read_backbone_dump(const fs::path& source) {
  BackboneDump dump;
  static_cast<PointMapDump&>(dump) = read_point_map_dump(source);
  dump.pred1_desc = read_optional_array(source, "pred1_desc");
  dump.pred2_desc = read_optional_array(source, "pred2_desc");
  return dump;
}

}  // namespace rasr::io
