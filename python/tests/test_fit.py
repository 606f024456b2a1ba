"""rasr.fit on arrays gives what rasr-fit writes for the same rows."""
import csv
import json
import subprocess

import numpy as np
import pytest

from conftest import tool

HEADS = ["distance_head_a", "distance_head_b", "distance_head_c", "distance_head_d"]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit")
    subprocess.run([tool("rasr-synth"), "--out", str(d / "synth.csv"), "--rows", "12000", "--scenes", "30",
                    "--seed", "5"], check=True, capture_output=True)
    subprocess.run([tool("rasr-fit"), "--calibration-table", str(d / "synth.csv"), "--out", str(d / "out"),
                    "--no-plots"], check=True, capture_output=True)
    with open(d / "synth.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return {
        "dir": d,
        "candidates": np.array([[float(r[h]) for h in HEADS] for r in rows]),
        "range": np.array([float(r["range_num"]) for r in rows]),
        "heading": np.array([float(r["heading_num"]) for r in rows]),
        "heading_pred": np.array([float(r["heading_pred"]) for r in rows]),
        "scene": [r["scene_id"] for r in rows],
    }


def without_provenance(config):
    return {k: v for k, v in config.items() if k not in ("provenance", "fit_rows", "fit_scenes", "fitted_by", "model_type")}


def test_same_configs_as_rasr_fit(rasr, table, tmp_path):
    t = table
    result = rasr.fit(t["candidates"], t["range"], t["heading"], t["heading_pred"], t["scene"], head_names=HEADS)
    assert result.rows == 12000 and result.scenes == 30
    tool_config = json.loads((t["dir"] / "out" / "lastmeter_config.json").read_text())
    tool_heading = json.loads((t["dir"] / "out" / "heading_transform.json").read_text())
    assert without_provenance(result.config) == without_provenance(tool_config)
    result.save(tmp_path)
    assert json.loads((tmp_path / "heading_transform.json").read_text()) == tool_heading
    saved = json.loads((tmp_path / "lastmeter_config.json").read_text())
    assert without_provenance(saved) == without_provenance(tool_config)
    if (t["dir"] / "out" / "lastmeter_config_decoder.json").exists():
        tool_decoder = json.loads((t["dir"] / "out" / "lastmeter_config_decoder.json").read_text())
        saved_decoder = json.loads((tmp_path / "lastmeter_config_decoder.json").read_text())
        assert without_provenance(saved_decoder) == without_provenance(tool_decoder)

    # Provenance is held to the nesting limit of every JSON rasr reads (256 levels), and a refused
    # one writes nothing.
    deep = {}
    for _ in range(300):
        deep = {"k": deep}
    with pytest.raises(rasr.InputError, match="nested deeper than 256 levels"):
        result.save(tmp_path / "deep", provenance=deep)
    assert not (tmp_path / "deep" / "lastmeter_config.json").exists()
    result.save(tmp_path / "shallow", provenance={"k": {"note": "ok"}})
    assert json.loads((tmp_path / "shallow" / "lastmeter_config.json").read_text())["provenance"]["k"] == {"note": "ok"}

    # The fitted calibration is the one rasr-calibrate would load from those files.
    cal = rasr.Calibration.load(t["dir"] / "out" / "lastmeter_config.json", t["dir"] / "out" / "heading_transform.json")
    a = result.calibration.command(t["candidates"], t["heading_pred"])
    b = cal.command(t["candidates"], t["heading_pred"])
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_single_fits(rasr, table):
    t = table
    transform, objective = rasr.fit_heading_transform(t["heading_pred"], t["heading"])
    written = json.loads((t["dir"] / "out" / "heading_transform.json").read_text())
    assert transform["scale"] == written["scale"] and transform["bias"] == written["bias"]
    assert objective == written["fit_metrics"]["angle_rel_error"]
    w, obj = rasr.fit_weights(t["candidates"], t["range"])
    assert w.shape == (4,) and abs(w.sum() - 1) < 1e-9 and (w >= 0).all() and obj > 0
    w2, obj2 = rasr.fit_weights(t["candidates"], t["range"], solver="slsqp")
    assert obj <= obj2 + 1e-12  # the exact LP is never worse than SLSQP
