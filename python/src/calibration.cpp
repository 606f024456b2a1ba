// rasr.Calibration: the released (or any fitted) per-pair command calibration, vectorised over
// whole splits held in NumPy arrays. The loop runs in C++ over the arrays' own memory, on
// several threads, without the GIL.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "common.hpp"
#include "rasr/calibration.hpp"
#include "rasr/io/config.hpp"
#include "rasr/parallel.hpp"

namespace rasr::python {

namespace {

// Rows per thread below which one thread is faster than starting another.
constexpr std::size_t kRowsPerThread = 1 << 16;

unsigned threads_for(int threads, std::size_t rows) {
  const unsigned t = rasr::thread_count(threads > 0 ? static_cast<unsigned>(threads) : 0u);
  return static_cast<unsigned>(std::max<std::size_t>(1, std::min<std::size_t>(t, rows / kRowsPerThread + 1)));
}

// Runs body(begin, end) over [0, rows) split into `threads` contiguous parts; the first error
// (by row order) is rethrown.
template <class Body>
void parallel_rows(std::size_t rows, unsigned threads, const Body& body) {
  const std::size_t chunk = (rows + threads - 1) / std::max(1u, threads);
  rasr::parallel_for(threads, threads, [&](std::size_t t, unsigned) {
    const std::size_t begin = std::min(rows, t * chunk);
    body(begin, std::min(rows, begin + chunk));
  });
}

std::string value_text(double v) { return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf"); }

// heading, distance for every row; non-finite inputs raise InputError naming the row, as
// rasr-calibrate refuses them in its CSVs.
py::tuple command_rows(const Calibration& cal, const py::object& candidates_obj, const py::object& phi_obj,
                       const py::object& self_pair_obj, int threads) {
  const std::size_t heads = cal.heads();
  const auto candidates = checked_array<double>(candidates_obj, "candidates", 2, {-1, static_cast<py::ssize_t>(heads)});
  const std::size_t rows = static_cast<std::size_t>(candidates.shape(0));
  const auto phi = checked_array<double>(phi_obj, "phi", 1, {static_cast<py::ssize_t>(rows)});
  py::array_t<bool, py::array::c_style> self_pair;
  if (!self_pair_obj.is_none()) self_pair = checked_array<bool>(self_pair_obj, "self_pair", 1, {static_cast<py::ssize_t>(rows)});
  const double* c = candidates.data();
  const double* p = phi.data();
  const bool* same = self_pair_obj.is_none() ? nullptr : self_pair.data();

  py::array_t<double> heading(static_cast<py::ssize_t>(rows)), distance(static_cast<py::ssize_t>(rows));
  double* h = heading.mutable_data();
  double* d = distance.mutable_data();
  {
    py::gil_scoped_release release;
    parallel_rows(rows, threads_for(threads, rows), [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const double* row = c + i * heads;
        for (std::size_t m = 0; m < heads; ++m) {
          if (!std::isfinite(row[m])) {
            throw InputError("candidates[" + std::to_string(i) + ", " + std::to_string(m) + "] is not finite (" +
                             value_text(row[m]) + ")");
          }
        }
        if (!std::isfinite(p[i])) throw InputError("phi[" + std::to_string(i) + "] is not finite (" + value_text(p[i]) + ")");
        if (same && same[i]) {
          h[i] = 0.0;
          d[i] = 0.0;
          continue;
        }
        const Command cmd = cal.command(Span<double>(row, heads), p[i]);
        h[i] = cmd.heading_deg;
        d[i] = cmd.distance_m;
      }
    });
  }
  return py::make_tuple(heading, distance);
}

}  // namespace

void bind_calibration(py::module_& m) {
  py::class_<Calibration>(m, "Calibration", R"doc(
The per-pair command calibration of RASR: distance candidates c1..c4 and the frozen heading
estimate phi in, the PairUAV command (heading in degrees, signed distance in metres) out.

    cal = rasr.Calibration.release()                  # the bundled released artifacts
    heading, distance = cal.command(candidates, phi)  # (N, 4) and (N,) float64 -> two (N,) float64

Bit-identical to rasr-calibrate on the same values (its result.txt prints "%.6f %.6f" of them).
)doc")
      .def_static(
          "release", [] { return io::load_release_calibration(); },
          "The bundled released calibration (lastmeter_config.json + heading_transform.json of "
          "rasr.release_dir()).")
      .def_static(
          "load",
          [](const std::filesystem::path& config, const std::filesystem::path& heading_transform) {
            require_file(config, "calibration config");
            require_file(heading_transform, "heading transform");
            return io::load_calibration(config, heading_transform);
          },
          py::arg("config"), py::arg("heading_transform"),
          "From lastmeter_config.json and heading_transform.json files (the released format, or "
          "rasr-fit's output). Raises rasr.ConfigError naming the file and JSON path of a bad value, "
          "rasr.FileNotFoundError for a missing file.")
      .def_property_readonly("heads", &Calibration::heads, "Number of distance candidates per row (4 released).")
      .def_property_readonly("head_names", &Calibration::head_names, "Head names of the config (may be empty).")
      .def_property_readonly(
          "boundaries", [](const Calibration& c) { return c.stacker().boundaries(); },
          "The stacker's cut points on |gate| (metres).")
      .def_property_readonly(
          "heading_transform",
          [](const Calibration& c) {
            const auto& t = c.heading_transform();
            py::dict d;
            d["scale"] = t.scale;
            d["bias"] = t.bias;
            d["snap_step"] = t.snap_step ? py::cast(*t.snap_step) : py::none();
            d["snap_offset"] = t.snap_offset;
            d["wrap"] = t.wrap;
            return d;
          },
          "The heading transform wrap180(snap(scale * phi + bias)) as a dict.")
      .def("command", &command_rows, py::arg("candidates"), py::arg("phi"), py::arg("self_pair") = py::none(),
           py::arg("threads") = 0, R"doc(
Commands of N pairs at once.

candidates: (N, heads) float64, C-contiguous (the head outputs c1..c4 of each pair, in the
    calibration's head order); phi: (N,) float64 (the heading estimate in degrees);
self_pair: None or (N,) bool: rows where it is True give (0, 0), as the release's self-pair
    rule (rasr.self_pairs(image_a, image_b) computes it from image names).
threads: worker threads (0: all cores). The GIL is released while it runs.

Returns (heading_deg, distance_m), two new (N,) float64 arrays, bit-identical to rasr-calibrate.
Raises rasr.InputError (a ValueError) for a wrong dtype, shape or layout (arrays are read in
place, never converted; lists are converted) and for a non-finite value, naming its row.
)doc")
      .def(
          "command_one",
          [](const Calibration& cal, const std::vector<double>& candidates, double phi) {
            if (candidates.size() != cal.heads()) {
              throw InputError("candidates: expected " + std::to_string(cal.heads()) + " values, got " +
                               std::to_string(candidates.size()));
            }
            const Command cmd = cal.command(Span<double>(candidates), phi);
            return py::make_tuple(cmd.heading_deg, cmd.distance_m);
          },
          py::arg("candidates"), py::arg("phi"), "One pair: (heading_deg, distance_m) as Python floats.")
      .def("__repr__", [](const Calibration& c) {
        return "<rasr.Calibration: " + std::to_string(c.heads()) + " heads, " + std::to_string(c.stacker().buckets()) +
               " buckets>";
      });

  m.def(
      "self_pairs",
      [](const std::vector<std::string>& image_a, const std::vector<std::string>& image_b) {
        if (image_a.size() != image_b.size()) {
          throw InputError("self_pairs: " + std::to_string(image_a.size()) + " image_a names but " +
                           std::to_string(image_b.size()) + " image_b names");
        }
        py::array_t<bool> out(static_cast<py::ssize_t>(image_a.size()));
        bool* o = out.mutable_data();
        for (std::size_t i = 0; i < image_a.size(); ++i) o[i] = is_self_pair(image_a[i], image_b[i]);
        return out;
      },
      py::arg("image_a"), py::arg("image_b"),
      "(N,) bool: True where both names have the same image id (basename after '\\\\' -> '/', blanks "
      "trimmed), the release's self-pair rule.");
}

}  // namespace rasr::python
