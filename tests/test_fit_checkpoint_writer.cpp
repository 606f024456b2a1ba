// The torch.save-compatible writer, read back through rasr's own checkpoint reader.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/formats/checkpoint_writer.hpp"

using rasr::formats::CheckpointValue;
namespace fs = std::filesystem;

TEST_CASE("checkpoints written by rasr load through the torch.save reader") {
  CheckpointValue state = CheckpointValue::ordered_dict();
  std::vector<float> w(6);
  for (int i = 0; i < 6; ++i) w[i] = 0.25f * static_cast<float>(i) - 1.0f;
  state.set("proj.weight", CheckpointValue::tensor({2, 3}, w));
  state.set("proj.bias", CheckpointValue::tensor({2}, {1.5f, -2.5f}));
  state.set("blocks.0.net.0.weight", CheckpointValue::tensor({4, 1, 1, 1}, {1, 2, 3, 4}));
  CheckpointValue root = CheckpointValue::dict();
  root.set("model_state_dict", state);
  root.set("feature_names", CheckpointValue::strings({"a", "b\xc3\xa9", "c"}));
  root.set("mean", CheckpointValue::floats({0.1, -2.0, 3.5}));
  CheckpointValue args = CheckpointValue::dict();
  args.set("hidden_dim", CheckpointValue::integer(48));
  args.set("big", CheckpointValue::integer(std::int64_t{1} << 40));
  args.set("negative", CheckpointValue::integer(-7));
  args.set("dropout", CheckpointValue::floating(0.05));
  args.set("flag", CheckpointValue::boolean(true));
  args.set("nothing", CheckpointValue());
  root.set("args", args);
  // Bytes >= 0x80 exercise the latin-1 encoding of numpy's raw data.
  root.set("bucket_centers", CheckpointValue::ndarray({3}, {-121.0, 0.0, 1e-300}));
  root.set("mean", CheckpointValue::floats({0.1, -2.0, 3.25}));  // replaces in place

  const fs::path path = fs::temp_directory_path() / "rasr_test_writer" / "my_head.pt";
  fs::remove_all(path.parent_path());
  rasr::formats::save_torch_checkpoint(path, root);
  REQUIRE(fs::exists(path));
  REQUIRE_FALSE(fs::exists(path.string() + ".zip-partial"));

  const rasr::formats::Value ckpt = rasr::formats::load_torch_checkpoint(path);
  REQUIRE(ckpt.dict().keys() == std::vector<std::string>{"model_state_dict", "feature_names", "mean", "args",
                                                         "bucket_centers"});
  const auto& sd = ckpt.at("model_state_dict");
  REQUIRE(sd.dict().keys() == std::vector<std::string>{"proj.weight", "proj.bias", "blocks.0.net.0.weight"});
  const rasr::formats::Tensor& t = sd.at("proj.weight").array({2, 3});
  REQUIRE(t.dtype() == rasr::formats::DType::float32);
  REQUIRE(t.to_float32() == w);
  REQUIRE(sd.at("proj.bias").to_floats() == std::vector<float>{1.5f, -2.5f});
  REQUIRE(sd.at("blocks.0.net.0.weight").array({4, 1, 1, 1}).to_float32() == std::vector<float>{1, 2, 3, 4});
  REQUIRE(ckpt.at("feature_names").to_strings() == std::vector<std::string>{"a", "b\xc3\xa9", "c"});
  REQUIRE(ckpt.at("mean").to_doubles() == std::vector<double>{0.1, -2.0, 3.25});
  REQUIRE(ckpt.at("args").at("hidden_dim").as_int() == 48);
  REQUIRE(ckpt.at("args").at("big").as_int() == (std::int64_t{1} << 40));
  REQUIRE(ckpt.at("args").at("negative").as_int() == -7);
  REQUIRE(ckpt.at("args").at("dropout").as_double() == 0.05);
  REQUIRE(ckpt.at("args").at("flag").as_bool());
  REQUIRE(ckpt.at("args").at("nothing").is_none());
  const auto& centers = ckpt.at("bucket_centers");
  REQUIRE(centers.kind() == rasr::formats::Value::Kind::ndarray);
  REQUIRE(centers.to_doubles() == std::vector<double>{-121.0, 0.0, 1e-300});

  // The archive is store-only with the file's stem as record prefix, like torch.save's.
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(bytes.find("my_head/data.pkl") != std::string::npos);
  REQUIRE(bytes.find("my_head/data/2") != std::string::npos);
  REQUIRE(bytes.find("my_head/version") != std::string::npos);
  fs::remove_all(path.parent_path());
}

TEST_CASE("checkpoint writer rejects inconsistent values") {
  REQUIRE_THROWS_AS(CheckpointValue::tensor({2, 2}, {1, 2, 3}), rasr::InvalidArgument);
  REQUIRE_THROWS_AS(CheckpointValue::ndarray({-1}, {}), rasr::InvalidArgument);
  CheckpointValue list = CheckpointValue::list();
  REQUIRE_THROWS_AS(list.set("k", CheckpointValue()), rasr::InvalidArgument);
  CheckpointValue d = CheckpointValue::dict();
  REQUIRE_THROWS_AS(d.push_back(CheckpointValue()), rasr::InvalidArgument);
  REQUIRE_THROWS_WITH(rasr::formats::save_torch_checkpoint("/proc/definitely/not/here.pt", d), Catch::Contains("here.pt"));
}
