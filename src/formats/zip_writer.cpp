#include "rasr/formats/zip_writer.hpp"

#include <fmt/format.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <vector>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"

namespace rasr::formats {
namespace fs = std::filesystem;
namespace {

// The reference packager's ZipInfo: date_time (2026, 6, 13, 3, 9, 54) in MS-DOS form, zipfile's
// DEFAULT_VERSION 2.0 (ZIP64_VERSION 4.5 once a size needs zip64), create_system 3 (Unix),
// regular file rw-r--r--.
constexpr std::uint16_t kDosTime = (3 << 11) | (9 << 5) | (54 / 2);
constexpr std::uint16_t kDosDate = ((2026 - 1980) << 9) | (6 << 5) | 13;
constexpr std::uint8_t kVersion = 20, kZip64Version = 45, kUnix = 3;
constexpr std::uint32_t kExternalAttr = 0100644u << 16;
constexpr std::uint16_t kDeflated = 8;
constexpr std::size_t kLocalHeaderSize = 30, kCentralHeaderSize = 46, kZip64ExtraSize = 20;
constexpr std::size_t kOutChunk = std::size_t{1} << 18;

class Bytes {
 public:
  Bytes& u8(std::uint8_t v) { return put(v, 1); }
  Bytes& u16(std::uint16_t v) { return put(v, 2); }
  Bytes& u32(std::uint32_t v) { return put(v, 4); }
  Bytes& u64(std::uint64_t v) { return put(v, 8); }
  Bytes& text(std::string_view s) {
    data_.append(s.data(), s.size());
    return *this;
  }
  const std::string& str() const { return data_; }

 private:
  Bytes& put(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) data_.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
    return *this;
  }
  std::string data_;
};

// zipfile's zip64 extra field: header id 1, then the uncompressed and compressed sizes.
void zip64_extra(Bytes& out, std::uint64_t file_size, std::uint64_t compress_size) {
  out.u16(1).u16(16).u64(file_size).u64(compress_size);
}

}  // namespace

struct ZipEntryWriter::State {
  fs::path path;
  std::string name;
  std::uint64_t limit;
  AtomicFile file;
  z_stream stream{};
  bool stream_open = false;
  std::uint32_t crc = 0;
  std::uint64_t file_size = 0, compress_size = 0;
  std::vector<unsigned char> out = std::vector<unsigned char>(kOutChunk);

  State(fs::path p, std::string n, std::uint64_t l) : path(std::move(p)), name(std::move(n)), limit(l), file(path) {}

  [[noreturn]] void fail(const std::string& what) const { throw Error(fmt::format("{}: {}", path.string(), what)); }
  [[noreturn]] void fail_zlib(const std::string& call, int rc) const {
    throw DependencyError(fmt::format("{}: zlib ({}): status {}{}{}", path.string(), call, rc, stream.msg ? ": " : "",
                                      stream.msg ? stream.msg : ""));
  }
  [[noreturn]] void fail_io(const std::string& what) const { throw IoError(path, errno, what); }

  void put(const void* data, std::size_t size) { file.write(static_cast<const char*>(data), size); }

  // Runs deflate until it has consumed its input (Z_NO_FLUSH) or ended the stream (Z_FINISH).
  void deflate_all(int flush) {
    for (;;) {
      stream.next_out = out.data();
      stream.avail_out = static_cast<uInt>(out.size());
      const int rc = ::deflate(&stream, flush);
      if (rc == Z_STREAM_ERROR) fail_zlib("deflate", rc);
      const std::size_t produced = out.size() - stream.avail_out;
      put(out.data(), produced);
      compress_size += produced;
      if (flush == Z_FINISH ? rc == Z_STREAM_END : (stream.avail_in == 0 && stream.avail_out != 0)) return;
    }
  }

