#pragma once
// Shared by the binding files of the rasr Python module: the per-concern bind functions and the
// NumPy argument checks, one rule for every array argument. An ndarray (or subclass) is read in
// place, never silently converted: it must have the documented dtype, shape and a C-contiguous,
// aligned layout, else rasr.InputError (a ValueError) naming the argument; a reversed, strided or
// Fortran-ordered view is refused. Anything else array-like (lists, tuples, objects with
// __array__ or the buffer protocol) is converted explicitly, once, into a new C-ordered array of
// the documented dtype, and only where that loses nothing (numbers of the same kind into float
// arguments; safe casts into integer and bool ones), else rasr.InputError naming the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/error.hpp"

namespace rasr::python {

namespace py = pybind11;

void bind_errors(py::module_& m);
void bind_calibration(py::module_& m);
void bind_heads(py::module_& m);
void bind_checkpoint(py::module_& m);
void bind_descriptor(py::module_& m);
void bind_fit(py::module_& m);
void bind_navigator(py::module_& m);  // only with RASR_PYTHON_NAVIGATOR

// rasr.FileNotFoundError (an OSError with errno ENOENT and the file name) when `path` does not
// exist; `what` says which file it should have been ("head checkpoint").
void require_file(const std::filesystem::path& path, const std::string& what);
// Raises rasr.FileNotFoundError (see above).
[[noreturn]] void throw_file_not_found(const std::filesystem::path& path, const std::string& what);

// "(3, 4)" for messages.
std::string shape_text(const py::array& a);
// "float64", "int32", ... for messages.
std::string dtype_text(const py::array& a);

// `obj` as a C-contiguous NumPy array of T, by the rule above: an ndarray must already have T's
// dtype and be C-contiguous and aligned; any other array-like becomes a new C-ordered copy (a
// list, a scalar, an object with __array__ whatever layout its array has). `rank` is checked when
// >= 0, and each extent of `shape` that is >= 0. Raises rasr::InputError naming `name` otherwise.
template <class T>
py::array_t<T, py::array::c_style> checked_array(const py::handle& obj, const std::string& name, int rank,
                                                 const std::vector<py::ssize_t>& shape = {},
                                                 const char* expected_dtype = nullptr);

// An ndarray of float32 or float64 (whichever it is), C-contiguous, of the given rank; other
// dtypes and layouts raise rasr::InputError naming `name`. Non-arrays become float64.
py::array checked_float_array(const py::handle& obj, const std::string& name, int rank);

}  // namespace rasr::python
