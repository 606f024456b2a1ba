#include "rasr/io/frame_watch.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <string>
#include <system_error>
#include <utility>

#include <sys/stat.h>

#include "rasr/error.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

namespace {

std::int64_t nanoseconds(const struct timespec& t) {
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(t.tv_nsec);
}

bool is_listed_frame(const fs::directory_entry& e, std::error_code& ec) {
  const std::string name = e.path().filename().string();
  return !name.empty() && name[0] != '.' && is_frame_file(e.path()) && e.is_regular_file(ec);
}

}  // namespace

bool stat_file(const fs::path& path, FileStamp& stamp) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;
  stamp.size = static_cast<std::uintmax_t>(st.st_size);
  stamp.mtime_ns = nanoseconds(st.st_mtim);
  stamp.ctime_ns = nanoseconds(st.st_ctim);
  return true;
}

bool is_frame_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* e : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm"})
    if (ext == e) return true;
  return false;
}

std::vector<fs::path> frame_files(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code entry_ec;
    if (is_listed_frame(*it, entry_ec)) out.push_back(it->path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

FrameWatch::FrameWatch(fs::path dir, FrameWatchOptions options) : dir_(std::move(dir)), options_(options) {
  if (options_.poll_ms < min_poll_ms || options_.poll_ms > max_poll_ms) {
    throw InvalidArgument(fmt::format("io::FrameWatch: poll_ms must be in [{}, {}] ms, got {}", min_poll_ms, max_poll_ms,
                                      options_.poll_ms));
  }
  const Clock::time_point now = Clock::now();
  for (const auto& f : list()) {
    Entry e;
    if (!stat_file(f, e.stamp)) continue;
    e.since = now;
    e.state = options_.existing ? State::waiting : State::taken;
    files_.emplace(f, e);
  }
  if (!options_.existing && options_.latest && !files_.empty()) mark_ = files_.rbegin()->first;
}

std::vector<fs::path> FrameWatch::list() const {
  struct stat st {};
  if (::stat(dir_.c_str(), &st) != 0) throw IoError(dir_, errno, "the watched folder is gone");
  if (!S_ISDIR(st.st_mode)) throw IoError(dir_, ENOTDIR, "the watched folder is gone");
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir_, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code entry_ec;  // an entry removed while listed is simply not there
    if (is_listed_frame(*it, entry_ec)) out.push_back(it->path());
  }
  if (ec) throw IoError(dir_, ec.value(), "cannot list the watched folder");
  std::sort(out.begin(), out.end());
  return out;
}

bool FrameWatch::complete(const Entry& e, Clock::time_point now) const {
  if (e.stamp.size == 0) return false;
  if (e.stamp.ctime_ns > e.stamp.mtime_ns) return true;  // renamed in (or its times set) after the last write
  return e.scans >= 2 && now - e.since >= std::chrono::milliseconds(2 * options_.poll_ms);
}

FrameScan FrameWatch::scan() {
  const Clock::time_point now = Clock::now();
  const std::vector<fs::path> names = list();
  // Rebuilt from the listing, so files that left the folder leave the state too.
  std::map<fs::path, Entry> next;
  for (const auto& f : names) {
    FileStamp stamp;
    if (!stat_file(f, stamp)) continue;
    const auto old = files_.find(f);
    Entry e;
    if (old == files_.end()) {
      e.stamp = stamp;
      e.since = now;
      // latest never goes back before the last frame taken.
      if (options_.latest && !mark_.empty() && f < mark_) e.state = State::taken;
    } else {
      e = old->second;
      if (e.stamp.same_data(stamp)) {
        ++e.scans;
      } else {
        e.since = now;
        e.scans = 0;
        if (e.state == State::failed) e.state = State::waiting;
      }
      e.stamp = stamp;
    }
    next.emplace(f, e);
  }
  files_.swap(next);

  FrameScan out;
  auto ready = [](const fs::path& f, const Entry& e, std::size_t skipped) {
    return ReadyFrame{f, 1e-9 * static_cast<double>(e.stamp.mtime_ns), skipped, e.stamp};
  };
  if (!options_.latest) {
    for (auto& [f, e] : files_) {
      if (e.state != State::waiting || !complete(e, now)) continue;
      e.state = State::taken;
      out.ready.push_back(ready(f, e, 0));
    }
    return out;
  }
  // The newest complete frame from the last one taken on (that one only when it failed and changed).
  const auto first = mark_.empty() ? files_.begin() : files_.lower_bound(mark_);
  auto pick = files_.end();
  for (auto it = first; it != files_.end(); ++it)
    if (it->second.state == State::waiting && complete(it->second, now)) pick = it;
  if (pick == files_.end()) return out;
  std::size_t skipped = 0;
  for (auto it = first; it != pick; ++it) {
    if (it->first != mark_) ++skipped;
    it->second.state = State::taken;
  }
  pick->second.state = State::taken;
  mark_ = pick->first;
  out.ready.push_back(ready(pick->first, pick->second, skipped));
  return out;
}

void FrameWatch::failed(const ReadyFrame& frame) {
  const auto it = files_.find(frame.path);
  if (it == files_.end()) return;  // gone already: nothing to retry
  it->second.state = State::failed;
  // Compared at the next scans: a change since the scan that took it counts as a change.
  it->second.stamp = frame.stamp;
}

}  // namespace rasr::io
