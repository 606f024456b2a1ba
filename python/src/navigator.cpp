// rasr.Navigator: the per-pair API from Python. Images are HxWx3 uint8 NumPy arrays (RGB, or
// BGR with order="bgr") or file paths; every call releases the GIL. The whole binding of
// rasr::Navigator lives in this file, so that a change of its C++ API touches only this file.
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <memory>
#include <optional>

#include "common.hpp"
#include "rasr/backbone.hpp"
#include "rasr/navigator/navigator.hpp"
#include "rasr/image/preprocess.hpp"

namespace rasr::python {

namespace {

// rasr::Navigator is safe for set_goal() beside navigate() (an immutable goal handle), so
// Python threads may call both at any time without a lock here.
struct PyNavigator {
  explicit PyNavigator(NavigatorConfig config) : nav(std::move(config)) {}
  Navigator nav;
};

struct NavigationResult {
  Command command;
  NavigationTrace trace;
};

bool is_path(const py::handle& obj) {
  return py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__");
}

std::filesystem::path as_path(const py::handle& obj, const char* which) {
  const std::filesystem::path p = py::module_::import("os").attr("fspath")(obj).cast<std::string>();
  require_file(p, std::string(which) + " image");
  return p;
}

bool parse_order(const std::string& order) {
  if (order == "rgb") return false;
  if (order == "bgr") return true;
  throw InputError("order must be \"rgb\" or \"bgr\", got \"" + order + "\"");
}

// An image array: (H, W) grey, (H, W, 3) RGB/BGR or (H, W, 4) RGBA/BGRA, uint8, C-contiguous;
// array-likes (a PIL image, an object with __array__) by common.hpp's rule.
py::array_t<std::uint8_t, py::array::c_style> image_array(const py::handle& obj, const char* which) {
  if (obj.is_none()) throw InputError(std::string(which) + ": expected an image path or an HxWx3 uint8 array, got None");
  const auto a = checked_array<std::uint8_t>(obj, which, -1);
  const bool ok = a.ndim() == 2 || (a.ndim() == 3 && (a.shape(2) == 3 || a.shape(2) == 4));
  if (!ok) throw InputError(std::string(which) + ": expected an (H, W, 3) uint8 image (or (H, W) grey, (H, W, 4)), got shape " + shape_text(a));
  return a;
}

// The array as a borrowed rasr::ImageView (no copy): RGB(A) or BGR(A) by `order`, grey as mono8.
ImageView to_view(const py::array_t<std::uint8_t, py::array::c_style>& a, bool bgr) {
  const int channels = a.ndim() == 2 ? 1 : static_cast<int>(a.shape(2));
  const PixelFormat format = channels == 1 ? PixelFormat::mono8
                             : channels == 3 ? (bgr ? PixelFormat::bgr8 : PixelFormat::rgb8)
                                             : (bgr ? PixelFormat::bgra8 : PixelFormat::rgba8);
  return ImageView{a.data(), static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)), 0, format};
}

// The array or file as rasr::image's RGB image (for backbone_outputs).
image::RgbImage to_rgb(const py::handle& obj, bool bgr, const char* which) {
  if (is_path(obj)) return image::read_rgb(as_path(obj, which));
  const auto a = image_array(obj, which);
  const int h = static_cast<int>(a.shape(0)), w = static_cast<int>(a.shape(1));
  const int channels = a.ndim() == 2 ? 1 : static_cast<int>(a.shape(2));
  image::RgbImage out(w, h);
  const cv::Mat view(h, w, CV_8UC(channels), const_cast<std::uint8_t*>(a.data()));
  cv::Mat rgb(h, w, CV_8UC3, out.pixels.data());
  const int code = channels == 1 ? cv::COLOR_GRAY2RGB
                   : channels == 3 ? (bgr ? cv::COLOR_BGR2RGB : -1)
                                   : (bgr ? cv::COLOR_BGRA2RGB : cv::COLOR_RGBA2RGB);
  if (code < 0) view.copyTo(rgb);
  else cv::cvtColor(view, rgb, code);
  return out;
}

