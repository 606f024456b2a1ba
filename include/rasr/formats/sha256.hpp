#pragma once
// SHA-256 (FIPS 180-4), streamed: what the release publishes for its frozen artifacts and its
// submission archive, and what a shard's identity records of its pair list.
//
//   rasr::formats::Sha256 h;  h.update(bytes);  std::string hex = h.hex();
//   std::string file_hex = rasr::formats::sha256_file("result.zip");
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace rasr::formats {

class Sha256 {
 public:
  Sha256();
  void update(const void* data, std::size_t size);
  void update(std::string_view bytes) { update(bytes.data(), bytes.size()); }
  // The digest as 64 lower-case hex digits; the object is finished (no more updates).
  std::string hex();

 private:
  void block(const std::uint8_t* p);
  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;
  std::uint64_t length_ = 0;  // bytes hashed
};

std::string sha256_hex(std::string_view bytes);

// Whether `text` is a digest as hex() writes it: 64 lower-case hex digits. What a file claims to
// be a SHA-256 is checked with this before it is compared to anything.
bool is_sha256_hex(std::string_view text) noexcept;

// Throws rasr::IoError naming the file when it cannot be opened or read, rasr::InputError when it
// is not a regular file (rasr/formats/input_file.hpp).
std::string sha256_file(const std::filesystem::path& path);

}  // namespace rasr::formats
