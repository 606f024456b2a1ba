// A camera node the way a ROS 2 stack would write it, without ROS: a driver thread delivers
// raw image messages (the fields of sensor_msgs/Image) at camera rate, the callback only keeps
// the newest one, and a worker thread navigates toward a fixed goal and publishes each command
// with its status. Frames that arrive while the worker is busy are dropped, as rasr-run
// --watch --latest does, so the commands never fall behind the camera. The node acts only on
// ok commands, lands when the navigator's arrival rule holds (Command::arrived), and holds for
// anything else: a degraded, failed or cancelled command. The driver's first frame is corrupt
// (its row step is shorter than a row): the navigator answers it with status failed, and the
// node goes on with the next frame. Each call has a deadline, so a stalled call cannot block it.
//
//   ros2_style_node BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE] [COMMANDS]
//
// In a real node: on_image() is the subscription callback, publish() a publisher of your
// command message, and the goal comes from a file or a topic.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/image_view.hpp"
#include "rasr/navigator/navigator.hpp"

namespace {

using Clock = std::chrono::steady_clock;

// The fields of sensor_msgs/Image that matter here.
struct ImageMsg {
  std::uint32_t height = 0, width = 0;
  std::string encoding;  // "rgb8", "bgr8", "rgba8", "bgra8", "mono8"
  std::uint32_t step = 0;  // bytes per row, may include padding
  std::vector<std::uint8_t> data;
  Clock::time_point stamp;
};

// A synthetic camera: a textured scene drifting sideways, rgb8 rows padded to 64 bytes.
ImageMsg render(int frame, int width = 320, int height = 240) {
  ImageMsg m;
  m.width = static_cast<std::uint32_t>(width);
  m.height = static_cast<std::uint32_t>(height);
  m.encoding = "rgb8";
  m.step = static_cast<std::uint32_t>((width * 3 + 63) / 64 * 64);
  m.data.assign(static_cast<std::size_t>(m.step) * m.height, 0);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int u = x + 3 * frame;
      std::uint8_t* p = m.data.data() + static_cast<std::size_t>(y) * m.step + static_cast<std::size_t>(x) * 3;
      p[0] = static_cast<std::uint8_t>((u * 7 + y * 3) & 0xFF);
      p[1] = static_cast<std::uint8_t>(((u / 8) ^ (y / 8)) * 40 & 0xFF);
      p[2] = static_cast<std::uint8_t>((u * y / 64) & 0xFF);
    }
  }
  m.stamp = Clock::now();
  return m;
}

// The message as the navigator's input: no copy, no colour conversion by hand.
rasr::ImageView view_of(const ImageMsg& m) {
  const auto format = rasr::parse_pixel_format(m.encoding);
  if (!format) throw rasr::InputError("unsupported image encoding '" + m.encoding + "'");
  return rasr::ImageView{m.data.data(), static_cast<int>(m.width), static_cast<int>(m.height),
                         static_cast<std::ptrdiff_t>(m.step), *format};
}

// The newest frame only: the callback overwrites, the worker takes.
class LatestFrame {
 public:
  void put(ImageMsg m) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (frame_) ++dropped_;
      frame_ = std::move(m);
    }
    ready_.notify_one();
  }
  // Waits for a frame; empty when stopped. `dropped` gets the frames overwritten since the last take.
  std::optional<ImageMsg> take(const std::atomic<bool>& stop, std::size_t& dropped) {
    std::unique_lock<std::mutex> lock(mutex_);
    ready_.wait(lock, [&] { return frame_.has_value() || stop.load(); });
    if (!frame_) return std::nullopt;
    std::optional<ImageMsg> out = std::move(frame_);
    frame_.reset();
    dropped = dropped_;
    dropped_ = 0;
    return out;
  }
  void wake() { ready_.notify_all(); }

 private:
  std::mutex mutex_;
  std::condition_variable ready_;
  std::optional<ImageMsg> frame_;
  std::size_t dropped_ = 0;
 public:
  // Waits until the worker took the frame put last (for the corrupt frame the node must see).
  void wait_taken(const std::atomic<bool>& stop) {
    while (!stop.load()) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!frame_) return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
};

// What the node does with a command: fly it only when ok, land on arrival, else hold position
// and wait for the next frame (degraded, failed, cancelled: the numbers are not to be trusted).
const char* action(const rasr::Command& cmd) {
  if (cmd.arrived) return "land";
  if (cmd.ok()) return "fly";
  return "hold";
}

void publish(int seq, const rasr::Command& cmd, std::size_t dropped, double latency_s) {
  std::string reasons;
  for (const auto& r : cmd.reasons) reasons += (reasons.empty() ? "" : ",") + r;
  std::printf("published %d: {\"heading_deg\": %.1f, \"distance_m\": %.1f, \"status\": \"%s\", \"reasons\": \"%s\", "
              "\"action\": \"%s\", \"spread_m\": %.3f, \"dropped\": %zu, \"latency_s\": %.3f}\n",
              seq, cmd.heading_deg, cmd.distance_m, rasr::status_name(cmd.status), reasons.c_str(), action(cmd),
              cmd.candidate_spread_m, dropped, latency_s);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::string_view(argv[1]) == "--help") {
    std::printf("usage: %s BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE] [COMMANDS]\nA camera node without ROS: raw buffers as rasr::ImageView, the newest frame kept, one\ncommand published per frame processed.\n", argv[0]);
    return 0;
  }
  if (argc < 6 || argc > 8) {
    std::fprintf(stderr, "usage: %s BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE] [COMMANDS]\n", argv[0]);
    return 2;
  }
  try {
    rasr::NavigatorConfig config;
    config.backbone = argv[1];
    config.heads = {argv[2], argv[3], argv[4], argv[5]};
    if (argc >= 7) config.image_size = std::atoi(argv[6]);
    const int commands = argc >= 8 ? std::atoi(argv[7]) : 5;
    config.threads = 0;  // this navigator's own threads: all cores, for its calls only
    rasr::Navigator nav(config);
    nav.set_goal(view_of(render(40)));  // the goal view, encoded once

    LatestFrame latest;
    std::atomic<bool> stop{false};
    std::exception_ptr failure;
    std::thread worker([&] {
      try {
        for (int seq = 1; seq <= commands; ++seq) {
          std::size_t dropped = 0;
          const std::optional<ImageMsg> msg = latest.take(stop, dropped);
          if (!msg) break;
          // The controller form: a bad frame is a failed command, not an exception; the deadline
          // bounds the call (status cancelled past it).
          rasr::CallOptions call;
          call.deadline = Clock::now() + std::chrono::seconds(60);
          const rasr::Command cmd = nav.navigate(view_of(*msg), call);
          publish(seq, cmd, dropped, std::chrono::duration<double>(Clock::now() - msg->stamp).count());
        }
      } catch (...) {
        failure = std::current_exception();
      }
      stop = true;
    });
    // A corrupt message first: rows claimed shorter than the pixels they hold.
    ImageMsg corrupt = render(0);
    corrupt.step = corrupt.width;
    latest.put(std::move(corrupt));
    latest.wait_taken(stop);
    // The camera driver: 30 frames per second, whatever the worker's pace.
    for (int frame = 0; !stop; ++frame) {
      latest.put(render(frame));
      std::this_thread::sleep_for(std::chrono::milliseconds(33));
    }
    latest.wake();
    worker.join();
    if (failure) std::rethrow_exception(failure);
  } catch (const std::exception& e) {  // rasr::Error: every library failure, with its context
    std::fprintf(stderr, "ros2_style_node: %s\n", e.what());
    return 1;
  }
  return 0;
}
