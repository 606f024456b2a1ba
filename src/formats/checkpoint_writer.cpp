#include "rasr/formats/checkpoint_writer.hpp"

#include <zip.h>

#include <cstring>
#include <fstream>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"

namespace rasr::formats {

CheckpointValue CheckpointValue::boolean(bool v) {
  CheckpointValue c;
  c.kind_ = Kind::boolean;
  c.bool_ = v;
  return c;
}
CheckpointValue CheckpointValue::integer(std::int64_t v) {
  CheckpointValue c;
  c.kind_ = Kind::integer;
  c.int_ = v;
  return c;
}
CheckpointValue CheckpointValue::floating(double v) {
  CheckpointValue c;
  c.kind_ = Kind::floating;
  c.float_ = v;
  return c;
}
CheckpointValue CheckpointValue::string(std::string v) {
  CheckpointValue c;
  c.kind_ = Kind::string;
  c.text_ = std::move(v);
  return c;
}
CheckpointValue CheckpointValue::list(std::vector<CheckpointValue> items) {
  CheckpointValue c;
  c.kind_ = Kind::list;
  c.items_ = std::move(items);
  return c;
}
CheckpointValue CheckpointValue::strings(const std::vector<std::string>& items) {
  CheckpointValue c = list();
  for (const auto& s : items) c.items_.push_back(string(s));
  return c;
}
CheckpointValue CheckpointValue::floats(const std::vector<double>& items) {
  CheckpointValue c = list();
  for (double v : items) c.items_.push_back(floating(v));
  return c;
}
CheckpointValue CheckpointValue::dict() {
  CheckpointValue c;
  c.kind_ = Kind::dict;
  return c;
}
CheckpointValue CheckpointValue::ordered_dict() {
  CheckpointValue c;
  c.kind_ = Kind::ordered_dict;
  return c;
}

namespace {
std::int64_t numel_of(const std::vector<std::int64_t>& shape) {
  std::int64_t n = 1;
  for (std::int64_t d : shape) {
    if (d < 0) throw InvalidArgument("checkpoint array: negative extent");
    n *= d;
  }
  return n;
}
}  // namespace

CheckpointValue CheckpointValue::tensor(std::vector<std::int64_t> shape, std::vector<float> data) {
  if (numel_of(shape) != static_cast<std::int64_t>(data.size())) {
    throw InvalidArgument("checkpoint tensor: " + std::to_string(data.size()) + " values do not fill its shape");
  }
  CheckpointValue c;
  c.kind_ = Kind::tensor;
  c.shape_ = std::move(shape);
  c.tensor_ = std::make_shared<const std::vector<float>>(std::move(data));
  return c;
}

CheckpointValue CheckpointValue::ndarray(std::vector<std::int64_t> shape, std::vector<double> data) {
  if (numel_of(shape) != static_cast<std::int64_t>(data.size())) {
    throw InvalidArgument("checkpoint ndarray: " + std::to_string(data.size()) + " values do not fill its shape");
  }
  CheckpointValue c;
  c.kind_ = Kind::ndarray;
  c.shape_ = std::move(shape);
  c.ndarray_ = std::make_shared<const std::vector<double>>(std::move(data));
  return c;
}

CheckpointValue& CheckpointValue::set(const std::string& key, CheckpointValue value) {
  if (kind_ != Kind::dict && kind_ != Kind::ordered_dict) throw InvalidArgument("CheckpointValue::set on a non-dict");
  for (auto& e : entries_) {
    if (e.first == key) {
      e.second = std::move(value);
      return e.second;
    }
  }
  entries_.emplace_back(key, std::move(value));
  return entries_.back().second;
}

void CheckpointValue::push_back(CheckpointValue v) {
  if (kind_ != Kind::list) throw InvalidArgument("CheckpointValue::push_back on a non-list");
  items_.push_back(std::move(v));
}

namespace {

// Pickle protocol 2 opcodes used here.
constexpr char MARK = '(', STOP = '.', BINPERSID = 'Q', REDUCE = 'R', BUILD = 'b', GLOBAL = 'c', NONE = 'N',
               BININT = 'J', BINFLOAT = 'G', BINUNICODE = 'X', EMPTY_LIST = ']', APPENDS = 'e', EMPTY_DICT = '}',
               SETITEMS = 'u', EMPTY_TUPLE = ')', TUPLE = 't';
constexpr unsigned char PROTO = 0x80, NEWTRUE = 0x88, NEWFALSE = 0x89, LONG1 = 0x8a, TUPLE1 = 0x85, TUPLE2 = 0x86,
                        TUPLE3 = 0x87;

class Pickler {
 public:
  explicit Pickler(std::vector<std::string>& storages) : storages_(storages) {}