// stop: a rasr.StopSource (or None); timeout_s: seconds from now (or None).
CallOptions call_options(const py::object& stop, const std::optional<double>& timeout_s) {
  CallOptions call;
  if (!stop.is_none()) {
    if (!py::isinstance<StopSource>(stop)) throw InputError("stop must be a rasr.StopSource or None");
    call.stop = stop.cast<const StopSource&>().token();
  }
  if (timeout_s) {
    if (!std::isfinite(*timeout_s)) throw InputError("timeout_s must be a finite number of seconds");
    call.deadline = std::chrono::steady_clock::now() +
                    std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(*timeout_s));
  }
  return call;
}

NavigationResult finish_result(NavigationResult r, const std::string& errors) {
  if (r.command.status == CommandStatus::failed && errors == "raise") throw InputError(r.command.message);
  return r;
}

NavigationResult navigate(const PyNavigator& self, const py::object& current, const py::object& goal,
                          const std::string& order, const py::object& stop, const std::optional<double>& timeout_s,
                          const std::string& errors) {
  const bool bgr = parse_order(order);
  if (errors != "raise" && errors != "status") throw InputError("errors must be \"raise\" or \"status\", got \"" + errors + "\"");
  const CallOptions call = call_options(stop, timeout_s);
  NavigationResult r;
  if (goal.is_none()) {
    if (is_path(current)) {
      const auto p = as_path(current, "current");
      py::gil_scoped_release release;
      r.command = self.nav.navigate(p, call, &r.trace);
    } else {
      const auto a = image_array(current, "current");
      py::gil_scoped_release release;
      r.command = self.nav.navigate(to_view(a, bgr), call, &r.trace);
    }
    return finish_result(std::move(r), errors);
  }
  if (is_path(current) != is_path(goal)) {
    throw InputError("current and goal must both be paths or both be arrays");
  }
  if (is_path(current)) {
    const auto a = as_path(current, "current"), b = as_path(goal, "goal");
    {
      py::gil_scoped_release release;
      r.command = self.nav.navigate(a, b, call, &r.trace);
    }
    return finish_result(std::move(r), errors);
  }
  const auto a = image_array(current, "current"), b = image_array(goal, "goal");
  {
    py::gil_scoped_release release;
    r.command = self.nav.navigate(to_view(a, bgr), to_view(b, bgr), call, &r.trace);
  }
  return finish_result(std::move(r), errors);
}

void set_goal(PyNavigator& self, const py::object& goal, const std::string& order) {
  const bool bgr = parse_order(order);
  if (is_path(goal)) {
    const auto p = as_path(goal, "goal");
    py::gil_scoped_release release;
    return self.nav.set_goal(p);
  }
  const auto a = image_array(goal, "goal");
  py::gil_scoped_release release;
  self.nav.set_goal(to_view(a, bgr));
}

// The symmetric forward's outputs under the reference's names, as arrays viewing the C++ result.
py::dict backbone_outputs(const PyNavigator& self, const py::object& current, const py::object& goal,
                          const std::string& order) {
  const bool bgr = parse_order(order);
  const image::RgbImage a = to_rgb(current, bgr, "current"), b = to_rgb(goal, bgr, "goal");
  auto out = std::make_shared<backbone::PairOutputs>();
  {
    py::gil_scoped_release release;
    image::PreprocessOptions prep;
    prep.size = self.nav.config().image_size;
    const auto input_a = image::preprocess(a, prep), input_b = image::preprocess(b, prep);
    if (input_a.shape() != input_b.shape()) {
      throw InputError("current and goal preprocess to different sizes (" + format_shape(input_a.shape()) + " vs " +
                       format_shape(input_b.shape()) + "); both views must have the same aspect ratio");
    }
    // The navigator's own thread count, as its navigate() runs: the DPT convolutions' bits
    // depend on it.
    const backbone::ThreadScope threads(self.nav.config().threads);
    *out = self.nav.backbone().forward_pair(input_a, input_b);
  }
  py::dict d;
  const py::capsule owner(new std::shared_ptr<backbone::PairOutputs>(out),
                          [](void* p) { delete static_cast<std::shared_ptr<backbone::PairOutputs>*>(p); });
  for (const auto& [name, view] : out->named()) {
    std::vector<py::ssize_t> shape(view.shape().begin(), view.shape().end());
    py::array a(py::dtype::of<float>(), shape, std::vector<py::ssize_t>{}, view.data(), owner);
    a.attr("setflags")(py::arg("write") = false);
    d[py::str(name)] = a;
  }
  return d;
}

