// torch.save reader: golden loads of the fixture checkpoints and clear errors for bad files.
#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>
#include <chrono>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/formats/checkpoint_writer.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::formats::DType;
using rasr::formats::Tensor;
using rasr::formats::Value;
using namespace std::string_literals;

namespace {

const fs::path kData = RASR_TEST_DATA;
const fs::path kRelease = fs::path(RASR_SOURCE_DIR) / "models" / "rasr-pairuav-2026";

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

fs::path write_temp(const std::string& name, const std::string& bytes) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_checkpoint_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

// Minimal safetensors reader (header JSON + raw little-endian data) as an independent oracle.
struct SafeTensor {
  std::string dtype;
  std::vector<std::int64_t> shape;
  std::string bytes;
};
std::map<std::string, SafeTensor> read_safetensors(const fs::path& p) {
  const std::string all = read_file(p);
  std::uint64_t n = 0;
  std::memcpy(&n, all.data(), 8);
  const auto header = nlohmann::json::parse(all.substr(8, n));
  std::map<std::string, SafeTensor> out;
  for (const auto& [name, info] : header.items()) {
    if (name == "__metadata__") continue;
    SafeTensor t;
    t.dtype = info.at("dtype").get<std::string>();
    t.shape = info.at("shape").get<std::vector<std::int64_t>>();
    const auto off = info.at("data_offsets").get<std::vector<std::uint64_t>>();
    t.bytes = all.substr(8 + n + off[0], off[1] - off[0]);
    out.emplace(name, std::move(t));
  }
  return out;
}

// Builds a pickle by hand: protocol 2, then the given body, then STOP.
std::string pickle(const std::string& body) { return std::string("\x80\x02", 2) + body + "."; }

std::uint32_t crc32(const std::string& data) {
  std::uint32_t crc = 0xffffffffu;
  for (unsigned char c : data) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}
std::uint32_t le(const std::string& b, std::size_t at, int bytes) {
  std::uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[at + i]);
  return v;
}
void put_le32(std::string& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

// Rewrites text inside the archive's data.pkl (same length) and fixes the CRCs, so that the
// archive stays valid and only the pickle is hostile.
std::string patch_pickle(std::string zip, const std::string& from, const std::string& to) {
  REQUIRE(from.size() == to.size());
  REQUIRE(le(zip, 0, 4) == 0x04034b50u);  // data.pkl is the first record torch writes
  const std::size_t name_len = le(zip, 26, 2), extra_len = le(zip, 28, 2);
  const std::string name = zip.substr(30, name_len);
  REQUIRE(name.size() > 8);
  REQUIRE(name.substr(name.size() - 8) == "data.pkl");
  const std::size_t data = 30 + name_len + extra_len;
  const std::size_t cd_name = zip.rfind(name);
  REQUIRE(cd_name > data);
  const std::size_t cd = cd_name - 46;
  REQUIRE(le(zip, cd, 4) == 0x02014b50u);
  const std::size_t size = le(zip, cd + 20, 4);
  const std::size_t at = zip.find(from, data);
  REQUIRE(at + from.size() <= data + size);
  zip.replace(at, from.size(), to);
  const std::uint32_t crc = crc32(zip.substr(data, size));
  put_le32(zip, cd + 16, crc);
  if (le(zip, 14, 4) != 0) put_le32(zip, 14, crc);
  const std::size_t desc = data + size;
  put_le32(zip, le(zip, desc, 4) == 0x08074b50u ? desc + 4 : desc, crc);
  return zip;
}

Value parse(const std::string& pkl) {
  return rasr::formats::parse_torch_pickle(
      pkl, [](const std::string&) { return std::shared_ptr<const std::vector<unsigned char>>(); },
      "crafted.pkl");
}

}  // namespace

