// rasr/io/frame_watch.hpp: which frames of a watched folder are complete and due, scan by scan,
// without a model: flags, the two-poll hold, frames renamed in, paused writers, failed frames
// retried once they change, latest's skips, files and folders that vanish.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "file_helpers.hpp"
#include "rasr/error.hpp"
#include "rasr/io/frame_watch.hpp"

namespace fs = std::filesystem;
using rasr::io::FrameWatch;
using rasr::io::FrameWatchOptions;

namespace {

constexpr int kPoll = rasr::io::min_poll_ms;

struct Folder : rasr_test::ScratchFolder {
  explicit Folder(const std::string& name) : ScratchFolder("io_frame_watch_" + name) {}
};

// Writes in place, as a writer without a temporary name does.
void write(const fs::path& p, const std::string& bytes, std::ios::openmode mode = std::ios::trunc) {
  std::ofstream(p, std::ios::binary | std::ios::out | mode) << bytes;
}

void pause_one_poll() { std::this_thread::sleep_for(std::chrono::milliseconds(kPoll + 2)); }

std::vector<fs::path> names(const rasr::io::FrameScan& s) {
  std::vector<fs::path> out;
  for (const auto& f : s.ready) out.push_back(f.path.filename());
  return out;
}

// Scans until something is due (at most `scans` times, a poll apart).
rasr::io::FrameScan next_scan(FrameWatch& w, int scans = 10) {
  for (int i = 0; i < scans; ++i) {
    auto s = w.scan();
    if (!s.ready.empty()) return s;
    pause_one_poll();
  }
  return {};
}
std::vector<fs::path> next_ready(FrameWatch& w, int scans = 10) { return names(next_scan(w, scans)); }

FrameWatchOptions options(bool existing, bool latest) {
  FrameWatchOptions o;
  o.existing = existing;
  o.latest = latest;
  o.poll_ms = kPoll;
  return o;
}

}  // namespace

TEST_CASE("FrameWatch refuses a poll interval that would spin or stall, and a folder that is not one") {
  Folder f("flags");
  for (int ms : {0, -1, rasr::io::min_poll_ms - 1, rasr::io::max_poll_ms + 1}) {
    FrameWatchOptions o;
    o.poll_ms = ms;
    try {
      FrameWatch(f.path, o);
      FAIL("poll_ms " << ms << " accepted");
    } catch (const rasr::Error& e) {
      CHECK(e.kind() == rasr::ErrorKind::invalid_argument);
      CHECK_THAT(e.what(), Catch::Contains("io::FrameWatch: poll_ms must be in [10, 3600000] ms, got " + std::to_string(ms)));
    }
  }
  CHECK_NOTHROW(FrameWatch(f.path, options(false, false)));
  try {
    FrameWatch(f.path / "missing", options(false, false));
    FAIL("a missing folder accepted");
  } catch (const rasr::IoError& e) {
    CHECK(e.error_number() == ENOENT);
    CHECK(e.path() == f.path / "missing");
  }
  write(f.path / "file.png", "x");
  try {
    FrameWatch(f.path / "file.png", options(false, false));
    FAIL("a file accepted as the folder");
  } catch (const rasr::IoError& e) {
    CHECK(e.error_number() == ENOTDIR);
  }
}

TEST_CASE("FrameWatch: a frame written in place is due once its size and mtime held for two polls") {
  Folder f("hold");
  write(f.path / "old.png", "there at the start");
  FrameWatch w(f.path, options(false, false));
  write(f.path / "a.png", "first half");
  CHECK(w.scan().ready.empty());  // first seen
  pause_one_poll();
  CHECK(w.scan().ready.empty());  // held one poll
  // The writer resumes before the second poll ends: the hold starts again, at the new size.
  write(f.path / "a.png", " and the rest", std::ios::app);
  pause_one_poll();
  CHECK(w.scan().ready.empty());
  pause_one_poll();
  CHECK(w.scan().ready.empty());
  pause_one_poll();
  const auto s = w.scan();
  REQUIRE(names(s) == std::vector<fs::path>{"a.png"});  // old.png was there before
  CHECK(s.ready[0].stamp.size == std::string("first half and the rest").size());
  {
    rasr::io::FileStamp now;
    REQUIRE(rasr::io::stat_file(f.path / "a.png", now));
    CHECK(s.ready[0].captured_unix_s == Approx(1e-9 * static_cast<double>(now.mtime_ns)).margin(1e-6));
    const double unix_now =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    CHECK(s.ready[0].captured_unix_s <= unix_now + 1.0);
    CHECK(s.ready[0].captured_unix_s >= unix_now - 60.0);
  }
  // Taken once: later scans do not offer it again.
  for (int i = 0; i < 4; ++i) {
    pause_one_poll();
    CHECK(w.scan().ready.empty());
  }
}

TEST_CASE("FrameWatch: scans a poll apart count, scans in a burst do not shorten the hold") {
  Folder f("burst");
  FrameWatchOptions o = options(false, false);
  o.poll_ms = 200;
  FrameWatch w(f.path, o);
  write(f.path / "a.png", "frame");
  for (int i = 0; i < 20; ++i) CHECK(w.scan().ready.empty());  // far less than 2 x 200 ms apart

  // Nor does one long gap count as two polls: three scans it takes.
  FrameWatch quick(f.path, options(false, false));
  write(f.path / "b.png", "frame");
  CHECK(quick.scan().ready.empty());
  std::this_thread::sleep_for(std::chrono::milliseconds(6 * kPoll));
  CHECK(quick.scan().ready.empty());
  CHECK(names(quick.scan()) == std::vector<fs::path>{"b.png"});
}

