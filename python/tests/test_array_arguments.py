"""One rule for every array argument of the module (python/src/common.hpp): an ndarray is read in
place, so a reversed, strided or Fortran-ordered view is refused with rasr.InputError naming the
argument; any other array-like (a list, an object with __array__ whatever the layout of the array
it hands out) is copied into C order and gives exactly what the C-ordered ndarray gives."""
import numpy as np
import pytest

from conftest import FIXTURE_HEADS, RELEASE_DIR, TEST_DATA, read_calibration_inputs

rasr_module = pytest.importorskip("rasr")


class ArrayLike:
    """Not an ndarray: hands out `array` (any layout) through __array__, as pandas, PIL or torch do."""

    def __init__(self, array):
        self.array = array

    def __array__(self, dtype=None, copy=None):
        return self.array if dtype is None else self.array.astype(dtype)


def reversed_view(x):
    """x's values in a view with negative strides along the first axis."""
    return np.ascontiguousarray(x[::-1])[::-1]


def strided_view(x):
    """x's values in every other row of a buffer twice as long."""
    s = np.zeros((2 * x.shape[0],) + x.shape[1:], x.dtype)
    s[::2] = x
    return s[::2]


def refused_views(x):
    views = {"reversed": reversed_view(x), "strided": strided_view(x)}
    if x.ndim >= 2:
        views["fortran"] = np.asfortranarray(x)
    for name, v in views.items():
        assert np.array_equal(v, x, equal_nan=x.dtype.kind == "f") and not v.flags.c_contiguous, name
    return views


def array_likes(x):
    likes = {"reversed __array__": ArrayLike(reversed_view(x)), "strided __array__": ArrayLike(strided_view(x))}
    if x.ndim >= 2:
        likes["fortran __array__"] = ArrayLike(np.asfortranarray(x))
    if x.dtype.kind in "fb":  # a list of Python ints is int64, which uint8 arguments refuse (not a safe cast)
        likes["list"] = x.tolist()
    return likes


def same(a, b):
    """Results compared exactly: arrays (nan == nan), tuples, dicts, floats."""
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    return a == b


# ---------------------------------------------------------------- the calls, one per array argument

def calibration_call(arg):
    candidates, phi, image_a, image_b = read_calibration_inputs()
    rows = slice(0, 300)
    args = {"candidates": candidates[rows].copy(), "phi": phi[rows].copy(),
            "self_pair": rasr_module.self_pairs(image_a[rows], image_b[rows])}
    assert args["self_pair"].any() and not args["self_pair"].all()
    cal = rasr_module.Calibration.release()

    def call(value):
        a = dict(args, **{arg: value})
        return cal.command(a["candidates"], a["phi"], self_pair=a["self_pair"])
    return args[arg], call


def head_call(arg, dtype):
    head = rasr_module.load_head(RELEASE_DIR / "distance_head_c.pt")
    features = np.random.default_rng(3).normal(size=(40, 422)).astype(dtype)
    return features, head.predict


DESCRIPTOR_KEYS = ["pred1_pts3d", "pred2_pts3d_in_other_view", "pred1_conf", "pred2_conf", "pred1_desc", "pred2_desc"]


def descriptor_call(arg):
    d = TEST_DATA / "descriptor"
    outputs = {k: np.load(d / f"pair_48x64.{k}.npy") for k in DESCRIPTOR_KEYS}
    return outputs[arg], lambda value: rasr_module.descriptor(dict(outputs, **{arg: value}), threads=1)


def synthetic_rows(rows=1200, seed=11):
    """Labelled rows on the PairUAV manifold with four noisy candidates."""
    rng = np.random.default_rng(seed)
    k = rng.integers(-200, 201, size=rows)
    k[k == 0] = 1
    range_m = -k / 2.0
    heading = ((4.0 * k + 180.0) % 360.0) - 180.0
    candidates = range_m[:, None] * rng.normal(1.0, 0.08, size=(rows, 4)) + rng.normal(0, 0.5, size=(rows, 4))
    heading_pred = heading + rng.normal(0, 3, size=rows)
    return candidates, range_m, heading, heading_pred


def fit_call(arg):
    candidates, range_m, heading, heading_pred = synthetic_rows()
    args = {"candidates": candidates, "range_m": range_m, "heading_deg": heading, "heading_pred": heading_pred}

    def call(value):
        a = dict(args, **{arg: value})
        r = rasr_module.fit(a["candidates"], a["range_m"], a["heading_deg"], a["heading_pred"], buckets=3,
                            min_bucket_rows=50, segments=1, min_cell_rows=50, min_segment_rows=50,
                            baselines=False, decoder=False, compare_solvers=False)
        return r.config, r.heading_transform
    return args[arg], call


def fit_weights_call(arg):
    candidates, range_m, _, _ = synthetic_rows(rows=300)
    args = {"x": candidates, "y": range_m}
    return args[arg], lambda value: rasr_module.fit_weights(**dict(args, **{arg: value}))


def fit_heading_call(arg):
    _, _, heading, heading_pred = synthetic_rows(rows=300)
    args = {"phi": heading_pred, "heading_deg": heading}
    return args[arg], lambda value: rasr_module.fit_heading_transform(**dict(args, **{arg: value}))


