// rasr-descriptor: the 422-value pair descriptor of a folder of backbone outputs (.npy).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <string>

#include "rasr/descriptor.hpp"
#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/io/descriptor_csv.hpp"
#include "rasr/io/point_map_dump.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-descriptor: reduce one pair's backbone outputs to the 422-value descriptor.\n\n"
      "--outputs is a folder with pred1_pts3d.npy (2,H,W,3), pred2_pts3d_in_other_view.npy\n"
      "(2,H,W,3), pred1_conf.npy and pred2_conf.npy (2,H,W), pred1_desc.npy and pred2_desc.npy\n"
      "(2,H,W,D), batch 0 being direction a->b (as rasr-backbone --out or the reference write\n"
      "them). --prefix P selects files named P.<array>.npy. Missing descriptor arrays give NaN\n"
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
    // Missing descriptor arrays come back empty: NaN columns.
    const rasr::io::BackboneDump dump = rasr::io::read_backbone_dump(prefix.empty() ? outputs : outputs / prefix);
    const rasr::descriptor::Descriptor d = rasr::descriptor::compute(
        rasr::descriptor::pair_maps(dump.pred1_pts3d, dump.pred2_pts3d_in_other_view, dump.pred1_conf,
                                    dump.pred2_conf, dump.pred1_desc, dump.pred2_desc),
        {threads});
    rasr::io::write_descriptor_csv(out, d);
    std::fprintf(stderr, "rasr-descriptor: wrote %zu values to %s\n", d.size(), out.c_str());
    return 0;
  });
}
