#pragma once
// A dense tensor of a model file (a torch.save checkpoint's tensor or NumPy array, a value of
// rasr::formats::Value), in C order over a shared byte buffer. Element types: dtype.hpp.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rasr/formats/dtype.hpp"

namespace rasr::formats {

// A dense array in C (row-major) order. Strides and storage offsets of the checkpoint are
// resolved when loading; contiguous tensors share the storage record's buffer (no copy).
class Tensor {
 public:
  Tensor() = default;
  // `bytes` must hold exactly numel(shape) * dtype_size(dtype) bytes from `byte_offset` on.
  Tensor(DType dtype, std::vector<std::int64_t> shape,
         std::shared_ptr<const std::vector<unsigned char>> buffer, std::size_t byte_offset = 0);
  // A copy of `values` (C order; float, double, int64, int32, uint8, int8 or int16): their count
  // must equal the product of `shape` (rasr::InvalidArgument otherwise).
  template <class T>
  static Tensor from_values(std::vector<std::int64_t> shape, const std::vector<T>& values);
  // A tensor whose bytes stay in its file (TorchArchive::index): byte_offset bytes into storage
  // record `storage_key`. Until read, raw() is null and element access throws rasr::InvalidArgument.
  static Tensor deferred(DType dtype, std::vector<std::int64_t> shape, std::string storage_key, std::size_t byte_offset);
  bool is_deferred() const { return !buffer_ && !storage_key_.empty(); }
  const std::string& storage_key() const { return storage_key_; }
  std::size_t byte_offset() const { return offset_; }

  DType dtype() const { return dtype_; }
  const std::vector<std::int64_t>& shape() const { return shape_; }
  std::size_t dim() const { return shape_.size(); }
  std::int64_t numel() const;
  std::size_t nbytes() const { return static_cast<std::size_t>(numel()) * dtype_size(dtype_); }
  const unsigned char* raw() const { return buffer_ ? buffer_->data() + offset_ : nullptr; }

  // Typed element pointer; throws rasr::InvalidArgument when T does not match dtype().
  template <class T>
  const T* data() const;

  // All elements converted to float / double (any numeric dtype; bool -> 0/1).
  std::vector<float> to_float32() const;
  std::vector<double> to_float64() const;
  // Element i (flat, C order) as double.
  double element(std::int64_t i) const;

  // "[256, 422]"
  std::string shape_string() const;

 private:
  DType dtype_ = DType::float32;
  std::vector<std::int64_t> shape_;
  std::shared_ptr<const std::vector<unsigned char>> buffer_;
  std::size_t offset_ = 0;
  std::string storage_key_;  // a deferred tensor's record
  void require_bytes() const;
};

}  // namespace rasr::formats
