// rasr-backbone: the symmetric MASt3R forward on one image pair, every output dumped as .npy.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <string>

#include "rasr/array.hpp"
#include "rasr/backbone.hpp"
#include "rasr/descriptor.hpp"
#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/descriptor_csv.hpp"
#include "rasr/io/point_map_dump.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/io/progress.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

using rasr::seconds_since;

// A .npy is taken as already preprocessed (1,3,H,W); anything else is decoded and preprocessed
// as the reference does (long side to `image_size`, centre crop to multiples of the patch).
xt::xtensor<float, 4> load_input(const fs::path& path, int image_size, int patch_size) {
  if (path.extension() == ".npy") {
    xt::xarray<float> image = rasr::formats::read_npy_float(path);
    if (image.dimension() == 3) image.reshape({1, image.shape()[0], image.shape()[1], image.shape()[2]});
    if (image.dimension() != 4 || image.shape()[0] != 1 || image.shape()[1] != 3)
      throw rasr::InputError(path.string() + ": expected a preprocessed image of shape (1, 3, H, W), found " +
                             rasr::format_shape(image.shape()));
    return image;
  }
  rasr::image::PreprocessOptions options;
  options.size = image_size;
  options.patch_size = patch_size;
  return rasr::image::load_image(path, options);
}

}  // namespace

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  CLI::App app{
      "rasr-backbone: run the frozen MASt3R backbone on one ordered image pair (a = current view,\n"
      "b = goal view) in both directions and dump every output as .npy.\n\n"
      "The checkpoint is the original .pth (torch.save with args + model) or the Hugging Face\n"
      "layout (a directory with model.safetensors and config.json, or the .safetensors file with\n"
      "config.json beside it). Images (PNG, JPEG, ...) are preprocessed as the reference does:\n"
      "long side resized to --image-size (Pillow-compatible LANCZOS/BICUBIC), centre crop to\n"
      "multiples of 16, square images cropped to 4:3, (x/255 - 0.5)/0.5. An image ending in .npy\n"
      "is an already preprocessed (1,3,H,W) float tensor, so outputs can be compared with the\n"
      "reference on identical inputs. Both images must end up the same size.\n\n"
      "Writes to --out: pred1_pts3d, pred1_conf, pred1_desc, pred1_desc_conf,\n"
      "pred2_pts3d_in_other_view, pred2_conf, pred2_desc, pred2_desc_conf (.npy, batch 0 = a->b,\n"
      "batch 1 = b->a), input_a.npy, input_b.npy and descriptor.csv (the 422-value pair\n"
      "descriptor, name,value).\n\n"
      "Example:\n"
      "  rasr-backbone --backbone MASt3R.pth --current a.jpg --goal b.jpg --out out/\n"
      "  rasr-backbone --backbone hf_dir/ --current a.input.npy --goal b.input.npy --out out/\n\n"
      "--check instead loads the whole checkpoint (a truncated or corrupt file fails), prints its\n"
      "architecture as JSON and fails unless it is the released MASt3R's (or --expect-config's):\n"
      "  rasr-backbone --check --backbone MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth\n"};
  std::string checkpoint, image_a, image_b, dump, expect_config;
  int image_size = 512, threads = 0;
  bool quiet = false, check = false;
  app.add_option("--backbone", checkpoint, "MASt3R checkpoint: .pth, .safetensors or a Hugging Face directory")
      ->required()
      ->check(CLI::ExistingPath);
  auto* check_flag = app.add_flag("--check", check, "only load and verify the checkpoint (see above)");
  app.add_option("--expect-config", expect_config, "with --check: the expected architecture, a JSON file as --check prints")
      ->needs(check_flag)
      ->check(CLI::ExistingFile);
  auto* a_opt = app.add_option("--current", image_a, "current view: an image file, or a preprocessed .npy (1,3,H,W)")->check(CLI::ExistingFile);
  auto* b_opt = app.add_option("--goal", image_b, "goal view: an image file, or a preprocessed .npy (1,3,H,W)")->check(CLI::ExistingFile);
  app.add_option("--image-size", image_size, "long side image files are resized to (not used for .npy inputs)")->capture_default_str();
  auto* out_opt = app.add_option("--out", dump, "output directory (created if needed)");
  for (auto* opt : {a_opt, b_opt, out_opt}) opt->excludes(check_flag);
  app.add_option("--threads", threads, "LibTorch threads (default: all cores)");
  rasr::cli::BackboneFlags backbone_flags;
  rasr::cli::add_backbone_options(app, backbone_flags);
  app.add_flag("--quiet", quiet, "no progress messages on stderr");
  if (auto rc = rasr::cli::parse(app, "rasr-backbone", argc, argv)) return *rc;
  if (!check && (image_a.empty() || image_b.empty() || dump.empty())) {
    std::cerr << "rasr-backbone: --current, --goal and --out are required (or --check)\n";
    return 2;
  }

  return rasr::cli::guarded("rasr-backbone", [&] {
    if (check) {
      const nlohmann::json expected = expect_config.empty()
          ? rasr::backbone::architecture_json(rasr::backbone::Mast3rConfig::released())
          : rasr::io::read_json_file(expect_config);
      const auto found = rasr::backbone::Mast3r::load(checkpoint).config();
      std::cout << rasr::backbone::architecture_json(found).dump(2) << "\n";
      rasr::backbone::require_architecture(expected, found, checkpoint);
      return 0;
    }
    rasr::backbone::set_threads(threads);
    auto log = [&](const std::string& line) {
      if (!quiet) std::cerr << "rasr-backbone: " << line << "\n";
    };
    auto t0 = Clock::now();
    const rasr::backbone::Mast3r model = rasr::backbone::Mast3r::load(checkpoint, backbone_flags.options());
    log(fmt::format("loaded {} in {:.2f} s: {}", model.source(), seconds_since(t0), model.config().summary()));

    const int patch = model.config().patch_size;
    const xt::xtensor<float, 4> a = load_input(image_a, image_size, patch);
    const xt::xtensor<float, 4> b = load_input(image_b, image_size, patch);
    log(fmt::format("forward on {}x{} pair, {} threads ...", a.shape()[2], a.shape()[3], rasr::backbone::threads()));
    t0 = Clock::now();
    const rasr::backbone::PairOutputs out = model.forward_pair(a, b);
    log(fmt::format("forward done in {:.2f} s", seconds_since(t0)));

    const fs::path dir(dump);
    for (const auto& [name, array] : out.named()) rasr::io::write_dump_array(dir, name, array);
    rasr::io::write_dump_array(dir, "input_a", a);
    rasr::io::write_dump_array(dir, "input_b", b);

    const auto maps = rasr::descriptor::pair_maps(out.pred1_pts3d, out.pred2_pts3d_in_other_view, out.pred1_conf,
                                                  out.pred2_conf, out.pred1_desc, out.pred2_desc);
    const rasr::descriptor::Descriptor values = rasr::descriptor::compute(maps, {0});
    rasr::io::write_descriptor_csv(dir / "descriptor.csv", values);
    log("wrote " + dir.string());
    return 0;
  });
}
