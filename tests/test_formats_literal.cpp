// The Python-literal and relaxed-JSON readers of model configs (rasr/formats/literal.hpp).
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "rasr/error.hpp"
#include "rasr/formats/literal.hpp"

using rasr::formats::parse_python_call;
using rasr::formats::parse_relaxed_json;

TEST_CASE("the .pth model string parser reads the released checkpoints' arguments", "[literal]") {
  // The string of MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth.
  const auto args = parse_python_call(
      "AsymmetricMASt3R(enc_depth=24, dec_depth=12, enc_embed_dim=1024, dec_embed_dim=768, enc_num_heads=16, "
      "dec_num_heads=12, pos_embed='RoPE100', patch_embed_cls='ManyAR_PatchEmbed', img_size=(512, 512), "
      "head_type='catmlp+dpt', output_mode='pts3d+desc24', depth_mode=('exp', -inf, inf), "
      "conf_mode=('exp', 1, inf), two_confs=True, desc_conf_mode=('exp', 0, inf), landscape_only=False)",
      "test");
  CHECK(args["__class__"] == "AsymmetricMASt3R");
  CHECK(args["enc_depth"] == 24);
  CHECK(args["img_size"] == nlohmann::json::array({512, 512}));
  CHECK(args["depth_mode"][0] == "exp");
  CHECK(std::isinf(args["depth_mode"][1].get<double>()));
  CHECK(args["depth_mode"][1].get<double>() < 0);
  CHECK(args["conf_mode"][1] == 1);
  CHECK(args["two_confs"] == true);
  CHECK(args["landscape_only"] == false);
  // Older spellings: float('inf'), -float('inf'), double quotes, a trailing comma, None.
  const auto old = parse_python_call("AsymmetricMASt3R(depth_mode=(\"exp\", -float('inf'), float('inf')), "
                                     "desc_conf_mode=None, mlp_ratio=4.0,)", "test");
  CHECK(old["depth_mode"][2].get<double>() == INFINITY);
  CHECK(old["depth_mode"][1].get<double>() == -INFINITY);
  CHECK(old["desc_conf_mode"].is_null());
  CHECK(old["mlp_ratio"] == 4.0);
  const auto json = parse_relaxed_json("{\"a\": [-Infinity, Infinity, NaN, 1e-3], \"b\": {\"c\": null}}", "j");
  CHECK(json["a"][0].get<double>() == -INFINITY);
  CHECK(std::isnan(json["a"][2].get<double>()));
  CHECK(json["a"][3] == 1e-3);
  CHECK_THROWS_WITH(parse_python_call("AsymmetricMASt3R(enc_depth=24, head_type=catmlp)", "ckpt.pth: args/model"),
                    Catch::Contains("ckpt.pth: args/model") && Catch::Contains("'catmlp'"));
  CHECK_THROWS_WITH(parse_python_call("AsymmetricMASt3R(enc_depth=(1, 2", "ctx"), Catch::Contains("ctx"));
}

TEST_CASE("model strings: escapes decode as Python's, nesting is bounded", "[literal]") {
  const auto v = parse_python_call("M(a='x\\by\\fz', b='\\u00e9\\ud83d\\ude00', c=\"q\\\"\")", "ctx");
  CHECK(v["a"] == "x\by\fz");
  CHECK(v["b"] == "\xc3\xa9\xf0\x9f\x98\x80");
  CHECK(v["c"] == "q\"");
  // 256 levels are fine, 257 are not.
  CHECK_NOTHROW(parse_relaxed_json(std::string(255, '[') + std::string(255, ']'), "ctx"));
  CHECK_THROWS_WITH(parse_relaxed_json(std::string(100000, '['), "deep.json"),
                    Catch::Contains("deep.json") && Catch::Contains("nesting deeper than 256"));
  CHECK_THROWS_WITH(parse_python_call("M(a='\\ud83d')", "ctx"), Catch::Contains("unpaired"));
  CHECK_THROWS_WITH(parse_python_call("M(a=1.2.3)", "ctx"), Catch::Contains("bad number '1.2.3'"));
}
