// The _rasr extension module: module set-up, rasr's exceptions as Python exceptions, and the
// array checks every binding file uses (common.hpp).
#include <cerrno>
#include <cstdint>
#include <system_error>

#include "common.hpp"
#include "rasr/array.hpp"
#include "rasr/io/paths.hpp"
#include "rasr/version.hpp"

namespace rasr::python {

namespace {

// The Python classes of rasr's errors, defined in rasr/__init__.py and handed over at import.
// Held for the life of the process (never released: the interpreter may be gone at exit).
struct ErrorClasses {
  py::handle error, config, input, format, invalid_argument, not_found, io, dependency;
};
ErrorClasses& classes() {
  static ErrorClasses c;
  return c;
}

[[noreturn]] void raise(py::handle cls, const char* message) {
  PyErr_SetString(cls.ptr(), message);
  throw py::error_already_set();
}

// OSError(errno, message, filename) fills e.errno and e.filename; str(e) keeps rasr's message.
[[noreturn]] void raise_os_error(py::handle cls, int error_number, const std::string& message,
                                 const std::filesystem::path& path) {
  py::object type = py::reinterpret_borrow<py::object>(cls);
  py::object e = type(error_number, message, path.string());
  PyErr_SetObject(type.ptr(), e.ptr());
  throw py::error_already_set();
}

}  // namespace

void throw_file_not_found(const std::filesystem::path& path, const std::string& what) {
  raise_os_error(classes().not_found ? classes().not_found : py::handle(PyExc_FileNotFoundError), ENOENT,
                 what + " not found: " + path.string(), path);
}

void require_file(const std::filesystem::path& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw_file_not_found(path, what);
}

std::string shape_text(const py::array& a) {
  return format_shape(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()));
}

