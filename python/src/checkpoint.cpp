// rasr.read_checkpoint / rasr.write_checkpoint: torch.save (.pt/.pth) and safetensors files as
// nested Python values and NumPy arrays, through rasr's own readers and writers (no torch).
// Arrays read are views of the reader's buffers (read-only, kept alive by the array), not copies.
#include <cstring>
#include <map>
#include <memory>

#include "common.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/formats/checkpoint_writer.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/formats/safetensors.hpp"

namespace rasr::python {

namespace {

namespace fmt_ = rasr::formats;
using fmt_::DType;
using fmt_::Value;
using Kind = Value::Kind;

// NumPy's dtype string of `d` (dtype.hpp's descr; bfloat16, which NumPy lacks, as its bits: uint16).
const char* numpy_dtype(DType d) {
  const char* descr = fmt_::npy_descr(d);
  return descr ? descr : "<u2";
}

// The rasr package's Python-side classes (rasr/__init__.py).
py::object package_attr(const char* name) { return py::module_::import("rasr").attr(name); }

// A read-only array over `data`, which `owner` (moved into a capsule, the array's base) keeps alive.
template <class Owner>
py::array view_array(const char* dtype, const std::vector<std::int64_t>& shape, const void* data, Owner owner) {
  std::vector<py::ssize_t> extents(shape.begin(), shape.end());
  auto* held = new Owner(std::move(owner));
  py::capsule base(held, [](void* p) { delete static_cast<Owner*>(p); });
  py::array a(py::dtype(dtype), extents, std::vector<py::ssize_t>{}, data, base);
  if (data == nullptr) return a;  // empty: pybind11 allocated it
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

py::object tensor_to_python(const Value& v) {
  const fmt_::Tensor& t = v.array();
  const bool bf16 = t.dtype() == DType::bfloat16;
  if (bf16 && v.kind() != Kind::tensor) throw FormatError(v.where() + ": a bfloat16 NumPy array cannot exist");
  py::array a = view_array(numpy_dtype(t.dtype()), t.shape(), t.raw(), t);
  switch (v.kind()) {
    case Kind::tensor: return a.attr("view")(package_attr(bf16 ? "BFloat16Tensor" : "Tensor"));
    case Kind::numpy_scalar: return a[py::tuple()];  // 0-d array -> np.float32(...) etc.
    default: return std::move(a);
  }
}

py::object to_python(const Value& v) {
  switch (v.kind()) {
    case Kind::none: return py::none();
    case Kind::boolean: return py::bool_(v.as_bool());
    case Kind::integer: return py::int_(v.as_int());
    case Kind::floating: return py::float_(v.as_double());
    case Kind::string: return py::str(v.as_string());
    case Kind::bytes: return py::bytes(v.as_bytes());
    case Kind::list:
    case Kind::tuple: {
      py::list items;
      for (const auto& item : v.items()) items.append(to_python(item));
      if (v.kind() == Kind::list) return std::move(items);
      return py::tuple(items);
    }
    case Kind::dict:
    case Kind::ordered_dict:
    case Kind::argparse_namespace: {
      py::dict d;
      for (const auto& [key, value] : v.dict()) d[py::str(key)] = to_python(value);
      if (v.kind() == Kind::dict) return std::move(d);
      if (v.kind() == Kind::ordered_dict) return py::module_::import("collections").attr("OrderedDict")(d);
      return py::module_::import("argparse").attr("Namespace")(**d);
    }
    case Kind::tensor:
    case Kind::ndarray:
    case Kind::numpy_scalar: return tensor_to_python(v);
  }
  throw FormatError(v.where() + ": unknown value kind");
}

// ---------------------------------------------------------------------------------- writing

DType dtype_of(const py::array& a, const std::string& path) {
  const std::string s = py::str(a.dtype().attr("str")).cast<std::string>();
  DType dtype;
  if (fmt_::dtype_from_npy_descr(s, dtype)) return dtype;
  throw InputError(path + ": dtype " + dtype_text(a) +
                   " cannot be written (float16/32/64, int8/16/32/64, uint8 or bool, little-endian)");
}

// The elements of `in` in C order (a copy; 0-d arrays stay 0-d, unlike np.ascontiguousarray).
std::vector<unsigned char> c_order_bytes(const py::array& in) {
  const py::array a = py::module_::import("numpy").attr("asarray")(in, py::arg("order") = "C");
  std::vector<unsigned char> bytes(static_cast<std::size_t>(a.nbytes()));
  if (!bytes.empty()) std::memcpy(bytes.data(), a.data(), bytes.size());
  return bytes;
}

// A C-ordered little-endian copy of `a`'s elements as a Tensor of `dtype`.
fmt_::Tensor tensor_from_array(const py::array& a, DType dtype) {
  auto bytes = std::make_shared<std::vector<unsigned char>>(c_order_bytes(a));
  std::vector<std::int64_t> shape(a.shape(), a.shape() + a.ndim());
  return fmt_::Tensor(dtype, std::move(shape), std::move(bytes));
}

std::string child(const std::string& path, const std::string& key) { return path.empty() ? key : path + "/" + key; }

Value from_python(const py::handle& obj, const std::string& path, int depth) {
  const std::string where = path.empty() ? "<root>" : path;
  if (static_cast<std::size_t>(depth) > fmt_::kMaxNestingDepth) {
    throw InputError(where + ": nested deeper than " + std::to_string(fmt_::kMaxNestingDepth) +
                     " levels (a self-containing value?)");
  }
  if (obj.is_none()) return Value();
  // First: np.float64 is also a Python float, and must stay a NumPy scalar.
  if (py::isinstance(obj, py::module_::import("numpy").attr("generic"))) {
    const py::array a = py::module_::import("numpy").attr("asarray")(obj);
    return Value::from_numpy_scalar(tensor_from_array(a, dtype_of(a, where)));
  }
  if (py::isinstance<py::bool_>(obj)) return Value::from_bool(obj.cast<bool>());
  if (py::isinstance<py::int_>(obj)) {
    try {
      return Value::from_int(obj.cast<std::int64_t>());
    } catch (const py::cast_error&) {
      throw InputError(where + ": integer " + std::string(py::str(obj)) + " does not fit in 64 bits");
    }
  }
  if (py::isinstance<py::float_>(obj)) return Value::from_float(obj.cast<double>());
  if (py::isinstance<py::str>(obj)) return Value::from_string(obj.cast<std::string>());
  if (py::isinstance<py::bytes>(obj)) return Value::from_bytes(obj.cast<std::string>());
  if (py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj)) {
    std::vector<Value> items;
    std::size_t i = 0;
    for (const auto& item : obj) items.push_back(from_python(item, child(path, std::to_string(i++)), depth + 1));
    return py::isinstance<py::list>(obj) ? Value::from_list(std::move(items)) : Value::from_tuple(std::move(items));
  }
  const py::object namespace_type = py::module_::import("argparse").attr("Namespace");
  const bool is_namespace = py::isinstance(obj, namespace_type);
  if (py::isinstance<py::dict>(obj) || is_namespace) {
    const py::dict d = is_namespace ? py::dict(py::module_::import("builtins").attr("vars")(obj))
                                    : py::reinterpret_borrow<py::dict>(obj);
    const Kind kind = is_namespace ? Kind::argparse_namespace
                      : py::isinstance(obj, py::module_::import("collections").attr("OrderedDict")) ? Kind::ordered_dict
                                                                                                    : Kind::dict;
    Value out = Value::from_dict({}, kind);
    for (const auto& [key, value] : d) {
      if (!py::isinstance<py::str>(key)) {
        throw InputError(where + ": dict key " + std::string(py::repr(key)) + " is not a str (checkpoints hold str keys)");
      }
      const std::string k = key.cast<std::string>();
      out.set(k, from_python(value, child(path, k), depth + 1));
    }
    return out;
  }
  if (py::isinstance(obj, package_attr("BFloat16Tensor"))) {
    const py::array a = py::reinterpret_borrow<py::array>(obj);
    if (dtype_text(a) != "uint16") throw InputError(where + ": a BFloat16Tensor holds the bits as uint16, got " + dtype_text(a));
    return Value::from_tensor(tensor_from_array(a, DType::bfloat16));
  }
  if (py::isinstance<py::array>(obj)) {
    const py::array a = py::reinterpret_borrow<py::array>(obj);
    const fmt_::Tensor t = tensor_from_array(a, dtype_of(a, where));
    return py::isinstance(obj, package_attr("Tensor")) ? Value::from_tensor(t) : Value::from_ndarray(t);
  }
  throw InputError(where + ": cannot write a " + std::string(py::str(obj.get_type().attr("__name__"))) +
                   " (checkpoints hold None, bool, int, float, str, bytes, list, tuple, dict, OrderedDict, "
                   "argparse.Namespace, NumPy arrays and scalars, rasr.Tensor)");
}

bool is_safetensors(const std::filesystem::path& path) { return path.extension() == ".safetensors"; }

py::dict read_safetensors(const std::filesystem::path& path) {
  std::shared_ptr<const fmt_::SafetensorsFile> file;
  {
    py::gil_scoped_release release;
    file = std::make_shared<const fmt_::SafetensorsFile>(path);
  }
  py::dict out;
  for (const auto& name : file->names()) {
    const auto& t = file->tensor(name);
    const bool bf16 = t.dtype == fmt_::DType::bfloat16;
    py::array a = view_array(numpy_dtype(t.dtype), t.shape, t.element_count() ? t.data : nullptr, file);
    out[py::str(name)] = a.attr("view")(package_attr(bf16 ? "BFloat16Tensor" : "Tensor"));
  }
  if (!file->metadata().empty()) out["__metadata__"] = file->metadata();
  return out;
}

void write_safetensors(const std::filesystem::path& path, const py::handle& tree) {
  if (!py::isinstance<py::dict>(tree)) throw InputError(path.string() + ": a safetensors file holds a flat {name: array} dict");
  std::vector<fmt_::SafetensorsEntry> entries;
  std::map<std::string, std::string> metadata;
  for (const auto& [key, value] : py::reinterpret_borrow<py::dict>(tree)) {
    const std::string name = py::str(key).cast<std::string>();
    if (name == "__metadata__") {
      metadata = value.cast<std::map<std::string, std::string>>();
      continue;
    }
    if (!py::isinstance<py::array>(value)) throw InputError(path.string() + ": '" + name + "' is not a NumPy array");
    const py::array a = py::reinterpret_borrow<py::array>(value);
    fmt_::SafetensorsEntry e;
    e.name = name;
    const bool bf16 = py::isinstance(value, package_attr("BFloat16Tensor"));
    // A rasr.BFloat16Tensor holds bfloat16 bits; any other array is named by its NumPy dtype.
    e.dtype = fmt_::DType::bfloat16;
    const bool known = bf16 || fmt_::dtype_from_npy_descr(py::str(a.dtype().attr("str")).cast<std::string>(), e.dtype);
    if (!known) throw InputError(path.string() + ": '" + name + "': dtype " + dtype_text(a) + " cannot be written");
    const std::vector<unsigned char> bytes = c_order_bytes(a);
    e.shape.assign(a.shape(), a.shape() + a.ndim());
    e.bytes.resize(bytes.size());
    if (!bytes.empty()) std::memcpy(e.bytes.data(), bytes.data(), bytes.size());
    entries.push_back(std::move(e));
  }
  py::gil_scoped_release release;
  fmt_::write_safetensors(path, entries, metadata);
}

}  // namespace

void bind_checkpoint(py::module_& m) {
  m.def(
      "read_checkpoint",
      [](const std::filesystem::path& path) -> py::object {
        require_file(path, "checkpoint");
        if (is_safetensors(path)) return read_safetensors(path);
        Value root;
        {
          py::gil_scoped_release release;
          root = fmt_::load_torch_checkpoint(path);
        }
        return to_python(root);
      },
      py::arg("path"), R"doc(
Reads a torch.save checkpoint (.pt, .pth: a zip archive with a pickle) or a .safetensors file
without torch, with rasr's strict reader (nothing in the file is executed).

Returns the stored tree: dict, collections.OrderedDict, argparse.Namespace, list, tuple, str,
bytes, int, float, bool and None as themselves; torch tensors as rasr.Tensor (a NumPy ndarray
subclass, so every NumPy function takes them); NumPy arrays as np.ndarray and NumPy scalars as
NumPy scalars. bfloat16 tensors are rasr.BFloat16Tensor holding their bits as uint16. A
.safetensors file gives {name: rasr.Tensor} (plus '__metadata__': {str: str} when present).
Arrays are read-only views of the loaded data (np.array(x) copies one).
Raises rasr.FileNotFoundError, rasr.FormatError naming the file and what is wrong.
)doc");
  m.def(
      "write_checkpoint",
      [](const std::filesystem::path& path, const py::handle& tree) {
        if (is_safetensors(path)) return write_safetensors(path, tree);
        const Value root = from_python(tree, "", 0);
        py::gil_scoped_release release;
        fmt_::save_torch_checkpoint(path, root);
      },
      py::arg("path"), py::arg("tree"), R"doc(
Writes `tree` as a torch.save checkpoint that torch.load and rasr.read_checkpoint read back as
the same tree (or, for a .safetensors path, a flat {name: array} dict as safetensors).

Each value is written as its Python class: rasr.Tensor (and rasr.BFloat16Tensor) become torch
tensors, other NumPy arrays and scalars stay NumPy; dict keys must be str. The file is written
to a temporary name and renamed. Raises rasr.InputError naming the key path of a value that
cannot be written.
)doc");
  m.def(
      "_checkpoint_arrays",
      [](const std::filesystem::path& path) {
        // The C++ reader's own view of every array, as copies: what the tests compare against.
        py::list out;
        if (is_safetensors(path)) {
          const fmt_::SafetensorsFile file(path);
          for (const auto& name : file.names()) {
            const auto& t = file.tensor(name);
            out.append(py::make_tuple(name, fmt_::safetensors_dtype_name(t.dtype), t.shape,
                                      py::bytes(reinterpret_cast<const char*>(t.data), t.nbytes)));
          }
          return out;
        }
        const Value root = fmt_::load_torch_checkpoint(path);
        for (const auto& [name, t] : fmt_::list_arrays(root)) {
          out.append(py::make_tuple(name, fmt_::dtype_name(t->dtype()), t->shape(),
                                    py::bytes(reinterpret_cast<const char*>(t->raw()), t->nbytes())));
        }
        return out;
      },
      py::arg("path"), "Internal (tests): (key path, dtype, shape, bytes) of every array, from the C++ reader.");
  m.def(
      "_checkpoint_difference",
      [](const std::filesystem::path& a, const std::filesystem::path& b) {
        return fmt_::first_difference(fmt_::load_torch_checkpoint(a), fmt_::load_torch_checkpoint(b));
      },
      py::arg("a"), py::arg("b"), "Internal (tests): the C++ reader's first difference of two checkpoints ('' if none).");
}

}  // namespace rasr::python
