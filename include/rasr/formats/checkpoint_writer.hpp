#pragma once
// Writing PyTorch `torch.save`-compatible checkpoints without Python or LibTorch: a store-only
// zip archive <name>/data.pkl + <name>/byteorder + <name>/data/<n> + <name>/version, where
// data.pkl is a protocol-2 pickle of a rasr::formats::Value tree (rasr/formats/value.hpp), each
// node written as its Python class: dict, OrderedDict, argparse.Namespace, list, tuple, str,
// bytes, int, float, bool, None; torch tensors are rebuilt by torch._utils._rebuild_tensor_v2
// from a persistent-id storage record of raw little-endian bytes, numpy arrays and scalars as
// numpy pickles them. torch.load() and rasr::formats::load_torch_checkpoint() both read it, and
// a checkpoint read and written again reads back as the same tree. (LibTorch's torch::save
// writes a TorchScript archive instead, which torch.load does not return as a dict.)
//
//   using rasr::formats::Value;
//   Value state = Value::from_dict({}, Value::Kind::ordered_dict);
//   state.set("proj.weight", Value::from_tensor(rasr::formats::Tensor::from_values({256, 422}, weights)));
//   Value root = Value::from_dict();
//   root.set("model_state_dict", state);
//   root.set("feature_names", Value::from_strings(names));
//   rasr::formats::save_torch_checkpoint("head.pt", root);
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/formats/value.hpp"

namespace rasr::formats {

// The pickle stream (protocol 2) of `root`; tensors are numbered 0, 1, ... in tree order and
// their raw bytes appended to `storages` (one entry per tensor). Throws rasr::InvalidArgument for
// what numpy cannot hold (a bfloat16 numpy array).
std::string pickle_checkpoint(const Value& root, std::vector<std::string>& storages);

// Writes `root` as a torch.save archive at `path` (atomically: temp name + rename). The archive's
// record prefix is `archive_name` (default: the file's stem, as torch.save names it).
void save_torch_checkpoint(const std::filesystem::path& path, const Value& root,
                           const std::string& archive_name = "");

}  // namespace rasr::formats