CALLS = {
    "Calibration.command(candidates)": lambda: calibration_call("candidates"),
    "Calibration.command(phi)": lambda: calibration_call("phi"),
    "Calibration.command(self_pair)": lambda: calibration_call("self_pair"),
    "Head.predict(features float32)": lambda: head_call("features", np.float32),
    "Head.predict(features float64)": lambda: head_call("features", np.float64),
    **{f"descriptor(outputs['{k}'])": (lambda k=k: descriptor_call(k)) for k in DESCRIPTOR_KEYS},
    "fit(candidates)": lambda: fit_call("candidates"),
    "fit(range_m)": lambda: fit_call("range_m"),
    "fit(heading_deg)": lambda: fit_call("heading_deg"),
    "fit(heading_pred)": lambda: fit_call("heading_pred"),
    "fit_weights(x)": lambda: fit_weights_call("x"),
    "fit_weights(y)": lambda: fit_weights_call("y"),
    "fit_heading_transform(phi)": lambda: fit_heading_call("phi"),
    "fit_heading_transform(heading_deg)": lambda: fit_heading_call("heading_deg"),
}
# The name each call's messages give its argument.
ARGUMENT = {key: key[key.index("(") + 1:-1].split(" ")[0] for key in CALLS}


@pytest.mark.parametrize("key", CALLS)
def test_views_that_are_not_c_contiguous_are_refused_naming_the_argument(rasr, key):
    x, call = CALLS[key]()
    for layout, view in refused_views(x).items():
        with pytest.raises(rasr.InputError, match="not C-contiguous") as e:
            call(view)
        assert str(e.value).startswith(ARGUMENT[key] + ":"), f"{layout}: {e.value}"


@pytest.mark.parametrize("key", CALLS)
def test_array_likes_give_what_the_c_ordered_array_gives(rasr, key):
    x, call = CALLS[key]()
    want = call(x)
    for kind, value in array_likes(x).items():
        assert same(call(value), want), kind


@pytest.mark.parametrize("key", CALLS)
def test_array_likes_that_would_lose_values_are_refused_naming_the_argument(rasr, key):
    x, call = CALLS[key]()
    for value in (np.array(x, dtype=str).tolist(), ArrayLike(x.astype(object)), ArrayLike(x.astype(np.complex128))):
        with pytest.raises(rasr.InputError, match="cannot be read as") as e:
            call(value)
        assert str(e.value).startswith(ARGUMENT[key] + ":"), str(e.value)


def test_bool_and_float_arguments_take_only_lossless_array_likes(rasr):
    x, call = calibration_call("self_pair")
    with pytest.raises(rasr.InputError, match=r"self_pair: a list of int64 cannot be read as bool"):
        call(x.astype(int).tolist())
    x, call = calibration_call("phi")
    assert same(call(x.astype(np.int64).tolist()), call(x.astype(np.int64).astype(np.float64)))  # ints are exact
    x, call = head_call("features", np.float32)
    assert same(call(ArrayLike(x.astype(np.float64))), call(x.astype(np.float64)))  # floats become float64


def test_misaligned_arrays_are_refused(rasr):
    x, call = calibration_call("phi")
    raw = np.zeros(x.nbytes + 1, np.uint8)
    misaligned = np.frombuffer(raw.data, dtype=np.float64, count=x.size, offset=1)
    assert misaligned.flags.c_contiguous and not misaligned.flags.aligned
    with pytest.raises(rasr.InputError, match="phi: the array's buffer is not aligned"):
        call(misaligned)


def test_write_checkpoint_writes_any_layout_in_c_order(rasr, tmp_path):
    x = np.arange(24, dtype=np.float32).reshape(4, 6)
    tree = {"reversed": reversed_view(x), "strided": strided_view(x), "fortran": np.asfortranarray(x),
            "tensor": rasr.Tensor(np.asfortranarray(x))}
    rasr.write_checkpoint(tmp_path / "t.pt", tree)
    back = rasr.read_checkpoint(tmp_path / "t.pt")
    for name in tree:
        assert back[name].flags.c_contiguous and np.array_equal(back[name], x), name
    rasr.write_checkpoint(tmp_path / "t.safetensors", {k: v for k, v in tree.items()})
    back = rasr.read_checkpoint(tmp_path / "t.safetensors")
    for name in tree:
        assert np.array_equal(back[name], x), name


# ---------------------------------------------------------------- images (the Navigator)

navigator = pytest.mark.skipif(not rasr_module.has_navigator, reason="built without LibTorch (no Navigator)")
MAST3R = TEST_DATA / "mast3r"


@pytest.fixture(scope="module")
def nav():
    return rasr_module.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, image_size=128, threads=2)


def image_calls(nav):
    a, b = rasr_module.read_image(MAST3R / "image_a.png"), rasr_module.read_image(MAST3R / "image_b.png")

    def navigate_current(value):
        r = nav.navigate(value, b)
        return r.distance_m, r.heading_deg, r.candidates

    def navigate_goal(value):
        return nav.navigate(a, value).distance_m

    def set_goal(value):
        nav.set_goal(value)
        return nav.navigate(a).distance_m

    def outputs(value):
        return nav.backbone_outputs(value, b)

    return {"current": (a, navigate_current), "goal": (b, navigate_goal), "goal ": (b, set_goal),
            "current ": (a, outputs)}


@navigator
def test_images_by_the_same_rule(rasr, nav):
    for arg, (x, call) in image_calls(nav).items():
        name = arg.strip()
        for layout, view in refused_views(x).items():
            with pytest.raises(rasr.InputError, match="not C-contiguous") as e:
                call(view)
            assert str(e.value).startswith(name + ":"), f"{layout}: {e.value}"
        want = call(x)
        for kind, value in array_likes(x).items():
            assert same(call(value), want), f"{arg}{kind}"
        with pytest.raises(rasr.InputError, match=name + r": a list of int64 cannot be read as uint8"):
            call(x.tolist())
        with pytest.raises(rasr.InputError, match=name + r": a ArrayLike of float32 cannot be read as uint8"):
            call(ArrayLike(x.astype(np.float32)))
