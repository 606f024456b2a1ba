#pragma once
// Training the distance heads on feature rows with LibTorch (CPU), saved in the released
// checkpoint layout (torch.load-able dicts written by rasr::formats::save_torch_checkpoint, read by
// rasr::io::load_distance_head / rasr-heads). Compiled in rasr::fit (src/fit/train_heads.cpp,
// the component's only LibTorch translation unit).
//
// Heads trained (families as in the release):
//   distance_head_a  hierarchical bucket-residual: cross-entropy on the distance bucket plus a
//                    Huber loss on softmax . (centres + residual)
//   distance_head_b  direct residual regression (specialist), Huber loss
//   distance_head_c  bucket-hybrid: cross-entropy on K range buckets plus a Huber loss on the
//                    within-bucket offset (output[2] * 132); outputs 0/1 learn sin/cos(heading)
//   distance_head_d  direct residual regression, narrower and deeper, another seed
//   public_mlp       the from-scratch public MLP layout (feature_mean/feature_std/target_scale)
// Features: exactly the descriptor's 422 columns of a rasr-extract table, in descriptor order
// (io::training_feature_columns: never a status column such as pair_wall_seconds or
// failure_reason, whatever else the table holds), or the columns given in feature_names (those a
// head checkpoint names). They are standardised with training-set mean and population std
// (std < 1e-6 -> 1); rows with is_valid false are left out of training.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/log.hpp"

namespace rasr::fit {

struct HeadTrainingOptions {
  int epochs = 6;
  int batch_size = 256;
  double learning_rate = 2e-3;
  double weight_decay = 1e-4;
  int hidden_dim = 64;
  int depth = 2;
  double dropout = 0.05;
  std::uint64_t seed = 2026;
  double holdout_fraction = 0;   // > 0: hold out these scenes (scene_id) for the validation error
  std::uint64_t split_seed = 0;
  bool write_predictions = true; // heads/predictions_<head>.csv: LibTorch's own outputs (eval mode)
  bool progress = true;
  LogSink log;  // progress lines; empty: rasr::io::log_sink(), the process default
  // The feature columns to train on, in this order; none: io::training_feature_columns.
  std::optional<std::vector<std::string>> feature_names;
};

// Trains every head on `features_csv`, writes out_dir/<head>.pt (and predictions), and returns
// a JSON summary per head: checkpoint path, family, rows, epochs, first/last epoch loss,
// training and hold-out mean relative distance error.
nlohmann::json train_heads_from_csv(const std::filesystem::path& features_csv, const std::filesystem::path& out_dir,
                                    const HeadTrainingOptions& options = {});

}  // namespace rasr::fit
