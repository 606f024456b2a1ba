#pragma once
// The names torch and numpy give element types in a pickle, one table each for the reader
// (pickle.cpp) and the writer (checkpoint_writer.cpp).
#include <cstddef>
#include <cstring>
#include <iterator>

#include "rasr/formats/value.hpp"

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
// numpy.dtype(<descr>); numpy has no bfloat16. "?" is numpy's other spelling of bool.
inline constexpr Name kNumpyDescrs[] = {
    {DType::float16, "f2"}, {DType::float32, "f4"}, {DType::float64, "f8"}, {DType::int8, "i1"},
    {DType::int16, "i2"},   {DType::int32, "i4"},   {DType::int64, "i8"},   {DType::uint8, "u1"},
    {DType::boolean, "b1"}, {DType::boolean, "?"}};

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

}  // namespace rasr::formats::pickle_names
