// rasr.Head (rasr.load_head): the released distance-head evaluators on (N, features) NumPy
// arrays, read in place (float32) and evaluated on all cores without the GIL; and
// rasr.read_feature_table, the feature-CSV reader the tools use.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>

#include "common.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/head_files.hpp"

namespace rasr::python {

namespace {

using Head = io::DistanceHead;
using RowMap = Eigen::Map<const heads::Matrix<float>, 0, Eigen::OuterStride<>>;

// Whether no value is inf or NaN (exponent bits all ones), on the bits: an integer OR over a
// chunk vectorises, where std::isfinite in a loop that may stop early does not.
bool all_finite(const float* data, std::size_t n) {
  constexpr std::uint32_t kExponent = 0x7f800000u;
  constexpr std::size_t kChunk = 4096;
  for (std::size_t start = 0; start < n; start += kChunk) {
    const std::size_t end = std::min(n, start + kChunk);
    std::uint32_t non_finite = 0;
    for (std::size_t i = start; i < end; ++i) {
      std::uint32_t bits;
      std::memcpy(&bits, data + i, sizeof bits);
      non_finite |= static_cast<std::uint32_t>((bits & kExponent) == kExponent);
    }
    if (non_finite) return false;
  }
  return true;
}

// (N,) float64 of the head's outputs (float32 values, as the reference computes them).
py::array_t<double> predict(const Head& head, const py::object& features, int threads, int block_rows) {
  const py::array a = checked_float_array(features, "features", 2);
  const py::ssize_t rows = a.shape(0), cols = a.shape(1);
  if (cols != head.input_dim()) {
    throw InputError("features: head '" + head.name() + "' takes " + std::to_string(head.input_dim()) +
                     " features per row (Head.feature_names), got shape " + shape_text(a));
  }
  if (block_rows < 1) throw InputError("block_rows must be >= 1");
  const bool is_float = a.dtype().is(py::dtype::of<float>());
  py::array_t<double> out(rows);
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    // float32 rows without non-finite values are read where they are; otherwise a float32 copy
    // with non-finite values set to 0, as the feature-CSV reader does.
    heads::Matrix<float> copy;
    const float* data = is_float ? static_cast<const float*>(a.data()) : nullptr;
    const std::size_t n = static_cast<std::size_t>(rows * cols);
    const bool clean = is_float && all_finite(data, n);
    if (!clean) {
      copy.resize(rows, cols);
      float* dst = copy.data();
      if (is_float) {
        for (std::size_t i = 0; i < n; ++i) dst[i] = std::isfinite(data[i]) ? data[i] : 0.0f;
      } else {
        const double* src = static_cast<const double*>(a.data());
        for (std::size_t i = 0; i < n; ++i) {
          const float v = static_cast<float>(src[i]);
          dst[i] = std::isfinite(v) ? v : 0.0f;
        }
      }
      data = copy.data();
    }
    std::vector<float> result(static_cast<std::size_t>(rows));
    if (rows > 0) {
      const RowMap x(data, rows, cols, Eigen::OuterStride<>(cols));
      head.predict(x, result.data(), threads > 0 ? static_cast<unsigned>(threads) : 0u, block_rows);
    }
    for (py::ssize_t i = 0; i < rows; ++i) o[i] = static_cast<double>(result[static_cast<std::size_t>(i)]);
  }
  return out;
}

}  // namespace

void bind_heads(py::module_& m) {
  py::class_<Head, std::shared_ptr<Head>>(m, "Head", R"doc(
A distance head (one of the four RASR families, or the public MLP) loaded from its checkpoint.

    head = rasr.load_head("distance_head_c.pt")
    head.feature_names          # the 422 inputs, in the order predict() reads them
    d = head.predict(features)  # (N, 422) float32 or float64 -> (N,) float64 metres

Evaluated in float32 exactly as the PyTorch reference (the same numbers as rasr-heads).
)doc")
      .def_property_readonly("name", &Head::name, "Name from the file: 'distance_head_c.pt' -> 'c'.")
      .def_property_readonly("family", &Head::family,
                             "hierarchical_bucket_residual, direct_residual_regression, bucket_hybrid or public_mlp.")
      .def_property_readonly("feature_names", &Head::feature_names,
                             "The input columns in checkpoint order: column j of predict()'s rows is feature_names[j].")
      .def_property_readonly("input_dim", &Head::input_dim, "len(feature_names).")
      .def_property_readonly(
          "mean", [](const Head& h) { return py::array_t<float>(h.input_dim(), h.mean().data()); },
          "Standardisation mean (float32 copy).")
      .def_property_readonly(
          "std", [](const Head& h) { return py::array_t<float>(h.input_dim(), h.stddev().data()); },
          "Standardisation std, zeros replaced by 1 (float32 copy).")
      .def("predict", &predict, py::arg("features"), py::arg("threads") = 0, py::arg("block_rows") = 512, R"doc(
Distances of N rows.

features: (N, input_dim) float32 (read in place) or float64 (converted to float32, the heads'
    precision), C-contiguous, columns in feature_names order. Non-finite values count as 0, as
    in a feature CSV.
threads: 0 = all cores. The GIL is released while it runs.
Returns (N,) float64. Raises rasr.InputError for a wrong dtype, shape or layout.
)doc")
      .def("__repr__", [](const Head& h) {
        return "<rasr.Head '" + h.name() + "': " + h.family() + ", " + std::to_string(h.input_dim()) + " features>";
      });

  m.def(
      "load_head",
      [](const std::filesystem::path& path) {
        require_file(path, "head checkpoint");
        return std::make_shared<Head>(io::load_distance_head(path));
      },
      py::arg("path"),
      "Loads a distance-head checkpoint (.pt, torch.save format; no torch needed). Raises "
      "rasr.FileNotFoundError, rasr.FormatError for an unreadable file, rasr.ConfigError for a "
      "checkpoint that is not a known head (naming the key).");

  m.def(
      "read_feature_table",
      [](const std::filesystem::path& path, const std::vector<std::string>& feature_names) {
        require_file(path, "feature table");
        io::FeatureBlock block;
        {
          py::gil_scoped_release release;
          block = io::read_feature_table(path, feature_names);
        }
        py::array_t<float> out({static_cast<py::ssize_t>(block.rows()), static_cast<py::ssize_t>(feature_names.size())});
        std::copy(block.values.data(), block.values.data() + block.values.size(), out.mutable_data());
        return out;
      },
      py::arg("path"), py::arg("feature_names"),
      "A feature CSV (rasr-extract's, the reference's) as (N, len(feature_names)) float32, columns "
      "looked up by name, with the reference's rules: empty, unparsable or non-finite cells are 0, "
      "rows whose is_valid is false are all 0. Raises rasr.InputError naming missing columns.");
}

}  // namespace rasr::python
