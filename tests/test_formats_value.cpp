// The checkpoint value tree: classes, builders, accessors, and first_difference (the comparison
// the round-trip tests rely on, so it must see every kind of difference).
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/formats/value.hpp"

using rasr::formats::DType;
using rasr::formats::first_difference;
using rasr::formats::Tensor;
using rasr::formats::Value;

namespace {

Value sample() {
  Value state = Value::from_dict({}, Value::Kind::ordered_dict);
  state.set("w", Value::from_tensor(Tensor::from_values({2, 2}, std::vector<float>{1, 2, 3, 4})));
  state.set("b", Value::from_tensor(Tensor::from_values({2}, std::vector<float>{0.5f, -0.5f})));
  Value args = Value::from_dict({}, Value::Kind::argparse_namespace);
  args.set("depth", Value::from_int(4));
  args.set("lr", Value::from_float(0.0));
  Value root = Value::from_dict();
  root.set("model_state_dict", state);
  root.set("args", args);
  root.set("mean", Value::from_list({Value::from_numpy_scalar(Tensor::from_values({}, std::vector<float>{1.5f}))}));
  root.set("centers", Value::from_ndarray(Tensor::from_values({3}, std::vector<double>{-1, 0, 1})));
  root.set("names", Value::from_strings({"a", "b"}));
  root.set("pair", Value::from_tuple({Value::from_bool(true), Value()}));
  return root;
}

}  // namespace

TEST_CASE("mappings and arrays of every class answer the same accessors") {
  const Value v = sample();
  CHECK(v.at("model_state_dict").kind() == Value::Kind::ordered_dict);
  CHECK(v.at("model_state_dict").is_dict());
  CHECK(v.at("model_state_dict").at("w").array({2, -1}).to_float32() == std::vector<float>{1, 2, 3, 4});
  CHECK(v.at("args").is_dict());
  CHECK(v.at("args").at("depth").as_int() == 4);
  CHECK(v.at("args").size() == 2);
  CHECK(v.at("mean").at(0).is_array());
  CHECK(v.at("mean").at(0).as_double() == 1.5);
  CHECK(v.at("mean").to_floats() == std::vector<float>{1.5f});
  CHECK(v.at("centers").to_doubles() == std::vector<double>{-1, 0, 1});
  CHECK(v.at("names").to_strings() == std::vector<std::string>{"a", "b"});
  CHECK(v.at("pair").at(0).as_bool());
  CHECK(std::string(Value::kind_name(Value::Kind::argparse_namespace)) == "argparse.Namespace");
  CHECK(rasr::formats::list_arrays(v).size() == 4);
  // A numpy array is no torch tensor.
  CHECK_THROWS_AS(v.at("centers").tensor(), rasr::ConfigError);
  CHECK_THROWS_AS(Value::from_numpy_scalar(Tensor::from_values({1}, std::vector<float>{1})), rasr::InvalidArgument);
  CHECK_THROWS_AS(Value::from_dict({}, Value::Kind::list), rasr::InvalidArgument);
}

TEST_CASE("set and push_back build trees; copies do not share changes") {
  Value d = Value::from_dict();
  d.set("a", Value::from_int(1));
  d.set("b", Value::from_int(2));
  d.set("a", Value::from_int(3));  // replaces in place, keeps the order
  CHECK(d.dict().keys() == std::vector<std::string>{"a", "b"});
  CHECK(d.at("a").as_int() == 3);
  Value copy = d;
  copy.set("c", Value());
  CHECK(d.size() == 2);
  CHECK(copy.size() == 3);

  Value l = Value::from_list();
  l.push_back(Value::from_int(1));
  Value l2 = l;
  l2.push_back(Value::from_int(2));
  CHECK(l.size() == 1);
  CHECK(l2.size() == 2);
  CHECK_THROWS_AS(Value().set("x", Value()), rasr::InvalidArgument);
  CHECK_THROWS_AS(Value::from_int(1).push_back(Value()), rasr::InvalidArgument);
}

TEST_CASE("Tensor::from_values copies the values with their dtype") {
  const Tensor t = Tensor::from_values({2, 3}, std::vector<std::int64_t>{1, 2, 3, 4, 5, -6});
  CHECK(t.dtype() == DType::int64);
  CHECK(t.shape() == std::vector<std::int64_t>{2, 3});
  CHECK(t.data<std::int64_t>()[5] == -6);
  CHECK(Tensor::from_values({}, std::vector<double>{2.5}).element(0) == 2.5);
  CHECK(Tensor::from_values({0}, std::vector<std::uint8_t>{}).numel() == 0);
  CHECK_THROWS_AS(Tensor::from_values({2}, std::vector<float>{1}), rasr::InvalidArgument);
  CHECK_THROWS_AS(Tensor::from_values({-2}, std::vector<float>{}), rasr::InvalidArgument);
}

TEST_CASE("first_difference finds class, key, order, scalar and array differences") {
  const Value a = sample();
  CHECK(first_difference(a, a).empty());
  CHECK(first_difference(a, sample()).empty());

  Value b = sample();
  b.set("args", Value::from_dict(b.at("args").dict()));  // Namespace -> dict, same items
  CHECK(first_difference(a, b) == "args: argparse.Namespace vs dict");

  b = sample();
  b.dict().find("model_state_dict")->dict().erase("w");
  b.dict().find("model_state_dict")->set("w", a.at("model_state_dict").at("w"));  // same items, new order
  CHECK(first_difference(a, b) == "model_state_dict: key 'w' vs 'b'");

  b = sample();
  b.dict().find("args")->set("lr", Value::from_float(-0.0));  // equal as doubles, not as bits
  CHECK(first_difference(a, b) == "args/lr: 0 vs -0");

  b = sample();
  b.set("centers", Value::from_ndarray(Tensor::from_values({3}, std::vector<double>{-1, 0, 1.0000000000000002})));
  CHECK(first_difference(a, b) == "centers: array values differ");

  b = sample();
  b.set("centers", Value::from_ndarray(Tensor::from_values({3}, std::vector<float>{-1, 0, 1})));
  CHECK(first_difference(a, b) == "centers: float64 [3] vs float32 [3]");

  b = sample();
  b.set("centers", Value::from_ndarray(Tensor::from_values({1, 3}, std::vector<double>{-1, 0, 1})));
  CHECK(first_difference(a, b) == "centers: float64 [3] vs float64 [1, 3]");

  b = sample();
  b.set("names", Value::from_strings({"a", "c"}));
  CHECK(first_difference(a, b) == "names/1: 'b' vs 'c'");

  b = sample();
  b.set("pair", Value::from_list({Value::from_bool(true), Value()}));
  CHECK(first_difference(a, b) == "pair: tuple vs list");

  b = sample();
  b.set("extra", Value());
  CHECK(first_difference(a, b) == "<root>: 6 vs 7 keys");
}
