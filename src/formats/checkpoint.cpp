// The torch.save zip container: finds data.pkl, checks the byte order, serves the storage records
// to the pickle VM (pickle.cpp).
#include "rasr/formats/checkpoint.hpp"

#include <unistd.h>
#include <zip.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <vector>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/formats/file_identity.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/parallel.hpp"

namespace rasr::formats {

namespace {

struct ZipCloser {
  void operator()(zip_t* z) const { zip_discard(z); }
};

std::string zip_error_text(int code) {
  zip_error_t err;
  zip_error_init_with_code(&err, code);
  std::string text = zip_error_strerror(&err);
  zip_error_fini(&err);
  return text;
}

class Archive {
 public:
  explicit Archive(const std::filesystem::path& path) : name_(path.string()) {
    require_regular_file(path, ErrorKind::format);  // libzip's open would block on a FIFO too
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw FormatError(name_ + ": cannot open checkpoint file");
    char magic[4] = {0, 0, 0, 0};
    probe.read(magic, 4);
    if (probe.gcount() < 4 || std::memcmp(magic, "PK\x03\x04", 4) != 0) {
      const bool legacy = probe.gcount() >= 2 && static_cast<unsigned char>(magic[0]) == 0x80;
      throw FormatError(name_ + ": not a torch.save zip archive (bad magic" +
                        std::string(legacy ? "; a legacy pre-1.6 torch.save pickle is not supported"
                                           : "") +
                        ")");
    }
    probe.close();
    // One open file for the whole read: libzip reads through a duplicate of its descriptor, and
    // fstat on it tells whether the file changed under us (check_unchanged).
    file_ = open_input_file(path, ErrorKind::format);
    identity_ = FileIdentity(file_, name_);
    const int fd = dup(fileno(file_));
    if (fd < 0) throw IoError(path, errno, "cannot duplicate the descriptor of");
    int code = 0;
    zip_t* z = zip_fdopen(fd, ZIP_CHECKCONS, &code);
    if (!z) {
      close(fd);
      throw FormatError(fmt::format("{}: cannot read zip archive: {} (truncated or corrupt?)",
                                    name_, zip_error_text(code)));
    }
    zip_.reset(z);
  }

  ~Archive() {
    zip_.reset();
    if (file_) std::fclose(file_);
  }
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;

  const std::string& name() const { return name_; }

  // A file truncated, extended or written to since it was opened: what was read may mix two
  // versions, so it is refused. (A file replaced by rename or deleted is still the one read.)
  void check_unchanged() const { identity_.require_unchanged(); }

  // Finds <prefix>data.pkl; torch writes one top-level folder named after the file stem.
  std::string find_pickle() {
    const zip_int64_t n = zip_get_num_entries(zip_.get(), 0);
    std::string found;
    for (zip_int64_t i = 0; i < n; ++i) {
      const char* entry = zip_get_name(zip_.get(), static_cast<zip_uint64_t>(i), 0);
      if (!entry) continue;
      std::string_view e(entry);
      if (e == "data.pkl" || (e.size() > 9 && e.substr(e.size() - 9) == "/data.pkl" &&
                              e.find('/') == e.size() - 9)) {
        if (!found.empty()) {
          throw FormatError(fmt::format("{}: two pickles in one archive ({} and {})", name_,
                                        found, e));
        }
        found = std::string(e);
      }
    }
    if (found.empty()) throw FormatError(name_ + ": zip archive has no data.pkl (not a torch.save file)");
    prefix_ = found.substr(0, found.size() - 8);
    return found;
  }

  const std::string& prefix() const { return prefix_; }

  bool has(const std::string& entry) {
    return zip_name_locate(zip_.get(), entry.c_str(), 0) >= 0;
  }

  std::shared_ptr<std::vector<unsigned char>> read(const std::string& entry) {
    const zip_stat_t st = stat(entry);
    auto buf = std::make_shared<std::vector<unsigned char>>(static_cast<std::size_t>(st.size));
    read_into(entry, st, 0, st.size, buf->data());
    return buf;
  }

