"""The descriptor of the fixtures' backbone outputs, bit-identical to the reference."""
import csv

import numpy as np
import pytest

from conftest import TEST_DATA

KEYS = ["pred1_pts3d", "pred2_pts3d_in_other_view", "pred1_conf", "pred2_conf", "pred1_desc", "pred2_desc"]


def expected(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [r["name"] for r in rows], np.array([float(r["value"]) for r in rows])


@pytest.mark.parametrize("pair", ["pair_48x64", "pair_96x128"])
def test_fixture_pairs(rasr, pair):
    d = TEST_DATA / "descriptor"
    outputs = {k: np.load(d / f"{pair}.{k}.npy") for k in KEYS}
    values, names = rasr.descriptor(outputs, threads=2)
    want_names, want = expected(d / f"{pair}.expected.csv")
    assert names == want_names == rasr.descriptor_names()
    assert values.shape == (422,) and values.dtype == np.float64
    same = (values == want) | (np.isnan(values) & np.isnan(want))
    assert same.all(), f"{(~same).sum()} values differ, first {names[int(np.argmin(same))]}"


def test_without_local_descriptors(rasr):
    d = TEST_DATA / "descriptor"
    outputs = {k: np.load(d / f"pair_48x64.{k}.npy") for k in KEYS[:4]}
    values, names = rasr.descriptor(outputs)
    full, _ = rasr.descriptor({k: np.load(d / f"pair_48x64.{k}.npy") for k in KEYS})
    desc = np.array([n.startswith("desc_") for n in names])
    assert np.isnan(values[desc]).all() and desc.sum() == 250
    assert np.array_equal(values[~desc], full[~desc], equal_nan=True)
