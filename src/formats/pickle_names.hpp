#pragma once
// The names torch and numpy give element types in a pickle, for the reader (pickle.cpp) and the
// writer (checkpoint_writer.cpp): torch's storage classes here, numpy's descrs from dtype.hpp.
#include <cstddef>
#include <cstring>
#include <iterator>
#include <string>

#include "rasr/formats/dtype.hpp"

namespace rasr::formats::pickle_names {

struct Name {
  DType dtype;
  const char* name;
};

// torch.<X>Storage in a persistent id.
inline constexpr Name kStorages[] = {
    {DType::float32, "FloatStorage"}, {DType::float64, "DoubleStorage"},  {DType::float16, "HalfStorage"},
    {DType::bfloat16, "BFloat16Storage"}, {DType::int64, "LongStorage"}, {DType::int32, "IntStorage"},
    {DType::int16, "ShortStorage"},   {DType::int8, "CharStorage"},      {DType::uint8, "ByteStorage"},
    {DType::boolean, "BoolStorage"}};
template <std::size_t N>
bool dtype_of(const Name (&table)[N], const char* name, DType& out) {
  for (const Name& n : table) {
    if (std::strcmp(n.name, name) == 0) {
      out = n.dtype;
      return true;
    }
  }
  return false;
}

// The first name of `dtype`, or nullptr when the table has none.
template <std::size_t N>
const char* name_of(const Name (&table)[N], DType dtype) {
  for (const Name& n : table) {
    if (n.dtype == dtype) return n.name;
  }
  return nullptr;
}

// numpy.dtype(<descr>): NumPy's descr without its byte order ("f4"), dtype.hpp's .npy spelling;
// "?" is numpy's other spelling of bool, and numpy has no bfloat16.
inline bool numpy_dtype_of(const std::string& descr, DType& out) {
  if (descr == "?") {
    out = DType::boolean;
    return true;
  }
  for (const auto& d : detail::kDTypes) {
    if (d.npy && descr == d.npy + 1) {
      out = d.dtype;
      return true;
    }
  }
  return false;
}

// The descr numpy.dtype() takes for `dtype` ("f4"), or nullptr.
inline const char* numpy_name_of(DType dtype) {
  const char* descr = npy_descr(dtype);
  return descr ? descr + 1 : nullptr;
}

}  // namespace rasr::formats::pickle_names