  // `bytes` bytes from `offset` on of record `entry` into `out`. The whole record is
  // CRC-checked: a stored one (a checkpoint's tensors) here, over the threads this process may
  // use, since zlib's CRC on one core (about 1.4 GB/s) was a sixth of a released model's load;
  // a compressed one by libzip as it reaches the end.
  void read_into(const std::string& entry, const zip_stat_t& st, std::uint64_t offset, std::uint64_t bytes, void* out) {
    if (offset > st.size || st.size - offset < bytes)
      throw FormatError(fmt::format("{}: archive record '{}' holds {} bytes, {} are needed from byte {}", name_, entry,
                                    st.size, bytes, offset));
    const bool whole = offset == 0 && bytes == st.size;
    const bool stored = (st.valid & ZIP_STAT_COMP_METHOD) && st.comp_method == ZIP_CM_STORE;
    if (!whole || !stored || !(st.valid & ZIP_STAT_CRC) || bytes < 2) {
      read_part(entry, offset, bytes, whole, out);
      return;
    }
    // Two reads that each stop short of a whole-record read, so libzip skips its own CRC: the
    // first byte, and the rest from byte 1 on, which must end where the record does.
    auto* data = static_cast<unsigned char*>(out);
    read_part(entry, 0, 1, false, data);
    read_part(entry, 1, bytes - 1, true, data + 1);
    const std::uint32_t crc = parallel_crc32(data, bytes);
    if (crc != st.crc)
      throw FormatError(fmt::format("{}: cannot read archive record '{}': CRC error (stored {:08x}, read {:08x}; "
                                    "truncated or corrupt?)", name_, entry, st.crc, crc));
  }

  // zlib's CRC-32 of `bytes` bytes, in one chunk per thread, combined.
  static std::uint32_t parallel_crc32(const unsigned char* data, std::uint64_t bytes) {
    constexpr std::uint64_t kChunk = std::uint64_t(8) << 20;  // below it a thread costs more than it saves
    const std::size_t chunks =
        static_cast<std::size_t>(std::min<std::uint64_t>(rasr::thread_count(0), (bytes + kChunk - 1) / kChunk));
    if (chunks <= 1) return static_cast<std::uint32_t>(crc32_z(0, data, static_cast<z_size_t>(bytes)));
    const std::uint64_t step = (bytes + chunks - 1) / chunks;
    std::vector<uLong> part(chunks);
    rasr::parallel_for(chunks, static_cast<unsigned>(chunks), [&](std::size_t i, unsigned) {
      const std::uint64_t begin = i * step, end = std::min(bytes, begin + step);
      part[i] = crc32_z(0, data + begin, static_cast<z_size_t>(end - begin));
    });
    uLong crc = part[0];
    for (std::size_t i = 1; i < chunks; ++i) {
      const std::uint64_t begin = i * step, end = std::min(bytes, begin + step);
      crc = crc32_combine64(crc, part[i], static_cast<z_off64_t>(end - begin));
    }
    return static_cast<std::uint32_t>(crc);
  }

  // `bytes` bytes from `offset` on, through libzip. `to_end`: the record must end there; read
  // from byte 0, libzip then verifies the CRC (zip_fclose reports a mismatch).
  void read_part(const std::string& entry, std::uint64_t offset, std::uint64_t bytes, bool to_end, void* out) {
    zip_file_t* f = zip_fopen(zip_.get(), entry.c_str(), 0);
    if (!f) {
      throw FormatError(fmt::format("{}: cannot open archive record '{}': {}", name_, entry,
                                    zip_strerror(zip_.get())));
    }
    if (offset && zip_fseek(f, static_cast<zip_int64_t>(offset), SEEK_SET) != 0) {
      const std::string err = zip_file_strerror(f);
      zip_fclose(f);
      throw FormatError(fmt::format("{}: cannot seek in archive record '{}': {}", name_, entry, err));
    }
    zip_int64_t got = bytes ? zip_fread(f, out, bytes) : 0;
    unsigned char probe = 0;
    if (to_end && got >= 0 && static_cast<zip_uint64_t>(got) == bytes && zip_fread(f, &probe, 1) != 0) got = -1;
    std::string err = got < 0 ? zip_file_strerror(f) : "";
    const int close_rc = zip_fclose(f);
    if (got < 0 || static_cast<zip_uint64_t>(got) != bytes || (to_end && offset == 0 && close_rc != 0)) {
      if (err.empty()) err = close_rc != 0 ? zip_error_text(close_rc) : "short read";
      throw FormatError(fmt::format("{}: cannot read archive record '{}': {} (truncated or corrupt?)",
                                    name_, entry, err));
    }
  }

