// rasr.descriptor: the 422-value pair descriptor of backbone outputs held in NumPy arrays
// (Navigator.backbone_outputs, or arrays under the reference's key names), read in place.
#include <array>
#include <optional>

#include "common.hpp"
#include "rasr/descriptor.hpp"

namespace rasr::python {

namespace {

using View4 = ConstView<float, 4>;
using View3 = ConstView<float, 3>;

template <std::size_t N>
ConstView<float, N> array_view(const py::handle& outputs, const char* key, std::vector<py::object>& keep) {
  const py::object value = outputs.attr("__getitem__")(key);
  const auto a = checked_array<float>(value, std::string("outputs['") + key + "']", static_cast<int>(N));
  keep.push_back(a);  // a converted list lives as long as the view
  std::array<std::size_t, N> shape{};
  for (std::size_t i = 0; i < N; ++i) shape[i] = static_cast<std::size_t>(a.shape(static_cast<py::ssize_t>(i)));
  return const_view(a.data(), shape);
}

bool has_key(const py::handle& outputs, const char* key) {
  return py::bool_(outputs.attr("__contains__")(key)) && !outputs.attr("__getitem__")(key).is_none();
}

py::list names_list() {
  py::list names;
  for (const auto& n : descriptor::feature_names()) names.append(n);
  return names;
}

}  // namespace

void bind_descriptor(py::module_& m) {
  m.def("descriptor_names", &names_list, "The 422 descriptor column names, in order.");
  m.def(
      "descriptor",
      [](const py::object& outputs, int threads) {
        if (!py::hasattr(outputs, "__getitem__") || !py::hasattr(outputs, "__contains__")) {
          throw InputError("outputs: expected a dict of arrays (Navigator.backbone_outputs or the reference's keys)");
        }
        for (const char* key : {"pred1_pts3d", "pred2_pts3d_in_other_view", "pred1_conf", "pred2_conf"}) {
          if (!has_key(outputs, key)) throw InputError(std::string("outputs: missing key '") + key + "'");
        }
        // Views of the arrays, which `keep` holds while this runs.
        std::vector<py::object> keep;
        const View4 pts1 = array_view<4>(outputs, "pred1_pts3d", keep);
        const View4 pts2 = array_view<4>(outputs, "pred2_pts3d_in_other_view", keep);
        const View3 conf1 = array_view<3>(outputs, "pred1_conf", keep);
        const View3 conf2 = array_view<3>(outputs, "pred2_conf", keep);
        const xt::xtensor<float, 4> none;
        std::optional<View4> desc1, desc2;
        if (has_key(outputs, "pred1_desc")) desc1 = array_view<4>(outputs, "pred1_desc", keep);
        if (has_key(outputs, "pred2_desc")) desc2 = array_view<4>(outputs, "pred2_desc", keep);
        if (desc1.has_value() != desc2.has_value()) {
          throw InputError("outputs: give both 'pred1_desc' and 'pred2_desc', or neither");
        }
        descriptor::Descriptor values;
        {
          py::gil_scoped_release release;
          descriptor::Options options;
          options.threads = threads > 0 ? static_cast<unsigned>(threads) : 0u;
          const auto maps = desc1 ? descriptor::pair_maps(pts1, pts2, conf1, conf2, *desc1, *desc2)
                                  : descriptor::pair_maps(pts1, pts2, conf1, conf2, none, none);
          values = descriptor::compute(maps, options);
        }
        py::array_t<double> out(static_cast<py::ssize_t>(values.size()));
        std::copy(values.begin(), values.end(), out.mutable_data());
        return py::make_tuple(out, names_list());
      },
      py::arg("outputs"), py::arg("threads") = 1, R"doc(
The 422-value descriptor of one ordered pair (a = current, b = goal).

outputs: a dict with the reference's keys and float32, C-contiguous arrays (batch 0 = a->b,
    1 = b->a): pred1_pts3d (2, H, W, 3), pred2_pts3d_in_other_view (B, H, W, 3), pred1_conf and
    pred2_conf (B, H, W), and optionally pred1_desc, pred2_desc (B, H, W, D) (absent: their 250
    statistics are NaN). Navigator.backbone_outputs(current, goal) returns such a dict.
threads: worker threads (0: all cores). The GIL is released while it runs.

Returns (values, names): (422,) float64 and the 422 column names (rasr.descriptor_names()),
bit-identical to the reference's NumPy feature extractor.
)doc");
}

}  // namespace rasr::python