TEST_CASE("MASt3R .pth loads with every tensor of the safetensors file beside it", "[checkpoint]") {
  const Value ckpt = rasr::formats::load_torch_checkpoint(kData / "mast3r" / "model.pth");
  // argparse.Namespace keeps its class and answers the dict accessors.
  CHECK(ckpt.kind() == Value::Kind::dict);
  CHECK(ckpt.at("args").kind() == Value::Kind::argparse_namespace);
  const std::string model = ckpt.at("args").at("model").as_string();
  CHECK(model.rfind("AsymmetricMASt3R(", 0) == 0);
  const Value& state = ckpt.at("model");
  REQUIRE(state.is_dict());
  CHECK(state.kind() == Value::Kind::dict);

  const auto reference = read_safetensors(kData / "mast3r" / "model.safetensors");
  REQUIRE(reference.size() > 100);
  CHECK(state.size() == reference.size());
  for (const auto& [name, ref] : reference) {
    INFO(name);
    const Value* v = state.find(name);
    REQUIRE(v != nullptr);
    const Tensor& t = v->tensor();
    CHECK(t.shape() == ref.shape);
    REQUIRE(ref.dtype == "F32");
    REQUIRE(t.dtype() == DType::float32);
    REQUIRE(t.nbytes() == ref.bytes.size());
    CHECK(std::memcmp(t.raw(), ref.bytes.data(), t.nbytes()) == 0);
    CHECK(v->path() == "model/" + name);
  }
}

TEST_CASE("Head checkpoints: tensors, numpy arrays and scalars, namespaces", "[checkpoint]") {
  const Value c = rasr::formats::load_torch_checkpoint(kRelease / "distance_head_c.pt");
  const Tensor& w = c.at("model_state_dict").at("backbone.0.weight").tensor();
  CHECK(w.shape() == std::vector<std::int64_t>{256, 422});
  CHECK(c.at("feature_names").to_strings().size() == 422);
  CHECK(c.at("feature_names").at(0).as_string() == "pts3d_a_c0_mean");
  CHECK(c.at("args").at("architecture").as_string() == "bucket_hybrid_head");
  CHECK(c.at("args").at("depth").as_int() == 4);
  CHECK(c.at("model_state_dict").kind() == Value::Kind::ordered_dict);
  CHECK(c.at("args").kind() == Value::Kind::dict);
  // mean/std are lists of numpy float32 scalars here.
  const auto mean = c.at("mean").to_floats();
  REQUIRE(mean.size() == 422);
  CHECK(c.at("mean").at(0).kind() == Value::Kind::numpy_scalar);
  CHECK(c.at("mean").at(0).array().dtype() == DType::float32);
  CHECK(c.at("mean").at(0).array().dim() == 0);
  // bucket_centers: a numpy array rebuilt from latin-1 encoded bytes.
  const Value& centers = c.at("bucket_centers");
  CHECK(centers.kind() == Value::Kind::ndarray);
  const auto cv = centers.to_floats();
  const std::vector<float> expect_centers = {-114, -80, -52, -32, -18, -8.5f, -3.5f, 0,
                                             3.5f, 8.5f, 18,  32,  52,  80,   114};
  CHECK(cv == expect_centers);
  CHECK(c.at("bucket_edges").array({16}).to_float32().front() == -132.0f);

  const Value mlp = rasr::formats::load_torch_checkpoint(kData / "heads" / "public_mlp.pt");
  CHECK(mlp.at("target_scale").as_double() == 132.0);
  CHECK(mlp.at("feature_mean").to_floats().size() == 422);
  CHECK(mlp.at("model_state_dict").at("network.1.weight").array({32, 422}).numel() == 32 * 422);
}

TEST_CASE("Accessor errors name the file and the key path", "[checkpoint][errors]") {
  const fs::path file = kData / "heads" / "hierarchical.pt";
  const Value ckpt = rasr::formats::load_torch_checkpoint(file);
  const Value& state = ckpt.at("model_state_dict");
  try {
    (void)state.at("no_such.weight");
    FAIL("expected ConfigError");
  } catch (const rasr::ConfigError& e) {
    const std::string msg = e.what();
    CHECK(msg.find(file.string()) != std::string::npos);
    CHECK(msg.find("model_state_dict") != std::string::npos);
    CHECK(msg.find("no_such.weight") != std::string::npos);
  }
  try {
    (void)state.at("proj.weight").array({422, 64});
    FAIL("expected ConfigError");
  } catch (const rasr::ConfigError& e) {
    const std::string msg = e.what();
    CHECK(msg.find("model_state_dict/proj.weight") != std::string::npos);
    CHECK(msg.find("[64, 422]") != std::string::npos);
  }
  CHECK_THROWS_WITH(ckpt.at("args").at("depth").as_string(),
                    Catch::Contains("args/depth") && Catch::Contains("expected str"));
  CHECK_THROWS_AS(ckpt.at("feature_names").tensor(), rasr::ConfigError);
}