TEST_CASE("FrameWatch: a frame renamed in is due at the first scan; empty files and dot-files never") {
  Folder f("rename");
  FrameWatch w(f.path, options(false, false));
  write(f.path / ".incoming.png", "whole frame");
  write(f.path / "empty.png", "");
  std::this_thread::sleep_for(std::chrono::milliseconds(30));  // the rename's ctime after the last write
  fs::rename(f.path / ".incoming.png", f.path / "b.png");
  rasr::io::FileStamp st;
  REQUIRE(rasr::io::stat_file(f.path / "b.png", st));
  REQUIRE(st.ctime_ns > st.mtime_ns);
  CHECK(names(w.scan()) == std::vector<fs::path>{"b.png"});
  for (int i = 0; i < 5; ++i) {
    pause_one_poll();
    CHECK(w.scan().ready.empty());  // the empty file is not a frame, however long it holds
  }
}

TEST_CASE("FrameWatch: existing files run first, in name order, once complete") {
  Folder f("existing");
  for (const char* n : {"c.png", "a.png", "b.jpg", "notes.txt", ".hidden.png"}) write(f.path / n, "frame");
  FrameWatch w(f.path, options(true, false));
  CHECK(next_ready(w) == std::vector<fs::path>{"a.png", "b.jpg", "c.png"});
}

TEST_CASE("FrameWatch: a failed frame is offered again once it changes, not before") {
  Folder f("retry");
  FrameWatch w(f.path, options(false, false));
  write(f.path / "a.png", "half");
  const auto s = next_scan(w);
  REQUIRE(names(s) == std::vector<fs::path>{"a.png"});
  w.failed(s.ready[0]);  // it did not decode
  for (int i = 0; i < 5; ++i) {
    pause_one_poll();
    CHECK(w.scan().ready.empty());  // unchanged: the same failure again would be pointless
  }
  write(f.path / "a.png", " and now whole", std::ios::app);
  const auto again = next_ready(w);
  CHECK(again == std::vector<fs::path>{"a.png"});
  // Taken successfully this time: done.
  for (int i = 0; i < 3; ++i) {
    pause_one_poll();
    CHECK(w.scan().ready.empty());
  }
}

TEST_CASE("FrameWatch latest: the newest complete frame, the older ones skipped and counted") {
  Folder f("latest");
  write(f.path / "f0000.png", "there before");
  FrameWatch w(f.path, options(false, true));
  for (const char* n : {"f0001.png", "f0002.png", "f0003.png"}) write(f.path / n, "frame");
  auto s = next_scan(w);
  REQUIRE(names(s) == std::vector<fs::path>{"f0003.png"});
  CHECK(s.ready[0].skipped == 2);  // f0001 and f0002
  write(f.path / "f0004.png", "frame");
  write(f.path / "f0005.png", "frame");
  write(f.path / "f0000b.png", "sorts before the last frame taken: never taken");
  s = next_scan(w);
  REQUIRE(names(s) == std::vector<fs::path>{"f0005.png"});
  CHECK(s.ready[0].skipped == 1);  // f0004
  CHECK(next_ready(w, 5).empty());

  // The newest failed: retried once it changes, unless a newer frame came in the meantime.
  w.failed(s.ready[0]);
  CHECK(next_ready(w, 4).empty());
  write(f.path / "f0005.png", " rewritten", std::ios::app);
  s = next_scan(w);
  REQUIRE(names(s) == std::vector<fs::path>{"f0005.png"});
  CHECK(s.ready[0].skipped == 0);
  w.failed(s.ready[0]);
  write(f.path / "f0005.png", " again", std::ios::app);
  write(f.path / "f0006.png", "newer");
  const auto newer = next_ready(w);
  CHECK(newer == std::vector<fs::path>{"f0006.png"});
  CHECK(next_ready(w, 4).empty());

  // existing: what is there counts too; the newest is taken, the rest skipped.
  FrameWatch all(f.path, options(true, true));
  s = next_scan(all);
  REQUIRE(names(s) == std::vector<fs::path>{"f0006.png"});
  CHECK(s.ready[0].skipped == 7);
}

TEST_CASE("FrameWatch forgets files that left the folder, and a folder that vanished ends the watch") {
  Folder f("vanish");
  FrameWatch w(f.path, options(false, false));
  for (int i = 0; i < 50; ++i) write(f.path / ("f" + std::to_string(100 + i) + ".png"), "frame");
  w.scan();
  CHECK(w.tracked() == 50);
  for (int i = 0; i < 50; ++i) fs::remove(f.path / ("f" + std::to_string(100 + i) + ".png"));
  CHECK(w.scan().ready.empty());
  CHECK(w.tracked() == 0);

  fs::remove_all(f.path);
  try {
    w.scan();
    FAIL("a vanished folder was scanned");
  } catch (const rasr::IoError& e) {
    CHECK(e.error_number() == ENOENT);
    CHECK_THAT(e.what(), Catch::StartsWith(f.path.string() + ": the watched folder is gone"));
  }
  write(f.path, "a file where the folder was");
  CHECK_THROWS_AS(w.scan(), rasr::IoError);
}
