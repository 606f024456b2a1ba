// The table of bad inputs: one case per class of hostile or broken file, each checked for the
// exception type and for a message that names the file (or source) and the place (row, line,
// column, key, byte or offset). The runner fails when a case stops throwing, throws something
// else, or when the table shrinks, so it cannot pass vacuously. docs/reliability.md lists the
// same classes.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <typeinfo>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rasr/error.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/batch/evaluation.hpp"
#include "rasr/io/frozen_manifest.hpp"
#include "rasr/batch/merge.hpp"
#include "rasr/io/shard_identity.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/formats/literal.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/formats/safetensors.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/io/result_txt.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using namespace std::string_literals;
using nlohmann::json;

namespace {

const fs::path kData = RASR_TEST_DATA;
const fs::path kSource = RASR_SOURCE_DIR;
const fs::path kRelease = kSource / "models" / "rasr-pairuav-2026";

const fs::path& scratch() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("rasr_test_bad_inputs_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

fs::path file(const std::string& name, const std::string& bytes) {
  const fs::path p = scratch() / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
  return p;
}

// A .npy file with the given header dict text and data bytes.
std::string npy(const std::string& dict, const std::string& data) {
  std::string header = dict;
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY\x01\x00"s;
  out.push_back(static_cast<char>(header.size() & 0xff));
  out.push_back(static_cast<char>(header.size() >> 8));
  return out + header + data;
}

// A safetensors file with the given header JSON and data bytes.
std::string safetensors(const json& header, const std::string& data) {
  const std::string text = header.dump();
  std::string out(8, '\0');
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((text.size() >> (8 * i)) & 0xff);
  return out + text + data;
}

std::string from_hex(const std::string& hex) {
  std::string out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) out.push_back(static_cast<char>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return out;
}

// A protocol-2 pickle around `body`.
std::string pickle(const std::string& body) { return "\x80\x02"s + body + "."; }

rasr::formats::Value run_pickle(const std::string& body) {
  auto storage = std::make_shared<std::vector<unsigned char>>(64);
  return rasr::formats::parse_torch_pickle(
      pickle(body), [&](const std::string&) { return std::shared_ptr<const std::vector<unsigned char>>(storage); },
      "hostile.pkl");
}

// A pickle calling _rebuild_tensor_v2 on a 16-float storage with the given size and stride text
// (pickle opcodes producing tuples), e.g. "K\x02\x85" for (2,).
std::string tensor_pickle(const std::string& numel, const std::string& size, const std::string& stride) {
  return "ctorch._utils\n_rebuild_tensor_v2\n(" "(X\x07\x00\x00\x00storagectorch\nFloatStorage\n"s +
         "X\x01\x00\x00\x00" "0X\x03\x00\x00\x00" "cpu"s + numel + "tQK\x00"s + size + stride +
         "\x89" "ccollections\nOrderedDict\n)RtR"s;
}
// An 8-byte little-endian LONG1 integer opcode.
std::string long8(std::uint64_t v) {
  std::string s = "\x8a\x08"s;
  for (int i = 0; i < 8; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  return s;
}

// The release calibration's four head files and a heading file, from CSV rows given as text.
rasr::batch::CalibrateFilesOptions calibrate_inputs(const std::string& name, const std::string& range_a,
                                                 const std::string& heading) {
  rasr::batch::CalibrateFilesOptions o;
  const std::string meta = "manifest_index,scene_id,pair_id,image_a,image_b,";
  for (const char* h : {"a", "b", "c", "d"}) {
    const std::string value = std::string(h) == "a" ? range_a : "3.5";
    o.head_csvs.push_back(file(name + "/distance_head_" + h + ".csv",
                               meta + "range_pred\r\n0,s,p0,x.jpg,y.jpg,1.0\r\n1,s,p1,x.jpg,z.jpg," + value + "\r\n"));
  }
  o.heading_csv = file(name + "/heading.csv", meta + "heading_pred\r\n0,s,p0,x.jpg,y.jpg,10\r\n1,s,p1,x.jpg,z.jpg," +
                                                  heading + "\r\n");
  o.out_dir = scratch() / name / "out";
  o.progress = false;
  return o;
}

void calibrate(const rasr::batch::CalibrateFilesOptions& o) {
  rasr::batch::calibrate_files(
      rasr::io::load_calibration(kRelease / "lastmeter_config.json", kRelease / "heading_transform.json"), o);
}

json release_config() { return rasr::io::read_json_file(kRelease / "lastmeter_config.json"); }

std::string png(const cv::Mat& image, const std::string& name) {
  const fs::path p = scratch() / name;
  REQUIRE(cv::imwrite(p.string(), image));
  return p.string();
}

// JSON text nested `depth` arrays deep around a 0.
std::string nested(std::size_t depth) { return std::string(depth, '[') + "0" + std::string(depth, ']'); }

// A named pipe with no writer: a blocking open of it for reading never returns.
fs::path fifo(const std::string& name) {
  const fs::path p = scratch() / name;
  fs::create_directories(p.parent_path());
  fs::remove(p);
  REQUIRE(::mkfifo(p.c_str(), 0600) == 0);
  return p;
}

fs::path folder(const std::string& name) {
  const fs::path p = scratch() / name;
  fs::create_directories(p);
  return p;
}

// A file of `size` bytes that takes no disk space (all zero bytes), after `prefix`.
fs::path sparse(const std::string& name, const std::string& prefix, std::uint64_t size) {
  const fs::path p = file(name, prefix);
  fs::resize_file(p, size);
  return p;
}

std::string identity_json(const std::string& num_shards, const std::string& digest) {
  return R"({"num_shards": )" + num_shards + R"(, "shard_id": 0, "total_pairs": 4, "shard_rows": 2, "pair_list_sha256": ")" +
         digest + "\"}\n";
}
const std::string kDigest(64, 'a');

// The kind of rasr::Error a case must throw (its class: FormatError, InputError, ConfigError).
using Type = rasr::ErrorKind;

struct Case {
  std::string klass;                  // the class of bad input (docs/reliability.md's table)
  std::string what;                   // this instance
  Type type;                          // the rasr::Error subclass it must throw
  std::function<void()> run;
  std::vector<std::string> message;   // substrings the message must hold: the file and the place
};

std::vector<Case> cases() {
  std::vector<Case> t;
  const auto path = [](const std::string& name) { return (scratch() / name).string(); };
  const std::string tiny_pt = slurp(kSource / "fuzz" / "corpus" / "pickle" / "seed_tiny.pt");
  REQUIRE(tiny_pt.size() > 500);

  // --- truncated, empty or zero-length files of every format
  t.push_back({"truncated, empty or zero-length", "empty .pt", Type::format,
               [=] { rasr::formats::load_torch_checkpoint(file("empty.pt", "")); }, {path("empty.pt"), "bad magic"}});
  t.push_back({"truncated, empty or zero-length", "truncated .pt", Type::format,
               [=] { rasr::formats::load_torch_checkpoint(file("cut.pt", tiny_pt.substr(0, tiny_pt.size() / 2))); },
               {path("cut.pt"), "zip"}});
  t.push_back({"truncated, empty or zero-length", "empty safetensors", Type::format,
               [=] { rasr::formats::SafetensorsFile(file("empty.safetensors", "")); },
               {path("empty.safetensors"), "shorter than its 8-byte header length"}});
  t.push_back({"truncated, empty or zero-length", "truncated safetensors header", Type::format,
               [=] { rasr::formats::SafetensorsFile(file("cut.safetensors", safetensors({{"a", 1}}, "").substr(0, 12))); },
               {path("cut.safetensors"), "header length 7 exceeds the file size"}});
  t.push_back({"truncated, empty or zero-length", "empty .npy", Type::format,
               [=] { rasr::formats::read_npy(file("empty.npy", "")); }, {path("empty.npy"), "bad magic"}});
  t.push_back({"truncated, empty or zero-length", "truncated .npy data", Type::format,
               [=] { rasr::formats::read_npy(file("cut.npy", npy("{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }", "abcd"))); },
               {path("cut.npy"), "needs 16 bytes, file has 4"}});
  t.push_back({"truncated, empty or zero-length", "empty CSV", Type::invalid_input,
               [=] { rasr::io::CsvReader(file("empty.csv", "")); }, {path("empty.csv"), "empty file"}});
  t.push_back({"truncated, empty or zero-length", "empty JSON config", Type::config,
               [=] { rasr::io::load_calibration_config(file("empty.json", "")); },
               {path("empty.json"), "invalid JSON at byte"}});
  t.push_back({"truncated, empty or zero-length", "truncated pair JSON", Type::invalid_input,
               [=] { rasr::io::read_pair_json(file("s/0001.json", "{\"image_a\": \"a.png\", \"ima")); },
               {path("s/0001.json"), "not valid JSON"}});
  t.push_back({"truncated, empty or zero-length", "truncated model string", Type::config,
               [] { rasr::formats::parse_python_call("AsymmetricMASt3R(enc_depth=(1, 2", "ckpt.pth: args/model"); },
               {"ckpt.pth: args/model", "offset 32"}});
  t.push_back({"truncated, empty or zero-length", "zero-byte image", Type::invalid_input,
               [=] { rasr::image::load_image(file("zero.png", "")); }, {path("zero.png"), "cannot decode"}});

  // --- a wrong magic
  t.push_back({"wrong magic", ".pt that is not a zip", Type::format,
               [=] { rasr::formats::load_torch_checkpoint(file("magic.pt", "PX" + tiny_pt.substr(2))); },
               {path("magic.pt"), "bad magic"}});
  t.push_back({"wrong magic", ".npy", Type::format,
               [=] { rasr::formats::read_npy(file("magic.npy", "\x93NUMPX\x01\x00\x10\x00{}")); }, {path("magic.npy"), "bad magic"}});

  // --- a CRC error
  t.push_back({"CRC error", "a flipped byte in a stored .pt record", Type::format,
               [=] {
                 std::string bad = tiny_pt;
                 const float six = 6.0f;
                 const auto at = bad.find(std::string(reinterpret_cast<const char*>(&six), 4));
                 REQUIRE(at != std::string::npos);
                 bad[at] ^= 0x40;
                 rasr::formats::load_torch_checkpoint(file("crc.pt", bad));
               },
               {path("crc.pt"), "tiny/data/0", "CRC"}});

  // --- hostile pickles
  t.push_back({"hostile pickle", "unknown global", Type::format, [] { run_pickle("cos\nsystem\n)R"); },
               {"hostile.pkl", "byte 2", "unsupported global 'os.system'"}});
  t.push_back({"hostile pickle", "deep nesting", Type::format, [] { run_pickle("]" + std::string(100000, '\x85')); },
               {"hostile.pkl", "nested too deeply"}});
  t.push_back({"hostile pickle", "memo abuse: 2^60 values from shared lists", Type::format,
               [] {
                 std::string body = "K\x01";
                 for (int i = 0; i < 60; ++i) body += "q"s + char(i) + "0(h"s + char(i) + "h"s + char(i) + "l";
                 run_pickle(body);
               },
               {"hostile.pkl", "memo abuse"}});
  t.push_back({"hostile pickle", "memo abuse: a huge memo index", Type::format,
               [] { run_pickle("Nr\xff\xff\xff\x7f"s); }, {"hostile.pkl", "byte 3", "memo index 2147483647 out of range"}});
  t.push_back({"hostile pickle", "self-containing list", Type::format, [] { run_pickle("]q\x00h\x00"s + "a"); },
               {"hostile.pkl", "nested too deeply"}});
  t.push_back({"hostile pickle", "huge storage size", Type::format,
               [] { run_pickle(tensor_pickle(long8(std::uint64_t{1} << 62), "K\x02\x85", "K\x01\x85")); },
               {"hostile.pkl", "storage record '0'", "more than fit in 64 bits"}});
  t.push_back({"hostile pickle", "huge tensor sizes", Type::format,
               [] { run_pickle(tensor_pickle("K\x10", long8(1ull << 32) + long8(1ull << 32) + "\x86", "K\x01K\x01\x86")); },
               {"hostile.pkl", "more elements than fit in 64 bits"}});
  t.push_back({"hostile pickle", "huge strides", Type::format,
               [] { run_pickle(tensor_pickle("K\x10", "K\x02K\x02\x86", long8(1ull << 62) + "K\x01\x86")); },
               {"hostile.pkl", "reaches beyond its storage '0'"}});
  t.push_back({"hostile pickle", "expanded view (stride 0) claiming memory", Type::format,
               [] { run_pickle(tensor_pickle("K\x10", long8(1ull << 40) + "\x85", "K\x00\x85"s)); },
               {"hostile.pkl", "expanded views are not supported"}});

  // --- wrong dtypes and byte orders
  t.push_back({"wrong dtype or byte order", ".npy complex dtype", Type::format,
               [=] { rasr::formats::read_npy(file("c16.npy", npy("{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }", std::string(16, '\0')))); },
               {path("c16.npy"), "unsupported .npy element type '<c16'"}});
  t.push_back({"wrong dtype or byte order", ".npy of int64 where floats are needed", Type::format,
               [=] { rasr::formats::read_npy_float(file("i8.npy", npy("{'descr': '<i8', 'fortran_order': False, 'shape': (1,), }", std::string(8, '\0')))); },
               {path("i8.npy"), "holds int64, expected float32 or float64"}});
  t.push_back({"wrong dtype or byte order", "safetensors dtype", Type::format,
               [=] { rasr::formats::SafetensorsFile(file("c64.safetensors", safetensors({{"w", {{"dtype", "C64"}, {"shape", {1}}, {"data_offsets", {0, 8}}}}}, std::string(8, '\0')))); },
               {path("c64.safetensors"), "tensor 'w'", "unsupported dtype"}});
  t.push_back({"wrong dtype or byte order", "big-endian numpy array in a checkpoint", Type::format,
               [] {
                 // _reconstruct(ndarray, (0,), b"b") built with (1, (1,), dtype("f4") with ">" order, False, 4 bytes).
                 run_pickle(from_hex("636e756d70792e636f72652e6d756c746961727261790a5f7265636f6e7374727563740a636e756d70790a6e6461727261790a4b00854301628752284b014b0185636e756d70790a64747970650a5802000000663489888752284b0358010000003e4e4e4e4affffffff4affffffff4b0074628943040000803f7462"));
               },
               {"hostile.pkl", "big-endian numpy arrays are not supported"}});

  // --- overlapping safetensors offsets and negative dims
  t.push_back({"overlapping offsets or negative dims", "safetensors overlap", Type::format,
               [=] {
                 rasr::formats::SafetensorsFile(file("overlap.safetensors",
                     safetensors({{"a", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {0, 8}}}},
                                  {"b", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {4, 12}}}}}, std::string(12, '\0'))));
               },
               {path("overlap.safetensors"), "tensor 'b'", "overlap tensor 'a'"}});
  t.push_back({"overlapping offsets or negative dims", "safetensors negative dim", Type::format,
               [=] { rasr::formats::SafetensorsFile(file("neg.safetensors", safetensors({{"a", {{"dtype", "F32"}, {"shape", {-1}}, {"data_offsets", {0, 4}}}}}, std::string(4, '\0')))); },
               {path("neg.safetensors"), "tensor 'a'", "bad shape [-1]"}});
  t.push_back({"overlapping offsets or negative dims", ".npy negative dim", Type::format,
               [=] { rasr::formats::read_npy(file("neg.npy", npy("{'descr': '<f4', 'fortran_order': False, 'shape': (-1,), }", ""))); },
               {path("neg.npy"), "bad shape entry"}});

  // --- a shape whose product overflows
  t.push_back({"shape product overflows", ".npy", Type::format,
               [=] { rasr::formats::read_npy(file("ovf.npy", npy("{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296), }", ""))); },
               {path("ovf.npy"), "more elements than fit in 64 bits"}});
  t.push_back({"shape product overflows", ".npy dimension beyond 64 bits", Type::format,
               [=] { rasr::formats::read_npy(file("huge.npy", npy("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,), }", ""))); },
               {path("huge.npy"), "dimension 99999999999999999999 does not fit in 64 bits"}});
  t.push_back({"shape product overflows", "safetensors", Type::format,
               [=] { rasr::formats::SafetensorsFile(file("ovf.safetensors", safetensors({{"a", {{"dtype", "F32"}, {"shape", {1ull << 62, 4}}, {"data_offsets", {0, 0}}}}}, ""))); },
               {path("ovf.safetensors"), "tensor 'a'", "more than fit in 64 bits"}});
  t.push_back({"shape product overflows", "safetensors extent above 2^63", Type::format,
               [=] { rasr::formats::SafetensorsFile(file("u64.safetensors", safetensors({{"a", {{"dtype", "F32"}, {"shape", {std::uint64_t{1} << 63}}, {"data_offsets", {0, 0}}}}}, ""))); },
               {path("u64.safetensors"), "tensor 'a'", "bad shape"}});

  // --- NaN / inf in numeric inputs
  t.push_back({"NaN or inf", "range_pred in a head CSV", Type::invalid_input,
               [=] { calibrate(calibrate_inputs("nan_range", "nan", "5")); },
               {path("nan_range/distance_head_a.csv"), "row 2 (line 3), column 'range_pred'", "not finite"}});
  t.push_back({"NaN or inf", "heading_pred in the heading CSV", Type::invalid_input,
               [=] { calibrate(calibrate_inputs("inf_heading", "2.5", "inf")); },
               {path("inf_heading/heading.csv"), "row 2 (line 3), column 'heading_pred'", "not finite"}});
  t.push_back({"NaN or inf", "a pair JSON label", Type::invalid_input,
               [=] { rasr::io::read_pair_json(file("s/0002.json", R"({"image_a": "a", "image_b": "b", "range_num": "-inf"})")); },
               {path("s/0002.json"), "key 'range_num' is not finite"}});
  t.push_back({"NaN or inf", "a calibration config number", Type::config,
               [] {
                 json c = release_config();
                 c["params"]["2"]["neg"]["bias"] = std::numeric_limits<double>::infinity();
                 rasr::io::parse_calibration_config(c, "lastmeter_config.json");
               },
               {"lastmeter_config.json", "/params/2/neg", "must be finite"}});

  // --- config keys misspelled, unknown or missing
  t.push_back({"config key misspelled, unknown or missing", "misspelled heading key", Type::config,
               [] { rasr::io::parse_heading_transform(json{{"scael", 1.014}, {"bias", 1.2}}, "heading_transform.json"); },
               {"heading_transform.json", "/scael", "did you mean 'scale'"}});
  t.push_back({"config key misspelled, unknown or missing", "unknown key in a calibrator cell", Type::config,
               [] {
                 json c = release_config();
                 c["params"]["0"]["pos"]["slope"] = 1.0;
                 rasr::io::parse_calibration_config(c, "lastmeter_config.json");
               },
               {"lastmeter_config.json", "/params/0/pos/slope", "unknown key"}});
  t.push_back({"config key misspelled, unknown or missing", "missing key", Type::config,
               [] {
                 json c = release_config();
                 c["stacker_candidate"].erase("weights");
                 rasr::io::parse_calibration_config(c, "lastmeter_config.json");
               },
               {"lastmeter_config.json", "/stacker_candidate/weights", "missing key"}});
  t.push_back({"config key misspelled, unknown or missing", "model string key of the wrong type", Type::config,
               [] { rasr::formats::parse_python_call("AsymmetricMASt3R(enc_depth=99999999999999999999)", "ckpt.pth: args/model"); },
               {"ckpt.pth: args/model", "offset", "integers must fit in 64 bits"}});

  // --- unsorted cuts or cut points
  t.push_back({"unsorted cuts or cut points", "stacker boundaries", Type::config,
               [] {
                 json c = release_config();
                 auto& b = c["stacker_candidate"]["boundaries"];
                 std::swap(b[1], b[2]);
                 rasr::io::parse_calibration_config(c, "lastmeter_config.json");
               },
               {"lastmeter_config.json", "/stacker_candidate", "strictly increasing"}});
  t.push_back({"unsorted cuts or cut points", "spread std_cuts", Type::config,
               [] {
                 json c = release_config();
                 for (auto& [key, seg] : c["segment_params"].items()) {
                   if (seg["std_cuts"].size() >= 2) {
                     std::swap(seg["std_cuts"][0], seg["std_cuts"][1]);
                     seg["std_cuts"][0] = seg["std_cuts"][1].get<double>() + 1.0;
                     break;
                   }
                 }
                 rasr::io::parse_calibration_config(c, "lastmeter_config.json");
               },
               {"lastmeter_config.json", "/segment_params/", "std_cuts must be non-decreasing"}});

  // --- images
  t.push_back({"image", "not an image", Type::invalid_input,
               [=] { rasr::image::load_image(file("text.png", "this is not a PNG")); }, {path("text.png"), "cannot decode"}});
  // Small images are scaled up to the working size; one 1 pixel wide stays narrower than a patch.
  t.push_back({"image", "too small for one patch", Type::invalid_input,
               [=] { rasr::image::load_image(png(cv::Mat(64, 1, CV_8UC3, cv::Scalar(1, 2, 3)), "thin.png")); },
               {path("thin.png"), "a 1x64 image at working size 512 leaves no whole 16-pixel patch"}});

  // --- strict tables
  t.push_back({"malformed table", "unterminated quote", Type::invalid_input,
               [=] { rasr::io::CsvReader r(file("q.csv", "a,b\n1,\"2\n")); while (r.next()) {} },
               {path("q.csv"), "row 1 (line 2), column 'b'", "unterminated quote"}});
  t.push_back({"malformed table", "a quote inside an unquoted field", Type::invalid_input,
               [=] { rasr::io::CsvReader r(file("q2.csv", "a,b\n1,2\"x\"\n")); while (r.next()) {} },
               {path("q2.csv"), "row 1 (line 2), column 'b'", "quote inside an unquoted field"}});
  t.push_back({"malformed table", "a row with an extra field", Type::invalid_input,
               [=] { rasr::io::CsvReader r(file("x.csv", "a,b\n1,2\n1,2,3\n")); while (r.next()) {} },
               {path("x.csv"), "row 2 (line 3), column 3", "has 3 fields, the header has 2"}});
  t.push_back({"malformed table", "duplicate header names", Type::invalid_input,
               [=] { rasr::io::CsvReader(file("d.csv", "range_pred,range_pred\n1,2\n")); },
               {path("d.csv"), "header (line 1), column 2", "duplicate column name 'range_pred'"}});
  t.push_back({"malformed table", "heading file with fewer rows than the head files", Type::invalid_input,
               [=] {
                 auto o = calibrate_inputs("short_heading", "2.5", "5");
                 file("short_heading/heading.csv", "manifest_index,scene_id,pair_id,image_a,image_b,heading_pred\r\n0,s,p0,x.jpg,y.jpg,10\r\n");
                 calibrate(o);
               },
               {path("short_heading/heading.csv"), "ends after 1 data rows (line 2)"}});
  t.push_back({"malformed table", "metadata mismatch between heading and head files", Type::invalid_input,
               [=] {
                 auto o = calibrate_inputs("mismatch", "2.5", "5");
                 file("mismatch/heading.csv", "manifest_index,scene_id,pair_id,image_a,image_b,heading_pred\r\n0,s,p0,x.jpg,y.jpg,10\r\n1,s,p9,x.jpg,z.jpg,5\r\n");
                 calibrate(o);
               },
               {path("mismatch/heading.csv"), "row 2 (line 3), column 'pair_id'", "'p9' here but 'p1'"}});

  // --- nesting deeper than the limit (formats/limits.hpp), refused while parsing: recursing over
  // the value afterwards (a copy of an unknown key, a dump into a message) would overflow the stack
  const std::string deep = nested(1000000);
  t.push_back({"nesting deeper than the limit", "heading_transform.json, an unknown key", Type::config,
               [=] { rasr::io::load_heading_transform(file("deep/heading_transform.json", R"({"scale": 1.0, "note": )" + deep + "}")); },
               {path("deep/heading_transform.json"), "nested deeper than 256 levels"}});
  t.push_back({"nesting deeper than the limit", "lastmeter_config.json, an unknown top-level key", Type::config,
               [=] {
                 std::string text = slurp(kRelease / "lastmeter_config.json");
                 text.insert(text.find('{') + 1, R"("provenance": )" + deep + ",");
                 rasr::io::load_calibration_config(file("deep/lastmeter_config.json", text));
               },
               {path("deep/lastmeter_config.json"), "nested deeper than 256 levels"}});
  t.push_back({"nesting deeper than the limit", "safetensors header metadata", Type::format,
               [=] {
                 const std::string header = R"({"__metadata__": {"m": )" + deep + "}}";
                 std::string bytes(8, '\0');
                 for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
                 rasr::formats::SafetensorsFile(file("deep.safetensors", bytes + header));
               },
               {path("deep.safetensors"), "header", "nested deeper than 256 levels"}});
  t.push_back({"nesting deeper than the limit", "shard identity", Type::invalid_input,
               [=] {
                 file("deep/shard.csv.shard.json", R"({"num_shards": )" + deep + "}");
                 rasr::io::read_shard_identity(scratch() / "deep" / "shard.csv");
               },
               {path("deep/shard.csv.shard.json"), "nested deeper than 256 levels"}});
  t.push_back({"nesting deeper than the limit", "frozen manifest", Type::invalid_input,
               [=] { rasr::io::read_frozen_manifest(file("deep/manifest.json", R"({"files": )" + deep + "}")); },
               {path("deep/manifest.json"), "nested deeper than 256 levels"}});
  t.push_back({"nesting deeper than the limit", "pair JSON", Type::invalid_input,
               [=] { rasr::io::read_pair_json(file("deep/s/0001.json", R"({"image_a": )" + deep + "}")); },
               {path("deep/s/0001.json"), "nested deeper than 256 levels"}});
  t.push_back({"nesting deeper than the limit", "one level past the limit", Type::config,
               [=] { rasr::io::parse_json_text(nested(rasr::formats::kMaxNestingDepth + 1), "limit.json"); },
               {"limit.json", "nested deeper than 256 levels"}});

  // --- special files where a file is expected: never a blocking open, an error naming the file
  t.push_back({"not a regular file", "shard identity that is a FIFO (rasr-merge)", Type::invalid_input,
               [=] {
                 fifo("special/t.csv.shard.json");
                 rasr::io::read_shard_identity(scratch() / "special" / "t.csv");
               },
               {path("special/t.csv.shard.json"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", "frozen manifest that is a FIFO", Type::invalid_input,
               [=] { rasr::io::read_frozen_manifest(fifo("special/manifest.json")); },
               {path("special/manifest.json"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", "CSV that is a FIFO", Type::invalid_input,
               [=] { rasr::io::CsvReader(fifo("special/table.csv")); },
               {path("special/table.csv"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", "config that is a FIFO", Type::config,
               [=] { rasr::io::load_calibration_config(fifo("special/lastmeter_config.json")); },
               {path("special/lastmeter_config.json"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", "safetensors that is a FIFO", Type::format,
               [=] { rasr::formats::SafetensorsFile(fifo("special/w.safetensors")); },
               {path("special/w.safetensors"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", ".npy that is a FIFO", Type::invalid_input,
               [=] { rasr::formats::read_npy(fifo("special/a.npy")); },
               {path("special/a.npy"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", "result.txt that is a FIFO (rasr-eval)", Type::invalid_input,
               [=] { rasr::io::load_result_txt(fifo("special/result.txt")); },
               {path("special/result.txt"), "a named pipe (FIFO), not a regular file"}});
  t.push_back({"not a regular file", "image that is a FIFO", Type::invalid_input,
               [=] { rasr::image::load_image(fifo("special/frame.png")); },
               {path("special/frame.png"), "not a regular file"}});
  t.push_back({"not a regular file", "config that is a directory", Type::config,
               [=] { rasr::io::load_heading_transform(folder("special/heading_transform.json")); },
               {path("special/heading_transform.json"), "a directory, not a regular file"}});
  t.push_back({"not a regular file", "CSV that is a directory", Type::invalid_input,
               [=] { rasr::io::CsvReader(folder("special/dir.csv")); },
               {path("special/dir.csv"), "a directory, not a regular file"}});
  t.push_back({"not a regular file", ".pt that is a directory", Type::format,
               [=] { rasr::formats::load_torch_checkpoint(folder("special/model.pt")); },
               {path("special/model.pt"), "a directory, not a regular file"}});
  t.push_back({"not a regular file", "shard identity that is a directory", Type::invalid_input,
               [=] {
                 folder("special/d.csv.shard.json");
                 rasr::io::read_shard_identity(scratch() / "special" / "d.csv");
               },
               {path("special/d.csv.shard.json"), "a directory, not a regular file"}});

  // --- sizes and counts a file claims, checked against the limits and the file's real size
  t.push_back({"size or count beyond the limit", "shard count from shard.json", Type::invalid_input,
               [=] {
                 file("counts/t.csv.shard.json", identity_json("1000000000000", kDigest));
                 rasr::io::read_shard_identity(scratch() / "counts" / "t.csv");
               },
               {path("counts/t.csv.shard.json"), "num_shards 1000000000000 is not from 1 to 10000000"}});
  t.push_back({"size or count beyond the limit", "two million missing shards: a capped list", Type::invalid_input,
               [=] {
                 const fs::path table = file("counts/s0.csv", "manifest_index,x\n0,1\n1,2\n");
                 rasr::io::ShardIdentity id;
                 id.num_shards = 2'000'000;
                 id.total_pairs = 4'000'000;
                 id.shard_rows = 2;
                 id.pair_list_sha256 = kDigest;
                 rasr::io::write_shard_identity(table, id);
                 try {
                   rasr::batch::merge_shards({table}, scratch() / "counts" / "merged.csv", {});
                 } catch (const rasr::Error& e) {
                   CHECK(std::string(e.what()).size() < 400);
                   throw;
                 }
               },
               {"1999999 of the 2000000 shards missing", "shards 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, and 1999989 more"}});
  t.push_back({"size or count beyond the limit", "safetensors header length", Type::format,
               [=] {
                 std::string prefix(8, '\0');
                 const std::uint64_t n = rasr::formats::kMaxSafetensorsHeaderBytes + 1;
                 for (int i = 0; i < 8; ++i) prefix[i] = static_cast<char>((n >> (8 * i)) & 0xff);
                 rasr::formats::SafetensorsFile(sparse("big.safetensors", prefix, n + 64));
               },
               {path("big.safetensors"), "header length 100000001 exceeds the limit of 100000000 bytes"}});
  t.push_back({"size or count beyond the limit", "a JSON config larger than the limit", Type::config,
               [=] { rasr::io::load_calibration_config(sparse("big.json", "{", rasr::formats::kMaxJsonBytes + 1)); },
               {path("big.json"), "67108865 bytes, more than the 67108864 this file may hold"}});
  t.push_back({"size or count beyond the limit", "a CSV header without a line end", Type::invalid_input,
               [=] { rasr::io::CsvReader(sparse("noend.csv", "a,b", rasr::formats::kMaxCsvRecordBytes + (1 << 20))); },
               {path("noend.csv"), "line 1", "a record of more than 16777216 bytes without a line end"}});

  // --- torn and empty inputs: one rule for every table reader, no score of nothing
  t.push_back({"torn or empty input", "a calibrate input cut mid-number", Type::invalid_input,
               [=] {
                 auto o = calibrate_inputs("torn", "2.5", "5");
                 const std::string text = slurp(o.head_csvs[1]);
                 file("torn/distance_head_b.csv", text.substr(0, text.size() - 3));  // "3.5\r\n" -> "3."
                 calibrate(o);
               },
               {path("torn/distance_head_b.csv"), "row 2 (line 3)", "torn last line (no line end)"}});
  t.push_back({"torn or empty input", "a torn header", Type::invalid_input,
               [=] { rasr::io::CsvReader(file("torn_header.csv", "manifest_index,ran")); },
               {path("torn_header.csv"), "header (line 1)", "torn last line"}});
  t.push_back({"torn or empty input", "a torn result.txt", Type::invalid_input,
               [=] { rasr::io::load_result_txt(file("torn/result.txt", "20.000000 -2.500000\n-40.000000 5.0")); },
               {path("torn/result.txt"), "line 2", "torn last line"}});
  t.push_back({"torn or empty input", "an empty result.txt", Type::invalid_input,
               [=] { rasr::io::load_result_txt(file("empty/result.txt", "")); },
               {path("empty/result.txt"), "empty (no predictions)"}});
  t.push_back({"torn or empty input", "a header-only truth CSV", Type::invalid_input,
               [=] { rasr::batch::load_ground_truth(file("empty/truth.csv", "heading_num,range_num\n")); },
               {path("empty/truth.csv"), "no rows"}});
  t.push_back({"torn or empty input", "nan in result.txt", Type::invalid_input,
               [=] { rasr::io::load_result_txt(file("nan/result.txt", "20.0 -2.5\nnan 5.0\n")); },
               {path("nan/result.txt"), "line 2", "finite"}});
  t.push_back({"torn or empty input", "nothing to score", Type::invalid_input,
               [] { rasr::batch::evaluate({}, {}); }, {"batch::evaluate", "no pairs"}});
  t.push_back({"torn or empty input", "a metric that is not finite in the JSON report", Type::invalid_input,
               [] {
                 rasr::Metrics m;
                 m.count = 1;
                 m.final_score = std::numeric_limits<double>::infinity();
                 rasr::batch::metrics_json(m, {});
               },
               {"batch::metrics_json", "not finite"}});
  t.push_back({"torn or empty input", "a shard identity digest that is not hex", Type::invalid_input,
               [=] {
                 file("hex/t.csv.shard.json", identity_json("2", std::string(64, 'z')));
                 rasr::io::read_shard_identity(scratch() / "hex" / "t.csv");
               },
               {path("hex/t.csv.shard.json"), "pair_list_sha256"}});
  t.push_back({"torn or empty input", "a frozen manifest digest that is not hex", Type::invalid_input,
               [=] {
                 rasr::io::read_frozen_manifest(file("hex/manifest.json", R"({"files": [{"path": "a.csv", "bytes": 1, "sha256": ")" +
                                                                             std::string(64, 'G') + R"("}]})"));
               },
               {path("hex/manifest.json"), "files[0].sha256", "64 lower-case hex digits"}});
  t.push_back({"torn or empty input", "a frozen manifest name of the wrong type", Type::invalid_input,
               [=] {
                 rasr::io::read_frozen_manifest(file("hex/name.json", R"({"name": 5, "files": [{"path": "a.csv", "bytes": 1, "sha256": ")" +
                                                                         kDigest + R"("}]})"));
               },
               {path("hex/name.json"), "key \"name\" missing or not a string"}});
  return t;
}

}  // namespace

TEST_CASE("every bad input is a rasr::Error of its type that names the file and the place", "[bad_inputs]") {
  const auto table = cases();
  // The table itself is checked: shrinking it is a failure too.
  REQUIRE(table.size() >= 87);
  // A reader that opens a FIFO blocking would hang here: the alarm ends the run as a failure.
  ::alarm(300);
  std::size_t threw = 0;
  for (const Case& c : table) {
    INFO(c.klass << ": " << c.what);
    bool thrown = false;
    try {
      c.run();
    } catch (const rasr::Error& e) {
      thrown = true;
      INFO("message: " << e.what() << " (" << typeid(e).name() << ")");
      CHECK(rasr::to_string(e.kind()) == std::string(rasr::to_string(c.type)));
      for (const auto& part : c.message) {
        INFO("expected in the message: " << part);
        CHECK(std::string(e.what()).find(part) != std::string::npos);
      }
    } catch (const std::exception& e) {
      FAIL_CHECK("threw a non-rasr exception: " << typeid(e).name() << ": " << e.what());
      thrown = true;
    }
    if (!thrown) FAIL_CHECK("did not throw");
    threw += thrown ? 1 : 0;
  }
  CHECK(threw == table.size());
  ::alarm(0);
}

TEST_CASE("images the reference converts are decoded, not rejected", "[bad_inputs][image]") {
  // Grey, RGBA, 16-bit and EXIF-rotated images become 8-bit RGB as Pillow's convert("RGB") does.
  cv::Mat grey(32, 48, CV_8UC1);
  for (int y = 0; y < grey.rows; ++y)
    for (int x = 0; x < grey.cols; ++x) grey.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x * 5);
  const auto g = rasr::image::read_rgb(png(grey, "grey.png"));
  REQUIRE(g.width == 48);
  CHECK(g.row(3)[3 * 7] == 35);
  CHECK(g.row(3)[3 * 7 + 1] == 35);
  CHECK(g.row(3)[3 * 7 + 2] == 35);

  cv::Mat rgba(32, 48, CV_8UC4, cv::Scalar(10, 20, 30, 0));  // BGRA, fully transparent
  const auto a = rasr::image::read_rgb(png(rgba, "rgba.png"));
  CHECK(a.row(0)[0] == 30);  // alpha dropped, colour kept
  CHECK(a.row(0)[2] == 10);

  cv::Mat deep(32, 48, CV_16UC3, cv::Scalar(256 * 40, 256 * 80, 256 * 120));
  const auto d = rasr::image::read_rgb(png(deep, "deep.png"));
  CHECK(d.row(0)[0] == 120);
  CHECK(d.row(0)[2] == 40);

  // EXIF orientation 6 (rotate 90 degrees clockwise) on a 48x32 JPEG: decoded 32 wide, 48 high.
  std::vector<std::uint8_t> jpeg;
  REQUIRE(cv::imencode(".jpg", cv::Mat(32, 48, CV_8UC3, cv::Scalar(0, 0, 255)), jpeg));
  const std::uint8_t exif[] = {0xFF, 0xE1, 0x00, 0x22, 'E', 'x', 'i', 'f', 0, 0, 'I', 'I', 0x2A, 0, 8, 0, 0, 0,
                               1, 0, 0x12, 0x01, 3, 0, 1, 0, 0, 0, 6, 0, 0, 0, 0, 0, 0, 0};
  std::string bytes(jpeg.begin(), jpeg.begin() + 2);
  bytes.append(reinterpret_cast<const char*>(exif), sizeof exif);
  bytes.append(jpeg.begin() + 2, jpeg.end());
  const auto r = rasr::image::read_rgb(file("rotated.jpg", bytes));
  CHECK(r.width == 32);
  CHECK(r.height == 48);
}