py::dict timings(const StageTimings& t) {
  py::dict d;
  for (const auto& [stage, seconds] : t.stages()) d[py::str(stage)] = seconds;
  d["total"] = t.total;
  return d;
}

NavigatorConfig make_config(const py::object& backbone, const std::vector<std::filesystem::path>& heads,
                            const py::object& calibration, const py::object& heading_transform,
                            const py::object& heading_model, const py::object& models_dir, int image_size,
                            int threads, const std::string& precision, bool file_pipeline_rounding,
                            const std::string& same_view) {
  auto path = [](const py::object& o) {
    return o.is_none() ? std::filesystem::path() : std::filesystem::path(py::module_::import("os").attr("fspath")(o).cast<std::string>());
  };
  NavigatorConfig c;
  c.backbone = path(backbone);
  c.heads = heads;
  c.calibration = path(calibration);
  c.heading_transform = path(heading_transform);
  c.heading_model = path(heading_model);
  c.models_dir = path(models_dir);
  c.image_size = image_size;
  c.threads = threads;
  c.backbone_options.precision = backbone::parse_precision(precision);
  c.file_pipeline_rounding = file_pipeline_rounding;
  if (same_view == "content") c.same_view = SameView::by_content;
  else if (same_view == "name") c.same_view = SameView::by_name;
  else if (same_view == "off") c.same_view = SameView::off;
  else throw InputError("same_view must be \"content\", \"name\" or \"off\", got \"" + same_view + "\"");
  for (const auto& h : c.heads) require_file(h, "head checkpoint");
  if (!c.backbone.empty()) require_file(c.backbone, "backbone checkpoint");
  for (const auto* p : {&c.calibration, &c.heading_transform, &c.heading_model}) {
    if (!p->empty()) require_file(*p, "model file");
  }
  return c;
}

}  // namespace

