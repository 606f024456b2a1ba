#include "rasr/formats/checkpoint_writer.hpp"

#include <zip.h>

#include <algorithm>
#include <cstring>
#include <fstream>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "pickle_names.hpp"
#include "pickle_ops.hpp"

namespace rasr::formats {

namespace {

using pickle_ops::Op;

class Pickler {
 public:
  explicit Pickler(std::vector<std::string>& storages) : storages_(storages) {}

  std::string run(const Value& root) {
    op(Op::PROTO);
    out_.push_back(2);  // protocol 2
    value(root);
    op(Op::STOP);
    return std::move(out_);
  }

 private:
  void op(Op o) { out_.push_back(static_cast<char>(o)); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  }
  void global(const char* module, const char* name) {
    op(Op::GLOBAL);
    out_ += module;
    out_.push_back('\n');
    out_ += name;
    out_.push_back('\n');
  }
  void str(const std::string& s) {
    op(Op::BINUNICODE);
    u32(static_cast<std::uint32_t>(s.size()));
    out_ += s;
  }
  void integer(std::int64_t v) {
    if (v >= INT32_MIN && v <= INT32_MAX) {
      op(Op::BININT);
      u32(static_cast<std::uint32_t>(static_cast<std::int32_t>(v)));
      return;
    }
    op(Op::LONG1);  // two's complement little-endian, 8 bytes
    out_.push_back(8);
    for (int i = 0; i < 8; ++i) out_.push_back(static_cast<char>((static_cast<std::uint64_t>(v) >> (8 * i)) & 0xff));
  }
  void floating(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    op(Op::BINFLOAT);
    for (int i = 7; i >= 0; --i) out_.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
  }
  // A tuple of n items, as Python pickles one: TUPLE1..3 after the items, else MARK ... TUPLE.
  template <class Items, class Write>
  void tuple_of(const Items& items, Write write) {
    if (items.empty()) {
      op(Op::EMPTY_TUPLE);
      return;
    }
    if (items.size() > 3) op(Op::MARK);
    for (const auto& x : items) write(x);
    if (items.size() == 1) op(Op::TUPLE1);
    else if (items.size() == 2) op(Op::TUPLE2);
    else if (items.size() == 3) op(Op::TUPLE3);
    else op(Op::TUPLE);
  }
  void tuple_of(const std::vector<std::int64_t>& v) {
    tuple_of(v, [this](std::int64_t x) { integer(x); });
  }
  // MARK key value ... SETITEMS in batches of 1000, as Python does.
  void set_items(const Dict& d) {
    for (std::size_t i = 0; i < d.size(); i += 1000) {
      op(Op::MARK);
      for (auto e = d.begin() + i; e != d.begin() + std::min(d.size(), i + 1000); ++e) {
        str(e->first);
        value(e->second);
      }
      op(Op::SETITEMS);
    }
  }
  void empty_ordered_dict() {
    global("collections", "OrderedDict");
    op(Op::EMPTY_TUPLE);
    op(Op::REDUCE);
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
    op(Op::TUPLE2);
    op(Op::REDUCE);
  }

  void tensor(const Tensor& t) {
    const std::string key = std::to_string(storages_.size());
    // The buffer holds little-endian bytes (the reader refuses big-endian files).
    storages_.emplace_back(reinterpret_cast<const char*>(t.raw()), t.nbytes());
    global("torch._utils", "_rebuild_tensor_v2");
    op(Op::MARK);
    op(Op::MARK);
    str("storage");
    global("torch", pickle_names::name_of(pickle_names::kStorages, t.dtype()));
    str(key);
    str("cpu");
    integer(t.numel());
    op(Op::TUPLE);
    op(Op::BINPERSID);
    integer(0);  // storage offset
    tuple_of(t.shape());
    std::vector<std::int64_t> stride(t.shape().size(), 1);
    for (std::size_t i = stride.size(); i-- > 1;) stride[i - 1] = stride[i] * t.shape()[i];
    tuple_of(stride);
    op(Op::NEWFALSE);  // requires_grad
    empty_ordered_dict();  // backward hooks
    op(Op::TUPLE);
    op(Op::REDUCE);
  }

