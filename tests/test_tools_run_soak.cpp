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
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "file_helpers.hpp"
#include "build_paths.hpp"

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

// Whole lines from a pipe by read(2), so that a test can also take, without blocking, what
// is already in the pipe (drain) while the writer is stopped.
class LineReader {
 public:
  explicit LineReader(int fd) : fd_(fd) {}

  // The next whole line, newline included; false at end of input. A last line without its
  // newline is returned as it is.
  bool next(std::string& line) {
    for (;;) {
      if (take_line(line)) return true;
      char buf[1 << 14];
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        if (pending_.empty()) return false;
        line.swap(pending_);
        pending_.clear();
        return true;
      }
      pending_.append(buf, static_cast<std::size_t>(n));
    }
  }

  // Every whole line already written to the pipe, without waiting for more.
  std::vector<std::string> drain() {
    const int flags = ::fcntl(fd_, F_GETFL);
    ::fcntl(fd_, F_SETFL, flags | O_NONBLOCK);
    char buf[1 << 14];
    for (;;) {
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      pending_.append(buf, static_cast<std::size_t>(n));
    }
    ::fcntl(fd_, F_SETFL, flags);
    std::vector<std::string> out;
    std::string line;
    while (take_line(line)) out.push_back(line);
    return out;
  }

  // Part of a line was written and the rest not yet.
  bool has_partial() const { return !pending_.empty(); }

 private:
  bool take_line(std::string& line) {
    const std::size_t nl = pending_.find('\n');
    if (nl == std::string::npos) return false;
    line.assign(pending_, 0, nl + 1);
    pending_.erase(0, nl + 1);
    return true;
  }

  int fd_;
  std::string pending_;
};

// Starts `args` (args[0] the program) with its stdout on a pipe, and its stderr in `err` when
// given; returns the child's pid and the pipe's read end.
std::pair<pid_t, int> spawn_reading_stdout(std::vector<std::string>& args, const fs::path& err = {}) {
  int pipe_fd[2];
  REQUIRE(::pipe(pipe_fd) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::dup2(pipe_fd[1], 1);
    if (!err.empty()) ::dup2(::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644), 2);
    ::close(pipe_fd[0]);
    ::close(pipe_fd[1]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(pipe_fd[1]);
  return {pid, pipe_fd[0]};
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

  const auto [pid, out_fd] = spawn_reading_stdout(args);
  LineReader reader{out_fd};

  std::vector<std::string> lines;
  long rss_warm = 0, rss_end = 0;
  std::size_t fds_warm = SIZE_MAX, fds_end = SIZE_MAX;
  constexpr std::size_t kFdSamples = 20;
  std::string fds_warm_text, fds_end_text;
  std::size_t frame_fds_max = 0;
  std::chrono::steady_clock::time_point interrupted;
  std::size_t lines_at_interrupt = 0;
  bool signalled = false;
  std::string line;
  while (reader.next(line)) {
    lines.push_back(line);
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
    if (lines.size() == kFrames && !signalled) {
      rss_end = resident_kib(pid);
      fds_end_text = fd_targets(pid);
      // The writer runs ahead of this reader: lines it wrote before the signal may still wait in
      // the pipe. Stop it, take what it already wrote, then interrupt it and let it go on: what
      // comes after that is what it wrote after SIGINT.
      signalled = true;
      REQUIRE(::kill(pid, SIGSTOP) == 0);
      int stop_status = 0;
      REQUIRE(::waitpid(pid, &stop_status, WUNTRACED) == pid);
      REQUIRE(WIFSTOPPED(stop_status));
      for (std::string& pending : reader.drain()) lines.push_back(std::move(pending));
      lines_at_interrupt = lines.size() + (reader.has_partial() ? 1 : 0);
      interrupted = std::chrono::steady_clock::now();
      REQUIRE(::kill(pid, SIGINT) == 0);
      REQUIRE(::kill(pid, SIGCONT) == 0);
    }
  }
  ::close(out_fd);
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

TEST_CASE("rasr-run --watch: its flags are checked, a folder that goes ends the run with an error") {
  const std::string run = std::string(RASR_BIN_DIR) + "/rasr-run";
  const fs::path dir = rasr_test::scratch_dir("run_watch_flags");
  const fs::path frames = dir / "frames", err = dir / "stderr.txt";
  fs::remove_all(frames);
  fs::create_directories(frames);
  const std::string goal = (kData / "mast3r" / "image_b.png").string();
  auto status_of = [&](const std::string& flags) {
    const int rc = std::system((run + " --goal " + goal + " " + flags + " 2> " + err.string()).c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  // A poll interval that would spin a core, and watch flags without --watch: usage errors.
  CHECK(status_of("--watch " + frames.string() + " --poll-ms 0") == 2);
  CHECK_THAT(rasr_test::read(err), Catch::Contains("--poll-ms: Value 0 not in range 10 to 3600000"));
  CHECK(status_of("--current " + goal + " --latest") == 2);
  CHECK_THAT(rasr_test::read(err), Catch::Contains("--latest requires --watch"));

  // A frame runs (--existing: it may be there before the watch starts); then the folder is
  // removed: the run ends, exit 1, naming it.
  std::vector<std::string> args = {run, "--goal", goal, "--watch", frames.string(), "--existing", "--poll-ms", "20", "--image-size",
                                   "32", "--threads", "1", "--backbone", (kData / "mast3r" / "model.pth").string(),
                                   "--heads"};
  for (const char* h : {"hierarchical.pt", "specialist.pt", "bucket_hybrid.pt", "public_mlp.pt"})
    args.push_back((kData / "heads" / h).string());
  const auto [pid, out_fd] = spawn_reading_stdout(args, err);
  LineReader reader{out_fd};
  fs::copy_file(kData / "mast3r" / "image_a.png", frames / ".f0001.png.tmp");
  fs::rename(frames / ".f0001.png.tmp", frames / "f0001.png");
  std::string line;
  REQUIRE(reader.next(line));
  const auto j = nlohmann::json::parse(line);
  CHECK(j["current"] == (frames / "f0001.png").string());
  CHECK(j.contains("status"));
  CHECK(j["latency_s"].get<double>() < 600.0);
  fs::remove_all(frames);
  CHECK_FALSE(reader.next(line));  // the run ends by itself
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  ::close(out_fd);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 1);
  CHECK_THAT(rasr_test::read(err), Catch::Contains("rasr-run: error: " + frames.string() + ": the watched folder is gone"));
}
