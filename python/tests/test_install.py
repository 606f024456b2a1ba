"""An installed package, moved elsewhere, still imports and finds its bundled models."""
import os
import re
import shutil
import subprocess
import sys

from conftest import BUILD_DIR


def test_relocated_install(tmp_path):
    cache = (BUILD_DIR / "CMakeCache.txt").read_text()
    site = re.search(r"^RASR_PYTHON_INSTALL_DIR:STRING=(.*)$", cache, re.M).group(1)
    subprocess.run(["cmake", "--install", str(BUILD_DIR), "--prefix", str(tmp_path / "a")], check=True,
                   capture_output=True)
    shutil.move(str(tmp_path / "a"), str(tmp_path / "b"))
    env = {k: v for k, v in os.environ.items() if k not in ("RASR_MODELS_DIR", "PYTHONPATH")}
    env["PYTHONPATH"] = str(tmp_path / "b" / site)
    code = ("import rasr, numpy as np; print(rasr.__file__); print(rasr.models_dir()); "
            "h, d = rasr.Calibration.release().command(np.array([[93.29, 92.86, 93.69, 93.0]]), np.array([172.05])); "
            "print(h[0], d[0])")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env,
                         cwd=tmp_path).stdout.splitlines()
    assert out[0].startswith(str(tmp_path / "b"))
    assert os.path.realpath(out[1]) == os.path.realpath(tmp_path / "b" / "share" / "rasr" / "models")
    assert out[2] == "-180.0 92.5"
