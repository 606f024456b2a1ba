#pragma once
// Reading PyTorch `torch.save` checkpoints (zip archives: <prefix>/data.pkl + <prefix>/data/<n>)
// without Python or LibTorch. The pickle is run by a small, strict interpreter that knows only
// what model checkpoints contain: dict, OrderedDict, argparse.Namespace, list, tuple, str, bytes,
// int, float, bool, None, torch tensors and numpy arrays/scalars, each kept with its class (see
// rasr/formats/value.hpp). Anything else is a rasr::FormatError naming the opcode or global;
// nothing is ever executed.
//
//   const auto ckpt = rasr::formats::load_torch_checkpoint("head.pt");
//   const rasr::formats::Tensor& w = ckpt.at("model_state_dict").at("proj.weight").tensor();
//   std::vector<float> mean = ckpt.at("mean").to_floats();
//
// An OrderedDict's attributes (state_dict()._metadata) are not items and are dropped; an
// nn.Parameter reads as its tensor.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/formats/tensor.hpp"
#include "rasr/formats/value.hpp"

namespace rasr::formats {

// Reads one torch.save zip archive (any prefix directory). Throws rasr::FormatError naming the
// file for a missing file, a non-zip or truncated archive, a missing data.pkl or storage record,
// big-endian data, and any pickle content outside the supported set.
Value load_torch_checkpoint(const std::filesystem::path& path);

// Lower level: runs a checkpoint pickle. `storage` returns the bytes of storage record <key>
// (data/<key> in the archive). `origin` names the source in error messages.
using StorageLoader =
    std::function<std::shared_ptr<const std::vector<unsigned char>>(const std::string& key)>;
Value parse_torch_pickle(std::string_view pickle, const StorageLoader& storage,
                         const std::string& origin);
// Lazily: `sizes` gives the byte size of storage record <key> (throwing when it is missing);
// contiguous tensors are then Tensor::deferred, their bytes left in the file. Strided views are
// still read through `storage` and copied out.
using StorageSizer = std::function<std::uint64_t(const std::string& key)>;
Value parse_torch_pickle(std::string_view pickle, const StorageLoader& storage, const std::string& origin,
                         const StorageSizer& sizes);

// A torch.save archive held open to read its tensors one at a time, each straight into memory
// of the caller's (Mast3r::load packs weights from it): the file's bytes are never all in memory
// at once, and nothing stays mapped or open once the archive is destroyed. Reads go through one
// open descriptor, so a file truncated, deleted or replaced meanwhile raises an error, never a
// signal.
class TorchArchive {
 public:
  // Opens and checks the container as load_torch_checkpoint does (errors alike).
  explicit TorchArchive(const std::filesystem::path& path);
  ~TorchArchive();
  TorchArchive(const TorchArchive&) = delete;
  TorchArchive& operator=(const TorchArchive&) = delete;

  const std::string& name() const;
  // The pickle's tree, its contiguous tensors deferred (Tensor::is_deferred).
  Value index();
  // t's t.nbytes() bytes into `out`: a deferred tensor from its storage record (one that spans
  // the whole record is CRC-checked), any other from its buffer. Throws rasr::FormatError naming
  // the file for a short read, a CRC mismatch, or a file changed since it was opened.
  void read(const Tensor& t, void* out);
  // Throws rasr::FormatError naming the file when it was truncated or written to since it was
  // opened (its size, modification time or inode differ from then).
  void check_unchanged() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace rasr::formats
