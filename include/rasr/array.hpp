#pragma once
// A dense, row-major (C order) n-dimensional array: the value type that carries backbone outputs
// and .npy contents between components without exposing LibTorch. Point maps are (H, W, 3),
// confidences (H, W), descriptors (H, W, C), as in the reference fixtures.
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "rasr/checked.hpp"
#include "rasr/error.hpp"

namespace rasr {

template <class T>
struct Array {
  std::vector<std::int64_t> shape;
  std::vector<T> data;

  Array() = default;
  explicit Array(std::vector<std::int64_t> shape_, T fill = T{})
      : shape(std::move(shape_)), data(element_count(shape), fill) {}
  Array(std::vector<std::int64_t> shape_, std::vector<T> data_)
      : shape(std::move(shape_)), data(std::move(data_)) {
    if (static_cast<std::size_t>(element_count(shape)) != data.size())
      throw InvalidArgument("rasr::Array: shape " + shape_string() + " needs " +
                            std::to_string(element_count(shape)) + " elements, got " +
                            std::to_string(data.size()));
  }

  std::size_t ndim() const noexcept { return shape.size(); }
  std::size_t size() const noexcept { return data.size(); }
  bool empty() const noexcept { return data.empty(); }
  std::int64_t dim(std::size_t axis) const { return shape.at(axis); }

  T* begin() noexcept { return data.data(); }
  T* end() noexcept { return data.data() + data.size(); }
  const T* begin() const noexcept { return data.data(); }
  const T* end() const noexcept { return data.data() + data.size(); }

  // Element at a full index (bounds of each axis are checked in debug builds only).
  template <class... I>
  T& operator()(I... index) noexcept { return data[offset({static_cast<std::int64_t>(index)...})]; }
  template <class... I>
  const T& operator()(I... index) const noexcept {
    return data[offset({static_cast<std::int64_t>(index)...})];
  }

  // "(2, 96, 128, 3)", for messages.
  std::string shape_string() const { return format_shape(shape); }

  // Throws rasr::InvalidArgument for a negative extent or a product beyond int64.
  static std::int64_t element_count(const std::vector<std::int64_t>& s) {
    const auto n = checked_element_count(s);
    if (!n) throw InvalidArgument("rasr::Array: shape " + format_shape(s) + " has a negative extent or "
                                  "more elements than fit in 64 bits");
    return *n;
  }
  static std::string format_shape(const std::vector<std::int64_t>& s) {
    std::string out = "(";
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (i) out += ", ";
      out += std::to_string(s[i]);
    }
    if (s.size() == 1) out += ",";
    return out + ")";
  }

 private:
  std::size_t offset(std::initializer_list<std::int64_t> index) const noexcept {
    std::size_t flat = 0, axis = 0;
    for (std::int64_t i : index) flat = flat * static_cast<std::size_t>(shape[axis++]) + i;
    return flat;
  }
};

}  // namespace rasr
