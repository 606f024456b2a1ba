#pragma once
// Distance-head checkpoints: torch.save files of the released RASR heads (and the from-scratch
// public MLP) turned into rasr::heads::DistanceHead evaluators. The family is recognised from
// the state-dict keys as the reference does, and every size is read from the weights; a missing
// or misshapen tensor is a rasr::ConfigError naming the file and the key path. Running heads
// over feature tables: rasr/batch/run_heads.hpp.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/heads.hpp"
#include "rasr/log.hpp"
#include "rasr/formats/checkpoint.hpp"

namespace rasr::io {

using DistanceHead = rasr::heads::DistanceHead<float>;

// Builds the head held by a loaded checkpoint; `name` labels it in messages and outputs.
//  - "feature_mean" (from-scratch layout) or network.* keys: PublicMlpHead
//  - distance_bucket.weight: HierarchicalBucketResidualHead
//  - out.weight: BucketHybridHead (centres from "bucket_centers")
//  - otherwise: DirectResidualRegressionHead (head.weight)
// Every state-dict key must be used (the reference loads strictly), and sizes given in "args"
// must agree with the weights.
DistanceHead distance_head_from_checkpoint(const formats::Value& checkpoint, const std::string& name);

// load_torch_checkpoint + distance_head_from_checkpoint, named head_name(path).
DistanceHead load_distance_head(const std::filesystem::path& path);

// "distance_head_c.pt" -> "c", "hierarchical.pt" -> "hierarchical".
std::string head_name(const std::filesystem::path& checkpoint);
// "c" -> "distance_head_c.csv": the file rasr-calibrate reads.
std::string head_output_file(const std::string& name);

// The head checkpoints of a models directory: its distance_head_*.pt files, or when there are
// none all *.pt files, sorted by name. Throws rasr::ConfigError when it holds neither.
std::vector<std::filesystem::path> resolve_head_files(const std::filesystem::path& dir);

}  // namespace rasr::io
