// rasr::formats::Tensor: a dense array over a shared buffer, its element access and conversions.
#include "rasr/formats/tensor.hpp"

#include <cstring>

#include <fmt/format.h>

#include "rasr/array.hpp"
#include "rasr/checked.hpp"
#include "rasr/error.hpp"

namespace rasr::formats {
namespace {

template <class T>
T load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

}  // namespace

// ---------------------------------------------------------------------------------- Tensor

Tensor::Tensor(DType dtype, std::vector<std::int64_t> shape,
               std::shared_ptr<const std::vector<unsigned char>> buffer, std::size_t byte_offset)
    : dtype_(dtype), shape_(std::move(shape)), buffer_(std::move(buffer)), offset_(byte_offset) {
  for (auto d : shape_) {
    if (d < 0) throw InvalidArgument("formats::Tensor: negative extent in " + shape_string());
  }
  if (!checked_array_bytes(shape_, dtype_size(dtype_)))
    throw InvalidArgument("formats::Tensor: " + std::string(dtype_name(dtype_)) + " " + shape_string() +
                          " has more bytes than fit in 64 bits");
  const std::size_t have = buffer_ ? buffer_->size() : 0;
  if (offset_ > have || have - offset_ < nbytes()) {
    throw InvalidArgument(fmt::format("formats::Tensor: {} {} needs {} bytes, buffer has {}",
                                      dtype_name(dtype_), shape_string(), nbytes(),
                                      have > offset_ ? have - offset_ : 0));
  }
}

Tensor Tensor::deferred(DType dtype, std::vector<std::int64_t> shape, std::string storage_key, std::size_t byte_offset) {
  if (storage_key.empty()) throw InvalidArgument("formats::Tensor::deferred: empty storage key");
  Tensor t;
  t.dtype_ = dtype;
  t.shape_ = std::move(shape);
  for (auto d : t.shape_) {
    if (d < 0) throw InvalidArgument("formats::Tensor: negative extent in " + t.shape_string());
  }
  if (!checked_array_bytes(t.shape_, dtype_size(dtype)))
    throw InvalidArgument("formats::Tensor: " + std::string(dtype_name(dtype)) + " " + t.shape_string() +
                          " has more bytes than fit in 64 bits");
  t.storage_key_ = std::move(storage_key);
  t.offset_ = byte_offset;
  return t;
}

void Tensor::require_bytes() const {
  if (is_deferred())
    throw InvalidArgument(fmt::format("formats::Tensor: the bytes of {} {} (storage record '{}') are still in the file",
                                      dtype_name(dtype_), shape_string(), storage_key_));
}

std::int64_t Tensor::numel() const {
  std::int64_t n = 1;
  for (auto d : shape_) n *= d;
  return n;
}

std::string Tensor::shape_string() const { return format_shape(shape_, ShapeNotation::list); }

double Tensor::element(std::int64_t i) const {
  require_bytes();
  const unsigned char* p = raw() + static_cast<std::size_t>(i) * dtype_size(dtype_);
  switch (dtype_) {
    case DType::float16: return half_to_float(load<std::uint16_t>(p));
    case DType::bfloat16: return bfloat16_to_float(load<std::uint16_t>(p));
    case DType::float32: return load<float>(p);
    case DType::float64: return load<double>(p);
    case DType::int8: return load<std::int8_t>(p);
    case DType::uint8: return load<std::uint8_t>(p);
    case DType::int16: return load<std::int16_t>(p);
    case DType::int32: return load<std::int32_t>(p);
    case DType::int64: return static_cast<double>(load<std::int64_t>(p));
    case DType::boolean: return *p ? 1.0 : 0.0;
  }
  return 0.0;
}

std::vector<float> Tensor::to_float32() const {
  require_bytes();
  const std::int64_t n = numel();
  std::vector<float> out(static_cast<std::size_t>(n));
  if (dtype_ == DType::float32) {
    if (n) std::memcpy(out.data(), raw(), nbytes());
    return out;
  }
  for (std::int64_t i = 0; i < n; ++i) out[i] = static_cast<float>(element(i));
  return out;
}

std::vector<double> Tensor::to_float64() const {
  const std::int64_t n = numel();
  std::vector<double> out(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) out[i] = element(i);
  return out;
}

#define RASR_TENSOR_DATA(T, D)                                                              \
  template <>                                                                               \
  const T* Tensor::data<T>() const {                                                        \
    if (dtype_ != DType::D) {                                                               \
      throw InvalidArgument(fmt::format("formats::Tensor: requested " #D " data of a {} tensor", \
                                        dtype_name(dtype_)));                               \
    }                                                                                       \
    require_bytes();                                                                        \
    return reinterpret_cast<const T*>(raw());                                               \
  }
RASR_TENSOR_DATA(float, float32)
RASR_TENSOR_DATA(double, float64)
RASR_TENSOR_DATA(std::int64_t, int64)
RASR_TENSOR_DATA(std::int32_t, int32)
RASR_TENSOR_DATA(std::uint8_t, uint8)
RASR_TENSOR_DATA(std::int8_t, int8)
RASR_TENSOR_DATA(std::int16_t, int16)
#undef RASR_TENSOR_DATA

namespace {
template <class T>
struct DTypeOf;
template <> struct DTypeOf<float> { static constexpr DType value = DType::float32; };
template <> struct DTypeOf<double> { static constexpr DType value = DType::float64; };
template <> struct DTypeOf<std::int64_t> { static constexpr DType value = DType::int64; };
template <> struct DTypeOf<std::int32_t> { static constexpr DType value = DType::int32; };
template <> struct DTypeOf<std::int16_t> { static constexpr DType value = DType::int16; };
template <> struct DTypeOf<std::int8_t> { static constexpr DType value = DType::int8; };
template <> struct DTypeOf<std::uint8_t> { static constexpr DType value = DType::uint8; };
}  // namespace

template <class T>
Tensor Tensor::from_values(std::vector<std::int64_t> shape, const std::vector<T>& values) {
  for (std::int64_t d : shape) {
    if (d < 0) throw InvalidArgument("formats::Tensor: negative extent in " + format_shape(shape, ShapeNotation::list));
  }
  const auto n = checked_element_count(shape);
  if (!n || *n != static_cast<std::int64_t>(values.size())) {
    throw InvalidArgument(fmt::format("formats::Tensor: {} values do not fill shape {}", values.size(),
                                      format_shape(shape, ShapeNotation::list)));
  }
  auto bytes = std::make_shared<std::vector<unsigned char>>(values.size() * sizeof(T));
  if (!values.empty()) std::memcpy(bytes->data(), values.data(), bytes->size());
  return Tensor(DTypeOf<T>::value, std::move(shape), std::move(bytes), 0);
}

template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<float>&);
template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<double>&);
template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<std::int64_t>&);
template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<std::int32_t>&);
template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<std::int16_t>&);
template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<std::int8_t>&);
template Tensor Tensor::from_values(std::vector<std::int64_t>, const std::vector<std::uint8_t>&);

}  // namespace rasr::formats