  std::string run(const CheckpointValue& root) {
    op(PROTO);
    out_.push_back(2);
    value(root);
    out_.push_back(STOP);
    return std::move(out_);
  }

 private:
  void op(unsigned char c) { out_.push_back(static_cast<char>(c)); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  }
  void global(const char* module, const char* name) {
    out_.push_back(GLOBAL);
    out_ += module;
    out_.push_back('\n');
    out_ += name;
    out_.push_back('\n');
  }
  void str(const std::string& s) {
    out_.push_back(BINUNICODE);
    u32(static_cast<std::uint32_t>(s.size()));
    out_ += s;
  }
  void integer(std::int64_t v) {
    if (v >= INT32_MIN && v <= INT32_MAX) {
      out_.push_back(BININT);
      u32(static_cast<std::uint32_t>(static_cast<std::int32_t>(v)));
      return;
    }
    op(LONG1);  // two's complement little-endian, 8 bytes
    out_.push_back(8);
    for (int i = 0; i < 8; ++i) out_.push_back(static_cast<char>((static_cast<std::uint64_t>(v) >> (8 * i)) & 0xff));
  }
  void floating(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    out_.push_back(BINFLOAT);
    for (int i = 7; i >= 0; --i) out_.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
  }
  void tuple_of(const std::vector<std::int64_t>& v) {
    if (v.empty()) {
      out_.push_back(EMPTY_TUPLE);
      return;
    }
    if (v.size() > 3) out_.push_back(MARK);
    for (std::int64_t x : v) integer(x);
    if (v.size() == 1) op(TUPLE1);
    else if (v.size() == 2) op(TUPLE2);
    else if (v.size() == 3) op(TUPLE3);
    else out_.push_back(TUPLE);
  }
  void empty_ordered_dict() {
    global("collections", "OrderedDict");
    out_.push_back(EMPTY_TUPLE);
    out_.push_back(REDUCE);
  }
  // bytes in protocol 2, as numpy writes them: _codecs.encode(<latin-1 text>, 'latin1').
  void latin1_bytes(const unsigned char* data, std::size_t n) {
    global("_codecs", "encode");
    std::string text;
    text.reserve(n * 2);
    for (std::size_t i = 0; i < n; ++i) {
      const unsigned char c = data[i];
      if (c < 0x80) {
        text.push_back(static_cast<char>(c));
      } else {
        text.push_back(static_cast<char>(0xc0 | (c >> 6)));
        text.push_back(static_cast<char>(0x80 | (c & 0x3f)));
      }
    }
    str(text);
    str("latin1");
    op(TUPLE2);
    out_.push_back(REDUCE);
  }

  void tensor(const CheckpointValue& t) {
    const std::string key = std::to_string(storages_.size());
    const auto& data = t.tensor_data();
    std::string bytes(data.size() * 4, '\0');
    for (std::size_t i = 0; i < data.size(); ++i) {
      std::uint32_t bits;
      std::memcpy(&bits, &data[i], 4);
      for (int b = 0; b < 4; ++b) bytes[i * 4 + b] = static_cast<char>((bits >> (8 * b)) & 0xff);
    }
    storages_.push_back(std::move(bytes));
    global("torch._utils", "_rebuild_tensor_v2");
    out_.push_back(MARK);
    out_.push_back(MARK);
    str("storage");
    global("torch", "FloatStorage");
    str(key);
    str("cpu");
    integer(static_cast<std::int64_t>(data.size()));
    out_.push_back(TUPLE);
    out_.push_back(BINPERSID);
    integer(0);  // storage offset
    tuple_of(t.shape());
    std::vector<std::int64_t> stride(t.shape().size(), 1);
    for (std::size_t i = stride.size(); i-- > 1;) stride[i - 1] = stride[i] * t.shape()[i];
    tuple_of(stride);
    op(NEWFALSE);  // requires_grad
    empty_ordered_dict();  // backward hooks
    out_.push_back(TUPLE);
    out_.push_back(REDUCE);
  }

  void ndarray(const CheckpointValue& a) {
    global("numpy.core.multiarray", "_reconstruct");
    global("numpy", "ndarray");
    tuple_of({0});
    latin1_bytes(reinterpret_cast<const unsigned char*>("b"), 1);
    op(TUPLE3);
    out_.push_back(REDUCE);
    out_.push_back(MARK);
    integer(1);
    tuple_of(a.shape());
    global("numpy", "dtype");
    str("f8");
    op(NEWFALSE);
    op(NEWTRUE);
    op(TUPLE3);
    out_.push_back(REDUCE);
    out_.push_back(MARK);
    integer(3);
    str("<");
    out_.push_back(NONE);
    out_.push_back(NONE);
    out_.push_back(NONE);
    integer(-1);
    integer(-1);
    integer(0);
    out_.push_back(TUPLE);
    out_.push_back(BUILD);
    op(NEWFALSE);  // not Fortran order
    const auto& data = a.ndarray_data();
    std::vector<unsigned char> bytes(data.size() * 8);
    for (std::size_t i = 0; i < data.size(); ++i) {
      std::uint64_t bits;
      std::memcpy(&bits, &data[i], 8);
      for (int b = 0; b < 8; ++b) bytes[i * 8 + b] = static_cast<unsigned char>((bits >> (8 * b)) & 0xff);
    }
    latin1_bytes(bytes.data(), bytes.size());
    out_.push_back(TUPLE);
    out_.push_back(BUILD);
  }

