#pragma once
// Readers for the two loosely specified text formats that describe a MASt3R model: the Python
// constructor call stored in a .pth checkpoint and Hugging Face config.json with non-finite
// literals. No LibTorch: the backbone uses these, and the fuzz targets test them alone.
#include <string>

#include <nlohmann/json.hpp>

namespace rasr::formats {

// Parses a Python constructor call such as "AsymmetricMASt3R(enc_depth=24, img_size=(512, 512),
// depth_mode=('exp', -inf, inf))" into {"__class__": "AsymmetricMASt3R", "enc_depth": 24, ...}.
// Literals: numbers, strings, tuples/lists (as arrays), dicts, True/False/None, inf/nan,
// float('inf'). Throws rasr::ConfigError quoting `context` and the offset on a syntax error,
// on nesting deeper than 256 levels, and on strings that are not valid UTF-8.
nlohmann::json parse_python_call(const std::string& text, const std::string& context);
// JSON that may hold Infinity, -Infinity and NaN literals (Hugging Face config.json).
nlohmann::json parse_relaxed_json(const std::string& text, const std::string& context);

}  // namespace rasr::formats
