// The fit / ablation report as JSON and Markdown.
#include <fmt/format.h>

#include "rasr/fit/pipeline.hpp"

namespace rasr::fit {
namespace {

using nlohmann::json;

json affine_json(const AffineSnap<double>& r) { return {{"scale", r.scale}, {"bias", r.bias}, {"step", r.step}}; }

std::string transform_text(const HeadingTransform<double>& t) {
  if (t.snap_step) return fmt::format("wrap180({:g} * round(({:.4f} * phi {:+.4f}) / {:g}))", *t.snap_step, t.scale, t.bias, *t.snap_step);
  return fmt::format("wrap180({:.4f} * phi {:+.4f})", t.scale, t.bias);
}

}  // namespace

std::string stacker_summary(const FitResult& fit, const std::string& solver) {
  std::string cuts;
  for (std::size_t i = 0; i < fit.config.stacker.boundaries().size(); ++i) {
    cuts += fmt::format("{}{:.4f}", i ? ", " : "", fit.config.stacker.boundaries()[i]);
  }
  return fmt::format(
      "- fitted on {} rows from {} scenes\n"
      "- stacker: gate `{}` (bucket = number of cut points <= |gate|), cut points [{}], convex weights by the `{}` "
      "solver{}\n",
      fit.rows, fit.scenes, fit.config.stacker.gate().name(), cuts, solver,
      solver == "slsqp" ? " (SLSQP, as the paper fits the stacker)"
                        : "; the paper fits the stacker with SLSQP, which `--solver slsqp` does");
}

std::string ablation_markdown(const Ablation& ablation) {
  std::string md = "## Ablation (scored set)\n\n";
  md += "Rows of Tables 1 and 2 of the RASR paper first, named as there (Calib.: the paper's check mark, the "
        "protocol-specific calibration fitted on that row's own estimate); rows marked *(rasr addition)* are not in "
        "the paper. The global rows are one affine of the global convex combination of the four heads, the baseline "
        "Figure 4 names; the same calibration on distance_geo and on the best head are additions.\n\n";
  md += "| table | method | Calib. | proxy u | distance_rel_error | angle_rel_error | final |\n"
        "|---|---|---|---|---:|---:|---:|\n";
  for (const auto& m : ablation.methods) {
    md += fmt::format("| {} | {}{} | {} | {} | {:.6f} | {:.6f} | {:.6f} |\n",
                      m.paper_table ? std::to_string(m.paper_table) : std::string("-"), m.name,
                      m.paper_row ? "" : " *(rasr addition)*", m.calibrated ? "yes" : "no", m.proxy,
                      m.metrics.distance_rel_error, m.metrics.angle_rel_error, m.metrics.final_error());
  }
  md += "\nDefinitions (distance; heading):\n\n";
  for (const auto& m : ablation.methods) md += fmt::format("- **{}** (`{}`): {}.\n", m.name, m.key, m.description);
  md += "\nEach paper row: what the paper states, and what rasr chose where it is silent:\n\n"
        "| method | paper states | rasr chose |\n|---|---|---|\n";
  for (const auto& m : ablation.methods)
    if (m.paper_row) md += fmt::format("| `{}` | {} | {} |\n", m.key, m.paper_states, m.rasr_choice);
  md += "\nMetrics: distance_rel_error = mean |d^-d| / max(|d|, 0.5) (the paper's Eq. rel); angle_rel_error = mean "
        "|wrap180(h^-h)| / max(|h|, 0.5), whose 0.5-degree floor is rasr's assumption (neither the paper nor the "
        "release's code defines the angle metric's floor); final = their mean.\n\n";
  return md;
}

json report_json(const FitResult& fit, const Ablation* ablation, const json& run_info) {
  json j;
  j["synthetic_note"] = run_info.value("synthetic", false)
                            ? "SYNTHETIC benchmark data (rasr-synth), not PairUAV measurements"
                            : "user-supplied calibration data";
  j["run"] = run_info;
  j["fit"] = {{"rows", fit.rows},
              {"scenes", fit.scenes},
              {"gate", fit.config.stacker.gate().name()},
              {"boundaries", fit.config.stacker.boundaries()},
              {"solver", run_info.value("solver", std::string("exact"))},
              {"paper_solver", "slsqp"},
              {"candidate_scale", fit.candidate_scale},
              {"best_head", fit.config.head_names.empty() ? json() : json(fit.config.head_names[fit.baselines.best_head])},
              {"best_head_boundaries", fit.baselines.best_head_boundaries}};
  json buckets = json::array();
  for (const auto& b : fit.bucket_weights) {
    buckets.push_back({{"bucket", b.bucket},
                       {"rows", b.rows},
                       {"weights", b.weights},
                       {"slsqp_objective", b.slsqp_objective >= 0 ? json(b.slsqp_objective) : json()},
                       {"exact_objective", b.exact_objective >= 0 ? json(b.exact_objective) : json()},
                       {"slsqp_evaluations", b.slsqp_evaluations},
                       {"exact_simplex_iterations", b.exact_iterations},
                       {"fallback_to_global", b.fallback}});
  }
  j["convex_weights"] = buckets;
  j["global_weights"] = {{"weights", fit.global_weights.weights},
                         {"slsqp_objective", fit.global_weights.slsqp_objective},
                         {"exact_objective", fit.global_weights.exact_objective}};
  json regimes = json::array();
  for (const auto& e : fit.regime_entries) {
    regimes.push_back({{"regime", e.regime}, {"rows", e.rows}, {"objective", e.objective}, {"rule", affine_json(e.rule)},
                       {"fallback", e.fallback.empty() ? json() : json(e.fallback)}});
  }
  j["regimes"] = regimes;
  json steps = json::array();
  for (const auto& [step, objective] : fit.heading_fit.per_step) steps.push_back({{"snap_step", step}, {"objective", objective}});
  j["heading_transform"] = {{"transform", io::to_json(fit.heading)}, {"fit_angle_rel_error", fit.heading_fit.objective},
                            {"per_snap_step", steps}};
  if (fit.decoder_fit) {
    const auto& d = *fit.decoder_fit;
    j["protocol_decoder"] = {{"decoder", io::to_json(d.decoder)},
                             {"calibration_final_decoded", d.decoded.final_score},
                             {"calibration_final_released", d.released.final_score},
                             {"calibration_rows_decoded", d.decoded_rows}};
  }
  json timings = json::object(), cpu = json::object();
  for (const auto& t : fit.timings) {
    timings[t.stage] = t.seconds;
    cpu[t.stage] = t.cpu_seconds;
  }
  timings["total"] = fit.total_seconds();
  cpu["total"] = fit.total_cpu_seconds();
  j["timings_seconds"] = timings;
  j["cpu_seconds"] = cpu;
  if (ablation) {
    json rows = json::array();
    for (const auto& m : ablation->methods) {
      rows.push_back({{"method", m.key},
                      {"name", m.name},
                      {"paper", m.paper_row ? json{{"table", m.paper_table},
                                                   {"row", m.paper_name},
                                                   {"calibrated", m.calibrated},
                                                   {"states", m.paper_states},
                                                   {"rasr_choice", m.rasr_choice}}
                                            : json()},
                      {"addition", !m.paper_row},
                      {"calibrated", m.calibrated},
                      {"proxy", m.proxy},
                      {"description", m.description},
                      {"distance_rel_error", m.metrics.distance_rel_error},
                      {"angle_rel_error", m.metrics.angle_rel_error},
                      {"final", m.metrics.final_error()}});
    }
    j["ablation"] = {{"rows", ablation->rows},
                     {"scenes", ablation->scenes},
                     {"invalid_excluded", ablation->invalid_excluded},
                     {"self_pairs", ablation->self_pairs},
                     {"methods", rows}};
  }
  return j;
}

std::string report_markdown(const FitResult& fit, const Ablation* ablation, const json& run_info) {
  std::string md;
  const bool synthetic = run_info.value("synthetic", false);
  md += "# RASR calibration fit report\n\n";
  if (synthetic) md += "> **SYNTHETIC data** (generated by `rasr-synth`): a benchmark of the procedure, not PairUAV results.\n\n";
  if (run_info.contains("calib")) md += fmt::format("- input: `{}`\n", run_info["calib"].get<std::string>());
  md += stacker_summary(fit, run_info.value("solver", std::string("exact")));
  if (run_info.contains("protocol")) {
    const auto& p = run_info["protocol"];
    md += fmt::format("- protocol `{}`: solver {} ({}), gate {}, cut points: {}\n", p.value("protocol", ""),
                      p.value("solver", ""), p.value("slsqp_tolerance", ""), p.value("gate", ""),
                      p.value("cut_points", ""));
    if (p.contains("rasr_choices")) {
      md += "- rasr's choices (what the paper does not fix):\n";
      for (const auto& c : p["rasr_choices"]) md += "  - " + c.get<std::string>() + "\n";
    }
  }
  if (ablation) {
    md += fmt::format("- scored on {} rows from {} scenes never used for fitting ({}; {} invalid rows left out, {} "
                      "self-pairs scored as (0, 0)); fitted on {} rows ({} invalid left out)\n\n",
                      ablation->rows, ablation->scenes, run_info.value("scored_set", std::string("held-out scenes")),
                      ablation->invalid_excluded, ablation->self_pairs, fit.rows,
                      run_info.value("calibration_invalid_excluded", std::size_t{0}));
    md += ablation_markdown(*ablation);
  } else {
    md += "\n";
  }
  md += "## Stacker\n\n";
  md += "Boundaries on |" + fit.config.stacker.gate().name() + "|: ";
  for (std::size_t i = 0; i < fit.config.stacker.boundaries().size(); ++i) {
    md += fmt::format("{}{:.4f}", i ? ", " : "", fit.config.stacker.boundaries()[i]);
  }
  md += "\n\n| bucket | rows |";
  for (const auto& name : fit.config.head_names) md += " w(" + name + ") |";
  md += " SLSQP objective | exact objective |\n|---:|---:|";
  for (std::size_t m = 0; m < fit.config.head_names.size(); ++m) md += "---:|";
  md += "---:|---:|\n";
  auto objective = [](double v) { return v >= 0 ? fmt::format("{:.8f}", v) : std::string("-"); };
  for (const auto& b : fit.bucket_weights) {
    md += fmt::format("| {}{} | {} |", b.bucket, b.fallback ? " (global)" : "", b.rows);
    for (double w : b.weights) md += fmt::format(" {:.4f} |", w);
    md += fmt::format(" {} | {} |\n", objective(b.slsqp_objective), objective(b.exact_objective));
  }
  md += fmt::format("| all | {} |", fit.global_weights.rows);
  for (double w : fit.global_weights.weights) md += fmt::format(" {:.4f} |", w);
  md += fmt::format(" {} | {} |\n\n", objective(fit.global_weights.slsqp_objective),
                    objective(fit.global_weights.exact_objective));
  md += "## Regime calibrator\n\n| regime | rows | scale | bias | snapped objective | fallback |\n|---|---:|---:|---:|---:|---|\n";
  for (const auto& e : fit.regime_entries) {
    md += fmt::format("| {} | {} | {:.4f} | {:+.4f} | {:.6f} | {} |\n", e.regime, e.rows, e.rule.scale, e.rule.bias,
                      e.objective, e.fallback.empty() ? "" : "-> " + e.fallback);
  }
  md += "\n## Heading transform\n\n`" + transform_text(fit.heading) +
        fmt::format("` (calibration angle_rel_error {:.6f})\n\n", fit.heading_fit.objective);
  md += "| snap step | best angle_rel_error |\n|---:|---:|\n";
  for (const auto& [step, obj] : fit.heading_fit.per_step) {
    md += fmt::format("| {} | {:.6f} |\n", step > 0 ? fmt::format("{:g}", step) : std::string("none"), obj);
  }
  if (fit.decoder_fit) {
    const auto& d = *fit.decoder_fit;
    md += fmt::format(
        "\n## Protocol decoder (beyond the released method)\n\nNearest PairUAV label (heading wrap180(4k), "
        "range -k/2) under heading_weight {:.4g} x angle error + distance error, used where the cost is at most {:.4g}; "
        "calibration final score {:.6f} decoded vs {:.6f} with the released snaps ({} of the sampled rows decoded). "
        "Config: lastmeter_config_decoder.json.\n",
        d.decoder.heading_weight, d.decoder.max_cost, d.decoded.final_score, d.released.final_score, d.decoded_rows);
  }
  md += "\n## Fit timings (seconds; wall clock depends on machine load, CPU time less so)\n\n"
        "| stage | wall | CPU |\n|---|---:|---:|\n";
  for (const auto& t : fit.timings) md += fmt::format("| {} | {:.3f} | {:.3f} |\n", t.stage, t.seconds, t.cpu_seconds);
  md += fmt::format("| total | {:.3f} | {:.3f} |\n", fit.total_seconds(), fit.total_cpu_seconds());
  if (run_info.contains("plots")) {
    md += "\n## Plots\n\n";
    for (const auto& p : run_info["plots"]) md += fmt::format("![{0}]({0})\n\n", p.get<std::string>());
  }
  return md;
}

}  // namespace rasr::fit
