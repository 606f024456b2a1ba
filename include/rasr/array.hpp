#pragma once
// rasr's n-d arrays are xtensor's. Containers own their elements, row-major (C order), as NumPy
// stores them: xt::xtensor<T, N> where the rank is fixed (backbone outputs, images),
// xt::xarray<T> where a file decides it (.npy). A buffer that already exists is viewed in place
// with xt::adapt, never copied; const_view() is that adapt for read-only data. The rest of this
// header is what every component needs around them: shape text for messages and a checked
// pointer to contiguous elements.
#include <array>
#include <cstddef>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <xtensor/xadapt.hpp>
#include <xtensor/xarray.hpp>
#include <xtensor/xtensor.hpp>

#include "rasr/checked.hpp"
#include "rasr/error.hpp"

namespace rasr {

// How a shape is written: as NumPy prints an array's (tuple), or as PyTorch prints a tensor's
// and a checkpoint stores it (list).
enum class ShapeNotation { tuple, list };

// The one shape printer of messages: "(2, 96, 128, 3)", a 1-d shape "(5,)", as NumPy prints it;
// ShapeNotation::list: "[2, 96, 128, 3]", "[5]".
template <class Shape>
std::string format_shape(const Shape& shape, ShapeNotation notation = ShapeNotation::tuple) {
  const bool list = notation == ShapeNotation::list;
  std::string out = list ? "[" : "(";
  std::size_t i = 0;
  for (const auto extent : shape) {
    if (i++) out += ", ";
    out += std::to_string(extent);
  }
  if (i == 1 && !list) out += ",";
  return out + (list ? "]" : ")");
}

// The element count of a shape read from a file (int64 extents). Throws rasr::InvalidArgument,
// prefixed with `what`, for a negative extent or a product beyond int64.
inline std::int64_t element_count(const std::vector<std::int64_t>& shape, const std::string& what) {
  const auto n = checked_element_count(shape);
  if (!n)
    throw InvalidArgument(what + ": shape " + format_shape(shape) +
                          " has a negative extent or more elements than fit in 64 bits");
  return *n;
}

// A read-only view of contiguous row-major elements, owning nothing (xt::adapt, no_ownership).
// Copying the view copies the pointer; assigning to it would write the elements, so it does not
// compile (they are const).
template <class T, std::size_t N>
using ConstView = decltype(xt::adapt(std::declval<const T*>(), std::size_t{}, xt::no_ownership(),
                                     std::declval<std::array<std::size_t, N>>()));
// The same of a rank known only at run time.
template <class T>
using ConstArrayView = decltype(xt::adapt(std::declval<const T*>(), std::size_t{}, xt::no_ownership(),
                                          std::declval<std::vector<std::size_t>>()));

template <class Shape>
std::size_t shape_size(const Shape& shape) noexcept {
  std::size_t n = 1;
  for (const auto extent : shape) n *= static_cast<std::size_t>(extent);
  return n;
}

template <class T, std::size_t N>
ConstView<T, N> const_view(const T* data, const std::array<std::size_t, N>& shape) {
  // The pointer goes in as a prvalue: an lvalue would make the view hold a reference to it.
  return xt::adapt(static_cast<const T*>(data), shape_size(shape), xt::no_ownership(), shape);
}
template <class T>
ConstArrayView<T> const_view(const T* data, std::vector<std::size_t> shape) {
  const std::size_t n = shape_size(shape);
  return xt::adapt(static_cast<const T*>(data), n, xt::no_ownership(), std::move(shape));
}
// All of a container or adaptor `e` (contiguous_data), as a view of rank known at run time.
template <class E>
ConstArrayView<typename E::value_type> const_view(const E& e, const std::string& name);

// Whether the elements of an xtensor container or adaptor are contiguous in row-major order.
template <class E>
bool is_contiguous_row_major(const E& e) {
  static_assert(xt::has_data_interface<E>::value,
                "rasr: pass an xtensor container or adaptor (xt::xtensor, xt::xarray, xt::adapt)");
  if (e.data_offset() != 0) return false;
  std::size_t stride = 1;
  for (std::size_t axis = e.dimension(); axis-- > 0;) {
    const auto extent = static_cast<std::size_t>(e.shape()[axis]);
    // Strides of extent-1 axes do not matter (xtensor stores them as 0).
    if (extent != 1 && static_cast<std::size_t>(e.strides()[axis]) != stride) return false;
    stride *= extent;
  }
  return true;
}

// The elements of `e`, contiguous in row-major order. Throws rasr::InvalidArgument naming `name`
// for another layout (column-major, strided).
template <class E>
const typename E::value_type* contiguous_data(const E& e, const std::string& name) {
  if (!is_contiguous_row_major(e))
    throw InvalidArgument(name + ": the array must be contiguous and row-major (C order)");
  return e.data();
}

template <class E>
ConstArrayView<typename E::value_type> const_view(const E& e, const std::string& name) {
  return const_view(contiguous_data(e, name), std::vector<std::size_t>(e.shape().begin(), e.shape().end()));
}

}  // namespace rasr
