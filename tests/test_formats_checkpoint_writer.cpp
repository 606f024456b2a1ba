// The torch.save-compatible writer: read back through rasr's own reader, every fixture checkpoint
// read -> written -> read to the same value tree, and the written pickle run by Python's own
// unpickler (the oracle for the classes it names).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "file_helpers.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/formats/checkpoint_writer.hpp"
#include "build_paths.hpp"

using rasr::formats::Tensor;
using rasr::formats::Value;
namespace fs = std::filesystem;

namespace {

// Every torch.save checkpoint among the fixtures: tests/data (heads, MASt3R) and the bundled
// release (head c).
std::vector<fs::path> fixture_checkpoints() {
  std::vector<fs::path> out;
  for (const fs::path& root : {fs::path(RASR_TEST_DATA), fs::path(RASR_SOURCE_DIR) / "models"}) {
    for (const auto& e : fs::recursive_directory_iterator(root)) {
      const std::string ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".pt" || ext == ".pth" || ext == ".ckpt")) out.push_back(e.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("checkpoints written by rasr load through the torch.save reader") {
  Value state = Value::from_dict({}, Value::Kind::ordered_dict);
  std::vector<float> w(6);
  for (int i = 0; i < 6; ++i) w[i] = 0.25f * static_cast<float>(i) - 1.0f;
  state.set("proj.weight", Value::from_tensor(Tensor::from_values({2, 3}, w)));
  state.set("proj.bias", Value::from_tensor(Tensor::from_values({2}, std::vector<float>{1.5f, -2.5f})));
  state.set("blocks.0.net.0.weight", Value::from_tensor(Tensor::from_values({4, 1, 1, 1}, std::vector<float>{1, 2, 3, 4})));
  Value root = Value::from_dict();
  root.set("model_state_dict", state);
  root.set("feature_names", Value::from_strings({"a", "b\xc3\xa9", "c"}));
  root.set("mean", Value::from_floats({0.1, -2.0, 3.5}));
  Value args = Value::from_dict();
  args.set("hidden_dim", Value::from_int(48));
  args.set("big", Value::from_int(std::int64_t{1} << 40));
  args.set("negative", Value::from_int(-7));
  args.set("dropout", Value::from_float(0.05));
  args.set("flag", Value::from_bool(true));
  args.set("nothing", Value());
  root.set("args", args);
  root.set("bucket_centers", Value::from_ndarray(Tensor::from_values({3}, std::vector<double>{-121.0, 0.0, 1e-300})));
  root.set("mean", Value::from_floats({0.1, -2.0, 3.25}));  // replaces in place

  const fs::path path = rasr_test::scratch_dir("checkpoint_writer") / "my_head.pt";
  rasr::formats::save_torch_checkpoint(path, root);
  REQUIRE(fs::exists(path));
  REQUIRE_FALSE(fs::exists(path.string() + ".zip-partial"));

  const Value ckpt = rasr::formats::load_torch_checkpoint(path);
  REQUIRE(ckpt.dict().keys() == std::vector<std::string>{"model_state_dict", "feature_names", "mean", "args",
                                                         "bucket_centers"});
  const auto& sd = ckpt.at("model_state_dict");
  REQUIRE(sd.kind() == Value::Kind::ordered_dict);
  REQUIRE(sd.dict().keys() == std::vector<std::string>{"proj.weight", "proj.bias", "blocks.0.net.0.weight"});
  const Tensor& t = sd.at("proj.weight").array({2, 3});
  REQUIRE(t.dtype() == rasr::formats::DType::float32);
  REQUIRE(t.to_float32() == w);
  REQUIRE(sd.at("proj.bias").to_floats() == std::vector<float>{1.5f, -2.5f});
  REQUIRE(sd.at("blocks.0.net.0.weight").array({4, 1, 1, 1}).to_float32() == std::vector<float>{1, 2, 3, 4});
  REQUIRE(ckpt.at("feature_names").to_strings() == std::vector<std::string>{"a", "b\xc3\xa9", "c"});
  REQUIRE(ckpt.at("mean").to_doubles() == std::vector<double>{0.1, -2.0, 3.25});
  REQUIRE(ckpt.at("args").kind() == Value::Kind::dict);
  REQUIRE(ckpt.at("args").at("hidden_dim").as_int() == 48);
  REQUIRE(ckpt.at("args").at("big").as_int() == (std::int64_t{1} << 40));
  REQUIRE(ckpt.at("args").at("negative").as_int() == -7);
  REQUIRE(ckpt.at("args").at("dropout").as_double() == 0.05);
  REQUIRE(ckpt.at("args").at("flag").as_bool());
  REQUIRE(ckpt.at("args").at("nothing").is_none());
  const auto& centers = ckpt.at("bucket_centers");
  REQUIRE(centers.kind() == Value::Kind::ndarray);
  REQUIRE(centers.to_doubles() == std::vector<double>{-121.0, 0.0, 1e-300});
  REQUIRE(rasr::formats::first_difference(root, ckpt).empty());

  // The archive is store-only with the file's stem as record prefix, like torch.save's.
  const std::string bytes = rasr_test::read(path);
  REQUIRE(bytes.find("my_head/data.pkl") != std::string::npos);
  REQUIRE(bytes.find("my_head/data/2") != std::string::npos);
  REQUIRE(bytes.find("my_head/version") != std::string::npos);
  fs::remove_all(path.parent_path());
}

TEST_CASE("every Python class a checkpoint holds is written as itself") {
  Value ns = Value::from_dict({}, Value::Kind::argparse_namespace);
  ns.set("model", Value::from_string("AsymmetricMASt3R(enc_depth=24)"));
  ns.set("lr", Value::from_float(-0.0));
  Value items = Value::from_tuple({Value::from_int(1), Value::from_bytes(std::string("\x00\xff\x80", 3)),
                                   Value::from_tuple(), Value::from_tuple({Value(), Value(), Value(), Value()})});
  Value root = Value::from_dict();
  root.set("args", ns);
  root.set("tuple", items);
  root.set("scalar", Value::from_numpy_scalar(Tensor::from_values({}, std::vector<float>{0.5f})));
  root.set("ints", Value::from_ndarray(Tensor::from_values({2, 2}, std::vector<std::int64_t>{1, -2, 3, 1LL << 50})));
  root.set("bytes", Value::from_ndarray(Tensor::from_values({3}, std::vector<std::uint8_t>{0, 200, 255})));
  root.set("long", Value::from_tensor(Tensor::from_values({3}, std::vector<std::int64_t>{7, -8, 9})));
  root.set("double", Value::from_tensor(Tensor::from_values({1, 0}, std::vector<double>{})));
  root.set("empty", Value::from_list());
  std::vector<Value> many;
  for (int i = 0; i < 2500; ++i) many.push_back(Value::from_int(i));  // more than one APPENDS batch
  root.set("many", Value::from_list(many));

  const fs::path path = rasr_test::scratch_dir("checkpoint_writer") / "classes.pt";
  rasr::formats::save_torch_checkpoint(path, root);
  const Value back = rasr::formats::load_torch_checkpoint(path);
  CHECK(rasr::formats::first_difference(root, back).empty());
  CHECK(back.at("args").kind() == Value::Kind::argparse_namespace);
  CHECK(back.at("tuple").at(1).as_bytes() == std::string("\x00\xff\x80", 3));
  CHECK(back.at("scalar").kind() == Value::Kind::numpy_scalar);
  CHECK(back.at("ints").array().data<std::int64_t>()[3] == (1LL << 50));
  CHECK(back.at("many").size() == 2500);

#ifdef RASR_PYTHON3
  // Python's own unpickler runs data.pkl (torch and numpy stubbed: neither is installed here) and
  // names the class of each value; OrderedDict and Namespace are the real ones.
  const fs::path py = path.parent_path() / "classes.py";
  rasr_test::write(py, R"(import argparse, collections, pickle, sys, zipfile
class U(pickle.Unpickler):
    def find_class(self, module, name):
        if (module, name) in (('collections', 'OrderedDict'), ('argparse', 'Namespace'), ('_codecs', 'encode')):
            return super().find_class(module, name)
        if name == '_rebuild_tensor_v2': return lambda storage, offset, size, *rest: ('tensor', storage[1], tuple(size))
        if module == 'torch': return name
        if name == 'dtype': return lambda descr, *a: type('dtype', (), {'__setstate__': lambda s, st: None, 'd': descr})()
        if name == 'scalar': return lambda dtype, raw: ('scalar', dtype.d, len(raw))
        if name == '_reconstruct': return lambda *a: type('nd', (), {'__setstate__': lambda s, st: setattr(s, 'st', st)})()
        if name == 'ndarray': return None
        raise pickle.UnpicklingError(module + '.' + name)
    def persistent_load(self, pid): return pid
z = zipfile.ZipFile(sys.argv[1])
root = U(z.open('classes/data.pkl')).load()
print(type(root).__name__, type(root['args']).__name__, root['args'].model, repr(root['args'].lr))
print(root['tuple'][1] == b'\x00\xff\x80', root['tuple'][2], len(root['tuple'][3]), root['scalar'])
print(root['ints'].st[1], root['ints'].st[2].d, root['bytes'].st[2].d, root['long'], root['double'], len(root['many']))
)");
  const fs::path out = path.parent_path() / "classes.txt";
  const std::string cmd = std::string(RASR_PYTHON3) + " " + py.string() + " " + path.string() + " > " + out.string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  const std::string printed = rasr_test::read(out);
  CHECK(printed ==
        "dict Namespace AsymmetricMASt3R(enc_depth=24) -0.0\n"
        "True () 4 ('scalar', 'f4', 4)\n"
        "(2, 2) i8 u1 ('tensor', 'LongStorage', (3,)) ('tensor', 'DoubleStorage', (1, 0)) 2500\n");
#endif
  fs::remove_all(path.parent_path());
}

TEST_CASE("every fixture checkpoint reads, writes and reads back as the same tree") {
  const auto files = fixture_checkpoints();
  // The four trained heads, head c of the release and the MASt3R fixture model.
  REQUIRE(files.size() >= 6);
  const fs::path dir = rasr_test::scratch_dir("checkpoint_writer");
  for (const fs::path& file : files) {
    INFO(file.string());
    const Value original = rasr::formats::load_torch_checkpoint(file);
    const fs::path copy = dir / file.filename();
    rasr::formats::save_torch_checkpoint(copy, original);
    const Value again = rasr::formats::load_torch_checkpoint(copy);
    CHECK(rasr::formats::first_difference(original, again) == "");
    CHECK(rasr::formats::list_arrays(again).size() == rasr::formats::list_arrays(original).size());
    // Writing is a function of the tree: the copy's pickle is the original's re-written.
    std::vector<std::string> s1, s2;
    CHECK(rasr::formats::pickle_checkpoint(original, s1) == rasr::formats::pickle_checkpoint(again, s2));
    CHECK(s1 == s2);
    fs::remove(copy);
  }
  fs::remove_all(dir);
}

TEST_CASE("checkpoint writer rejects inconsistent values") {
  REQUIRE_THROWS_AS(Tensor::from_values({2, 2}, std::vector<float>{1, 2, 3}), rasr::InvalidArgument);
  REQUIRE_THROWS_AS(Tensor::from_values({-1}, std::vector<double>{}), rasr::InvalidArgument);
  Value list = Value::from_list();
  REQUIRE_THROWS_AS(list.set("k", Value()), rasr::InvalidArgument);
  Value d = Value::from_dict();
  REQUIRE_THROWS_AS(d.push_back(Value()), rasr::InvalidArgument);
  REQUIRE_THROWS_WITH(rasr::formats::save_torch_checkpoint("/proc/definitely/not/here.pt", d), Catch::Contains("here.pt"));
  // libzip refusing the archive is a dependency failure, named as one, with the file first.
  try {
    rasr::formats::save_torch_checkpoint("/proc/definitely/not/here.pt", d);
    FAIL("no error");
  } catch (const rasr::Error& e) {
    CHECK(e.kind() == rasr::ErrorKind::dependency);
    CHECK(std::string(e.what()).rfind("/proc/definitely/not/here.pt: ", 0) == 0);
    CHECK_THAT(e.what(), Catch::Contains("libzip"));
  }
  // numpy has no bfloat16.
  auto bf16 = std::make_shared<const std::vector<unsigned char>>(2, 0);
  Value nd = Value::from_dict();
  nd.set("x", Value::from_ndarray(Tensor(rasr::formats::DType::bfloat16, {1}, bf16)));
  std::vector<std::string> storages;
  REQUIRE_THROWS_WITH(rasr::formats::pickle_checkpoint(nd, storages), Catch::Contains("bfloat16"));
}
