// A strict pickle interpreter for torch.save checkpoints. It builds a small object graph (pickle
// memo entries are shared and mutated by later opcodes), then converts it into the immutable
// rasr::formats::Value tree. Only the globals listed in resolve_global() are known; they are
// interpreted, never executed, so a hostile file can at worst produce an error.
#include <cmath>
#include <cstring>

#include <fmt/format.h>

#include "rasr/array.hpp"
#include "rasr/checked.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/formats/limits.hpp"
#include "pickle_names.hpp"
#include "pickle_ops.hpp"

namespace rasr::formats {
namespace {

using pickle_ops::Op;

enum class Global {
  ordered_dict,
  namespace_,
  rebuild_tensor_v2,
  rebuild_parameter,
  storage_type,
  numpy_reconstruct,
  numpy_ndarray,
  numpy_dtype,
  numpy_scalar,
  codecs_encode,
};

enum class K {
  none,
  boolean,
  integer,
  floating,
  str,
  bytes,
  list,
  tuple,
  dict,
  tensor,
  ndarray,
  numpy_scalar,
  global,
  storage,
  dtype,
  ndarray_pending,
};

struct Obj;
using Ref = std::shared_ptr<Obj>;

struct Obj {
  K kind = K::none;
  bool b = false;
  std::int64_t i = 0;
  double f = 0.0;
  std::string s;  // str / bytes contents; "module.name" of a global
  std::vector<Ref> items;
  std::vector<std::pair<Ref, Ref>> entries;
  Value::Kind mapping = Value::Kind::dict;  // a dict's class: dict, OrderedDict or Namespace
  Global global{};
  DType dtype = DType::float32;  // storage type, numpy dtype
  std::shared_ptr<const std::vector<unsigned char>> buffer;  // storage bytes
  std::string storage_key;
  std::shared_ptr<Tensor> tensor;

  Obj() = default;
  Obj(const Obj&) = delete;
  Obj& operator=(const Obj&) = delete;
  // Tears nested containers down iteratively: a hostile pickle can nest millions deep, and
  // recursive destruction would overflow the stack.
  ~Obj() {
    std::vector<std::shared_ptr<Obj>> pending;
    release_children(pending);
    while (!pending.empty()) {
      std::shared_ptr<Obj> o = std::move(pending.back());
      pending.pop_back();
      if (o.use_count() == 1) o->release_children(pending);
    }
  }

 private:
  void release_children(std::vector<std::shared_ptr<Obj>>& out) {
    for (auto& r : items) {
      if (r) out.push_back(std::move(r));
    }
    items.clear();
    for (auto& [k, v] : entries) {
      if (k) out.push_back(std::move(k));
      if (v) out.push_back(std::move(v));
    }
    entries.clear();
  }
};

Ref make(K kind) {
  auto o = std::make_shared<Obj>();
  o->kind = kind;
  return o;
}

const char* kind_text(const Obj& o) {
  switch (o.kind) {
    case K::none: return "None";
    case K::boolean: return "bool";
    case K::integer: return "int";
    case K::floating: return "float";
    case K::str: return "str";
    case K::bytes: return "bytes";
    case K::list: return "list";
    case K::tuple: return "tuple";
    case K::dict: return "dict";
    case K::tensor: return "tensor";
    case K::ndarray: return "ndarray";
    case K::numpy_scalar: return "numpy scalar";
    case K::global: return "global";
    case K::storage: return "storage";
    case K::dtype: return "numpy dtype";
    case K::ndarray_pending: return "ndarray (unbuilt)";
  }
  return "?";
}

bool storage_dtype(const std::string& name, DType& out) {
  return pickle_names::dtype_of(pickle_names::kStorages, name.c_str(), out);
}

bool numpy_descr_dtype(const std::string& descr, DType& out) {
  return pickle_names::numpy_dtype_of(descr, out);
}

// UTF-8 -> code points -> latin-1 bytes (what _codecs.encode(s, "latin1") does for numpy data).
bool utf8_to_latin1(const std::string& in, std::string& out) {
  out.clear();
  out.reserve(in.size());
  for (std::size_t i = 0; i < in.size();) {
    const auto c = static_cast<unsigned char>(in[i]);
    if (c < 0x80) {
      out.push_back(static_cast<char>(c));
      i += 1;
    } else if ((c & 0xe0) == 0xc0 && i + 1 < in.size()) {
      const unsigned cp = ((c & 0x1fu) << 6) | (static_cast<unsigned char>(in[i + 1]) & 0x3fu);
      if (cp > 0xff) return false;
      out.push_back(static_cast<char>(cp));
      i += 2;
    } else {
      return false;  // a code point above U+00FF cannot be latin-1
    }
  }
  return true;
}

class Unpickler {
 public:
  Unpickler(std::string_view data, const StorageLoader& storage, const std::string& origin,
            const StorageSizer* sizes = nullptr)
      : data_(data), storage_(storage), origin_(origin), sizes_(sizes) {}
  Unpickler(const Unpickler&) = delete;
  Unpickler& operator=(const Unpickler&) = delete;
  // A hostile pickle can make a container hold itself (memo + APPEND); shared_ptr alone would
  // leak such cycles, so every container this run created is emptied here.
  ~Unpickler() {
    std::vector<Ref> garbage;
    for (const auto& weak : containers_) {
      if (Ref o = weak.lock()) {
        for (auto& r : o->items) garbage.push_back(std::move(r));
        o->items.clear();
        for (auto& [k, v] : o->entries) {
          garbage.push_back(std::move(k));
          garbage.push_back(std::move(v));
        }
        o->entries.clear();
      }
    }
  }

