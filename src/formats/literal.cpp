// Recursive-descent reader for Python literals and JSON with non-finite literals.
#include "rasr/formats/literal.hpp"

#include <cctype>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/formats/limits.hpp"

namespace rasr::formats {
namespace {

using nlohmann::json;
constexpr double kInf = std::numeric_limits<double>::infinity();
// The one nesting limit (rasr/formats/limits.hpp) keeps hostile input off the stack.
constexpr int kMaxDepth = static_cast<int>(kMaxNestingDepth);

// Appends code point `cp` as UTF-8.
void append_utf8(std::string& out, unsigned cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xc0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xe0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  } else {
    out += static_cast<char>(0xf0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3f));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  }
}

// Length of the valid UTF-8 sequence starting at s[i], or 0.
std::size_t utf8_sequence(const std::string& s, std::size_t i) {
  const auto c = static_cast<unsigned char>(s[i]);
  std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  unsigned cp = n == 1 ? c : n == 2 ? (c & 0x1fu) : n == 3 ? (c & 0x0fu) : (c & 0x07u);
  for (std::size_t k = 1; k < n; ++k) {
    const auto t = static_cast<unsigned char>(s[i + k]);
    if ((t & 0xc0) != 0x80) return 0;
    cp = (cp << 6) | (t & 0x3fu);
  }
  static constexpr unsigned kMin[] = {0, 0, 0x80, 0x800, 0x10000};
  if (cp < kMin[n] || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;  // overlong, surrogate
  return n;
}

class LiteralParser {
 public:
  LiteralParser(const std::string& text, const std::string& context) : s_(text), context_(context) {}

  json parse_document(bool call) {
    json v = call ? parse_call_expression() : parse_value();
    skip();
    if (pos_ != s_.size()) fail("unexpected trailing text");
    return v;
  }

 private:
  const std::string& s_;
  const std::string& context_;
  std::size_t pos_ = 0;
  int depth_ = 0;

  // Counts one level of nesting for as long as it lives.
  struct Nested {
    LiteralParser& p;
    explicit Nested(LiteralParser& parser) : p(parser) {
      if (++p.depth_ > kMaxDepth) p.fail(fmt::format("nesting deeper than {} levels", kMaxDepth));
    }
    ~Nested() { --p.depth_; }
  };

  [[noreturn]] void fail(const std::string& what) const {
    const std::size_t at = std::min(pos_, s_.size());
    const std::size_t from = at > 30 ? at - 30 : 0;
    // The excerpt may cut a multi-byte character; json::dump elsewhere never sees it.
    throw ConfigError(fmt::format("{}: cannot parse model configuration: {} at offset {} (near \"{}\")",
                                  context_, what, at, s_.substr(from, 60)));
  }
  void skip() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  bool accept(char c) {
    skip();
    if (pos_ < s_.size() && s_[pos_] == c) { ++pos_; return true; }
    return false;
  }
  void expect(char c) {
    if (!accept(c)) fail(std::string("expected '") + c + "'");
  }
  char peek() {
    skip();
    return pos_ < s_.size() ? s_[pos_] : '\0';
  }
  std::string identifier() {
    skip();
    std::size_t start = pos_;
    while (pos_ < s_.size() && (std::isalnum(static_cast<unsigned char>(s_[pos_])) || s_[pos_] == '_' ||
                                s_[pos_] == '.'))
      ++pos_;
    return s_.substr(start, pos_ - start);
  }

  json parse_call_expression() {
    std::string name = identifier();
    if (name.empty()) fail("expected a class name");
    if (peek() != '(') fail("expected '(' after " + name);
    return parse_call_arguments(name);
  }

  // After NAME: "(" [value | key=value] {"," ...} ")".
  json parse_call_arguments(const std::string& name) {
    Nested nested(*this);
    expect('(');
    json kwargs = json::object();
    json positional = json::array();
    while (!accept(')')) {
      std::size_t save = pos_;
      std::string key = identifier();
      if (!key.empty() && accept('=')) {
        kwargs[key] = parse_value();
      } else {
        pos_ = save;
        positional.push_back(parse_value());
      }
      if (!accept(',')) { expect(')'); break; }
    }
    if (name == "float" && positional.size() == 1 && positional[0].is_string() && kwargs.empty()) {
      std::string v = positional[0].get<std::string>();
      for (auto& c : v) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (v == "inf" || v == "+inf" || v == "infinity") return kInf;
      if (v == "-inf" || v == "-infinity") return -kInf;
      if (v == "nan") return std::numeric_limits<double>::quiet_NaN();
      return to_double(v, "bad float() argument");
    }
    kwargs["__class__"] = name;
    if (!positional.empty()) kwargs["__args__"] = positional;
    return kwargs;
  }

  unsigned hex4() {
    if (pos_ + 4 > s_.size()) fail("bad \\u escape");
    unsigned code = 0;
    for (int k = 0; k < 4; ++k) {
      const char h = s_[pos_++];
      const int v = h >= '0' && h <= '9' ? h - '0' : h >= 'a' && h <= 'f' ? h - 'a' + 10
                    : h >= 'A' && h <= 'F' ? h - 'A' + 10 : -1;
      if (v < 0) fail("bad \\u escape");
      code = code * 16 + static_cast<unsigned>(v);
    }
    return code;
  }

  json parse_string() {
    const char quote = s_[pos_++];
    std::string out;
    while (true) {
      if (pos_ >= s_.size()) fail("unterminated string");
      char c = s_[pos_];
      if (c == quote) { ++pos_; break; }
      if (c != '\\') {
        const std::size_t n = utf8_sequence(s_, pos_);
        if (n == 0) fail("string is not valid UTF-8");
        out.append(s_, pos_, n);
        pos_ += n;
        continue;
      }
      ++pos_;
      if (pos_ >= s_.size()) fail("unterminated string");
      const char e = s_[pos_++];
      switch (e) {
        case 'n': out += '\n'; break;
        case 't': out += '\t'; break;
        case 'r': out += '\r'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case '0': out += '\0'; break;
        case '\\': case '\'': case '"': case '/': out += e; break;
        case 'u': {
          unsigned code = hex4();
          if (code >= 0xd800 && code <= 0xdbff) {  // a UTF-16 surrogate pair
            if (pos_ + 2 > s_.size() || s_[pos_] != '\\' || s_[pos_ + 1] != 'u') fail("unpaired \\u surrogate");
            pos_ += 2;
            const unsigned low = hex4();
            if (low < 0xdc00 || low > 0xdfff) fail("unpaired \\u surrogate");
            code = 0x10000 + ((code - 0xd800) << 10) + (low - 0xdc00);
          } else if (code >= 0xdc00 && code <= 0xdfff) {
            fail("unpaired \\u surrogate");
          }
          append_utf8(out, code);
          break;
        }
        default: fail(std::string("unknown escape '\\") + e + "'");
      }
    }
    return out;
  }

  json parse_sequence(char close) {
    Nested nested(*this);
    json arr = json::array();
    while (!accept(close)) {
      arr.push_back(parse_value());
      if (!accept(',')) { expect(close); break; }
    }
    return arr;
  }

  json parse_dict() {
    Nested nested(*this);
    json obj = json::object();
    while (!accept('}')) {
      json key = parse_value();
      expect(':');
      obj[key.is_string() ? key.get<std::string>() : key.dump()] = parse_value();
      if (!accept(',')) { expect('}'); break; }
    }
    return obj;
  }

  // The whole of `text` as a double; partial parses ("1.2.3") are errors, not 1.2.
  double to_double(const std::string& text, const std::string& what) {
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(text, &used);
    } catch (const std::exception&) {
      fail(what + " '" + text + "'");
    }
    if (used != text.size()) fail(what + " '" + text + "'");
    return v;
  }

  json parse_number() {
    std::size_t start = pos_;
    if (s_[pos_] == '-' || s_[pos_] == '+') ++pos_;
    bool is_float = false;
    while (pos_ < s_.size()) {
      char c = s_[pos_];
      if (std::isdigit(static_cast<unsigned char>(c))) { ++pos_; continue; }
      if (c == '.' || c == 'e' || c == 'E') { is_float = true; ++pos_; continue; }
      if ((c == '-' || c == '+') && (s_[pos_ - 1] == 'e' || s_[pos_ - 1] == 'E')) { ++pos_; continue; }
      break;
    }
    const std::string text = s_.substr(start, pos_ - start);
    if (is_float) return to_double(text, "bad number");
    std::size_t used = 0;
    long long v = 0;
    try {
      v = std::stoll(text, &used);
    } catch (const std::exception&) {
      fail("bad number '" + text + "' (integers must fit in 64 bits)");
    }
    if (used != text.size()) fail("bad number '" + text + "'");
    return static_cast<std::int64_t>(v);
  }

  json parse_value() {
    const char c = peek();
    if (c == '\0') fail("unexpected end");
    if (c == '\'' || c == '"') return parse_string();
    if (c == '(') { ++pos_; return parse_sequence(')'); }
    if (c == '[') { ++pos_; return parse_sequence(']'); }
    if (c == '{') { ++pos_; return parse_dict(); }
    if (c == '-' || c == '+') {
      const bool negative = c == '-';
      std::size_t save = pos_++;
      std::string word = identifier();
      if (word == "inf" || word == "Infinity") return negative ? -kInf : kInf;
      if (word == "nan" || word == "NaN") return std::numeric_limits<double>::quiet_NaN();
      pos_ = save;
      if (!word.empty() && !std::isdigit(static_cast<unsigned char>(word[0])) && word[0] != '.') {
        // e.g. -float('inf')
        Nested nested(*this);
        ++pos_;
        json v = parse_value();
        if (!v.is_number()) fail("cannot negate a non-number");
        return negative ? json(-v.get<double>()) : v;
      }
      return parse_number();
    }
    if (std::isdigit(static_cast<unsigned char>(c)) || c == '.') return parse_number();
    std::string word = identifier();
    if (word.empty()) fail(std::string("unexpected character '") + c + "'");
    if (word == "True" || word == "true") return true;
    if (word == "False" || word == "false") return false;
    if (word == "None" || word == "null") return nullptr;
    if (word == "inf" || word == "Infinity") return kInf;
    if (word == "nan" || word == "NaN") return std::numeric_limits<double>::quiet_NaN();
    if (peek() == '(') return parse_call_arguments(word);
    fail("unknown name '" + word + "'");
  }
};

}  // namespace

json parse_python_call(const std::string& text, const std::string& context) {
  return LiteralParser(text, context).parse_document(true);
}

json parse_relaxed_json(const std::string& text, const std::string& context) {
  return LiteralParser(text, context).parse_document(false);
}

}  // namespace rasr::formats
