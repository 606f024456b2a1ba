#include "rasr/io/ordered_table.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>

#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"

namespace rasr::io {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const std::string& what, const fs::path& path) {
  throw IoError(path, errno, what);
}

}  // namespace

OrderedTable::OrderedTable(TableWriter& table, bool resume) : table_(table) {
  pending_path_ = table.out_path();
  pending_path_ += ".pending";
  std::error_code ec;
  if (!resume) fs::remove(pending_path_, ec);
  if (resume && fs::exists(pending_path_, ec)) {
    // Index the whole lines; a torn last line (a crash mid-append) is cut off.
    formats::require_regular_file(pending_path_);
    std::ifstream in(pending_path_, std::ios::binary);
    if (!in) fail("cannot read", pending_path_);
    std::string line;
    std::uint64_t offset = 0;
    std::size_t number = 0;
    while (std::getline(in, line)) {
      if (in.eof()) break;
      ++number;
      std::size_t index = 0;
      const auto r = std::from_chars(line.data(), line.data() + line.size(), index);
      if (r.ec != std::errc() || r.ptr == line.data() + line.size() || *r.ptr != ',')
        throw InputError("cannot resume " + pending_path_.string() + ": line " + std::to_string(number) +
                         " has no manifest_index");
      if (!table_.has(index)) pending_[index] = {offset, static_cast<std::uint32_t>(line.size() + 1)};
      offset += line.size() + 1;
    }
    in.close();
    fs::resize_file(pending_path_, offset, ec);
    if (ec) throw IoError(pending_path_, ec.value(), "cannot truncate");
    pending_size_ = offset;
  }
  fd_ = ::open(pending_path_.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) fail("cannot open", pending_path_);
}

OrderedTable::~OrderedTable() {
  if (fd_ >= 0) ::close(fd_);
}

bool OrderedTable::has(std::size_t manifest_index) const {
  return table_.has(manifest_index) || pending_.count(manifest_index);
}

void OrderedTable::expect(std::vector<std::size_t> order) {
  order_ = std::move(order);
  next_ = 0;
  drain();
}

void OrderedTable::put(std::size_t manifest_index, std::string_view line) {
  if (has(manifest_index)) return;
  ++unsynced_;
  if (next_ < order_.size() && order_[next_] == manifest_index) {
    table_.add_line(line);
    ++next_;
    drain();
    return;
  }
  for (std::size_t done = 0; done < line.size();) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("cannot write", pending_path_);
    }
    done += static_cast<std::size_t>(n);
  }
  pending_[manifest_index] = {pending_size_, static_cast<std::uint32_t>(line.size())};
  pending_size_ += line.size();
}

std::string OrderedTable::read_pending(std::uint64_t offset, std::uint32_t length) const {
  std::string line(length, '\0');
  for (std::size_t done = 0; done < length;) {
    const ssize_t n = ::pread(fd_, line.data() + done, length - done, static_cast<off_t>(offset + done));
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      fail("cannot read", pending_path_);
    }
    done += static_cast<std::size_t>(n);
  }
  return line;
}

void OrderedTable::drain() {
  while (next_ < order_.size()) {
    const auto it = pending_.find(order_[next_]);
    if (it == pending_.end()) break;
    table_.add_line(read_pending(it->second.first, it->second.second));
    pending_.erase(it);  // now in the table (its copy in .pending is ignored on resume)
    ++next_;
  }
}

void OrderedTable::flush() {
  // The waiting rows first: every row is then on disk in one file or the other.
  if (::fsync(fd_) != 0) fail("cannot sync", pending_path_);
  table_.flush();
  unsynced_ = 0;
}

void OrderedTable::commit() {
  if (next_ != order_.size())
    throw Error("" + table_.out_path().string() + ": " + std::to_string(order_.size() - next_) +
                " rows were never computed");
  table_.commit();
  ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  fs::remove(pending_path_, ec);
}

}  // namespace rasr::io