TEST_CASE("Truncated archive and wrong magic are FormatErrors naming the file", "[checkpoint][errors]") {
  const std::string good = read_file(kData / "heads" / "specialist.pt");
  REQUIRE(good.size() > 1000);
  for (std::size_t keep : {good.size() / 2, good.size() - 10, std::size_t{100}}) {
    INFO(keep);
    const fs::path p = write_temp("truncated.pt", good.substr(0, keep));
    CHECK_THROWS_AS(rasr::formats::load_torch_checkpoint(p), rasr::FormatError);
    CHECK_THROWS_WITH(rasr::formats::load_torch_checkpoint(p), Catch::Contains(p.string()));
  }
  std::string bad = good;
  bad[0] = 'X';
  const fs::path p = write_temp("bad_magic.pt", bad);
  CHECK_THROWS_WITH(rasr::formats::load_torch_checkpoint(p),
                    Catch::Contains(p.string()) && Catch::Contains("bad magic"));
  CHECK_THROWS_WITH(rasr::formats::load_torch_checkpoint(kData / "heads" / "missing.pt"),
                    Catch::Contains("missing.pt"));
  // A storage record whose bytes were damaged fails its CRC check.
  std::string flipped = good;
  const std::size_t at = flipped.find("data/0");
  REQUIRE(at != std::string::npos);
  flipped[at + 6 + 30 + 100] ^= 0x55;  // inside data/0's payload (after its local header)
  const fs::path pf = write_temp("crc.pt", flipped);
  CHECK_THROWS_AS(rasr::formats::load_torch_checkpoint(pf), rasr::FormatError);
}

TEST_CASE("An archive whose pickle names an unsupported global", "[checkpoint][errors]") {
  const std::string good = read_file(kData / "heads" / "specialist.pt");
  // Same-length patch: the archive stays intact, the tensor rebuild function is unknown.
  const fs::path p = write_temp("bad_global.pt", patch_pickle(good, "_rebuild_tensor_v2", "_rebuild_tensor_v9"));
  CHECK_THROWS_WITH(rasr::formats::load_torch_checkpoint(p),
                    Catch::Contains(p.string()) &&
                        Catch::Contains("unsupported global 'torch._utils._rebuild_tensor_v9'"));
  // The unpatched bytes through the same patcher load fine (the patcher itself is sound).
  const fs::path same = write_temp("same.pt", patch_pickle(good, "_rebuild_tensor_v2", "_rebuild_tensor_v2"));
  CHECK(rasr::formats::load_torch_checkpoint(same).at("model_state_dict").size() == 24);
  // An unknown storage type in the persistent id.
  const fs::path st = write_temp("bad_storage.pt", patch_pickle(good, "FloatStorage", "FloatStorag3"));
  CHECK_THROWS_WITH(rasr::formats::load_torch_checkpoint(st), Catch::Contains("'torch.FloatStorag3'"));
}

TEST_CASE("Pickle interpreter: containers and strictness", "[checkpoint][pickle]") {
  // {'a': [1, -2, 3.5, True, None, 'x'], 'b': (300, 70000)}
  const std::string body = std::string("}(X\x01\x00\x00\x00" "a]q\x00(K\x01J\xfe\xff\xff\xff", 19) +
                           std::string("G@\x0c\x00\x00\x00\x00\x00\x00\x88N\x8c\x01xeX\x01\x00\x00\x00" "b", 21) +
                           std::string("M,\x01J\x70\x11\x01\x00\x86u", 10);
  const Value v = parse(pickle(body));
  const auto& a = v.at("a").items();
  REQUIRE(a.size() == 6);
  CHECK(a[0].as_int() == 1);
  CHECK(a[1].as_int() == -2);
  CHECK(a[2].as_double() == 3.5);
  CHECK(a[3].as_bool());
  CHECK(a[4].is_none());
  CHECK(a[5].as_string() == "x");
  CHECK(v.at("b").at(0).as_int() == 300);
  CHECK(v.at("b").at(1).as_int() == 70000);
  CHECK(v.at("b").at(1).path() == "b/1");

  // Unsupported global: named, never executed.
  CHECK_THROWS_WITH(parse(pickle("cos\nsystem\n)R")),
                    Catch::Contains("unsupported global 'os.system'") && Catch::Contains("crafted.pkl"));
  CHECK_THROWS_AS(parse(pickle("cbuiltins\neval\n)R")), rasr::FormatError);
  // Unsupported opcode: named.
  CHECK_THROWS_WITH(parse(pickle("\x8f")), Catch::Contains("EMPTY_SET"));
  CHECK_THROWS_WITH(parse(std::string("\x80\x02}", 3)), Catch::Contains("without STOP"));
  CHECK_THROWS_WITH(parse(pickle("h\x05")), Catch::Contains("memo entry 5"));
  CHECK_THROWS_WITH(parse(pickle("a")), Catch::Contains("underflow"));
  CHECK_THROWS_WITH(parse(pickle("X\xff\xff\xff\x7f")), Catch::Contains("beyond the end"));
  // Hostile nesting (a million tuples deep) and a self-containing list: errors, not crashes.
  CHECK_THROWS_WITH(parse(pickle("]" + std::string(1000000, '\x85'))), Catch::Contains("nested too deeply"));
  CHECK_THROWS_WITH(parse(pickle("]q\x00h\x00"s + "a")), Catch::Contains("nested too deeply"));
}

