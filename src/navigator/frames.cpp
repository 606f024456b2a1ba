#include "rasr/navigator/frames.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <map>
#include <set>
#include <thread>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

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
  std::string j = fmt::format("{{\"current\": {}, \"heading_deg\": {:.6f}, \"distance_m\": {:.6f}, \"status\": \"{}\"",
                              json_quoted(current), cmd.heading_deg, cmd.distance_m, status_name(cmd.status));
  j += fmt::format(", \"heading_continuous_deg\": {:.6f}, \"distance_continuous_m\": {:.6f}, \"candidate_spread_m\": "
                   "{:.6f}, \"inlier_fraction\": {}, \"replaced_values\": {}",
                   cmd.heading_continuous_deg, cmd.distance_continuous_m, cmd.candidate_spread_m,
                   cmd.inlier_fraction ? fmt::format("{:.6f}", *cmd.inlier_fraction) : std::string("null"),
                   cmd.replaced_values);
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
                         "\"inliers_ba\": {}, \"distance_geo_m\": {:.6f}}}",
                         t.geometric.ab.yaw_deg, t.geometric.ba.yaw_deg, t.geometric.ab.inliers, t.geometric.ba.inliers,
                         t.geometric.distance_geo);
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
      j += fmt::format(", \"kernels\": {{\"heads\": {}, \"attention\": {}}}", json_quoted(t.heads_kernel),
                       json_quoted(t.attention_kernel));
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

FrameLine navigate_frame(const Navigator& nav, const fs::path& frame, bool verbose, const WatchedFrame* watched) {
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
  if (watched) {
    line.json.pop_back();  // '}' and '\n' make room for the capture fields
    line.json.pop_back();
    line.json += fmt::format(", \"captured_unix_s\": {:.6f}, \"latency_s\": {:.6f}, \"skipped\": {}}}\n",
                             watched->captured_unix_s, unix_now_seconds() - watched->captured_unix_s, watched->skipped);
  }
  return line;
}

LineFile::LineFile(const fs::path& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError(path, errno, "cannot open for writing");
}

LineFile::~LineFile() {
  if (fd_ >= 0) ::close(fd_);
}

void LineFile::append(const std::string& line) {
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw IoError(path_, errno, "write failed");
    done += static_cast<std::size_t>(n);
  }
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

namespace {

// The file's modification time in seconds since the Unix epoch; 0 when it cannot be read.
double mtime_unix_seconds(const fs::path& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) return 0;
  return static_cast<double>(st.st_mtim.tv_sec) + 1e-9 * static_cast<double>(st.st_mtim.tv_nsec);
}

// Size now, and whether it equals the size seen at the previous scan (a writer is done with it).
bool holds_still(const fs::path& f, std::map<fs::path, std::uintmax_t>& pending) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(f, ec);
  if (ec) return false;
  const auto seen = pending.find(f);
  const bool still = size > 0 && seen != pending.end() && seen->second == size;
  pending[f] = size;
  return still;
}

}  // namespace

double unix_now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::size_t watch_folder(const fs::path& dir, const WatchOptions& options,
                         const std::function<void(const WatchedFrame&)>& on_frame,
                         const std::function<bool()>& should_stop) {
  // All state is about files still in the folder (or one name, for --latest), so memory stays
  // bounded however many frames pass.
  std::set<fs::path> done;                      // replay: run, or there at the start
  std::map<fs::path, std::uintmax_t> pending;   // size at the last scan of files not yet run
  fs::path mark;                                // latest: the newest frame taken (or there at the start)
  const auto initial = image_files(dir);
  if (!options.existing) {
    if (options.latest && !initial.empty()) mark = initial.back();
    if (!options.latest) done.insert(initial.begin(), initial.end());
  }
  auto run = [&](const fs::path& f, std::size_t skipped) {
    on_frame(WatchedFrame{f, mtime_unix_seconds(f), skipped});
  };
  std::size_t frames = 0;
  while (!should_stop()) {
    const auto files = image_files(dir);
    const std::set<fs::path> present(files.begin(), files.end());
    for (auto it = done.begin(); it != done.end();) it = present.count(*it) ? std::next(it) : done.erase(it);
    for (auto it = pending.begin(); it != pending.end();) it = present.count(it->first) ? std::next(it) : pending.erase(it);
    bool ran = false;
    if (options.latest) {
      // The newest file that holds still; the older ones after the last frame are skipped.
      const auto first = mark.empty() ? files.begin() : std::upper_bound(files.begin(), files.end(), mark);
      auto pick = files.end();
      for (auto f = first; f != files.end(); ++f)
        if (holds_still(*f, pending)) pick = f;
      if (pick != files.end()) {
        mark = *pick;
        pending.erase(pending.begin(), pending.upper_bound(mark));
        run(mark, static_cast<std::size_t>(pick - first));
        ++frames;
        ran = true;
      }
    } else {
      for (const auto& f : files) {
        if (should_stop()) break;
        if (done.count(f) || !holds_still(f, pending)) continue;
        done.insert(f);
        pending.erase(f);
        run(f, 0);
        ++frames;
        ran = true;
      }
    }
    if (!ran) {
      // Sleeps the poll interval, waking early when asked to stop.
      for (int waited = 0; waited < options.poll_ms && !should_stop(); waited += 10)
        std::this_thread::sleep_for(std::chrono::milliseconds(std::min(10, std::max(1, options.poll_ms))));
    }
  }
  return frames;
}

}  // namespace rasr