void bind_navigator(py::module_& m) {
  py::class_<StopSource>(m, "StopSource", R"doc(
A stop request for Navigator.navigate(stop=...): request_stop() from any thread ends the call
within one backbone block, with status "cancelled".
)doc")
      .def(py::init<>())
      .def("request_stop", &StopSource::request_stop, "Asks the calls holding it to stop; True the first time.")
      .def_property_readonly("stop_requested", &StopSource::stop_requested, "Whether request_stop() was called.");
  m.def(
      "read_image",
      [](const py::object& path) {
        const image::RgbImage rgb = image::read_rgb(as_path(path, "image"));
        py::array_t<std::uint8_t> out({static_cast<py::ssize_t>(rgb.height), static_cast<py::ssize_t>(rgb.width),
                                       static_cast<py::ssize_t>(3)});
        std::copy(rgb.pixels.begin(), rgb.pixels.end(), out.mutable_data());
        return out;
      },
      py::arg("path"),
      "An image file as an (H, W, 3) uint8 RGB array, decoded as rasr's tools and Navigator decode it "
      "(EXIF orientation applied, alpha dropped, grey expanded).");
  py::class_<NavigationResult>(m, "NavigationResult", R"doc(
The command of one pair and everything it went through (rasr::NavigationTrace).

heading_deg, distance_m: the command (degrees in [-180, 180), signed metres).
candidates: (heads,) float64 distance candidates; head_names; phi: the heading estimate;
bucket, stacked, spread, regime: the calibration's choices; self_pair; input_size: the
preprocessed (height, width); timings: seconds per stage.
)doc")
      .def_property_readonly("heading_deg", [](const NavigationResult& r) { return r.command.heading_deg; },
                             "Heading to fly, degrees in [-180, 180).")
      .def_property_readonly("distance_m", [](const NavigationResult& r) { return r.command.distance_m; },
                             "Signed distance to fly along the heading, metres.")
      .def_property_readonly("status", [](const NavigationResult& r) { return std::string(status_name(r.command.status)); },
                             "\"ok\", \"same_view\" (the same image: (0, 0), nothing run), \"degraded\" (see "
                             "reasons), \"failed\" (errors=\"status\": no command, see reasons and message) or "
                             "\"cancelled\" (stopped by stop or timeout_s).")
      .def_property_readonly("reasons", [](const NavigationResult& r) { return r.command.reasons; },
                             "Why degraded or failed: e.g. ['low_inliers'], ['undecodable_image'] (rasr/command.hpp).")
      .def_property_readonly("message", [](const NavigationResult& r) { return r.command.message; },
                             "The error of a failed frame ('' otherwise).")
      .def_property_readonly("arrived", [](const NavigationResult& r) { return r.command.arrived; },
                             "Whether the navigator's arrival rule holds (rasr::ArrivalRule).")
      .def_property_readonly("distance_interval_m", [](const NavigationResult& r) -> py::object {
        const auto& i = r.command.distance_interval_m;
        return i ? py::object(py::make_tuple(i->lo, i->hi)) : py::object(py::none());
      }, "(lo, hi) calibrated interval of the true distance (metres), None when the calibration has none.")
      .def_property_readonly("heading_interval_deg", [](const NavigationResult& r) -> py::object {
        const auto& i = r.command.heading_interval_deg;
        return i ? py::object(py::make_tuple(i->lo, i->hi)) : py::object(py::none());
      }, "(lo, hi) calibrated interval of the true heading (degrees, modulo 360), or None.")
      .def_property_readonly("relative_pose", [](const NavigationResult& r) -> py::object {
        if (!r.trace.relative_pose) return py::none();
        const auto& p = *r.trace.relative_pose;
        py::dict d;
        d["yaw_rad"] = p.yaw_rad;
        d["translation"] = py::make_tuple(p.translation.x(), p.translation.y(), p.translation.z());
        d["direction"] = py::make_tuple(p.direction.x(), p.direction.y(), p.direction.z());
        return d;
      }, "The geometric relative pose in REP-103 body axes (x forward, y left, z up; yaw counter-clockwise, "
         "radians): {'yaw_rad', 'translation', 'direction'}; None for a ridge heading or when nothing ran.")
      .def_property_readonly("heading_continuous_deg", [](const NavigationResult& r) { return r.command.heading_continuous_deg; },
                             "The heading before the 20-degree snap.")
      .def_property_readonly("distance_continuous_m", [](const NavigationResult& r) { return r.command.distance_continuous_m; },
                             "The distance before the 2.5 m snap.")
      .def_property_readonly("candidate_spread_m", [](const NavigationResult& r) { return r.command.candidate_spread_m; },
                             "Population standard deviation of the distance candidates (metres).")
      .def_property_readonly("inlier_fraction", [](const NavigationResult& r) { return r.command.inlier_fraction; },
                             "Share of the geometric fit's points within 5 % of the cloud's scale of the fit, in [0, 1] "
                             "(None for a ridge heading); below the navigator's min_inlier_fraction: degraded.")
      .def_property_readonly("candidates", [](const NavigationResult& r) {
        return py::array_t<double>(static_cast<py::ssize_t>(r.trace.candidates.size()), r.trace.candidates.data());
      }, "(heads,) float64: the distance candidates c1..c4 as the calibration saw them.")
      .def_property_readonly("head_names", [](const NavigationResult& r) { return r.trace.head_names; },
                             "Names of the heads that gave candidates, in order.")
      .def_property_readonly("phi", [](const NavigationResult& r) { return r.trace.phi; },
                             "The heading estimate (degrees) before the heading transform.")
      .def_property_readonly("bucket", [](const NavigationResult& r) { return r.trace.calibration.bucket; },
                             "The stacker's range bucket.")
      .def_property_readonly("stacked", [](const NavigationResult& r) { return r.trace.calibration.stacked; },
                             "The stacked distance r before the regime calibrator.")
      .def_property_readonly("spread", [](const NavigationResult& r) { return r.trace.calibration.spread; },
                             "Population std of the candidates.")
      .def_property_readonly("regime", [](const NavigationResult& r) {
        const auto& g = r.trace.calibration.regime;
        py::dict d;
        d["bucket"] = g.bucket;
        d["positive"] = g.positive;
        d["segment"] = g.segment ? py::cast(*g.segment) : py::none();
        return d;
      }, "The regime cell: {'bucket', 'positive', 'segment'}.")
      .def_property_readonly("self_pair", [](const NavigationResult& r) { return r.trace.calibration.self_pair; },
                             "True when the self-pair rule gave (0, 0) without running the model.")
      .def_property_readonly("input_size", [](const NavigationResult& r) {
        return py::make_tuple(r.trace.input_size[0], r.trace.input_size[1]);
      }, "(height, width) of the preprocessed views.")
      .def_property_readonly("timings", [](const NavigationResult& r) { return timings(r.trace.timings); },
                             "Seconds per stage (load_images, preprocess, backbone, ...) and the total.")
      .def("__repr__", [](const NavigationResult& r) {
        return "<rasr.NavigationResult heading_deg=" + std::to_string(r.command.heading_deg) +
               " distance_m=" + std::to_string(r.command.distance_m) + ">";
      });

  py::class_<PyNavigator>(m, "Navigator", R"doc(
The per-pair API: the current and the goal image in, the command (heading, signed distance) out.

    nav = rasr.Navigator(backbone="MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth",
                         heads=["distance_head_a.pt", "distance_head_b.pt",
                                "distance_head_c.pt", "distance_head_d.pt"])
    r = nav.navigate(current, goal)      # HxWx3 uint8 RGB arrays, or image paths
    r.heading_deg, r.distance_m          # the command; r.candidates, r.phi, r.timings: the trace
    nav.set_goal(goal)                   # a fixed goal, encoded once
    r = nav.navigate(frame)              # bit-identical to navigate(frame, goal)

backbone: MASt3R checkpoint (.pth, .safetensors or a Hugging Face folder; None: looked up in
    models_dir). heads: head checkpoints in the calibration's order (None: models_dir's
    distance_head_*.pt). calibration, heading_transform: lastmeter_config.json and
    heading_transform.json (None: the bundled release). heading_model: ridge heading JSON
    (None: geometric heading). image_size: long side of the network input. threads: CPU threads
    (0: all). precision: "fp32" or "bf16". file_pipeline_rounding: round candidates and phi to
    the tools' six decimals, so the command equals the file pipeline's (rasr-run's).
    same_view: when the two views count as the same image, giving (0, 0) with status
    "same_view" and nothing run: "content" (identical decoded pixels; the default), "name"
    (the same file name, the PairUAV dataset rule) or "off". aspect: a view of another aspect
    ratio than the goal's is "refuse"d (status failed), "crop"ped or "letterbox"ed.
    min_inlier_fraction, max_interval_width_m (0: off): when a command counts as degraded
    (reasons low_inliers, wide_interval). arrival_distance_m: the arrival rule's reach
    (NavigationResult.arrived).
Arrays are RGB unless order="bgr" (OpenCV's cv2.imread order); (H, W) grey and (H, W, 4) are
taken too. navigate() releases the GIL, and several Python threads may call it at once;
set_goal() may run beside them (a running call finishes on the goal it started with). Errors: rasr.InputError (a ValueError) for
unusable images, rasr.ConfigError for models that do not fit together, rasr.FileNotFoundError.
)doc")
      .def(py::init([](const py::object& backbone, const std::optional<std::vector<std::filesystem::path>>& heads,
                       const py::object& calibration, const py::object& heading_transform,
                       const py::object& heading_model, const py::object& models_dir, int image_size, int threads,
                       const std::string& precision, bool file_pipeline_rounding, const std::string& same_view,
                       const std::string& aspect, double min_inlier_fraction, double max_interval_width_m,
                       double arrival_distance_m) {
             NavigatorConfig c = make_config(backbone, heads.value_or(std::vector<std::filesystem::path>{}), calibration,
                                             heading_transform, heading_model, models_dir, image_size, threads,
                                             precision, file_pipeline_rounding, same_view);
             if (aspect == "refuse") c.aspect = AspectPolicy::refuse;
             else if (aspect == "crop") c.aspect = AspectPolicy::crop;
             else if (aspect == "letterbox") c.aspect = AspectPolicy::letterbox;
             else throw InputError("aspect must be \"refuse\", \"crop\" or \"letterbox\", got \"" + aspect + "\"");
             c.min_inlier_fraction = min_inlier_fraction;
             c.max_interval_width_m = max_interval_width_m;
             c.arrival.max_distance_m = arrival_distance_m;
             py::gil_scoped_release release;
             return std::make_unique<PyNavigator>(std::move(c));
           }),
           py::arg("backbone") = py::none(), py::arg("heads") = py::none(), py::arg("calibration") = py::none(),
           py::arg("heading_transform") = py::none(), py::kw_only(), py::arg("heading_model") = py::none(),
           py::arg("models_dir") = py::none(), py::arg("image_size") = 512, py::arg("threads") = 0,
           py::arg("precision") = "fp32", py::arg("file_pipeline_rounding") = true, py::arg("same_view") = "content",
           py::arg("aspect") = "refuse", py::arg("min_inlier_fraction") = 0.5, py::arg("max_interval_width_m") = 0.0,
           py::arg("arrival_distance_m") = 0.0)
      .def("navigate", &navigate, py::arg("current"), py::arg("goal") = py::none(), py::kw_only(),
           py::arg("order") = "rgb", py::arg("stop") = py::none(), py::arg("timeout_s") = py::none(),
           py::arg("errors") = "raise", R"doc(
The command from current to goal (both arrays or both paths). With goal None, toward the goal
of set_goal(). The same_view rule of the constructor gives (0, 0) for the same image.
stop: a rasr.StopSource; its request_stop() (from another thread) ends the call within one
backbone block with status "cancelled", as does passing timeout_s seconds. errors: "raise"
(the default: a bad frame raises rasr.InputError) or "status" (it returns status "failed" with
reasons and message, as rasr::Navigator's controller forms do).
Returns a rasr.NavigationResult. Releases the GIL.
)doc")
      .def("set_goal", &set_goal, py::arg("goal"), py::kw_only(), py::arg("order") = "rgb",
           "Fixes the goal (array or path), encoded once; navigate(current) then runs only what depends on "
           "the current view. A failure keeps the previous goal.")
      .def("clear_goal", [](PyNavigator& self) {
        py::gil_scoped_release release;
        self.nav.clear_goal();
      }, "Forgets the goal of set_goal().")
      .def_property_readonly("has_goal", [](const PyNavigator& self) { return self.nav.has_goal(); },
                             "Whether set_goal() fixed a goal.")
      .def("backbone_outputs", &backbone_outputs, py::arg("current"), py::arg("goal"), py::kw_only(),
           py::arg("order") = "rgb", R"doc(
The MASt3R outputs of the pair (preprocessed as navigate() does) as a dict of read-only float32
arrays under the reference's names, batch 0 = current->goal, 1 = goal->current: pred1_pts3d,
pred1_conf, pred1_desc, pred1_desc_conf, pred2_pts3d_in_other_view, pred2_conf, pred2_desc,
pred2_desc_conf. rasr.descriptor(outputs) gives the descriptor navigate() uses. Releases the GIL.
)doc")
      .def_property_readonly("head_names", [](const PyNavigator& self) { return self.nav.head_names(); },
                             "Names of the loaded heads, in the calibration's order.")
      .def_property_readonly("calibration", [](const PyNavigator& self) { return self.nav.calibration(); },
                             "A copy of the rasr.Calibration in use.")
      .def_property_readonly("image_size", [](const PyNavigator& self) { return self.nav.config().image_size; },
                             "Long side of the network input, pixels.")
      .def("summary", [](const PyNavigator& self) { return self.nav.summary(); },
           "'backbone: ...; heads: ...; calibration: ...; heading: ...' for logs.")
      .def("__repr__", [](const PyNavigator& self) { return "<rasr.Navigator " + self.nav.summary() + ">"; });
}

}  // namespace rasr::python
