// Soak test of rasr-run --watch on the fixture model: 2,000 frames through the folder watch.
// After warm-up the resident memory grows by at most 5 MB and no file descriptor leaks; SIGINT
// ends the run within one frame, with every finished line written (stdout and --out agree).
// The frames are hard links of one picture, so the folder costs no disk; the network input is
// small (--image-size 32) to keep the run short on CI's two cores.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "file_helpers.hpp"
#include "test_paths.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kData = RASR_TEST_DATA;

long resident_kib(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  long value = -1;
  while (in >> key) {
    if (key == "VmRSS:") {
      in >> value;
      return value;
    }
    in.ignore(1 << 20, '\n');
  }
  return value;
}

// Open descriptors of pid, less those on the frames folder, which are counted in *on_frames:
// the frame being decoded is open for a moment (at most one may be), which is no leak.
std::size_t open_fds(pid_t pid, const fs::path& frames, std::size_t* on_frames) {
  std::size_t n = 0, frame_fds = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/proc/" + std::to_string(pid) + "/fd")) {
    const std::string target = fs::read_symlink(e.path(), ec).string();
    ++(target.rfind(frames.string(), 0) == 0 ? frame_fds : n);
  }
  *on_frames = std::max(*on_frames, frame_fds);
  return n;
}

// What each open descriptor is, for the failure message.
std::string fd_targets(pid_t pid) {
  std::string out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/proc/" + std::to_string(pid) + "/fd", ec))
    out += e.path().filename().string() + "->" + fs::read_symlink(e.path(), ec).string() + " ";
  return out;
}

}  // namespace

TEST_CASE("rasr-run --watch soak: 2,000 frames, bounded memory, no fd leak, clean SIGINT", "[soak]") {
  constexpr int kFrames = 2000, kExtra = 40, kWarmup = 200;
  const fs::path dir = rasr_test::scratch_dir("run_soak");
  const fs::path frames = dir / "frames", out = dir / "out.jsonl";
  fs::remove_all(frames);
  fs::create_directories(frames);
  // The frames are hard links to one copy inside the scratch folder: the test data may be on
  // another file system than the temporary folder (a bind-mounted /tmp, a tmpfs).
  const fs::path original = dir / "frame.png";
  fs::copy_file(kData / "mast3r" / "image_a.png", original, fs::copy_options::overwrite_existing);
  for (int i = 0; i < kFrames + kExtra; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "f%05d.png", i);
    fs::create_hard_link(original, frames / name);
  }
  const std::string model = (kData / "mast3r" / "model.pth").string();
  std::vector<std::string> args = {std::string(RASR_BIN_DIR) + "/rasr-run", "--goal", (kData / "mast3r" / "image_b.png").string(),
                                   "--watch", frames.string(), "--existing", "--poll-ms", "20", "--image-size", "32",
                                   "--threads", "1", "--backbone", model, "--out", out.string(), "--heads"};
  for (const char* h : {"hierarchical.pt", "specialist.pt", "bucket_hybrid.pt", "public_mlp.pt"})
    args.push_back((kData / "heads" / h).string());

  int pipe_fd[2];
  REQUIRE(::pipe(pipe_fd) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::dup2(pipe_fd[1], 1);
    ::close(pipe_fd[0]);
    ::close(pipe_fd[1]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(pipe_fd[1]);
  FILE* lines_in = ::fdopen(pipe_fd[0], "r");
  REQUIRE(lines_in != nullptr);

  std::vector<std::string> lines;
  long rss_warm = 0, rss_end = 0;
  std::size_t fds_warm = SIZE_MAX, fds_end = SIZE_MAX;
  constexpr std::size_t kFdSamples = 20;
  std::string fds_warm_text, fds_end_text;
  std::size_t frame_fds_max = 0;
  std::chrono::steady_clock::time_point interrupted;
  std::size_t lines_at_interrupt = 0;
  char buf[1 << 14];
  while (std::fgets(buf, sizeof buf, lines_in)) {
    lines.emplace_back(buf);
    // A frame in flight holds its image or a directory open for a moment: the fewest
    // descriptors over 20 frames is what stays open, and a leak raises that.
    if (lines.size() >= kWarmup - kFdSamples && lines.size() < kWarmup)
      fds_warm = std::min(fds_warm, open_fds(pid, frames, &frame_fds_max));
    if (lines.size() >= kFrames - kFdSamples && lines.size() < kFrames)
      fds_end = std::min(fds_end, open_fds(pid, frames, &frame_fds_max));
    if (lines.size() == kWarmup) {
      rss_warm = resident_kib(pid);
      fds_warm_text = fd_targets(pid);
    }
    if (lines.size() == kFrames) {
      rss_end = resident_kib(pid);
      fds_end_text = fd_targets(pid);
      lines_at_interrupt = lines.size();
      interrupted = std::chrono::steady_clock::now();
      ::kill(pid, SIGINT);
    }
  }
  std::fclose(lines_in);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  const double stop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - interrupted).count();

  REQUIRE(lines.size() >= static_cast<std::size_t>(kFrames));
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  // Within one frame: at most the frame in flight finished after the signal.
  CHECK(lines.size() - lines_at_interrupt <= 1);
  INFO("resident KiB after warm-up " << rss_warm << ", at frame " << kFrames << " " << rss_end << "; stopped in "
                                     << stop_seconds << " s");
  CHECK(rss_warm > 0);
  CHECK(rss_end - rss_warm <= 5 * 1024);
  CHECK(fds_warm < SIZE_MAX);
  INFO("descriptors after warm-up: " << fds_warm_text << "; at the end: " << fds_end_text);
  CHECK(fds_end == fds_warm);
  CHECK(frame_fds_max <= 1);
  // Every finished line is whole, on stdout and in --out alike.
  const std::string written = rasr_test::read(out);
  std::string printed;
  for (const auto& l : lines) printed += l;
  CHECK(written == printed);
  for (std::size_t i = 0; i < lines.size(); i += 97) {
    const auto j = nlohmann::json::parse(lines[i]);
    CHECK(j.at("status") != "same_view");
    CHECK(j.contains("captured_unix_s"));
  }
  CHECK(nlohmann::json::parse(lines.back()).contains("heading_deg"));
}
