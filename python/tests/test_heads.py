"""Heads: every fixture head gives its golden outputs, and the same numbers as rasr-heads."""
import csv
import subprocess

import numpy as np
import pytest

from conftest import RELEASE_DIR, TEST_DATA, tool

CASES = [
    (TEST_DATA / "heads" / "hierarchical.pt", "expected_hierarchical.csv", "hierarchical_bucket_residual"),
    (TEST_DATA / "heads" / "specialist.pt", "expected_specialist.csv", "direct_residual_regression"),
    (TEST_DATA / "heads" / "bucket_hybrid.pt", "expected_bucket_hybrid.csv", "bucket_hybrid"),
    (TEST_DATA / "heads" / "public_mlp.pt", "expected_public_mlp.csv", "public_mlp"),
    (RELEASE_DIR / "distance_head_c.pt", "expected_release_head_c.csv", "bucket_hybrid"),
]
FEATURES = TEST_DATA / "heads" / "features.csv"


def expected_range(name):
    with open(TEST_DATA / "heads" / name, newline="") as f:
        return np.array([float(r["range_pred"]) for r in csv.DictReader(f)])


@pytest.mark.parametrize("checkpoint,expected,family", CASES, ids=[c[0].stem for c in CASES])
def test_golden_outputs(rasr, checkpoint, expected, family):
    head = rasr.load_head(checkpoint)
    assert head.family == family and head.input_dim == 422 == len(head.feature_names)
    x = rasr.read_feature_table(FEATURES, head.feature_names)
    assert x.dtype == np.float32 and x.shape == (400, 422)
    got = head.predict(x, threads=2, block_rows=48)
    assert got.dtype == np.float64 and got.shape == (400,)
    assert np.max(np.abs(got - expected_range(expected))) <= 2e-4  # FIXTURES.md's tolerance
    # float64 rows are the same rows once in the heads' float32; one thread gives the same bits.
    assert np.array_equal(head.predict(x.astype(np.float64)), got)
    assert np.array_equal(head.predict(x, threads=1), got)


def test_same_numbers_as_rasr_heads(rasr, tmp_path):
    cmd = [tool("rasr-heads"), "--threads", "1", "--features", str(FEATURES), "--out", str(tmp_path)]
    for checkpoint, _, _ in CASES:
        cmd += ["--model", str(checkpoint)]
    subprocess.run(cmd, check=True, capture_output=True)
    for checkpoint, _, _ in CASES:
        head = rasr.load_head(checkpoint)
        got = head.predict(rasr.read_feature_table(FEATURES, head.feature_names))
        with open(tmp_path / f"distance_head_{head.name}.csv", newline="") as f:
            written = [r["range_pred"] for r in csv.DictReader(f)]
        assert ["%.6f" % v for v in got] == written, head.name


def test_non_finite_features_count_as_zero(rasr):
    head = rasr.load_head(CASES[0][0])
    x = rasr.read_feature_table(FEATURES, head.feature_names)[:8].copy()
    y = x.copy()
    x[:, 5] = np.nan
    x[:, 7] = np.inf
    y[:, 5] = 0
    y[:, 7] = 0
    assert np.array_equal(head.predict(x), head.predict(y))
