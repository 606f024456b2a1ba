"""Shared paths and readers of the pytest suite (run by ctest as python_pytest, with
PYTHONPATH=build/python; the paths default to the source tree and ./build)."""
import csv
import os
import pathlib

import numpy as np
import pytest

_ROOT = pathlib.Path(__file__).resolve().parents[2]
SOURCE_DIR = pathlib.Path(os.environ.get("RASR_SOURCE_DIR", _ROOT))
TEST_DATA = pathlib.Path(os.environ.get("RASR_TEST_DATA", SOURCE_DIR / "tests" / "data"))
BUILD_DIR = pathlib.Path(os.environ.get("RASR_BUILD_DIR", SOURCE_DIR / "build"))
BIN_DIR = pathlib.Path(os.environ.get("RASR_BIN_DIR", BUILD_DIR / "bin"))
RELEASE_DIR = SOURCE_DIR / "models" / "rasr-pairuav-2026"
FIXTURE_HEADS = [TEST_DATA / "heads" / n for n in ("hierarchical.pt", "specialist.pt", "bucket_hybrid.pt", "public_mlp.pt")]


def tool(name):
    """The path of a rasr tool of this build; skips the test when it was not built."""
    path = BIN_DIR / name
    if not path.exists():
        pytest.skip(f"{name} not built (RASR_BUILD_TOOLS=OFF?)")
    return str(path)


def read_columns(path, *columns):
    """The named columns of a CSV as lists of strings."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [[r[c] for r in rows] for c in columns]


def read_calibration_inputs():
    """The calibration fixture: (candidates (N, 4), phi (N,), image_a, image_b)."""
    d = TEST_DATA / "calibration"
    heads = [read_columns(d / f"distance_head_{h}.csv", "range_pred")[0] for h in "abcd"]
    candidates = np.array([[float(v) for v in col] for col in heads]).T.copy()
    phi, image_a, image_b = read_columns(d / "heading_predictions.csv", "heading_pred", "image_a", "image_b")
    return candidates, np.array([float(v) for v in phi]), image_a, image_b


@pytest.fixture(scope="session")
def rasr():
    import rasr as module
    return module
