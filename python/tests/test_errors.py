"""Bad input: a clear exception of the right class each, never a crash."""
import errno

import numpy as np
import pytest

from conftest import RELEASE_DIR, TEST_DATA


def test_exception_classes(rasr):
    assert issubclass(rasr.InputError, rasr.Error) and issubclass(rasr.InputError, ValueError)
    assert issubclass(rasr.ConfigError, ValueError) and issubclass(rasr.FormatError, OSError)
    assert issubclass(rasr.FileNotFoundError, OSError) and issubclass(rasr.FileNotFoundError, FileNotFoundError)
    # One class per rasr::ErrorKind: io (with errno and filename) and dependency too.
    assert issubclass(rasr.IoError, rasr.Error) and issubclass(rasr.IoError, OSError)
    assert issubclass(rasr.FileNotFoundError, rasr.IoError)
    assert issubclass(rasr.DependencyError, rasr.Error) and issubclass(rasr.DependencyError, RuntimeError)


@pytest.fixture(scope="module")
def cal(rasr):
    return rasr.Calibration.release()


def test_wrong_dtype(rasr, cal):
    with pytest.raises(rasr.InputError, match=r"candidates: expected dtype float64, got float32"):
        cal.command(np.zeros((3, 4), np.float32), np.zeros(3))
    with pytest.raises(ValueError, match=r"phi: expected dtype float64, got int64"):
        cal.command(np.zeros((3, 4)), np.zeros(3, np.int64))
    head = rasr.load_head(RELEASE_DIR / "distance_head_c.pt")
    with pytest.raises(rasr.InputError, match="features: expected dtype float32 or float64, got int32"):
        head.predict(np.zeros((2, 422), np.int32))
    with pytest.raises(rasr.InputError, match="self_pair: expected dtype bool"):
        cal.command(np.zeros((3, 4)), np.zeros(3), self_pair=np.zeros(3, np.int8))


def test_wrong_shape(rasr, cal):
    with pytest.raises(rasr.InputError, match=r"candidates: expected a 2-d array shaped \(N, 4\).*got shape \(3, 5\)"):
        cal.command(np.zeros((3, 5)), np.zeros(3))
    with pytest.raises(rasr.InputError, match=r"phi: .*shaped \(3,\).*got shape \(4,\)"):
        cal.command(np.zeros((3, 4)), np.zeros(4))
    head = rasr.load_head(RELEASE_DIR / "distance_head_c.pt")
    with pytest.raises(rasr.InputError, match="takes 422 features per row"):
        head.predict(np.zeros((2, 421), np.float32))
    with pytest.raises(rasr.InputError, match="missing key 'pred1_conf'"):
        rasr.descriptor({"pred1_pts3d": np.zeros((2, 4, 4, 3), np.float32),
                         "pred2_pts3d_in_other_view": np.zeros((2, 4, 4, 3), np.float32)})


def test_non_contiguous(rasr, cal):
    c = np.zeros((3, 8))[:, ::2]
    with pytest.raises(rasr.InputError, match="not C-contiguous"):
        cal.command(c, np.zeros(3))
    head = rasr.load_head(RELEASE_DIR / "distance_head_c.pt")
    with pytest.raises(rasr.InputError, match="not C-contiguous"):
        head.predict(np.zeros((422, 2), np.float32).T)


def test_non_finite_rows_are_named(rasr, cal):
    c = np.ones((5, 4))
    c[3, 2] = np.nan
    with pytest.raises(rasr.InputError, match=r"candidates\[3, 2\] is not finite \(nan\)"):
        cal.command(c, np.zeros(5), threads=2)
    with pytest.raises(rasr.InputError, match=r"phi\[1\] is not finite \(inf\)"):
        cal.command(np.ones((2, 4)), np.array([0.0, np.inf]))


def test_missing_files(rasr, tmp_path):
    for call in (lambda p: rasr.load_head(p), lambda p: rasr.read_checkpoint(p),
                 lambda p: rasr.Calibration.load(p, RELEASE_DIR / "heading_transform.json"),
                 lambda p: rasr.read_feature_table(p, ["a"])):
        with pytest.raises(rasr.FileNotFoundError) as e:
            call(tmp_path / "nope.pt")
        assert isinstance(e.value, FileNotFoundError) and e.value.errno == errno.ENOENT
        assert "nope.pt" in str(e.value) and e.value.filename == str(tmp_path / "nope.pt")


def test_corrupt_files(rasr, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a zip")
    with pytest.raises(rasr.FormatError, match="bad.pt"):
        rasr.read_checkpoint(bad)
    with pytest.raises(OSError):
        rasr.load_head(bad)
    cfg = tmp_path / "cfg.json"
    cfg.write_text("{")
    with pytest.raises(rasr.ConfigError, match="cfg.json"):
        rasr.Calibration.load(cfg, RELEASE_DIR / "heading_transform.json")
    with pytest.raises(rasr.ConfigError, match="model_state_dict"):
        rasr.load_head(TEST_DATA / "mast3r" / "model.pth")


def test_fit_argument_errors(rasr):
    with pytest.raises(rasr.InputError, match="range_m"):
        rasr.fit(np.zeros((4, 4)), np.zeros(3), np.zeros(4), np.zeros(4))
    with pytest.raises(rasr.Error, match="unknown solver"):
        rasr.fit(np.zeros((4, 4)), np.zeros(4), np.zeros(4), np.zeros(4), solver="x")
