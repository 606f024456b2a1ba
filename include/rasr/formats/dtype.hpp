#pragma once
// The one element-type vocabulary of the formats: torch tensors in checkpoints (value.hpp),
// safetensors and .npy files all speak rasr::formats::DType, with one table for its size and its
// spellings, and one conversion from each 16-bit float to float.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>

namespace rasr::formats {

enum class DType : std::uint8_t {
  float16,
  bfloat16,
  float32,
  float64,
  int8,
  uint8,
  int16,
  int32,
  int64,
  boolean
};

namespace detail {

struct DTypeInfo {
  DType dtype;
  std::size_t size;
  const char* name;         // rasr's and NumPy's name, for messages ("float32", "bool")
  const char* safetensors;  // the safetensors header's spelling ("F32")
  const char* npy;          // the little-endian .npy descr ("<f4"); nullptr: NumPy has none
};

// In the enum's order: dtype_info indexes it.
inline constexpr DTypeInfo kDTypes[] = {
    {DType::float16, 2, "float16", "F16", "<f2"},  {DType::bfloat16, 2, "bfloat16", "BF16", nullptr},
    {DType::float32, 4, "float32", "F32", "<f4"},  {DType::float64, 8, "float64", "F64", "<f8"},
    {DType::int8, 1, "int8", "I8", "|i1"},         {DType::uint8, 1, "uint8", "U8", "|u1"},
    {DType::int16, 2, "int16", "I16", "<i2"},      {DType::int32, 4, "int32", "I32", "<i4"},
    {DType::int64, 8, "int64", "I64", "<i8"},      {DType::boolean, 1, "bool", "BOOL", "|b1"},
};

constexpr const DTypeInfo& dtype_info(DType dtype) noexcept { return kDTypes[static_cast<std::size_t>(dtype)]; }

}  // namespace detail

constexpr std::size_t dtype_size(DType dtype) noexcept { return detail::dtype_info(dtype).size; }
// "float32", "int64", "bool", ...
constexpr const char* dtype_name(DType dtype) noexcept { return detail::dtype_info(dtype).name; }
// "F32", "BF16", ... as spelled in a safetensors header.
constexpr const char* safetensors_dtype_name(DType dtype) noexcept { return detail::dtype_info(dtype).safetensors; }

// The dtype a safetensors header spells `name`; false when there is none.
inline bool dtype_from_safetensors(std::string_view name, DType& out) noexcept {
  for (const auto& d : detail::kDTypes) {
    if (name == d.safetensors) {
      out = d.dtype;
      return true;
    }
  }
  return false;
}

// The little-endian NumPy descr of `dtype` ("<f4", "|b1"); nullptr for bfloat16, which NumPy lacks.
constexpr const char* npy_descr(DType dtype) noexcept { return detail::dtype_info(dtype).npy; }

// The dtype whose NumPy descr is exactly `descr` ("<f4"; a big-endian ">f4" is none); false when none.
inline bool dtype_from_npy_descr(std::string_view descr, DType& out) noexcept {
  for (const auto& d : detail::kDTypes) {
    if (d.npy && descr == d.npy) {
      out = d.dtype;
      return true;
    }
  }
  return false;
}

// IEEE binary16 to float, exactly (subnormals, infinities and NaN payloads kept).
inline float half_to_float(std::uint16_t h) noexcept {
  const std::uint32_t sign = (h & 0x8000u) << 16;
  std::uint32_t exponent = (h >> 10) & 0x1f, mantissa = h & 0x3ff, bits;
  if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;
    } else {  // subnormal: normalise
      exponent = 127 - 15 + 1;
      while (!(mantissa & 0x400)) {
        mantissa <<= 1;
        --exponent;
      }
      bits = sign | (exponent << 23) | ((mantissa & 0x3ff) << 13);
    }
  } else if (exponent == 31) {
    bits = sign | 0x7f800000u | (mantissa << 13);
  } else {
    bits = sign | ((exponent + 127 - 15) << 23) | (mantissa << 13);
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

// bfloat16 is the high half of a float.
inline float bfloat16_to_float(std::uint16_t b) noexcept {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

}  // namespace rasr::formats