  Ref run() {
    while (true) {
      if (pos_ >= data_.size()) fail("pickle ends without STOP (truncated?)");
      op_pos_ = pos_;
      const auto byte = static_cast<unsigned char>(data_[pos_++]);
      const auto op = static_cast<Op>(byte);
      switch (op) {
        case Op::PROTO: {
          const unsigned proto = u8();
          if (proto > 5) fail(fmt::format("pickle protocol {} is not supported", proto));
          break;
        }
        case Op::FRAME: take(8); break;  // framing is transparent to us
        case Op::STOP: {
          if (stack_.size() != 1 || !marks_.empty()) fail("malformed pickle: stack not empty at STOP");
          return stack_.back();
        }
        case Op::MARK: marks_.push_back(stack_.size()); break;
        case Op::POP: pop(); break;
        case Op::POP_MARK: pop_mark(); break;
        case Op::DUP: push(top()); break;
        case Op::NONE: push(make(K::none)); break;
        case Op::NEWTRUE: push(boolean(true)); break;
        case Op::NEWFALSE: push(boolean(false)); break;
        case Op::BININT: {
          std::int32_t v;
          std::memcpy(&v, take(4), 4);
          push(integer(v));
          break;
        }
        case Op::BININT1: push(integer(u8())); break;
        case Op::BININT2: {
          const auto* p = reinterpret_cast<const unsigned char*>(take(2));
          push(integer(p[0] | (p[1] << 8)));
          break;
        }
        case Op::LONG1: push(long_int(u8())); break;
        case Op::LONG4: push(long_int(u32())); break;
        case Op::BINFLOAT: {  // big-endian double
          const auto* p = reinterpret_cast<const unsigned char*>(take(8));
          std::uint64_t bits = 0;
          for (int k = 0; k < 8; ++k) bits = (bits << 8) | p[k];
          double v;
          std::memcpy(&v, &bits, 8);
          auto o = make(K::floating);
          o->f = v;
          push(o);
          break;
        }
        case Op::SHORT_BINUNICODE: push(text(K::str, u8())); break;
        case Op::BINUNICODE: push(text(K::str, u32())); break;
        case Op::BINUNICODE8: push(text(K::str, u64())); break;
        case Op::SHORT_BINBYTES: push(text(K::bytes, u8())); break;
        case Op::BINBYTES: push(text(K::bytes, u32())); break;
        case Op::BINBYTES8: push(text(K::bytes, u64())); break;
        case Op::EMPTY_LIST: push(container(K::list)); break;
        case Op::LIST: {
          auto o = container(K::list);
          o->items = pop_mark();
          push(o);
          break;
        }
        case Op::APPEND: {
          Ref v = pop();
          list_target()->items.push_back(std::move(v));
          break;
        }
        case Op::APPENDS: {
          auto items = pop_mark();
          auto& dst = list_target()->items;
          dst.insert(dst.end(), items.begin(), items.end());
          break;
        }
        case Op::EMPTY_TUPLE: push(container(K::tuple)); break;
        case Op::TUPLE: {
          auto o = container(K::tuple);
          o->items = pop_mark();
          push(o);
          break;
        }
        case Op::TUPLE1:
        case Op::TUPLE2:
        case Op::TUPLE3: {
          const std::size_t n = byte - static_cast<unsigned char>(Op::TUPLE1) + 1;
          if (stack_.size() < stack_floor() + n) fail("malformed pickle: stack underflow");
          auto o = container(K::tuple);
          o->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
          stack_.resize(stack_.size() - n);
          push(o);
          break;
        }
        case Op::EMPTY_DICT: push(container(K::dict)); break;
        case Op::DICT: {
          auto items = pop_mark();
          auto o = container(K::dict);
          set_items(*o, items);
          push(o);
          break;
        }
        case Op::SETITEM: {
          Ref v = pop();
          Ref k = pop();
          set_items(*dict_target(), {k, v});
          break;
        }
        case Op::SETITEMS: {
          auto items = pop_mark();
          set_items(*dict_target(), items);
          break;
        }
        case Op::BINPUT: memo_put(u8()); break;
        case Op::LONG_BINPUT: memo_put(u32()); break;
        case Op::MEMOIZE: memo_put(memo_.size()); break;
        case Op::BINGET: push(memo_get(u8())); break;
        case Op::LONG_BINGET: push(memo_get(u32())); break;
        case Op::GLOBAL: {
          const std::string module = line();
          const std::string name = line();
          push(resolve_global(module, name));
          break;
        }
        case Op::STACK_GLOBAL: {
          Ref name = pop();
          Ref module = pop();
          if (module->kind != K::str || name->kind != K::str) fail("STACK_GLOBAL needs two str");
          push(resolve_global(module->s, name->s));
          break;
        }
        case Op::BINPERSID: {
          Ref pid = pop();
          push(persistent_load(*pid));
          break;
        }
        case Op::REDUCE: {
          Ref args = pop();
          Ref callable = pop();
          push(reduce(*callable, *args));
          break;
        }
        case Op::NEWOBJ: {
          Ref args = pop();
          Ref cls = pop();
          push(new_object(*cls, *args));
          break;
        }
        case Op::BUILD: {
          Ref state = pop();
          build(*top(), *state);
          break;
        }
        default: {
          const char* name = op_name(op);
          fail(fmt::format("unsupported pickle opcode {} (0x{:02x})",
                           name ? std::string(name) : std::string("<unknown>"), byte));
        }
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw FormatError(fmt::format("{}: data.pkl byte {}: {}", origin_, op_pos_, what));
  }

  const char* take(std::size_t n) {
    if (data_.size() - pos_ < n) fail("pickle truncated inside an opcode argument");
    const char* p = data_.data() + pos_;
    pos_ += n;
    return p;
  }
  unsigned u8() { return static_cast<unsigned char>(*take(1)); }
  std::uint32_t u32() {
    std::uint32_t v;
    std::memcpy(&v, take(4), 4);
    return v;
  }
  std::uint64_t u64() {
    std::uint64_t v;
    std::memcpy(&v, take(8), 8);
    return v;
  }
  std::string line() {
    const std::size_t end = data_.find('\n', pos_);
    if (end == std::string_view::npos) fail("pickle truncated inside GLOBAL");
    std::string s(data_.substr(pos_, end - pos_));
    pos_ = end + 1;
    return s;
  }

  static Ref boolean(bool v) {
    auto o = make(K::boolean);
    o->b = v;
    return o;
  }
  static Ref integer(std::int64_t v) {
    auto o = make(K::integer);
    o->i = v;
    return o;
  }
  Ref long_int(std::uint64_t n) {
    if (n > 8) fail(fmt::format("integer of {} bytes does not fit in 64 bits", n));
    const auto* p = reinterpret_cast<const unsigned char*>(take(static_cast<std::size_t>(n)));
    std::uint64_t v = 0;
    for (std::uint64_t k = 0; k < n; ++k) v |= static_cast<std::uint64_t>(p[k]) << (8 * k);
    if (n > 0 && n < 8 && (p[n - 1] & 0x80)) v |= ~std::uint64_t{0} << (8 * n);  // sign-extend
    return integer(static_cast<std::int64_t>(v));
  }
  Ref text(K kind, std::uint64_t n) {
    if (n > data_.size()) fail("string length beyond the end of the pickle");
    auto o = make(kind);
    o->s.assign(take(static_cast<std::size_t>(n)), static_cast<std::size_t>(n));
    return o;
  }

  Ref container(K kind) {
    Ref o = make(kind);
    containers_.push_back(o);
    return o;
  }

  std::size_t stack_floor() const { return marks_.empty() ? 0 : marks_.back(); }
  void push(Ref o) { stack_.push_back(std::move(o)); }
  Ref pop() {
    if (stack_.size() <= stack_floor()) fail("malformed pickle: stack underflow");
    Ref o = std::move(stack_.back());
    stack_.pop_back();
    return o;
  }
  const Ref& top() {
    if (stack_.size() <= stack_floor()) fail("malformed pickle: stack underflow");
    return stack_.back();
  }
  std::vector<Ref> pop_mark() {
    if (marks_.empty()) fail("malformed pickle: no MARK on the stack");
    const std::size_t m = marks_.back();
    marks_.pop_back();
    std::vector<Ref> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }
  Obj* list_target() {
    Obj* o = top().get();
    if (o->kind != K::list) fail(fmt::format("APPEND to a {}, not a list", kind_text(*o)));
    return o;
  }
  Obj* dict_target() {
    Obj* o = top().get();
    if (o->kind != K::dict) fail(fmt::format("SETITEM on a {}, not a dict", kind_text(*o)));
    return o;
  }
  void set_items(Obj& dict, const std::vector<Ref>& kv) {
    if (kv.size() % 2) fail("malformed pickle: odd number of dict items");
    for (std::size_t k = 0; k < kv.size(); k += 2) dict.entries.emplace_back(kv[k], kv[k + 1]);
  }
  void memo_put(std::uint64_t index) {
    // Picklers number memo entries 0, 1, 2...: an index beyond the pickle's size is abuse.
    if (index > data_.size()) fail(fmt::format("memo index {} out of range", index));
    if (memo_.size() <= index) memo_.resize(static_cast<std::size_t>(index) + 1);
    memo_[static_cast<std::size_t>(index)] = top();
  }
  Ref memo_get(std::uint64_t index) {
    if (index >= memo_.size() || !memo_[static_cast<std::size_t>(index)]) {
      fail(fmt::format("memo entry {} used before it was stored", index));
    }
    return memo_[static_cast<std::size_t>(index)];
  }

  Ref resolve_global(const std::string& module, const std::string& name) {
    auto o = make(K::global);
    o->s = module + "." + name;
    auto is_numpy_core = [&] {
      return module == "numpy.core.multiarray" || module == "numpy._core.multiarray";
    };
    if (module == "collections" && name == "OrderedDict") {
      o->global = Global::ordered_dict;
    } else if (module == "argparse" && name == "Namespace") {
      o->global = Global::namespace_;
    } else if (module == "torch._utils" && name == "_rebuild_tensor_v2") {
      o->global = Global::rebuild_tensor_v2;
    } else if (module == "torch._utils" && name == "_rebuild_parameter") {
      o->global = Global::rebuild_parameter;
    } else if (module == "torch" && storage_dtype(name, o->dtype)) {
      o->global = Global::storage_type;
    } else if (is_numpy_core() && name == "_reconstruct") {
      o->global = Global::numpy_reconstruct;
    } else if (is_numpy_core() && name == "scalar") {
      o->global = Global::numpy_scalar;
    } else if (module == "numpy" && name == "ndarray") {
      o->global = Global::numpy_ndarray;
    } else if (module == "numpy" && name == "dtype") {
      o->global = Global::numpy_dtype;
    } else if (module == "_codecs" && name == "encode") {
      o->global = Global::codecs_encode;
    } else {
      fail(fmt::format("unsupported global '{}.{}' (only tensors, numpy arrays, containers and "
                       "argparse.Namespace are allowed)",
                       module, name));
    }
    return o;
  }

  static bool is_global(const Obj& o, Global g) { return o.kind == K::global && o.global == g; }

  const std::vector<Ref>& tuple_args(const Obj& args, std::size_t min, std::size_t max,
                                     const std::string& what) const {
    if (args.kind != K::tuple || args.items.size() < min || args.items.size() > max) {
      fail(fmt::format("{}: unexpected arguments", what));
    }
    return args.items;
  }

  std::int64_t int_of(const Obj& o, const std::string& what) const {
    if (o.kind != K::integer) fail(fmt::format("{}: expected int, found {}", what, kind_text(o)));
    return o.i;
  }

  std::vector<std::int64_t> ints_of(const Obj& o, const std::string& what) const {
    if (o.kind != K::tuple && o.kind != K::list) {
      fail(fmt::format("{}: expected a tuple of ints, found {}", what, kind_text(o)));
    }
    std::vector<std::int64_t> out;
    for (const Ref& item : o.items) out.push_back(int_of(*item, what));
    return out;
  }

  Ref persistent_load(const Obj& pid) {
    if (pid.kind != K::tuple || pid.items.size() != 5 || pid.items[0]->kind != K::str ||
        pid.items[0]->s != "storage") {
      fail("persistent id is not a ('storage', type, key, location, numel) tuple");
    }
    const Obj& type = *pid.items[1];
    if (!is_global(type, Global::storage_type)) fail("persistent id names no torch storage type");
    if (pid.items[2]->kind != K::str) fail("storage key is not a str");
    const std::string& key = pid.items[2]->s;
    const std::int64_t numel = int_of(*pid.items[4], "storage numel");
    auto o = make(K::storage);
    o->dtype = type.dtype;
    o->storage_key = key;
    std::uint64_t have = 0;
    if (sizes_) {
      have = (*sizes_)(key);
    } else {
      o->buffer = storage_(key);
      if (!o->buffer) fail(fmt::format("storage record '{}' is missing", key));
      have = o->buffer->size();
    }
    const auto want = checked_byte_count(numel, dtype_size(o->dtype));
    if (!want || have < *want) {
      fail(fmt::format("storage record '{}' holds {} bytes, {} {} elements need {}", key,
                       have, numel, dtype_name(o->dtype),
                       want ? std::to_string(*want) : std::string("more than fit in 64 bits")));
    }
    o->i = numel;
    return o;
  }

  Ref rebuild_tensor(const Obj& args) {
    const auto& a = tuple_args(args, 4, 7, "_rebuild_tensor_v2");
    const Obj& storage = *a[0];
    if (storage.kind != K::storage) fail("_rebuild_tensor_v2: first argument is not a storage");
    const std::int64_t offset = int_of(*a[1], "tensor storage offset");
    const auto size = ints_of(*a[2], "tensor size");
    const auto stride = ints_of(*a[3], "tensor stride");
    if (size.size() != stride.size()) fail("tensor size and stride differ in length");
    for (std::size_t d = 0; d < size.size(); ++d) {
      if (size[d] < 0 || stride[d] < 0) fail("negative tensor size or stride");
    }
    const auto checked_numel = checked_element_count(size);
    if (!checked_numel) {
      fail(fmt::format("tensor size {} has more elements than fit in 64 bits", format_shape(size, ShapeNotation::list)));
    }
    const std::int64_t numel = *checked_numel;
    // The last element's index, offset + sum (size - 1) * stride, checked step by step.
    std::optional<std::int64_t> last = offset;
    for (std::size_t d = 0; d < size.size() && numel > 0 && last; ++d) {
      const auto step = checked_mul(size[d] - 1, stride[d]);
      last = step ? checked_add(*last, *step) : std::nullopt;
    }
    if (offset < 0 || (numel > 0 && (!last || *last >= storage.i))) {
      fail(fmt::format("tensor of size {} (offset {}) reaches beyond its storage '{}' of {} elements",
                       format_shape(size, ShapeNotation::list), offset, storage.storage_key, storage.i));
    }
    const std::size_t esize = dtype_size(storage.dtype);
    bool contiguous = true;
    std::optional<std::int64_t> expect = 1;
    for (std::int64_t d = static_cast<std::int64_t>(size.size()) - 1; d >= 0 && expect; --d) {
      if (size[d] != 1 && stride[d] != *expect) contiguous = false;
      expect = checked_mul(*expect, size[d]);
    }
    if (!expect) contiguous = false;
    // A strided view is copied out; one with more elements than its storage (stride 0, an
    // expanded view) would let a few bytes of file claim any amount of memory.
    if (!contiguous && numel > storage.i) {
      fail(fmt::format("tensor of size {} repeats the {} elements of its storage '{}' (expanded views are "
                       "not supported)", format_shape(size, ShapeNotation::list), storage.i, storage.storage_key));
    }
    auto o = make(K::tensor);
    if (sizes_ && (contiguous || numel == 0)) {
      o->tensor = std::make_shared<Tensor>(Tensor::deferred(storage.dtype, size, storage.storage_key,
                                                            numel ? static_cast<std::size_t>(offset) * esize : 0));
      return o;
    }
    std::shared_ptr<const std::vector<unsigned char>> bytes = storage.buffer;
    if (!bytes) {
      bytes = storage_(storage.storage_key);
      if (!bytes || bytes->size() < static_cast<std::size_t>(storage.i) * esize)
        fail(fmt::format("storage record '{}' is missing or short", storage.storage_key));
    }
    if (contiguous || numel == 0) {
      o->tensor = std::make_shared<Tensor>(storage.dtype, size, bytes,
                                           numel ? static_cast<std::size_t>(offset) * esize : 0);
    } else {
      auto out = std::make_shared<std::vector<unsigned char>>(static_cast<std::size_t>(numel) * esize);
      std::vector<std::int64_t> idx(size.size(), 0);
      const unsigned char* src = bytes->data();
      for (std::int64_t n = 0; n < numel; ++n) {
        std::int64_t at = offset;
        for (std::size_t d = 0; d < size.size(); ++d) at += idx[d] * stride[d];
        std::memcpy(out->data() + static_cast<std::size_t>(n) * esize,
                    src + static_cast<std::size_t>(at) * esize, esize);
        for (std::int64_t d = static_cast<std::int64_t>(size.size()) - 1; d >= 0; --d) {
          if (++idx[d] < size[d]) break;
          idx[d] = 0;
        }
      }
      o->tensor = std::make_shared<Tensor>(storage.dtype, size, out, 0);
    }
    return o;
  }

  Ref reduce(const Obj& callable, const Obj& args) {
    if (callable.kind != K::global) fail(fmt::format("REDUCE on a {}, not a global", kind_text(callable)));
    switch (callable.global) {
      case Global::ordered_dict: {
        const auto& a = tuple_args(args, 0, 1, "OrderedDict");
        auto o = container(K::dict);
        o->mapping = Value::Kind::ordered_dict;
        if (!a.empty()) {  // OrderedDict([(k, v), ...])
          if (a[0]->kind != K::list) fail("OrderedDict: argument is not a list of pairs");
          for (const Ref& kv : a[0]->items) {
            if ((kv->kind != K::tuple && kv->kind != K::list) || kv->items.size() != 2) {
              fail("OrderedDict: item is not a (key, value) pair");
            }
            o->entries.emplace_back(kv->items[0], kv->items[1]);
          }
        }
        return o;
      }
      case Global::rebuild_tensor_v2:
        return rebuild_tensor(args);
      case Global::rebuild_parameter: {
        const auto& a = tuple_args(args, 2, 3, "_rebuild_parameter");
        if (a[0]->kind != K::tensor) fail("_rebuild_parameter: first argument is not a tensor");
        return a[0];
      }
      case Global::numpy_dtype: {
        const auto& a = tuple_args(args, 1, 3, "numpy.dtype");
        if (a[0]->kind != K::str) fail("numpy.dtype: descriptor is not a str");
        auto o = make(K::dtype);
        if (!numpy_descr_dtype(a[0]->s, o->dtype)) {
          fail(fmt::format("numpy dtype '{}' is not supported", a[0]->s));
        }
        o->s = "<";
        return o;
      }
      case Global::numpy_reconstruct: {
        const auto& a = tuple_args(args, 3, 3, "numpy _reconstruct");
        if (!is_global(*a[0], Global::numpy_ndarray)) {
          fail(fmt::format("numpy _reconstruct of '{}' (only numpy.ndarray is supported)",
                           a[0]->kind == K::global ? a[0]->s : kind_text(*a[0])));
        }
        return make(K::ndarray_pending);
      }
      case Global::numpy_scalar: {
        const auto& a = tuple_args(args, 2, 2, "numpy scalar");
        if (a[0]->kind != K::dtype || a[1]->kind != K::bytes) fail("numpy scalar: expected (dtype, bytes)");
        check_byteorder(*a[0]);
        if (a[1]->s.size() != dtype_size(a[0]->dtype)) fail("numpy scalar: wrong number of bytes");
        auto buf = std::make_shared<std::vector<unsigned char>>(a[1]->s.begin(), a[1]->s.end());
        auto o = make(K::numpy_scalar);
        o->tensor = std::make_shared<Tensor>(a[0]->dtype, std::vector<std::int64_t>{}, buf, 0);
        return o;
      }
      case Global::codecs_encode: {
        const auto& a = tuple_args(args, 1, 2, "_codecs.encode");
        if (a[0]->kind != K::str) fail("_codecs.encode: argument is not a str");
        const std::string enc = a.size() > 1 && a[1]->kind == K::str ? a[1]->s : "utf-8";
        auto o = make(K::bytes);
        if (enc == "latin1" || enc == "latin-1") {
          if (!utf8_to_latin1(a[0]->s, o->s)) fail("_codecs.encode: text is not latin-1");
        } else if (enc == "utf-8" || enc == "utf8") {
          o->s = a[0]->s;
        } else {
          fail(fmt::format("_codecs.encode: encoding '{}' is not supported", enc));
        }
        return o;
      }
      case Global::namespace_:
        return new_object(callable, args);
      default:
        fail(fmt::format("global '{}' cannot be called", callable.s));
    }
  }

  Ref new_object(const Obj& cls, const Obj& args) {
    if (is_global(cls, Global::namespace_)) {
      if (args.kind != K::tuple || !args.items.empty()) fail("argparse.Namespace with arguments");
      auto o = container(K::dict);
      o->mapping = Value::Kind::argparse_namespace;
      return o;
    }
    if (is_global(cls, Global::ordered_dict)) return reduce(cls, args);
    fail(fmt::format("NEWOBJ of '{}' is not supported", cls.kind == K::global ? cls.s : kind_text(cls)));
  }

  void check_byteorder(const Obj& dtype) const {
    if (dtype.s == ">" && dtype_size(dtype.dtype) > 1) fail("big-endian numpy arrays are not supported");
  }

  void build(Obj& target, const Obj& state) {
    switch (target.kind) {
      case K::dict:
        if (target.mapping == Value::Kind::argparse_namespace) {  // Namespace attributes are its content
          if (state.kind != K::dict) fail("argparse.Namespace state is not a dict");
          target.entries.insert(target.entries.end(), state.entries.begin(), state.entries.end());
        } else if (state.kind != K::dict && state.kind != K::none) {
          fail("OrderedDict state is not a dict");
        }
        // An OrderedDict's instance attributes (state_dict()._metadata) are not items: dropped.
        return;
      case K::dtype: {
        if (state.kind != K::tuple || state.items.size() < 2 || state.items[1]->kind != K::str) {
          fail("numpy dtype state is not a tuple");
        }
        target.s = state.items[1]->s;
        for (std::size_t k = 2; k < 5 && k < state.items.size(); ++k) {
          if (state.items[k]->kind != K::none) fail("structured numpy dtypes are not supported");
        }
        return;
      }
      case K::ndarray_pending:
        build_ndarray(target, state);
        return;
      default:
        fail(fmt::format("BUILD on a {} is not supported", kind_text(target)));
    }
  }

  void build_ndarray(Obj& target, const Obj& state) {
    if (state.kind != K::tuple || state.items.size() != 5) fail("numpy array state is not a 5-tuple");
    const auto shape = ints_of(*state.items[1], "numpy array shape");
    const Obj& dtype = *state.items[2];
    if (dtype.kind != K::dtype) fail("numpy array state has no dtype");
    check_byteorder(dtype);
    const Obj& fortran = *state.items[3];
    const Obj& raw = *state.items[4];
    if (raw.kind != K::bytes) fail("numpy object arrays are not supported (data is not raw bytes)");
    for (auto d : shape) {
      if (d < 0) fail("negative numpy array extent");
    }
    const std::size_t esize = dtype_size(dtype.dtype);
    const auto want = checked_array_bytes(shape, esize);
    if (!want) {
      fail(fmt::format("numpy array {} has more bytes than fit in 64 bits", format_shape(shape, ShapeNotation::list)));
    }
    const std::int64_t numel = static_cast<std::int64_t>(*want / esize);
    if (raw.s.size() != *want) {
      fail(fmt::format("numpy array {} of {} needs {} bytes, found {}", format_shape(shape, ShapeNotation::list),
                       dtype_name(dtype.dtype), *want, raw.s.size()));
    }
    auto buf = std::make_shared<std::vector<unsigned char>>(raw.s.begin(), raw.s.end());
    if (fortran.kind == K::boolean && fortran.b && shape.size() > 1) {
      // Column-major data: reorder into C order.
      auto c = std::make_shared<std::vector<unsigned char>>(buf->size());
      std::vector<std::int64_t> idx(shape.size(), 0);
      for (std::int64_t n = 0; n < numel; ++n) {
        std::int64_t f = 0, mul = 1;
        for (std::size_t d = 0; d < shape.size(); ++d) {
          f += idx[d] * mul;
          mul *= shape[d];
        }
        std::memcpy(c->data() + static_cast<std::size_t>(n) * esize,
                    buf->data() + static_cast<std::size_t>(f) * esize, esize);
        for (std::int64_t d = static_cast<std::int64_t>(shape.size()) - 1; d >= 0; --d) {
          if (++idx[d] < shape[d]) break;
          idx[d] = 0;
        }
      }
      buf = c;
    }
    target.kind = K::ndarray;
    target.tensor = std::make_shared<Tensor>(dtype.dtype, shape, buf, 0);
  }

  std::string_view data_;
  const StorageLoader& storage_;
  const std::string& origin_;
  const StorageSizer* sizes_;  // lazy: storages are sized, not read
  std::size_t pos_ = 0, op_pos_ = 0;
  std::vector<Ref> stack_;
  std::vector<std::size_t> marks_;
  std::vector<Ref> memo_;
  std::vector<std::weak_ptr<Obj>> containers_;
};

// `budget` counts the values still allowed: memo references can share one container many times
// over, so a small hostile pickle could otherwise expand into an exponentially large tree.
Value convert(const Obj& o, const std::string& origin, const std::string& path, int depth,
              std::size_t& budget) {
  if (depth > static_cast<int>(kMaxNestingDepth)) {
    throw FormatError(fmt::format("{}: {}: checkpoint nested too deeply (more than {} levels)", origin, path, kMaxNestingDepth));
  }
  if (budget == 0) {
    throw FormatError(origin + ": " + (path.empty() ? "<root>" : path) +
                      ": checkpoint expands to more values than the pickle could hold without "
                      "repeating shared containers (memo abuse?)");
  }
  --budget;
  auto sub = [&](const std::string& key) { return path.empty() ? key : path + "/" + key; };
  switch (o.kind) {
    case K::none: return Value();
    case K::boolean: return Value::from_bool(o.b);
    case K::integer: return Value::from_int(o.i);
    case K::floating: return Value::from_float(o.f);
    case K::str: return Value::from_string(o.s);
    case K::bytes: return Value::from_bytes(o.s);
    case K::list:
    case K::tuple: {
      std::vector<Value> items;
      items.reserve(o.items.size());
      for (std::size_t k = 0; k < o.items.size(); ++k) {
        items.push_back(convert(*o.items[k], origin, sub(std::to_string(k)), depth + 1, budget));
      }
      return o.kind == K::list ? Value::from_list(std::move(items)) : Value::from_tuple(std::move(items));
    }
    case K::dict: {
      Dict d;
      for (const auto& [k, v] : o.entries) {
        std::string key;
        if (k->kind == K::str) {
          key = k->s;
        } else if (k->kind == K::integer) {
          key = std::to_string(k->i);  // e.g. optimizer state {0: ...}: keyed by its decimal text
        } else {
          throw FormatError(fmt::format("{}: {}: dict key of type {} is not supported", origin,
                                        path.empty() ? "<root>" : path, kind_text(*k)));
        }
        d.insert(key, convert(*v, origin, sub(key), depth + 1, budget));
      }
      return Value::from_dict(std::move(d), o.mapping);
    }
    case K::tensor: return Value::from_tensor(*o.tensor);
    case K::ndarray: return Value::from_ndarray(*o.tensor);
    case K::numpy_scalar: return Value::from_numpy_scalar(*o.tensor);
    default:
      throw FormatError(fmt::format("{}: {}: a {} cannot appear in a checkpoint value", origin,
                                    path.empty() ? "<root>" : path, kind_text(o)));
  }
}

}  // namespace

Value parse_torch_pickle(std::string_view pickle, const StorageLoader& storage,
                         const std::string& origin) {
  return parse_torch_pickle(pickle, storage, origin, StorageSizer());
}

Value parse_torch_pickle(std::string_view pickle, const StorageLoader& storage, const std::string& origin,
                         const StorageSizer& sizes) {
  Unpickler unpickler(pickle, storage, origin, sizes ? &sizes : nullptr);
  Ref root = unpickler.run();
  // Every value needs at least one opcode byte; a few times that allows honest sharing.
  std::size_t budget = 8 * pickle.size() + 4096;
  Value value = convert(*root, origin, "", 0, budget);
  value.set_location("", std::make_shared<const std::string>(origin));
  return value;
}

}  // namespace rasr::formats