TEST_CASE("Tensor rebuild honours strides and offsets", "[checkpoint][pickle]") {
  // storage '0' = float32 [0..11]; tensor size (3, 2) stride (1, 3) offset 1 -> transposed view.
  auto storage = std::make_shared<std::vector<unsigned char>>(12 * 4);
  for (int i = 0; i < 12; ++i) {
    const float f = static_cast<float>(i);
    std::memcpy(storage->data() + 4 * i, &f, 4);
  }
  const std::string body =
      "ctorch._utils\n_rebuild_tensor_v2\n("s +
      "(X\x07\x00\x00\x00storagectorch\nFloatStorage\nX\x01\x00\x00\x00"s + "0X\x03\x00\x00\x00"s +
      "cpuK\x0c"s + "tQ"s + "K\x01K\x03K\x02\x86K\x01K\x03\x86\x89"s +
      "ccollections\nOrderedDict\n)RtR"s;
  const Value v = rasr::formats::parse_torch_pickle(
      pickle(body), [&](const std::string& key) {
        REQUIRE(key == "0");
        return std::shared_ptr<const std::vector<unsigned char>>(storage);
      },
      "strided.pkl");
  const Tensor& t = v.tensor();
  CHECK(t.shape() == std::vector<std::int64_t>{3, 2});
  CHECK(t.to_float32() == std::vector<float>{1, 4, 2, 5, 3, 6});
  // The same view reaching past the storage end is rejected.
  std::string too_far = body;
  too_far.replace(too_far.find(std::string("K\x01K\x03K\x02", 6)), 6, std::string("K\x07K\x03K\x02", 6));
  CHECK_THROWS_WITH(rasr::formats::parse_torch_pickle(
                        pickle(too_far), [&](const std::string&) {
                          return std::shared_ptr<const std::vector<unsigned char>>(storage);
                        },
                        "strided.pkl"),
                    Catch::Contains("beyond its storage"));
}

TEST_CASE("TorchArchive: deferred tensors read straight into the caller's memory, equal to the eager reader",
          "[checkpoint]") {
  const fs::path source = kData / "mast3r" / "model.pth";
  const Value eager = rasr::formats::load_torch_checkpoint(source);
  rasr::formats::TorchArchive archive(source);
  const Value lazy = archive.index();
  CHECK(lazy.at("args").at("model").as_string() == eager.at("args").at("model").as_string());
  const Value& state = lazy.at("model");
  REQUIRE(state.size() == eager.at("model").size());
  std::size_t deferred = 0;
  for (const auto& name : eager.at("model").dict().keys()) {
    INFO(name);
    const Tensor& want = eager.at("model").at(name).tensor();
    const Tensor& t = state.at(name).tensor();
    CHECK(t.shape() == want.shape());
    if (t.is_deferred()) {
      ++deferred;
      CHECK(t.raw() == nullptr);
      CHECK_THROWS_AS(t.to_float32(), rasr::InvalidArgument);
    }
    std::vector<unsigned char> bytes(t.nbytes());
    archive.read(t, bytes.data());
    CHECK(std::memcmp(bytes.data(), want.raw(), bytes.size()) == 0);
  }
  CHECK(deferred == state.size());  // a state_dict's tensors are contiguous
  archive.check_unchanged();
}

