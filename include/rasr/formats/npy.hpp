#pragma once
// NumPy .npy files (format versions 1-3): read and write float32, float64, int64 and bool arrays
// in C order. Fortran-ordered and big-endian files are converted on reading. Writes go through
// rasr::formats::AtomicFile, so a failed write never leaves a partial file.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/array.hpp"

namespace rasr::formats {

enum class NpyType { float32, float64, int32, int64, boolean, uint8 };

// "float32", "int64", ... for messages.
const char* npy_type_name(NpyType type) noexcept;

// A file's contents as stored: element type, shape, and the elements as little-endian C-order
// bytes.
struct NpyArray {
  NpyType type = NpyType::float32;
  std::vector<std::int64_t> shape;
  std::vector<std::byte> bytes;

  std::int64_t element_count() const { return Array<float>::element_count(shape); }
};

// Reads any supported .npy. Throws rasr::FormatError naming the file on a malformed or
// unsupported file (and saying what is wrong), rasr::InputError when it cannot be opened.
NpyArray read_npy(const std::filesystem::path& path);
// Parses .npy bytes held in memory; `name` is used in error messages.
NpyArray parse_npy(const std::byte* data, std::size_t size, const std::string& name);

// Typed readers. Floating-point files of either width convert to the requested one; the integer
// reader accepts int32 and int64. Any other stored type is a rasr::FormatError naming the file,
// the stored type and the requested one.
Array<float> read_npy_float(const std::filesystem::path& path);
Array<double> read_npy_double(const std::filesystem::path& path);
Array<std::int64_t> read_npy_int64(const std::filesystem::path& path);
// Booleans as 0/1 bytes.
Array<std::uint8_t> read_npy_bool(const std::filesystem::path& path);

// Serialises to .npy version 1.0 bytes (version 2.0 when the header would not fit).
std::string npy_bytes(const Array<float>& array);
std::string npy_bytes(const Array<double>& array);
std::string npy_bytes(const Array<std::int64_t>& array);
std::string npy_bytes_bool(const Array<std::uint8_t>& array);

// Writes atomically (temporary file + rename). Throws rasr::Error naming the file on failure.
void write_npy(const std::filesystem::path& path, const Array<float>& array);
void write_npy(const std::filesystem::path& path, const Array<double>& array);
void write_npy(const std::filesystem::path& path, const Array<std::int64_t>& array);
void write_npy_bool(const std::filesystem::path& path, const Array<std::uint8_t>& array);

}  // namespace rasr::formats
