// Protocol presets (--protocol paper|rasr), the record of what the paper leaves open and rasr
// decides, and the fitted configs written for rasr-calibrate and the navigator.
#include <fmt/format.h>

#include "rasr/fit/cut_points.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/io/config.hpp"

namespace rasr::fit {
namespace {

nlohmann::json json_other_solver(WeightSolver s) {
  return solver_name(s == WeightSolver::exact ? WeightSolver::slsqp : WeightSolver::exact);
}


}  // namespace

void apply_protocol(FitOptions& options, const std::string& protocol) {
  if (protocol == "rasr") return;
  if (protocol != "paper") throw InvalidArgument("unknown protocol \"" + protocol + "\": use paper or rasr");
  options.solver = WeightSolver::slsqp;
  options.compare_solvers = false;
  options.slsqp_max_evaluations = 300;
  options.slsqp_ftol_abs = 1e-6;
  options.gate = Gate::parse("head0");
  options.buckets = 7;
  options.normalise_candidate_scale = false;
  options.heading.snap_steps = {20.0};  // Eq. heading fixes the 20-degree grid
}

nlohmann::json protocol_json(const FitOptions& options, const std::string& protocol) {
  std::string steps;
  for (double s : options.heading.snap_steps) steps += fmt::format("{}{:g}", steps.empty() ? "" : ", ", s);
  const auto& affine = options.regimes.affine;
  // What the paper leaves open and rasr decides, whatever the preset.
  const std::vector<std::string> choices = {
      fmt::format("heading snap step searched among {{{}}} degrees (0: none){}", steps,
                  options.heading.snap_steps == std::vector<double>{20.0} ? " (the paper's Eq. heading: 20)" : ""),
      fmt::format("heading transform's scale and bias fitted on the calibration rows (scale grid [{:g}, {:g}], bias "
                  "[{:g}, {:g}] degrees); the paper states 1.014 and 1.2",
                  options.heading.scales.min, options.heading.scales.max, options.heading.bias_min, options.heading.bias_max),
      options.boundaries.empty() ? fmt::format("cut points: {} calibration quantiles of |{}| (the paper states its "
                                               "six values: --cut-points paper)",
                                               options.buckets - 1, options.gate.name())
                                 : options.boundaries == paper_cut_points()
                                       ? std::string("cut points: the paper's six stated values (--cut-points paper)")
                                       : std::string("cut points given explicitly"),
      fmt::format("regime rules: snapped affine per (bucket, sign, spread segment), scale searched over the "
                  "unconstrained fit's scale times [{:g}, {:g}] (steps {:g}, {:g}), bias over its bias + [{:g}, {:g}] m",
                  affine.scales.min, affine.scales.max, affine.scales.coarse, affine.scales.fine, affine.bias_min,
                  affine.bias_max),
      fmt::format("spread segments: {} calibration quantiles of the four heads' population std per (bucket, sign) "
                  "cell; a cell or segment under {} / {} rows takes its parent's rule; a bucket under {} rows takes "
                  "the global weights",
                  options.regimes.segments, options.regimes.min_cell_rows, options.regimes.min_segment_rows,
                  options.min_bucket_rows),
      options.normalise_candidate_scale
          ? std::string("convex weights fitted on the candidates times their best pure scale s0 (scale-free)")
          : std::string("convex weights fitted on the candidates as they are (the paper's objective)"),
      "sign of r for the regime: r >= 0 is positive",
      "the angle metric's floor max(|h|, 0.5) degrees: rasr's assumption (the paper defines the 0.5 floor for the "
      "distance only; the release's code has no angle metric, its one floor is RANGE_CLIP = 0.5 for the distance)",
      "best single head: the lowest calibration error after one global affine of each head",
      "global scale calibration's proxy u: the global convex combination of the four heads"};
  return {{"protocol", protocol},
          {"solver", solver_name(options.solver)},
          {"slsqp_tolerance", options.slsqp_ftol_abs > 0 ? fmt::format("ftol_abs {:g} (scipy's default)", options.slsqp_ftol_abs)
                                                         : std::string("ftol_rel 1e-12, xtol_rel 1e-10")},
          {"slsqp_max_evaluations", options.slsqp_max_evaluations},
          {"compared_with", options.compare_solvers ? json_other_solver(options.solver) : nlohmann::json()},
          {"gate", options.gate.name()},
          {"heading_snap_steps", options.heading.snap_steps},
          {"normalise_candidate_scale", options.normalise_candidate_scale},
          {"cut_points", options.boundaries.empty()
                             ? fmt::format("{} quantile cut points of |{}| on the calibration rows", options.buckets - 1,
                                           options.gate.name())
                             : fmt::format("explicit{}", options.boundaries == paper_cut_points() ? " (the paper's)" : "")},
          {"rasr_choices", choices}};
}

void save_fitted_config(const std::filesystem::path& dir, const FitResult& fit, const nlohmann::json& provenance) {
  io::CalibrationConfig config = fit.config;
  config.metadata["model_type"] = "rasr_pairuav_protocol_specific_calibration";
  config.metadata["fitted_by"] = "rasr-fit";
  config.metadata["fit_rows"] = fit.rows;
  config.metadata["fit_scenes"] = fit.scenes;
  if (!provenance.is_null()) config.metadata["provenance"] = provenance;
  io::save_calibration_config(dir / "lastmeter_config.json", config);
  nlohmann::json meta = {{"model_type", "rasr_pairuav_heading_output_transform"},
                         {"name", "rasr_fit_heading_transform"},
                         {"fit_metrics", {{"angle_rel_error", fit.heading_fit.objective}, {"valid_rows", fit.rows}}}};
  io::save_heading_transform(dir / "heading_transform.json", fit.heading, meta);
  if (fit.decoder_fit) {
    // The same calibration with the fitted protocol decoder selected, for rasr-calibrate --calibration.
    config.decoder.kind = DecoderChoice::Kind::protocol_manifold;
    config.decoder.protocol = fit.decoder_fit->decoder;
    io::save_calibration_config(dir / "lastmeter_config_decoder.json", config);
  }
}

}  // namespace rasr::fit
