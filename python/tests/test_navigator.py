"""Navigator on the fixture model: rasr-run's command bit for bit, fixed goals, threads, the GIL."""
import json
import subprocess
import sys
import threading
import time

import math

import numpy as np
import pytest

from conftest import FIXTURE_HEADS, TEST_DATA, tool

rasr_module = pytest.importorskip("rasr")
pytestmark = pytest.mark.skipif(not rasr_module.has_navigator, reason="built without LibTorch (no Navigator)")

MAST3R = TEST_DATA / "mast3r"
A, B = MAST3R / "image_a.png", MAST3R / "image_b.png"


@pytest.fixture(scope="module")
def nav(rasr):
    return rasr.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, image_size=128, threads=2)


@pytest.fixture(scope="module")
def reference(nav):
    return nav.navigate(A, B)


def test_same_command_as_rasr_run(rasr, nav, reference):
    cmd = [tool("rasr-run"), "--image-size", "128", "--threads", "2", "--backbone", str(MAST3R / "model.pth"),
           "--current", str(A), "--goal", str(B), "--verbose", "--heads"] + [str(h) for h in FIXTURE_HEADS]
    line = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()[0])
    # rasr-run prints %.6f; the command lies on its grids, so the printed values are exact.
    assert "%.6f" % reference.heading_deg == "%.6f" % line["heading_deg"]
    assert "%.6f" % reference.distance_m == "%.6f" % line["distance_m"]
    assert reference.heading_deg == line["heading_deg"] and reference.distance_m == line["distance_m"]
    arrays = nav.navigate(rasr.read_image(A), rasr.read_image(B))
    assert (arrays.heading_deg, arrays.distance_m) == (reference.heading_deg, reference.distance_m)
    assert np.array_equal(arrays.candidates, reference.candidates) and arrays.phi == reference.phi
    assert reference.candidates.shape == (4,) and len(reference.head_names) == 4
    assert reference.input_size == (96, 128) and reference.timings["total"] > 0
    assert set(reference.regime) == {"bucket", "positive", "segment"}


def test_bgr_order_and_fixed_goal(rasr, nav, reference):
    a, b = rasr.read_image(A), rasr.read_image(B)
    bgr = nav.navigate(np.ascontiguousarray(a[..., ::-1]), np.ascontiguousarray(b[..., ::-1]), order="bgr")
    assert (bgr.heading_deg, bgr.distance_m, bgr.phi) == (reference.heading_deg, reference.distance_m, reference.phi)
    goal_nav = rasr.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, image_size=128, threads=2)
    goal_nav.set_goal(b)
    assert goal_nav.has_goal
    r = goal_nav.navigate(a)
    assert (r.heading_deg, r.distance_m, r.phi) == (reference.heading_deg, reference.distance_m, reference.phi)
    assert np.array_equal(r.candidates, reference.candidates)
    # The random-weight fixture model's point maps disagree: degraded for low inliers.
    assert r.status == reference.status and r.candidate_spread_m == reference.candidate_spread_m
    assert r.reasons == reference.reasons and r.status == ("degraded" if r.reasons else "ok")
    goal_nav.set_goal(B)
    same = goal_nav.navigate(b)  # the goal's pixels (by content, the default): (0, 0), nothing run
    assert same.status == "same_view" and (same.heading_deg, same.distance_m) == (0.0, 0.0)
    by_name = rasr.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, image_size=128, threads=2,
                             same_view="name")
    assert by_name.navigate(B, B).status == "same_view"
    with pytest.raises(ValueError, match="same_view"):
        rasr.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, same_view="pixels")


def test_backbone_outputs_give_the_navigators_candidates(rasr, nav, reference):
    outputs = nav.backbone_outputs(A, B)
    assert outputs["pred1_pts3d"].shape == (2, 96, 128, 3) and outputs["pred1_conf"].dtype == np.float32
    values, names = rasr.descriptor(outputs)
    for h, path in enumerate(FIXTURE_HEADS):
        head = rasr.load_head(path)
        index = [names.index(n) for n in head.feature_names]
        c = head.predict(values[index][None, :].astype(np.float32))[0]
        assert float("%.6f" % c) == reference.candidates[h]  # the navigator rounds as the tools print
    h, d = nav.calibration.command(reference.candidates[None, :], np.array([reference.phi]))
    assert (h[0], d[0]) == (reference.heading_deg, reference.distance_m)


