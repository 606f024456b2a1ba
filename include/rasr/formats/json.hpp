#pragma once
// JSON parsing under the nesting limit (rasr/formats/limits.hpp), for every JSON rasr reads:
// the depth is checked while parsing, so no deeper value ever exists to be recursed over (a copy,
// a dump, a comparison), and errors quote values through json_excerpt, never whole.
#include <fmt/format.h>

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "rasr/formats/limits.hpp"

namespace rasr::formats {
namespace detail {
struct JsonTooDeep {};  // thrown by the parse callback, caught in parse_json
}  // namespace detail

// `text` parsed as JSON (Json: nlohmann::json, or ordered_json to keep key order). Throws Error
// (a rasr::Error class taking a message) as "<source>: invalid JSON at byte N: ..." or
// "<source>: nested deeper than 256 levels".
template <class Error, class Json = nlohmann::json>
Json parse_json(std::string_view text, const std::string& source) {
  const typename Json::parser_callback_t limit = [](int depth, typename Json::parse_event_t event, Json&) {
    // `depth` counts the containers open around this one.
    if ((event == Json::parse_event_t::object_start || event == Json::parse_event_t::array_start) &&
        static_cast<std::size_t>(depth) >= kMaxNestingDepth) {
      throw detail::JsonTooDeep{};
    }
    return true;
  };
  try {
    return Json::parse(text.begin(), text.end(), limit);
  } catch (const detail::JsonTooDeep&) {
    throw Error(fmt::format("{}: nested deeper than {} levels", source, kMaxNestingDepth));
  } catch (const typename Json::parse_error& e) {
    throw Error(fmt::format("{}: invalid JSON at byte {}: {}", source, e.byte, e.what()));
  } catch (const typename Json::exception& e) {
    // e.g. out_of_range 406: a number beyond double's range.
    throw Error(fmt::format("{}: invalid JSON: {}", source, e.what()));
  }
}

// A value as an error message may quote it: a number, true/false/null, a string of at most 40
// characters (longer ones cut with "..."), or "an object of N keys" / "an array of N values".
template <class Json>
std::string json_excerpt(const Json& value) {
  if (value.is_object()) return fmt::format("an object of {} keys", value.size());
  if (value.is_array()) return fmt::format("an array of {} values", value.size());
  if (value.is_string()) {
    const auto& s = value.template get_ref<const std::string&>();
    if (s.size() > 40) return Json(s.substr(0, 40)).dump(-1, ' ', false, Json::error_handler_t::replace) + "...";
  }
  return value.dump(-1, ' ', false, Json::error_handler_t::replace);
}

}  // namespace rasr::formats