  // The local header as zipfile writes it once the sizes and CRC are known. zipfile chooses the
  // zip64 form up front from the size it is given: file_size * 1.05 > ZIP64_LIMIT (2 GiB - 1,
  // not 4 GiB), in double arithmetic, as the compressed size may come out larger. The header then
  // carries the zip64 extra, but its own size fields say 0xFFFFFFFF (and version 4.5) only when a
  // size really passes the limit: so does the reference's Python 3.10 (and Debian's 3.11.2);
  // CPython 3.11.4+ writes 0xFFFFFFFF whenever the extra is there, which differs only for texts
  // of 1.95 to 2 GiB. The 2.77 M-row test set (about 60 MB) needs no zip64 at all.
  bool local_zip64() const { return static_cast<double>(file_size) * 1.05 > static_cast<double>(limit); }
  bool sizes_need_zip64() const { return file_size > limit || compress_size > limit; }
  std::uint8_t version() const { return sizes_need_zip64() ? kZip64Version : kVersion; }

  std::string local_header() const {
    const bool large = sizes_need_zip64();
    Bytes h;
    h.u32(0x04034b50).u8(version()).u8(0).u16(0).u16(kDeflated).u16(kDosTime).u16(kDosDate).u32(crc);
    h.u32(large ? 0xFFFFFFFFu : static_cast<std::uint32_t>(compress_size));
    h.u32(large ? 0xFFFFFFFFu : static_cast<std::uint32_t>(file_size));
    h.u16(static_cast<std::uint16_t>(name.size())).u16(local_zip64() ? kZip64ExtraSize : 0).text(name);
    if (local_zip64()) zip64_extra(h, file_size, compress_size);
    return h.str();
  }

  // The central directory and end records; zipfile adds the zip64 end record and its locator
  // only when the directory's offset (or size) passes ZIP64_LIMIT.
  std::string directory(std::uint64_t start_dir) const {
    const bool large = sizes_need_zip64();
    Bytes d;
    d.u32(0x02014b50).u8(version()).u8(kUnix).u8(version()).u8(0).u16(0).u16(kDeflated).u16(kDosTime).u16(kDosDate);
    d.u32(crc).u32(large ? 0xFFFFFFFFu : static_cast<std::uint32_t>(compress_size));
    d.u32(large ? 0xFFFFFFFFu : static_cast<std::uint32_t>(file_size));
    d.u16(static_cast<std::uint16_t>(name.size())).u16(large ? kZip64ExtraSize : 0).u16(0).u16(0).u16(0);
    d.u32(kExternalAttr).u32(0).text(name);  // header offset 0: the entry opens the archive
    if (large) zip64_extra(d, file_size, compress_size);
    const std::uint64_t size = d.str().size();
    if (start_dir > limit || size > limit) {
      d.u32(0x06064b50).u64(44).u16(kZip64Version).u16(kZip64Version).u32(0).u32(0).u64(1).u64(1).u64(size).u64(start_dir);
      d.u32(0x07064b50).u32(0).u64(start_dir + size).u32(1);
    }
    d.u32(0x06054b50).u16(0).u16(0).u16(1).u16(1);
    d.u32(static_cast<std::uint32_t>(std::min<std::uint64_t>(size, 0xFFFFFFFFu)));
    d.u32(static_cast<std::uint32_t>(std::min<std::uint64_t>(start_dir, 0xFFFFFFFFu))).u16(0);
    return d.str();
  }

  // The deflated data went out right after a local header without the zip64 extra; when the
  // final size asks for it, move the data up by the extra's 20 bytes, last chunk first.
  void make_room_for_zip64_extra() {
    std::FILE* w = file.stream();
    if (std::fflush(w) != 0) fail_io("write failed");
    std::FILE* r = std::fopen(file.temporary().c_str(), "rb");
    if (!r) fail_io("cannot reopen " + file.temporary().string());
    const std::uint64_t begin = kLocalHeaderSize + name.size();
    std::vector<char> chunk(kOutChunk);
    bool ok = true;
    for (std::uint64_t end = begin + compress_size; ok && end > begin;) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(chunk.size(), end - begin));
      end -= n;
      ok = fseeko(r, static_cast<off_t>(end), SEEK_SET) == 0 && std::fread(chunk.data(), 1, n, r) == n &&
           fseeko(w, static_cast<off_t>(end + kZip64ExtraSize), SEEK_SET) == 0 &&
           std::fwrite(chunk.data(), 1, n, w) == n && std::fflush(w) == 0;
    }
    std::fclose(r);
    if (!ok) fail_io("cannot move the deflated data");
  }
};