  zip_stat_t stat(const std::string& entry) {
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat(zip_.get(), entry.c_str(), 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE)) {
      throw FormatError(fmt::format("{}: missing archive record '{}'", name_, entry));
    }
    // Deflate expands at most ~1032:1; a record declaring more than that (or more than its
    // stored bytes when uncompressed) is corrupt or hostile, and must not claim the memory.
    if (st.valid & ZIP_STAT_COMP_SIZE) {
      const bool stored = (st.valid & ZIP_STAT_COMP_METHOD) && st.comp_method == ZIP_CM_STORE;
      if (stored ? st.size != st.comp_size : st.size / 1100 > st.comp_size + 4) {
        throw FormatError(fmt::format("{}: archive record '{}' declares {} bytes from {} compressed (corrupt?)",
                                      name_, entry, st.size, st.comp_size));
      }
    }
    return st;
  }

 private:
  std::string name_;
  std::string prefix_;
  std::FILE* file_ = nullptr;
  FileIdentity identity_;
  std::unique_ptr<zip_t, ZipCloser> zip_;
};

void check_byteorder(Archive& archive) {
  const std::string byteorder_entry = archive.prefix() + "byteorder";
  if (archive.has(byteorder_entry)) {
    auto order = archive.read(byteorder_entry);
    const std::string text(order->begin(), order->end());
    if (text != "little") {
      throw FormatError(fmt::format("{}: byteorder '{}' is not supported (little-endian only)",
                                    archive.name(), text));
    }
  }
}

}  // namespace

Value load_torch_checkpoint(const std::filesystem::path& path) {
  Archive archive(path);
  const std::string pickle_entry = archive.find_pickle();
  check_byteorder(archive);
  const auto pickle = archive.read(pickle_entry);
  std::map<std::string, std::shared_ptr<const std::vector<unsigned char>>> cache;
  StorageLoader storage = [&](const std::string& key) {
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
    const std::string entry = archive.prefix() + "data/" + key;
    if (!archive.has(entry)) {
      throw FormatError(fmt::format("{}: tensor storage record '{}' is missing", archive.name(), entry));
    }
    std::shared_ptr<const std::vector<unsigned char>> bytes = archive.read(entry);
    cache.emplace(key, bytes);
    return bytes;
  };
  return parse_torch_pickle(
      std::string_view(reinterpret_cast<const char*>(pickle->data()), pickle->size()), storage,
      archive.name());
}

struct TorchArchive::State {
  explicit State(const std::filesystem::path& path) : archive(path) {}
  Archive archive;
};

TorchArchive::TorchArchive(const std::filesystem::path& path) : state_(std::make_unique<State>(path)) {}
TorchArchive::~TorchArchive() = default;

const std::string& TorchArchive::name() const { return state_->archive.name(); }

void TorchArchive::check_unchanged() const { state_->archive.check_unchanged(); }

Value TorchArchive::index() {
  Archive& archive = state_->archive;
  const std::string pickle_entry = archive.find_pickle();
  check_byteorder(archive);
  const auto pickle = archive.read(pickle_entry);
  auto entry_of = [&](const std::string& key) {
    const std::string entry = archive.prefix() + "data/" + key;
    if (!archive.has(entry)) {
      throw FormatError(fmt::format("{}: tensor storage record '{}' is missing", archive.name(), entry));
    }
    return entry;
  };
  // Strided views are copied out of their storage at once (rare in model files): read here.
  StorageLoader storage = [&](const std::string& key) -> std::shared_ptr<const std::vector<unsigned char>> {
    return archive.read(entry_of(key));
  };
  StorageSizer sizes = [&](const std::string& key) -> std::uint64_t { return archive.stat(entry_of(key)).size; };
  return parse_torch_pickle(
      std::string_view(reinterpret_cast<const char*>(pickle->data()), pickle->size()), storage, archive.name(), sizes);
}

void TorchArchive::read(const Tensor& t, void* out) {
  if (!t.is_deferred()) {
    if (t.nbytes()) std::memcpy(out, t.raw(), t.nbytes());
    return;
  }
  Archive& archive = state_->archive;
  const std::string entry = archive.prefix() + "data/" + t.storage_key();
  archive.check_unchanged();
  archive.read_into(entry, archive.stat(entry), t.byte_offset(), t.nbytes(), out);
}

}  // namespace rasr::formats