  // numpy.dtype(descr, False, True) with its state (3, byte order, None, None, None, -1, -1, 0),
  // as numpy pickles it; one-byte types have no byte order ('|').
  void numpy_dtype(DType dtype) {
    const char* descr = pickle_names::numpy_name_of(dtype);
    if (!descr) throw InvalidArgument(std::string("checkpoint writer: numpy has no ") + dtype_name(dtype) + " arrays");
    global("numpy", "dtype");
    str(descr);
    op(Op::NEWFALSE);
    op(Op::NEWTRUE);
    op(Op::TUPLE3);
    op(Op::REDUCE);
    op(Op::MARK);
    integer(3);
    str(dtype_size(dtype) == 1 ? "|" : "<");
    op(Op::NONE);
    op(Op::NONE);
    op(Op::NONE);
    integer(-1);
    integer(-1);
    integer(0);
    op(Op::TUPLE);
    op(Op::BUILD);
  }

  void ndarray(const Tensor& a) {
    global("numpy.core.multiarray", "_reconstruct");
    global("numpy", "ndarray");
    tuple_of({0});
    latin1_bytes(reinterpret_cast<const unsigned char*>("b"), 1);
    op(Op::TUPLE3);
    op(Op::REDUCE);
    op(Op::MARK);
    integer(1);
    tuple_of(a.shape());
    numpy_dtype(a.dtype());
    op(Op::NEWFALSE);  // not Fortran order
    latin1_bytes(a.raw(), a.nbytes());
    op(Op::TUPLE);
    op(Op::BUILD);
  }

  // numpy.core.multiarray.scalar(dtype, bytes), as numpy pickles numpy.float32(...).
  void numpy_scalar(const Tensor& a) {
    global("numpy.core.multiarray", "scalar");
    numpy_dtype(a.dtype());
    latin1_bytes(a.raw(), a.nbytes());
    op(Op::TUPLE2);
    op(Op::REDUCE);
  }

  void value(const Value& v) {
    using K = Value::Kind;
    switch (v.kind()) {
      case K::none: op(Op::NONE); break;
      case K::boolean: op(v.as_bool() ? Op::NEWTRUE : Op::NEWFALSE); break;
      case K::integer: integer(v.as_int()); break;
      case K::floating: floating(v.as_double()); break;
      case K::string: str(v.as_string()); break;
      case K::bytes: {
        const std::string& b = v.as_bytes();
        latin1_bytes(reinterpret_cast<const unsigned char*>(b.data()), b.size());
        break;
      }
      case K::list: {
        op(Op::EMPTY_LIST);
        const auto& items = v.items();
        for (std::size_t i = 0; i < items.size(); i += 1000) {
          op(Op::MARK);
          for (std::size_t j = i; j < std::min(items.size(), i + 1000); ++j) value(items[j]);
          op(Op::APPENDS);
        }
        break;
      }
      case K::tuple: tuple_of(v.items(), [this](const Value& x) { value(x); }); break;
      case K::dict:
        op(Op::EMPTY_DICT);
        set_items(v.dict());
        break;
      case K::ordered_dict:
        empty_ordered_dict();
        set_items(v.dict());
        break;
      case K::argparse_namespace:  // copyreg.__newobj__: Namespace() then its __dict__ as state
        global("argparse", "Namespace");
        op(Op::EMPTY_TUPLE);
        op(Op::NEWOBJ);
        op(Op::EMPTY_DICT);
        set_items(v.dict());
        op(Op::BUILD);
        break;
      case K::tensor: tensor(v.array()); break;
      case K::ndarray: ndarray(v.array()); break;
      case K::numpy_scalar: numpy_scalar(v.array()); break;
    }
  }

  std::vector<std::string>& storages_;
  std::string out_;
};

}  // namespace

std::string pickle_checkpoint(const Value& root, std::vector<std::string>& storages) {
  return Pickler(storages).run(root);
}

void save_torch_checkpoint(const std::filesystem::path& path, const Value& root,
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
  if (!zip) {
    throw DependencyError(path.string() + ": cannot create the checkpoint archive: libzip (zip_open): error " +
                          std::to_string(error));
  }
  auto fail = [&](const std::string& what) {
    const std::string message = path.string() + ": " + what + ": libzip: " + zip_strerror(zip);
    zip_discard(zip);
    std::filesystem::remove(temporary, ec);
    throw DependencyError(message);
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
    const int err = ec.value();
    std::filesystem::remove(temporary, ec);
    throw IoError(path, err, "cannot move the checkpoint into place");
  }
}

}  // namespace rasr::formats
