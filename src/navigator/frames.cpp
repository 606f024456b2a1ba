#include "rasr/navigator_frames.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <map>
#include <set>
#include <thread>

#include "rasr/error.hpp"

namespace rasr {
namespace fs = std::filesystem;

std::string json_quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\u{:04x}", static_cast<int>(static_cast<unsigned char>(c)));
      continue;
    }
    out += c;
  }
  return out + "\"";
}

std::string command_json(const std::string& current, const Command& cmd, const NavigationTrace& t,
                         const CommandJsonOptions& options) {
  std::string j = fmt::format("{{\"current\": {}, \"heading_deg\": {:.6f}, \"distance_m\": {:.6f}", json_quoted(current),
                              cmd.heading_deg, cmd.distance_m);
  if (options.verbose) {
    j += fmt::format(", \"self_pair\": {}", t.calibration.self_pair ? "true" : "false");
    if (!t.calibration.self_pair) {
      j += ", \"candidates\": {";
      for (std::size_t i = 0; i < t.candidates.size(); ++i) {
        j += fmt::format("{}{}: {:.6f}", i ? ", " : "", json_quoted(t.head_names[i]), t.candidates[i]);
      }
      j += "}";
      j += fmt::format(", \"phi_deg\": {:.6f}", t.phi);
      if (options.geometric) {
        j += fmt::format(", \"geometric\": {{\"yaw_ab_deg\": {:.6f}, \"yaw_ba_deg\": {:.6f}, \"inliers_ab\": {}, "
                         "\"inliers_ba\": {}}}",
                         t.geometric.ab.yaw_deg, t.geometric.ba.yaw_deg, t.geometric.ab.inliers, t.geometric.ba.inliers);
      }
      const auto& c = t.calibration;
      j += fmt::format(", \"bucket\": {}, \"gate\": {:.6f}, \"stacked_m\": {:.9f}, \"spread_m\": {:.9f}", c.bucket,
                       c.gate, c.stacked, c.spread);
      j += fmt::format(", \"regime\": {{\"bucket\": {}, \"sign\": \"{}\", \"segment\": {}}}", c.regime.bucket,
                       c.regime.positive ? "pos" : "neg",
                       c.regime.segment ? std::to_string(*c.regime.segment) : std::string("null"));
      if (options.decoder) {
        j += fmt::format(", \"decoder\": {{\"decoded\": {}, \"label_step\": {}}}", c.decoded ? "true" : "false",
                         c.label_step);
      }
      j += fmt::format(", \"input_size\": [{}, {}]", t.input_size[0], t.input_size[1]);
    }
    j += ", \"timings_s\": {";
    bool first = true;
    for (const auto& [stage, seconds] : t.timings.stages()) {
      j += fmt::format("{}\"{}\": {:.6f}", first ? "" : ", ", stage, seconds);
      first = false;
    }
    j += fmt::format(", \"total\": {:.6f}}}", t.timings.total);
  }
  return j + "}\n";
}

std::string frame_error_json(const std::string& current, const std::string& message) {
  return fmt::format("{{\"current\": {}, \"error\": {}}}\n", json_quoted(current), json_quoted(message));
}

FrameLine navigate_frame(const Navigator& nav, const fs::path& frame, bool verbose) {
  FrameLine line;
  try {
    NavigationTrace trace;
    const Command cmd = nav.navigate(frame, &trace);
    CommandJsonOptions options;
    options.verbose = verbose;
    options.geometric = nav.config().heading_model.empty();
    options.decoder = nav.calibration().decoder().enabled();
    line.json = command_json(frame.string(), cmd, trace, options);
  } catch (const Error& e) {
    line.error = e.what();
    line.json = frame_error_json(frame.string(), line.error);
  }
  return line;
}

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* e : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm"})
    if (ext == e) return true;
  return false;
}

std::vector<fs::path> image_files(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec) && is_image_file(e.path()) && e.path().filename().string()[0] != '.')
      out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::size_t watch_folder(const fs::path& dir, const WatchOptions& options,
                         const std::function<void(const fs::path&)>& on_frame, const std::function<bool()>& should_stop) {
  std::set<fs::path> done;
  std::map<fs::path, std::uintmax_t> last_size;
  if (!options.existing)
    for (const auto& f : image_files(dir)) done.insert(f);
  std::size_t frames = 0;
  while (!should_stop()) {
    bool ran = false;
    for (const auto& f : image_files(dir)) {
      if (should_stop()) break;
      if (done.count(f)) continue;
      std::error_code ec;
      const std::uintmax_t size = fs::file_size(f, ec);
      if (ec) continue;
      const auto seen = last_size.find(f);
      if (size == 0 || seen == last_size.end() || seen->second != size) {
        last_size[f] = size;  // still being written, or new: run it once it holds still
        continue;
      }
      done.insert(f);
      last_size.erase(f);
      on_frame(f);
      ++frames;
      ran = true;
    }
    if (!ran) {
      // Sleeps the poll interval, waking early when asked to stop.
      for (int waited = 0; waited < options.poll_ms && !should_stop(); waited += 10)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  return frames;
}

}  // namespace rasr
