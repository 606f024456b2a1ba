// rasr-descriptor: the 422-value pair descriptor of a folder of backbone outputs (.npy).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <string>

#include "rasr/descriptor.hpp"
#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/format.hpp"
#include "rasr/formats/npy.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-descriptor: reduce one pair's backbone outputs to the 422-value descriptor.\n\n"
      "--outputs is a folder with pred1_pts3d.npy (2,H,W,3), pred2_pts3d_in_other_view.npy\n"
      "(2,H,W,3), pred1_conf.npy and pred2_conf.npy (2,H,W), pred1_desc.npy and pred2_desc.npy\n"
      "(2,H,W,D), batch 0 being direction a->b (as rasr-backbone --out or the reference write\n"
      "them). --prefix selects files named <prefix><array>.npy. Missing descriptor arrays give NaN\n"
      "descriptor columns. Writes name,value rows (CSV) to --out, atomically.\n\n"
      "Example:\n"
      "  rasr-descriptor --outputs dump/ --out dump/descriptor.csv"};
  fs::path outputs, out;
  std::string prefix;
  unsigned threads = 2;
  app.add_option("--outputs", outputs, "folder of the backbone's .npy outputs")->required()->check(CLI::ExistingDirectory);
  app.add_option("--out", out, "CSV to write (default: <outputs>/descriptor.csv)");
  app.add_option("--prefix", prefix, "file name prefix, e.g. pair_48x64.");
  app.add_option("--threads", threads, "worker threads")->capture_default_str();
  if (auto rc = rasr::cli::parse(app, "rasr-descriptor", argc, argv)) return *rc;
  if (out.empty()) out = outputs / "descriptor.csv";

  return rasr::cli::guarded("rasr-descriptor", [&] {
    auto load = [&](const char* name, bool optional) {
      const fs::path path = outputs / (prefix + name + ".npy");
      if (optional && !fs::exists(path)) return xt::xarray<float>::from_shape({0});  // absent: NaN columns
      return rasr::formats::read_npy_float(path);
    };
    const xt::xarray<float> pts1 = load("pred1_pts3d", false), pts2 = load("pred2_pts3d_in_other_view", false),
                            conf1 = load("pred1_conf", false), conf2 = load("pred2_conf", false),
                            desc1 = load("pred1_desc", true), desc2 = load("pred2_desc", true);
    const rasr::descriptor::Descriptor d = rasr::descriptor::compute(
        rasr::descriptor::pair_maps(pts1, pts2, conf1, conf2, desc1, desc2), {threads});
    std::string csv = "name,value\r\n";  // CRLF, byte-identical to the reference's csv module
    const auto& names = rasr::descriptor::feature_names();
    for (std::size_t i = 0; i < d.size(); ++i) csv += names[i] + "," + rasr::io::python_float(d[i]) + "\r\n";
    rasr::formats::write_file_atomically(out, csv);
    std::fprintf(stderr, "rasr-descriptor: wrote %zu values to %s\n", d.size(), out.c_str());
    return 0;
  });
}
