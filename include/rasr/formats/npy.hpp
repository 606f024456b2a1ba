#pragma once
// NumPy .npy files (format versions 1-3) as xtensor arrays: read float32, float64, int32, int64,
// bool and uint8 files into xt::xarray containers, converting the element type where asked;
// Fortran-ordered and big-endian files are converted on reading, and every malformed or
// truncated file is an error naming it (xtensor's own xt::load_npy does none of this). Writing
// takes any xtensor expression: a row-major container or an xt::adapt of a buffer is written
// from its own elements, anything else is evaluated first. Writes go through
// rasr::formats::AtomicFile, so a failed write never leaves a partial file.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <type_traits>
#include <vector>

#include <xtensor/xarray.hpp>
#include <xtensor/xexpression.hpp>

#include "rasr/array.hpp"
#include "rasr/formats/dtype.hpp"

namespace rasr::formats {

// .npy element types are the formats' one vocabulary (dtype.hpp); every DType but bfloat16 has a
// NumPy descr.

// A file's contents as stored: element type, shape, and the elements as little-endian C-order
// bytes.
struct NpyArray {
  DType type = DType::float32;
  std::vector<std::int64_t> shape;
  std::vector<std::byte> bytes;

  std::int64_t element_count() const { return rasr::element_count(shape, ".npy array"); }
};

// Reads any supported .npy. Throws rasr::FormatError naming the file on a malformed or
// unsupported file (and saying what is wrong), rasr::InputError when it cannot be opened.
NpyArray read_npy(const std::filesystem::path& path);
// Parses .npy bytes held in memory; `name` is used in error messages.
NpyArray parse_npy(const std::byte* data, std::size_t size, const std::string& name);

// Typed readers. Floating-point files of either width convert to the requested one; the integer
// reader accepts int32 and int64. Any other stored type is a rasr::FormatError naming the file,
// the stored type and the requested one.
xt::xarray<float> read_npy_float(const std::filesystem::path& path);
xt::xarray<double> read_npy_double(const std::filesystem::path& path);
xt::xarray<std::int64_t> read_npy_int64(const std::filesystem::path& path);
// Booleans as 0/1 bytes.
xt::xarray<std::uint8_t> read_npy_bool(const std::filesystem::path& path);

// The .npy type of elements of type T (float, double, int32, int64, bool, uint8).
template <class T>
constexpr DType npy_type_of() {
  using U = std::remove_cv_t<T>;
  static_assert(std::is_same<U, float>::value || std::is_same<U, double>::value ||
                    std::is_same<U, std::int32_t>::value || std::is_same<U, std::int64_t>::value ||
                    std::is_same<U, bool>::value || std::is_same<U, std::uint8_t>::value,
                "rasr::formats::npy: float, double, int32, int64, bool or uint8 elements");
  if (std::is_same<U, float>::value) return DType::float32;
  if (std::is_same<U, double>::value) return DType::float64;
  if (std::is_same<U, std::int32_t>::value) return DType::int32;
  if (std::is_same<U, std::int64_t>::value) return DType::int64;
  if (std::is_same<U, bool>::value) return DType::boolean;
  return DType::uint8;
}

// .npy version 1.0 bytes (2.0 when the header would not fit) of `shape` C-order elements of
// `type` at `data`, written as they are (booleans must be 0 or 1).
std::string npy_bytes(DType type, const std::vector<std::size_t>& shape, const void* data);
// Writes those bytes atomically (temporary file + rename). Throws rasr::Error naming the file.
void write_npy(const std::filesystem::path& path, DType type, const std::vector<std::size_t>& shape,
               const void* data);

namespace detail {
// Calls f(type, shape, data) on the C-order elements of `expr`: its own when it is a row-major
// contiguous container or adaptor, else those of its evaluation.
template <class E, class F>
auto with_npy_elements(const xt::xexpression<E>& expr, F&& f) {
  const E& e = expr.derived_cast();
  using T = std::decay_t<typename E::value_type>;
  auto call = [&](const auto& c) {
    return f(npy_type_of<T>(), std::vector<std::size_t>(c.shape().begin(), c.shape().end()),
             static_cast<const void*>(c.data()));
  };
  if constexpr (xt::has_data_interface<E>::value) {
    if (is_contiguous_row_major(e)) return call(e);
  }
  const xt::xarray<T> evaluated = e;
  return call(evaluated);
}
}  // namespace detail

// The .npy bytes of an xtensor expression of float, double, int32, int64, bool or uint8.
template <class E>
std::string npy_bytes(const xt::xexpression<E>& array) {
  return detail::with_npy_elements(array, [](DType type, const std::vector<std::size_t>& shape, const void* data) {
    return npy_bytes(type, shape, data);
  });
}

// Writes an xtensor expression atomically, e.g. a container, or a buffer of one's own without
// copying it: write_npy(path, xt::adapt(pointer, size, xt::no_ownership(), shape)).
template <class E>
void write_npy(const std::filesystem::path& path, const xt::xexpression<E>& array) {
  detail::with_npy_elements(array, [&](DType type, const std::vector<std::size_t>& shape, const void* data) {
    write_npy(path, type, shape, data);
    return 0;
  });
}

// Writes any integer-valued expression as a bool .npy (non-zero is true).
template <class E>
void write_npy_bool(const std::filesystem::path& path, const xt::xexpression<E>& array) {
  write_npy(path, xt::cast<bool>(array.derived_cast()));
}

}  // namespace rasr::formats
