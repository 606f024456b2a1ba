// torch.save reader: the pickle VM alone, or (input starting with "PK") the whole zip archive.
#include <cstring>
#include <memory>
#include <string_view>
#include <vector>

#include "fuzz_common.hpp"
#include "rasr/formats/checkpoint.hpp"

namespace {

// Touches every array a load produced, so reading past a buffer shows up under ASan.
void consume(const rasr::formats::Value& root) {
  double sum = 0;
  for (const auto& [name, tensor] : rasr::formats::list_arrays(root)) {
    if (tensor->dtype() == rasr::formats::DType::boolean || tensor->numel() > (1 << 16)) continue;
    for (float v : tensor->to_float32()) sum += v;
  }
  (void)sum;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rasr::fuzz::expect_rasr_errors_only([&] {
    if (size >= 2 && data[0] == 'P' && data[1] == 'K') {
      consume(rasr::formats::load_torch_checkpoint(rasr::fuzz::scratch_file("fuzz.pt", data, size)));
      return;
    }
    // Storage records: 4 KiB of a fixed pattern for any key, enough for small tensors.
    auto storage = std::make_shared<std::vector<unsigned char>>(4096);
    for (std::size_t i = 0; i < storage->size(); ++i) (*storage)[i] = static_cast<unsigned char>(i * 37);
    const rasr::formats::StorageLoader loader = [&](const std::string&) {
      return std::shared_ptr<const std::vector<unsigned char>>(storage);
    };
    consume(rasr::formats::parse_torch_pickle(std::string_view(reinterpret_cast<const char*>(data), size), loader,
                                         "fuzz.pkl"));
  });
  return 0;
}