def test_two_threads_at_once_and_the_gil_is_released(nav, reference):
    # Timing-free: with a 1000 s switch interval the interpreter never takes the GIL from a thread
    # that holds it, so the counter thread can only advance while navigate() runs if navigate()
    # released the GIL.
    previous = sys.getswitchinterval()
    sys.setswitchinterval(1000)
    try:
        count = [0]
        stop = threading.Event()

        def counter():
            while not stop.is_set():
                count[0] += 1
                time.sleep(1e-6)  # releases the GIL: lets a waiting thread take it

        results, advanced = [None, None], [0, 0]

        def run(i):
            before = count[0]
            results[i] = nav.navigate(A, B)
            advanced[i] = count[0] - before

        c = threading.Thread(target=counter)
        c.start()
        workers = [threading.Thread(target=run, args=(i,)) for i in range(2)]
        for w in workers:
            w.start()
        for w in workers:
            w.join(timeout=600)
        stop.set()
        c.join()
    finally:
        sys.setswitchinterval(previous)
    assert all(not w.is_alive() for w in workers)
    for r in results:
        assert (r.heading_deg, r.distance_m, r.phi) == (reference.heading_deg, reference.distance_m, reference.phi)
    assert all(n > 0 for n in advanced), advanced


def test_bad_images(rasr, nav, tmp_path):
    with pytest.raises(rasr.InputError, match="current: expected dtype uint8, got float32"):
        nav.navigate(np.zeros((96, 128, 3), np.float32), np.zeros((96, 128, 3), np.uint8))
    with pytest.raises(rasr.InputError, match=r"expected an \(H, W, 3\) uint8 image.*got shape \(96, 128, 2\)"):
        nav.navigate(np.zeros((96, 128, 2), np.uint8), np.zeros((96, 128, 3), np.uint8))
    with pytest.raises(rasr.InputError, match="not C-contiguous"):
        nav.navigate(rasr.read_image(A)[:, ::-1], rasr.read_image(B))
    with pytest.raises(rasr.InputError, match="order must be"):
        nav.navigate(A, B, order="rbg")
    with pytest.raises(rasr.InputError, match="different sizes"):
        nav.navigate(np.zeros((96, 128, 3), np.uint8), np.zeros((128, 96, 3), np.uint8))
    with pytest.raises(rasr.FileNotFoundError, match="current image not found"):
        nav.navigate(tmp_path / "missing.png", B)
    with pytest.raises(rasr.Error, match="no goal is set"):
        rasr.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, image_size=128).navigate(A)
    with pytest.raises(rasr.ConfigError, match="expects 4 distance heads"):
        rasr.Navigator(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS[:3], image_size=128)


def test_controller_fields_stop_and_failed_status(rasr, nav, reference, tmp_path):
    assert reference.distance_interval_m is None and reference.heading_interval_deg is None  # release calibration
    assert 0.0 <= reference.inlier_fraction <= 1.0 and isinstance(reference.arrived, bool)
    pose = reference.relative_pose
    assert set(pose) == {"yaw_rad", "translation", "direction"} and -math.pi <= pose["yaw_rad"] < math.pi
    stop = rasr.StopSource()
    assert not stop.stop_requested
    assert nav.navigate(A, B, stop=stop).status != "cancelled"
    assert stop.request_stop() and not stop.request_stop() and stop.stop_requested
    cancelled = nav.navigate(A, B, stop=stop)
    assert cancelled.status == "cancelled" and len(cancelled.candidates) == 0
    assert nav.navigate(A, B, timeout_s=-1.0).status == "cancelled"
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    failed = nav.navigate(A, bad, errors="status")
    assert failed.status == "failed" and failed.reasons == ["undecodable_image"] and "bad.png" in failed.message
    with pytest.raises(rasr.InputError, match="could not be decoded"):
        nav.navigate(A, bad)
    with pytest.raises(rasr.InputError, match="errors must be"):
        nav.navigate(A, B, errors="ignore")


def test_aspect_policy_and_degraded_thresholds(rasr):
    a, b = rasr.read_image(A), rasr.read_image(B)
    wide = np.ascontiguousarray(np.concatenate([a, a[:, : a.shape[1] // 2]], axis=1))
    kw = dict(backbone=MAST3R / "model.pth", heads=FIXTURE_HEADS, image_size=128, threads=2)
    refused = rasr.Navigator(**kw).navigate(wide, b, errors="status")
    assert refused.status == "failed" and refused.reasons == ["aspect_ratio"]
    cropped = rasr.Navigator(aspect="crop", **kw).navigate(wide, b)
    assert cropped.status in ("ok", "degraded") and cropped.input_size == (96, 128)
    lenient = rasr.Navigator(min_inlier_fraction=0.0, **kw).navigate(A, B)
    assert "low_inliers" not in lenient.reasons
    with pytest.raises(rasr.InputError, match="aspect must be"):
        rasr.Navigator(aspect="stretch", **kw)
