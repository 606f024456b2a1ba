// rasr.fit and the single fits (convex weights, heading transform) on NumPy arrays: the same
// calibration procedure as rasr-fit (rasr::fit::fit_calibration) on rows held in memory.
#include <cmath>
#include <memory>
#include <unordered_map>

#include "common.hpp"
#include "rasr/fit/convex_weights.hpp"
#include "rasr/fit/heading_fit.hpp"
#include "rasr/fit/conformal.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/io/config.hpp"

namespace rasr::python {

namespace {

py::object to_python(const nlohmann::json& j) { return py::module_::import("json").attr("loads")(j.dump()); }
nlohmann::json to_json(const py::handle& obj) {
  // Under the one nesting limit of every JSON rasr reads (rasr/formats/limits.hpp).
  return formats::parse_json<InputError>(py::module_::import("json").attr("dumps")(obj).cast<std::string>(),
                                         "fit options");
}

std::vector<double> column(const py::object& obj, const std::string& name, std::size_t rows) {
  const auto a = checked_array<double>(obj, name, 1, {static_cast<py::ssize_t>(rows)});
  std::vector<double> out(a.data(), a.data() + rows);
  for (std::size_t i = 0; i < rows; ++i) {
    if (!std::isfinite(out[i])) throw InputError(name + "[" + std::to_string(i) + "] is not finite");
  }
  return out;
}

// The scene of each row (any hashable: str, int), numbered by first appearance.
void scenes(const py::object& scene, std::size_t rows, fit::LabelledTable& t) {
  t.scene.assign(rows, 0);
  if (scene.is_none()) {
    t.scene_names = {"all"};
    return;
  }
  const py::list items(scene);
  if (items.size() != rows) {
    throw InputError("scene: expected " + std::to_string(rows) + " entries, got " + std::to_string(items.size()));
  }
  std::unordered_map<std::string, std::uint32_t> index;
  for (std::size_t i = 0; i < rows; ++i) {
    const std::string name = py::str(items[i]).cast<std::string>();
    auto [it, added] = index.emplace(name, static_cast<std::uint32_t>(t.scene_names.size()));
    if (added) t.scene_names.push_back(name);
    t.scene[i] = it->second;
  }
}

fit::LabelledTable labelled_table(const py::object& candidates_obj, const py::object& range, const py::object& heading,
                                  const py::object& heading_pred, const py::object& scene,
                                  const std::optional<std::vector<std::string>>& head_names) {
  const auto c = checked_array<double>(candidates_obj, "candidates", 2);
  fit::LabelledTable t;
  const std::size_t rows = static_cast<std::size_t>(c.shape(0));
  t.heads = static_cast<std::size_t>(c.shape(1));
  if (head_names) {
    t.head_names = *head_names;
  } else if (t.heads != t.head_names.size()) {
    t.head_names.clear();
    for (std::size_t m = 0; m < t.heads; ++m) t.head_names.push_back("head_" + std::to_string(m));
  }
  if (t.head_names.size() != t.heads) throw InputError("head_names: one name per candidate column expected");
  t.candidates.assign(c.data(), c.data() + rows * t.heads);
  for (std::size_t i = 0; i < t.candidates.size(); ++i) {
    if (!std::isfinite(t.candidates[i])) {
      throw InputError("candidates[" + std::to_string(i / t.heads) + ", " + std::to_string(i % t.heads) + "] is not finite");
    }
  }
  t.range = column(range, "range_m", rows);
  t.heading = column(heading, "heading_deg", rows);
  t.heading_pred = column(heading_pred, "heading_pred", rows);
  scenes(scene, rows, t);
  t.validate();
  return t;
}

}  // namespace

void bind_fit(py::module_& m) {
  py::class_<fit::FitResult, std::shared_ptr<fit::FitResult>>(m, "FitResult", R"doc(
What rasr.fit() fitted: the calibration (stacker cut points and convex weights, regime
calibrator), the heading transform, and the fit's report.
)doc")
      .def_property_readonly("calibration", &fit::FitResult::calibration,
                             "The fitted rasr.Calibration (released grid snaps), ready for command().")
      .def("decoded_calibration", &fit::FitResult::decoded_calibration,
           "The same with the fitted protocol decoder selected (needs decoder=True).")
      .def_property_readonly(
          "config", [](const fit::FitResult& r) { return to_python(io::to_json(r.config)); },
          "lastmeter_config.json's content as a dict (without rasr-fit's provenance).")
      .def_property_readonly(
          "heading_transform", [](const fit::FitResult& r) { return to_python(io::to_json(r.heading)); },
          "heading_transform.json's content as a dict.")
      .def_property_readonly(
          "report", [](const fit::FitResult& r) { return to_python(fit::report_json(r, nullptr, nlohmann::json::object())); },
          "report.json's content (per-bucket weights and solver objectives, regimes, heading fit, timings).")
      .def_readonly("rows", &fit::FitResult::rows, "Rows fitted on.")
      .def_readonly("scenes", &fit::FitResult::scenes, "Distinct scenes among them.")
      .def(
          "save",
          [](const fit::FitResult& r, const std::filesystem::path& dir, const py::object& provenance) {
            std::filesystem::create_directories(dir);
            fit::save_fitted_config(dir, r, provenance.is_none() ? nlohmann::json() : to_json(provenance));
          },
          py::arg("dir"), py::arg("provenance") = py::none(),
          "Writes lastmeter_config.json and heading_transform.json (and lastmeter_config_decoder.json "
          "with a decoder) into dir, as rasr-fit does; `provenance` (a JSON-able dict) is recorded in the config.");

  m.def(
      "fit",
      [](const py::object& candidates, const py::object& range_m, const py::object& heading_deg,
         const py::object& heading_pred, const py::object& scene, const std::string& solver, bool compare_solvers,
         const std::string& gate, std::size_t buckets, const std::vector<double>& boundaries,
         std::size_t min_bucket_rows, std::size_t segments, std::size_t min_cell_rows, std::size_t min_segment_rows,
         bool baselines, bool decoder, const std::optional<std::vector<std::string>>& head_names, double coverage,
         std::uint64_t seed) {
        const fit::LabelledTable table = labelled_table(candidates, range_m, heading_deg, heading_pred, scene, head_names);
        fit::FitOptions options;
        options.solver = fit::parse_weight_solver(solver);
        options.compare_solvers = compare_solvers;
        options.gate = Gate::parse(gate);
        options.buckets = buckets;
        options.boundaries = boundaries;
        options.min_bucket_rows = min_bucket_rows;
        options.regimes.segments = segments;
        options.regimes.min_cell_rows = min_cell_rows;
        options.regimes.min_segment_rows = min_segment_rows;
        options.fit_baselines = baselines;
        options.fit_decoder = decoder;
        if (!(coverage >= 0.0 && coverage < 1.0)) throw InputError("coverage must be in [0, 1) (0: no intervals)");
        py::gil_scoped_release release;
        auto result = std::make_shared<fit::FitResult>(fit::fit_calibration(table, options));
        if (coverage > 0) {
          // rasr-fit's rule (FitRun::conformal): the conformal split's seed is the fit's + 1.
          fit::ConformalOptions conformal;
          conformal.coverage = coverage;
          conformal.seed = seed + 1;
          try {
            result->config.intervals = fit::conformal_intervals(table, options, conformal);
          } catch (const InvalidArgument&) {
            // too few scenes or rows: no intervals, as rasr-fit
          }
        }
        return result;
      },
      py::arg("candidates"), py::arg("range_m"), py::arg("heading_deg"), py::arg("heading_pred"),
      py::arg("scene") = py::none(), py::kw_only(), py::arg("solver") = "exact", py::arg("compare_solvers") = true,
      py::arg("gate") = "head0", py::arg("buckets") = 7, py::arg("boundaries") = std::vector<double>{},
      py::arg("min_bucket_rows") = 100, py::arg("segments") = 3, py::arg("min_cell_rows") = 200,
      py::arg("min_segment_rows") = 200, py::arg("baselines") = true, py::arg("decoder") = true,
      py::arg("head_names") = py::none(), py::arg("coverage") = 0.9, py::arg("seed") = 0, R"doc(
Fits every RASR calibration parameter on labelled rows, as rasr-fit does on the same rows (with
its defaults; rasr-fit --holdout-fraction 0 fits all rows): stacker cut points (quantiles of
|gate|) and per-bucket convex weights, the regime calibrator (bucket x sign x spread segment,
snapped affine rules) and the heading transform.

candidates: (N, heads) float64 (c1..c4 per row); range_m, heading_deg: (N,) true signed distance
    and heading; heading_pred: (N,) the frozen heading estimate phi; scene: N scene ids (str or
    int; None: one scene). Options as rasr-fit's flags: solver "exact" (LP) or "slsqp",
    compare_solvers, gate "head<k>"/"median"/"mean", buckets or explicit boundaries,
    min_bucket_rows, segments, min_cell_rows, min_segment_rows; baselines (the ablation's
    methods), decoder (the optional protocol decoder); coverage: the calibrated intervals'
    nominal coverage (rasr-fit --coverage; 0: none; none either with fewer than two scenes),
    seed: rasr-fit --seed. The GIL is released while it runs.
Returns a rasr.FitResult.
)doc");

  m.def(
      "fit_weights",
      [](const py::object& x_obj, const py::object& y_obj, const std::string& solver) {
        const auto x = checked_array<double>(x_obj, "x", 2);
        const std::size_t rows = static_cast<std::size_t>(x.shape(0));
        fit::WeightProblem p;
        p.heads = static_cast<std::size_t>(x.shape(1));
        p.x.assign(x.data(), x.data() + rows * p.heads);
        p.y = column(y_obj, "y", rows);
        const fit::WeightSolver s = fit::parse_weight_solver(solver);
        fit::WeightFit w;
        {
          py::gil_scoped_release release;
          w = s == fit::WeightSolver::exact ? fit::fit_weights_exact(p) : fit::fit_weights_slsqp(p);
        }
        return py::make_tuple(py::array_t<double>(static_cast<py::ssize_t>(w.weights.size()), w.weights.data()),
                              w.objective);
      },
      py::arg("x"), py::arg("y"), py::arg("solver") = "exact",
      "Convex weights w (>= 0, sum 1) minimising mean |x w - y| / max(|y|, 0.5) over the rows of one "
      "bucket: x (N, heads), y (N,) float64. Returns (weights, objective).");

  m.def(
      "fit_heading_transform",
      [](const py::object& phi_obj, const py::object& heading_obj) {
        const auto phi = checked_array<double>(phi_obj, "phi", 1);
        const std::size_t rows = static_cast<std::size_t>(phi.shape(0));
        const std::vector<double> p = column(phi_obj, "phi", rows), h = column(heading_obj, "heading_deg", rows);
        fit::HeadingFit f;
        {
          py::gil_scoped_release release;
          f = fit::fit_heading_transform(p, h);
        }
        return py::make_tuple(to_python(io::to_json(f.transform)), f.objective);
      },
      py::arg("phi"), py::arg("heading_deg"),
      "The heading transform wrap180(snap(scale * phi + bias)) minimising the mean angle error, as "
      "rasr-fit fits it. Returns (transform dict as heading_transform.json, objective).");
}

}  // namespace rasr::python