  void value(const CheckpointValue& v) {
    using K = CheckpointValue::Kind;
    switch (v.kind()) {
      case K::none: out_.push_back(NONE); break;
      case K::boolean: op(v.bool_value() ? NEWTRUE : NEWFALSE); break;
      case K::integer: integer(v.int_value()); break;
      case K::floating: floating(v.float_value()); break;
      case K::string: str(v.string_value()); break;
      case K::list: {
        out_.push_back(EMPTY_LIST);
        for (std::size_t i = 0; i < v.items().size(); i += 1000) {
          out_.push_back(MARK);
          for (std::size_t j = i; j < std::min(v.items().size(), i + 1000); ++j) value(v.items()[j]);
          out_.push_back(APPENDS);
        }
        break;
      }
      case K::dict:
      case K::ordered_dict: {
        if (v.kind() == K::dict) out_.push_back(EMPTY_DICT);
        else empty_ordered_dict();
        const auto& e = v.entries();
        for (std::size_t i = 0; i < e.size(); i += 1000) {
          out_.push_back(MARK);
          for (std::size_t j = i; j < std::min(e.size(), i + 1000); ++j) {
            str(e[j].first);
            value(e[j].second);
          }
          out_.push_back(SETITEMS);
        }
        break;
      }
      case K::tensor: tensor(v); break;
      case K::ndarray: ndarray(v); break;
    }
  }

  std::vector<std::string>& storages_;
  std::string out_;
};

}  // namespace

std::string pickle_checkpoint(const CheckpointValue& root, std::vector<std::string>& storages) {
  return Pickler(storages).run(root);
}

void save_torch_checkpoint(const std::filesystem::path& path, const CheckpointValue& root,
                           const std::string& archive_name) {
  std::vector<std::string> storages;
  const std::string pickle = pickle_checkpoint(root, storages);
  const std::string prefix = archive_name.empty() ? path.stem().string() : archive_name;
  // Build the archive in a temporary file beside the target, then move it into place.
  const std::filesystem::path temporary = path.string() + ".zip-partial";
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path().empty() ? "." : path.parent_path(), ec);
  std::filesystem::remove(temporary, ec);
  int error = 0;
  zip_t* zip = zip_open(temporary.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  if (!zip) throw Error(path.string() + ": cannot create the checkpoint archive (libzip error " + std::to_string(error) + ")");
  auto fail = [&](const std::string& what) {
    const std::string message = path.string() + ": " + what + ": " + zip_strerror(zip);
    zip_discard(zip);
    std::filesystem::remove(temporary, ec);
    throw Error(message);
  };
  // The sources reference these strings until zip_close, so keep them alive here.
  std::vector<std::pair<std::string, const std::string*>> records;
  static const std::string version = "3\n", byteorder = "little";
  records.emplace_back(prefix + "/data.pkl", &pickle);
  records.emplace_back(prefix + "/byteorder", &byteorder);
  for (std::size_t i = 0; i < storages.size(); ++i) records.emplace_back(prefix + "/data/" + std::to_string(i), &storages[i]);
  records.emplace_back(prefix + "/version", &version);
  for (const auto& [name, bytes] : records) {
    zip_source_t* src = zip_source_buffer(zip, bytes->data(), bytes->size(), 0);
    if (!src) fail("cannot add " + name);
    const zip_int64_t index = zip_file_add(zip, name.c_str(), src, ZIP_FL_ENC_UTF_8 | ZIP_FL_OVERWRITE);
    if (index < 0) {
      zip_source_free(src);
      fail("cannot add " + name);
    }
    if (zip_set_file_compression(zip, static_cast<zip_uint64_t>(index), ZIP_CM_STORE, 0) != 0) fail("cannot store " + name);
  }
  if (zip_close(zip) != 0) fail("cannot write the checkpoint archive");
  std::filesystem::rename(temporary, path, ec);
  if (ec) {
    std::filesystem::remove(temporary, ec);
    throw Error(path.string() + ": cannot move the checkpoint into place: " + ec.message());
  }
}

}  // namespace rasr::formats