ZipEntryWriter::ZipEntryWriter(fs::path zip_path, std::string entry_name, std::uint64_t zip64_limit)
    : state_(std::make_unique<State>(std::move(zip_path), std::move(entry_name), zip64_limit)) {
  State& s = *state_;
  if (s.name.empty() || s.name.size() > 0xFFFF) s.fail(fmt::format("bad entry name '{}'", s.name));
  // zipfile's compressor: zlib.compressobj(Z_DEFAULT_COMPRESSION, DEFLATED, -15), i.e. level 6,
  // raw deflate, memLevel 8, default strategy. Feeding it in pieces with Z_NO_FLUSH and ending
  // with Z_FINISH gives the bytes zipfile's single compress() + flush() gives.
  if (const int rc = deflateInit2(&s.stream, Z_DEFAULT_COMPRESSION, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY); rc != Z_OK) {
    s.fail_zlib("deflateInit2", rc);
  }
  s.stream_open = true;
  s.crc = static_cast<std::uint32_t>(crc32(0L, Z_NULL, 0));
  // A placeholder for the local header, rewritten by commit() with the CRC and sizes.
  const std::string placeholder(kLocalHeaderSize + s.name.size(), '\0');
  s.put(placeholder.data(), placeholder.size());
}

ZipEntryWriter::~ZipEntryWriter() {
  if (state_ && state_->stream_open) deflateEnd(&state_->stream);
}

void ZipEntryWriter::write(std::string_view bytes) {
  State& s = *state_;
  if (!s.stream_open) s.fail("write after commit");
  // zlib counts in uInt; feed very large buffers in pieces.
  constexpr std::size_t kPiece = std::size_t{1} << 30;
  while (!bytes.empty()) {
    const std::size_t n = std::min(bytes.size(), kPiece);
    const auto* data = reinterpret_cast<const Bytef*>(bytes.data());
    s.crc = static_cast<std::uint32_t>(crc32(s.crc, data, static_cast<uInt>(n)));
    s.stream.next_in = const_cast<Bytef*>(data);
    s.stream.avail_in = static_cast<uInt>(n);
    s.deflate_all(Z_NO_FLUSH);
    s.file_size += n;
    bytes.remove_prefix(n);
  }
}

void ZipEntryWriter::commit() {
  State& s = *state_;
  if (!s.stream_open) s.fail("committed twice");
  s.stream.next_in = nullptr;
  s.stream.avail_in = 0;
  s.deflate_all(Z_FINISH);
  deflateEnd(&s.stream);
  s.stream_open = false;
  // zipfile refuses sizes past ZIP64_LIMIT unless it chose zip64 up front.
  if (s.sizes_need_zip64() && !s.local_zip64()) s.fail("compressed size exceeds the zip64 limit");
  if (s.local_zip64()) s.make_room_for_zip64_extra();
  const std::string header = s.local_header();
  const std::uint64_t start_dir = header.size() + s.compress_size;
  std::FILE* w = s.file.stream();
  if (std::fflush(w) != 0 || fseeko(w, 0, SEEK_SET) != 0) s.fail_io("seek failed");
  s.put(header.data(), header.size());
  if (fseeko(w, static_cast<off_t>(start_dir), SEEK_SET) != 0) s.fail_io("seek failed");
  const std::string directory = s.directory(start_dir);
  s.put(directory.data(), directory.size());
  s.file.commit();
}

void write_single_file_zip(const fs::path& zip_path, const fs::path& file, const std::string& entry_name) {
  std::FILE* in = std::fopen(file.c_str(), "rb");
  if (!in) throw IoError(file, errno, "cannot read it into " + zip_path.string());
  try {
    ZipEntryWriter zip(zip_path, entry_name);
    std::vector<char> chunk(std::size_t{1} << 20);
    std::size_t n;
    while ((n = std::fread(chunk.data(), 1, chunk.size(), in)) > 0) zip.write(std::string_view(chunk.data(), n));
    if (std::ferror(in)) throw IoError(file, errno, "cannot read it into " + zip_path.string());
    zip.commit();
  } catch (...) {
    std::fclose(in);
    throw;
  }
  std::fclose(in);
}

}  // namespace rasr::formats