std::string dtype_text(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

namespace {

void check_shape(const py::array& a, const std::string& name, int rank, const std::vector<py::ssize_t>& shape,
                 const std::string& want) {
  bool ok = rank < 0 || a.ndim() == rank;
  for (std::size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] < 0 || a.shape(static_cast<py::ssize_t>(i)) == shape[i];
  if (!ok) {
    std::string expected = "(";
    for (int i = 0; i < rank; ++i) {
      const bool given = static_cast<std::size_t>(i) < shape.size() && shape[static_cast<std::size_t>(i)] >= 0;
      expected += (i ? ", " : "") + (given ? std::to_string(shape[static_cast<std::size_t>(i)]) : std::string("N"));
    }
    expected += rank == 1 ? ",)" : ")";
    throw InputError(name + ": expected a " + std::to_string(rank) + "-d array shaped " + expected + " of " + want +
                     ", got shape " + shape_text(a));
  }
}

void check_contiguous(const py::array& a, const std::string& name) {
  if (!(a.flags() & py::array::c_style)) {
    throw InputError(name + ": the array is not C-contiguous (a reversed, strided or Fortran-ordered view?); rasr "
                            "reads arrays in place, pass np.ascontiguousarray(" + name + ")");
  }
  // A C-contiguous array over an offset bytes buffer can still be misaligned for its type.
  if (!py::bool_(a.attr("flags").attr("aligned"))) {
    throw InputError(name + ": the array's buffer is not aligned for its dtype; rasr reads arrays in place, "
                            "pass " + name + ".copy()");
  }
}

std::string type_name(const py::handle& obj) { return py::str(obj.get_type().attr("__name__")).cast<std::string>(); }

// An array-like that is not an ndarray (a list, a tuple, an object with __array__ or the buffer
// protocol) as a new array of `dtype` in C order: always a copy, so the buffer read is one rasr
// owns whatever layout the object's own array has. Only lossless conversions: numbers of the
// same kind into floats (ints and floats; float64 rounds to float32), and for integer and bool
// dtypes only what casts safely; strings, objects and ragged nesting are refused.
py::array converted(const py::handle& obj, const py::dtype& dtype, const std::string& name, const std::string& want) {
  const py::module_ np = py::module_::import("numpy");
  py::array a;
  try {
    a = np.attr("asarray")(obj);
  } catch (const py::error_already_set& e) {
    throw InputError(name + ": a " + type_name(obj) + " that cannot be read as an array of " + want + " (" +
                     std::string(py::str(e.value())) + ")");
  }
  const bool to_float = dtype.kind() == 'f';
  const char* casting = to_float ? "same_kind" : "safe";
  if (!np.attr("can_cast")(a.dtype(), dtype, py::arg("casting") = casting).cast<bool>()) {
    throw InputError(name + ": a " + type_name(obj) + " of " + dtype_text(a) + " cannot be read as " + want +
                     " without loss (pass an ndarray of " + want + ")");
  }
  return a.attr("astype")(dtype, py::arg("order") = "C", py::arg("casting") = casting);
}

}  // namespace

template <class T>
py::array_t<T, py::array::c_style> checked_array(const py::handle& obj, const std::string& name, int rank,
                                                 const std::vector<py::ssize_t>& shape, const char* expected_dtype) {
  const std::string want = expected_dtype ? expected_dtype : dtype_text(py::array_t<T>());
  py::array a;
  if (py::isinstance<py::array>(obj)) {
    a = py::reinterpret_borrow<py::array>(obj);
    if (!a.dtype().is(py::dtype::of<T>())) {
      throw InputError(name + ": expected dtype " + want + ", got " + dtype_text(a) + " (convert with " + name +
                       ".astype(np." + want + "))");
    }
    check_contiguous(a, name);
  } else if (obj.is_none()) {
    throw InputError(name + ": expected an array of " + want + ", got None");
  } else {
    a = converted(obj, py::dtype::of<T>(), name, want);
    check_contiguous(a, name);
  }
  check_shape(a, name, rank, shape, want);
  return py::reinterpret_borrow<py::array_t<T, py::array::c_style>>(a);
}

py::array checked_float_array(const py::handle& obj, const std::string& name, int rank) {
  if (py::isinstance<py::array>(obj)) {
    const py::array a = py::reinterpret_borrow<py::array>(obj);
    if (a.dtype().is(py::dtype::of<float>())) return checked_array<float>(obj, name, rank, {}, "float32 or float64");
  }
  return checked_array<double>(obj, name, rank, {}, "float32 or float64");
}

template py::array_t<float, py::array::c_style> checked_array<float>(const py::handle&, const std::string&, int,
                                                                     const std::vector<py::ssize_t>&, const char*);
template py::array_t<double, py::array::c_style> checked_array<double>(const py::handle&, const std::string&, int,
                                                                       const std::vector<py::ssize_t>&, const char*);
template py::array_t<std::uint8_t, py::array::c_style> checked_array<std::uint8_t>(const py::handle&,
                                                                                   const std::string&, int,
                                                                                   const std::vector<py::ssize_t>&,
                                                                                   const char*);
template py::array_t<bool, py::array::c_style> checked_array<bool>(const py::handle&, const std::string&, int,
                                                                   const std::vector<py::ssize_t>&, const char*);

void bind_errors(py::module_& m) {
  m.def(
      "_set_error_classes",
      [](py::handle error, py::handle config, py::handle input, py::handle format, py::handle invalid,
         py::handle not_found, py::handle io, py::handle dependency) {
        for (py::handle h : {error, config, input, format, invalid, not_found, io, dependency}) h.inc_ref();
        classes() = {error, config, input, format, invalid, not_found, io, dependency};
      },
      "Internal: the exception classes of rasr/__init__.py.");
  // Each rasr exception becomes the Python class of its kind, with rasr's message.
  py::register_exception_translator([](std::exception_ptr p) {
    const ErrorClasses& c = classes();
    if (!c.error) return;  // not set up: pybind11's default translation
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      switch (e.kind()) {
        case ErrorKind::config: raise(c.config, e.what());
        case ErrorKind::invalid_input: raise(c.input, e.what());
        case ErrorKind::format: raise(c.format, e.what());
        case ErrorKind::invalid_argument: raise(c.invalid_argument, e.what());
        case ErrorKind::dependency: raise(c.dependency, e.what());
        case ErrorKind::io: {
          const auto& io = static_cast<const IoError&>(e);
          raise_os_error(io.error_number() == ENOENT ? c.not_found : c.io, io.error_number(), e.what(), io.path());
        }
        case ErrorKind::internal: break;
      }
      raise(c.error, e.what());
    }
  });
}

}  // namespace rasr::python

PYBIND11_MODULE(_rasr, m) {
  namespace rp = rasr::python;
  m.doc() = "rasr's C++ library (the compiled part of the rasr package; import rasr, not this).";
  rp::bind_errors(m);
  m.attr("__version__") = RASR_VERSION_STRING;
  m.attr("_version_full") = rasr::version();
  m.def(
      "_register_models_dir", [](const std::string& dir) { rasr::io::register_package_models_dir(dir.c_str()); },
      "Internal: the bundled models folder of this package (found from its own location).");
  m.def(
      "models_dir", [] { return rasr::io::models_dir(); },
      "The folder of the bundled model artifacts: $RASR_MODELS_DIR, else the package's own "
      "(<prefix>/share/rasr/models, found from where the module lies).");
  m.def(
      "release_dir", [] { return rasr::io::release_dir(); },
      "models_dir() / 'rasr-pairuav-2026': the released RASR calibration, heading transform and head c.");
  rp::bind_calibration(m);
  rp::bind_heads(m);
  rp::bind_checkpoint(m);
  rp::bind_descriptor(m);
  rp::bind_fit(m);
#ifdef RASR_PYTHON_NAVIGATOR
  rp::bind_navigator(m);
#endif
  m.attr("has_navigator") = pybind11::bool_(
#ifdef RASR_PYTHON_NAVIGATOR
      true
#else
      false
#endif
  );
}