TEST_CASE("TorchArchive: a large stored record is CRC-checked in chunks over the threads, and damage is found",
          "[checkpoint][errors]") {
  // 24 MiB of distinct floats: three CRC chunks where the process has the CPUs for them.
  const std::size_t n = std::size_t(6) << 20;
  auto bytes = std::make_shared<std::vector<unsigned char>>(n * sizeof(float));
  for (std::size_t i = 0; i < n; ++i) {
    const float v = static_cast<float>(i);
    std::memcpy(bytes->data() + i * sizeof(float), &v, sizeof v);
  }
  rasr::formats::Dict state;
  state.insert("big", Value::from_tensor(Tensor(DType::float32, {static_cast<std::int64_t>(n)}, bytes)));
  rasr::formats::Dict root;
  root.insert("model", Value::from_dict(std::move(state), Value::Kind::ordered_dict));
  const fs::path good = fs::temp_directory_path() / fmt::format("rasr_crc_big_{}.pth", getpid());
  rasr::formats::save_torch_checkpoint(good, Value::from_dict(std::move(root)));
  {
    rasr::formats::TorchArchive archive(good);
    const Value index = archive.index();
    std::vector<unsigned char> read(bytes->size());
    archive.read(index.at("model").at("big").tensor(), read.data());
    CHECK(read == *bytes);
  }
  // One bit flipped in the middle of the payload: both readers refuse the record.
  std::string damaged = read_file(good);
  fs::remove(good);
  float pair[2] = {3000000.0f, 3000001.0f};
  const std::size_t at = damaged.find(std::string(reinterpret_cast<const char*>(pair), sizeof pair));
  REQUIRE(at != std::string::npos);
  damaged[at] ^= 0x01;
  const fs::path bad = write_temp("crc_big.pth", damaged);
  rasr::formats::TorchArchive archive(bad);
  const Value index = archive.index();
  std::vector<unsigned char> read(bytes->size());
  CHECK_THROWS_WITH(archive.read(index.at("model").at("big").tensor(), read.data()),
                    Catch::Contains(bad.string()) && Catch::Contains("CRC error"));
  CHECK_THROWS_AS(rasr::formats::load_torch_checkpoint(bad), rasr::FormatError);
}

TEST_CASE("TorchArchive: a file truncated or rewritten while open is an error naming it, never a signal",
          "[checkpoint][errors]") {
  const std::string bytes = read_file(kData / "mast3r" / "model.pth");
  const fs::path copy = write_temp("changing.pth", bytes);
  auto first_tensor = [](const Value& root) -> const Tensor& {
    const Value& state = root.at("model");
    return state.at(state.dict().keys().back()).tensor();
  };
  {
    rasr::formats::TorchArchive archive(copy);
    const Value index = archive.index();
    fs::resize_file(copy, bytes.size() / 2);  // truncated under the reader
    const Tensor& t = first_tensor(index);
    std::vector<unsigned char> out(t.nbytes());
    try {
      archive.read(t, out.data());
      FAIL("read a truncated file");
    } catch (const rasr::FormatError& e) {
      CHECK_THAT(e.what(), Catch::Contains(copy.string()));
      CHECK_THAT(e.what(), Catch::Contains("changed while it was being read"));
    }
    CHECK_THROWS_AS(archive.check_unchanged(), rasr::FormatError);
  }
  {
    std::ofstream(copy, std::ios::binary) << bytes;
    rasr::formats::TorchArchive archive(copy);
    const Value index = archive.index();
    // Rewritten in place with the same size: the modification time gives it away.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::ofstream(copy, std::ios::binary | std::ios::in | std::ios::out) << "PK";
    CHECK_THROWS_WITH(archive.check_unchanged(), Catch::Contains(copy.string()));
  }
  {
    // Replaced by a rename, or deleted: the open file is still the one read, whole.
    std::ofstream(copy, std::ios::binary) << bytes;
    rasr::formats::TorchArchive archive(copy);
    const Value index = archive.index();
    fs::remove(copy);
    const Tensor& t = first_tensor(index);
    std::vector<unsigned char> out(t.nbytes());
    archive.read(t, out.data());
    const Value eager = rasr::formats::load_torch_checkpoint(kData / "mast3r" / "model.pth");
    CHECK(std::memcmp(out.data(), first_tensor(eager).raw(), out.size()) == 0);
    archive.check_unchanged();
  }
}
