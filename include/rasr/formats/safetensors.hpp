#pragma once
// Hugging Face .safetensors files without LibTorch: an 8-byte little-endian header length, a
// JSON header {name: {dtype, shape, data_offsets}, "__metadata__": {...}}, then raw
// little-endian tensor bytes. The file is memory-mapped; tensors are views into it.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <xtensor/xarray.hpp>

#include "rasr/array.hpp"
#include "rasr/formats/dtype.hpp"

namespace rasr::formats {

// Element types are the formats' one vocabulary (dtype.hpp: DType::float32 is "F32");
// safetensors_dtype_name gives the header's spelling.

struct SafetensorsTensor {
  std::string name;
  DType dtype = DType::float32;
  std::vector<std::int64_t> shape;
  const std::byte* data = nullptr;  // valid while the SafetensorsFile lives
  std::size_t nbytes = 0;
  std::uint64_t file_offset = 0;    // of the first byte in the file (for reading without the map)

  std::int64_t element_count() const { return rasr::element_count(shape, "safetensors tensor '" + name + "'"); }
};

class SafetensorsFile {
 public:
  // Maps `path` and validates the header: JSON syntax, known dtypes, offsets inside the file and
  // consistent with shape x dtype. Throws rasr::InputError (cannot open) or rasr::FormatError
  // naming the file and, where it applies, the tensor.
  explicit SafetensorsFile(const std::filesystem::path& path);
  ~SafetensorsFile();
  SafetensorsFile(SafetensorsFile&&) noexcept;
  SafetensorsFile& operator=(SafetensorsFile&&) noexcept;

  const std::filesystem::path& path() const noexcept;
  // Tensor names in header order.
  const std::vector<std::string>& names() const noexcept;
  bool contains(const std::string& name) const noexcept;
  // Throws rasr::FormatError naming the file and the tensor when absent.
  const SafetensorsTensor& tensor(const std::string& name) const;
  // Elements converted to float32 (from F32, F64, F16 or BF16); other dtypes are a FormatError.
  xt::xarray<float> read_float(const std::string& name) const;
  // The same into `out`, which holds tensor(name).element_count() floats (e.g. a buffer of one's
  // own, or an xtensor container's data()): no intermediate copy.
  void read_float(const std::string& name, float* out) const;
  // The optional "__metadata__" string map.
  const std::map<std::string, std::string>& metadata() const noexcept;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// A tensor to write: bytes are little-endian, C order, shape x dtype in size.
struct SafetensorsEntry {
  std::string name;
  DType dtype = DType::float32;
  std::vector<std::int64_t> shape;
  std::vector<std::byte> bytes;
};

// Writes a .safetensors file atomically (temporary file + rename), tensors in the given order.
void write_safetensors(const std::filesystem::path& path, const std::vector<SafetensorsEntry>& tensors,
                       const std::map<std::string, std::string>& metadata = {});

}  // namespace rasr::formats
