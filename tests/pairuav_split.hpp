#pragma once
// A synthetic PairUAV split for the split-job tests: a few scenes of views cut from one real
// photograph (tests/data/mast3r/image_a.png), every ordered pair of a scene's views (self-pairs
// included), and a models folder holding the fixture MASt3R and four fixture heads under the
// names the release calibration expects (distance_head_a..d.pt).
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include "build_paths.hpp"

namespace pairuav_test {

namespace fs = std::filesystem;

inline const fs::path kData = RASR_TEST_DATA;
inline const fs::path kBin = RASR_BIN_DIR;
// Small working size: the fixture model at 64x48 keeps every run to seconds.
inline const std::string kImageSize = "64";

inline std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

inline std::string q(const fs::path& p) { return "'" + p.string() + "'"; }
inline std::string tool(const char* name) { return q(kBin / name); }

// Runs a shell command, stdout and stderr into `log`; the exit status (-1 if it did not exit).
inline int run(const std::string& command, const fs::path& log) {
  const int status = std::system((command + " > " + q(log) + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The table's lines with the pair_wall_seconds cell (the 11th) blanked: timings differ per run.
inline std::string without_timing(const fs::path& table) {
  std::istringstream in(read(table));
  std::string out;
  const std::regex timing(R"(^((?:[^,]*,){10})[^,]*,)");
  for (std::string line; std::getline(in, line);) out += std::regex_replace(line, timing, "$1T,") + "\n";
  return out;
}

inline std::size_t lines(const fs::path& file) {
  const std::string text = read(file);
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}
// Complete data rows of a CSV with a header (a torn last line does not count).
inline std::size_t data_lines(const fs::path& csv) {
  const std::size_t n = lines(csv);
  return n > 0 ? n - 1 : 0;
}

struct SplitSpec {
  std::vector<int> views_per_scene = {3, 2, 1};
  bool missing_image = false;  // one more pair, in the last scene, naming an image that does not exist
};

// <root>/test/<scene>/pNN.json and <root>/test_tour/<scene>/vN.png; also <root>/models.
struct SyntheticSplit {
  fs::path root, models;
  std::size_t pairs = 0, self_pairs = 0;

  SyntheticSplit(const std::string& name, const SplitSpec& spec = {}) {
    root = fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
    fs::remove_all(root);
    const cv::Mat photo = cv::imread((kData / "mast3r" / "image_a.png").string());  // 320x240
    int view_number = 0;
    for (std::size_t s = 0; s < spec.views_per_scene.size(); ++s) {
      const std::string scene = "scene" + std::to_string(s + 1);
      const int views = spec.views_per_scene[s];
      for (int v = 0; v < views; ++v, ++view_number) {
        // 4:3 crops at different offsets and zooms: overlapping views of one place.
        const int w = 192 - 16 * (view_number % 3), h = w * 3 / 4;
        const int x = (view_number * 37) % (photo.cols - w), y = (view_number * 23) % (photo.rows - h);
        fs::create_directories(root / "test_tour" / scene);
        cv::imwrite((root / "test_tour" / scene / ("v" + std::to_string(v) + ".png")).string(),
                    photo(cv::Rect(x, y, w, h)).clone());
      }
      int k = 0;
      auto pair = [&](const std::string& a, const std::string& b) {
        const int step = (k * 7) % 40 - 20;
        char file[16];
        std::snprintf(file, sizeof file, "p%02d.json", k++);
        write(root / "test" / scene / file,
              "{\"image_a\": \"" + scene + "/" + a + "\", \"image_b\": \"" + scene + "/" + b +
                  "\", \"heading_num\": " + std::to_string(4 * step) + ", \"range_num\": " +
                  std::to_string(-step / 2.0) + "}");
        ++pairs;
      };
      for (int a = 0; a < views; ++a) {
        for (int b = 0; b < views; ++b) {
          pair("v" + std::to_string(a) + ".png", "v" + std::to_string(b) + ".png");
          if (a == b) ++self_pairs;
        }
      }
      if (spec.missing_image && s + 1 == spec.views_per_scene.size()) pair("v0.png", "gone.png");
    }
    models = root / "models";
    fs::create_directories(models / "mast3r");
    fs::create_symlink(kData / "mast3r" / "model.pth", models / "mast3r" / "model.pth");
    const char* heads[] = {"hierarchical.pt", "specialist.pt", "bucket_hybrid.pt", "public_mlp.pt"};
    for (int i = 0; i < 4; ++i) {
      fs::create_symlink(kData / "heads" / heads[i], models / ("distance_head_" + std::string(1, char('a' + i)) + ".pt"));
    }
  }
  ~SyntheticSplit() {
    if (!std::getenv("RASR_KEEP_TEST_FILES")) fs::remove_all(root);
  }

  // rasr-pairuav over this split into `out`, fixture-sized.
  std::string pairuav(const fs::path& out, const std::string& extra = "") const {
    return tool("rasr-pairuav") + " --data-root " + q(root) + " --split test --models " + q(models) +
           " --image-size " + kImageSize + " --threads 2 --out " + q(out) + " " + extra;
  }
};

}  // namespace pairuav_test
