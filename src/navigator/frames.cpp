#include "rasr/navigator/frames.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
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

namespace {
std::string interval_json(const std::optional<Interval>& i) {
  return i ? fmt::format("[{:.6f}, {:.6f}]", i->lo, i->hi) : std::string("null");
}
}  // namespace

std::string command_json(const std::string& current, const Command& cmd, const NavigationTrace& t,
                         const CommandJsonOptions& options) {
  if (cmd.status == CommandStatus::failed) {
    return frame_error_json(current, cmd.message, cmd.reasons.empty() ? std::string("bad_input") : cmd.reasons.front());
  }
  if (cmd.status == CommandStatus::cancelled) {
    return fmt::format("{{\"current\": {}, \"status\": \"cancelled\"}}\n", json_quoted(current));
  }
  std::string j = fmt::format("{{\"current\": {}, \"heading_deg\": {:.6f}, \"distance_m\": {:.6f}, \"status\": \"{}\"",
                              json_quoted(current), cmd.heading_deg, cmd.distance_m, status_name(cmd.status));
  j += fmt::format(", \"heading_continuous_deg\": {:.6f}, \"distance_continuous_m\": {:.6f}, \"candidate_spread_m\": "
                   "{:.6f}, \"inlier_fraction\": {}, \"replaced_values\": {}",
                   cmd.heading_continuous_deg, cmd.distance_continuous_m, cmd.candidate_spread_m,
                   cmd.inlier_fraction ? fmt::format("{:.6f}", *cmd.inlier_fraction) : std::string("null"),
                   cmd.replaced_values);
  j += fmt::format(", \"distance_interval_m\": {}, \"heading_interval_deg\": {}, \"arrived\": {}, \"reasons\": [",
                   interval_json(cmd.distance_interval_m), interval_json(cmd.heading_interval_deg),
                   cmd.arrived ? "true" : "false");
  for (std::size_t i = 0; i < cmd.reasons.size(); ++i) j += (i ? ", " : "") + json_quoted(cmd.reasons[i]);
  j += "]";
  if (options.verbose && t.relative_pose) {
    const auto& p = *t.relative_pose;
    j += fmt::format(", \"relative_pose_rep103\": {{\"yaw_rad\": {:.6f}, \"direction\": [{:.6f}, {:.6f}, {:.6f}]}}", p.yaw_rad,
                     p.direction.x(), p.direction.y(), p.direction.z());
  }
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

std::string frame_error_json(const std::string& current, const std::string& message, const std::string& reason) {
  return fmt::format("{{\"current\": {}, \"status\": \"failed\", \"reasons\": [{}], \"error\": {}}}\n",
                     json_quoted(current), json_quoted(reason), json_quoted(message));
}

FrameLine navigate_frame(const Navigator& nav, const fs::path& frame, bool verbose, const WatchedFrame* watched,
                         const CallOptions& call, Command* command) {
  FrameLine line;
  Command cmd;
  std::string error;
  try {
    NavigationTrace trace;
    cmd = nav.navigate(frame, call, &trace);
    if (cmd.status == CommandStatus::failed) {
      error = cmd.message;
    } else {
      CommandJsonOptions options;
      options.verbose = verbose;
      options.geometric = nav.config().heading_model.empty();
      options.decoder = nav.calibration().decoder().enabled();
      line.json = command_json(frame.string(), cmd, trace, options);
    }
  } catch (const Error& e) {
    error = e.what();
    cmd = Command::failed("error", error);
  }
  if (command) *command = cmd;
  if (!error.empty()) {
    io::FileStamp stamp;
    if (watched && !io::stat_file(frame, stamp)) {
      // Gone between the scan and the read: skipped with the reason, not a failed frame.
      line.vanished = true;
      line.json = fmt::format("{{\"current\": {}, \"status\": \"skipped\", \"vanished\": \"the file was removed before it "
                              "could be read\"}}\n",
                              json_quoted(frame.string()));
    } else {
      line.error = error;
      line.json = frame_error_json(frame.string(), line.error, cmd.reasons.empty() ? "error" : cmd.reasons.front());
    }
  }
  if (watched) {
    line.json.pop_back();  // '}' and '\n' make room for the capture fields
    line.json.pop_back();
    line.json += fmt::format(", \"captured_unix_s\": {:.6f}, \"latency_s\": {:.6f}, \"skipped\": {}}}\n",
                             watched->captured_unix_s, unix_now_seconds() - watched->captured_unix_s, watched->skipped);
  }
  return line;
}

bool is_image_file(const fs::path& p) { return io::is_frame_file(p); }

std::vector<fs::path> image_files(const fs::path& dir) { return io::frame_files(dir); }

double unix_now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::size_t watch_folder(const fs::path& dir, const WatchOptions& options,
                         const std::function<bool(const WatchedFrame&)>& on_frame,
                         const std::function<bool()>& should_stop) {
  io::FrameWatch watch(dir, options);
  std::size_t frames = 0;
  while (!should_stop()) {
    const io::FrameScan scan = watch.scan();
    for (const io::ReadyFrame& f : scan.ready) {
      if (should_stop()) return frames;
      if (!on_frame(WatchedFrame{f.path, f.captured_unix_s, f.skipped})) watch.failed(f);
      ++frames;
    }
    if (scan.ready.empty()) {
      // Sleeps the poll interval, waking early when asked to stop.
      for (int waited = 0; waited < options.poll_ms && !should_stop(); waited += 10)
        std::this_thread::sleep_for(std::chrono::milliseconds(std::min(10, options.poll_ms - waited)));
    }
  }
  return frames;
}

}  // namespace rasr
