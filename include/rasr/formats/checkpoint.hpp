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
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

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

}  // namespace rasr::formats
