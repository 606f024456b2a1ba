#!/usr/bin/env python3
"""python_bench: the rasr Python module against the C++ library, measured in the same run.

  PYTHONPATH=build/python python3 bench/python_bench.py [--build build] [--repeats 3]

1. Calibration.command on 2,773,116 rows in memory (the official test-set size), 2 threads,
   against rasr-bench-calibrate's in-memory rate (C++, one thread, the same row count).
2. Head c (the released distance_head_c.pt) on (N, 422) float32 from NumPy, 2 threads, against
   rasr-bench-heads' evaluation-only rate (AVX2/FMA kernel, 2 threads, block 512).
3. The per-call overhead of Navigator.navigate on the fixture model: Python wall time per call
   minus the C++ call's own total (NavigationTrace timings of the same call), for image paths and
   for NumPy arrays; rasr-bench-navigator's total on the same pair for reference.
Timings are the best (rates) or median (overheads) of --repeats runs. Prints one JSON object.
"""
import argparse
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def run_tool(build, name, *args):
    out = subprocess.run([str(build / "bin" / name), *args], check=True, capture_output=True, text=True)
    return out.stdout


def bench_calibration(rasr, build, repeats, rows):
    rng = np.random.default_rng(2026)
    step = rng.integers(-264, 265, rows)
    truth = -step / 2.0
    candidates = truth[:, None] * (1 + 0.02 * rng.standard_normal((rows, 4))) + 0.5 * rng.standard_normal((rows, 4))
    phi = np.remainder(4.0 * rng.integers(-264, 265, rows) + 3 * rng.standard_normal(rows) + 180, 360) - 180
    candidates = np.ascontiguousarray(candidates)
    cal = rasr.Calibration.release()
    best = {}
    for threads in (1, 2):
        t = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            cal.command(candidates, phi, threads=threads)
            t.append(time.perf_counter() - t0)
        best[threads] = rows / min(t)
    cpp = run_tool(build, "rasr-bench-calibrate", "--rows", str(rows))
    cpp_rate = float(re.search(r"in_memory_rows_per_second=(\d+)", cpp).group(1))
    return {"rows": rows, "python_rows_per_s_1_thread": best[1], "python_rows_per_s_2_threads": best[2],
            "cpp_in_memory_rows_per_s_1_thread": cpp_rate, "ratio_2_threads_vs_cpp": best[2] / cpp_rate}


def bench_head(rasr, build, repeats, rows):
    head = rasr.load_head(rasr.release_dir() / "distance_head_c.pt")
    rng = np.random.default_rng(7)
    x = (head.mean + head.std * rng.standard_normal((rows, head.input_dim))).astype(np.float32)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        head.predict(x, threads=2)
        t.append(time.perf_counter() - t0)
    python_rate = rows / min(t)
    cpp = run_tool(build, "rasr-bench-heads", "--eval-rows", str(rows), "--csv-rows", "2000", "--repeats", str(repeats))
    m = re.search(r"kernel avx2_fma\s+threads 2 block\s+512:\s+(\d+) rows/s wall", cpp) or \
        re.search(r"kernel eigen\s+threads 2 block\s+512:\s+(\d+) rows/s wall", cpp)
    cpp_rate = float(m.group(1))
    return {"rows": rows, "python_rows_per_s_2_threads": python_rate, "cpp_eval_rows_per_s_2_threads": cpp_rate,
            "ratio_vs_cpp": python_rate / cpp_rate}


def bench_navigator(rasr, build, repeats):
    data = ROOT / "tests" / "data"
    heads = [data / "heads" / n for n in ("hierarchical.pt", "specialist.pt", "bucket_hybrid.pt", "public_mlp.pt")]
    a, b = data / "mast3r" / "image_a.png", data / "mast3r" / "image_b.png"
    nav = rasr.Navigator(backbone=data / "mast3r" / "model.pth", heads=heads, image_size=128, threads=2)
    ia, ib = rasr.read_image(a), rasr.read_image(b)
    result = {}
    for label, args in (("paths", (a, b)), ("arrays", (ia, ib))):
        nav.navigate(*args)  # warm-up
        walls, overheads = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = nav.navigate(*args)
            wall = time.perf_counter() - t0
            walls.append(wall)
            overheads.append(wall - r.timings["total"])
        result[label] = {"python_wall_s": statistics.median(walls), "overhead_s": statistics.median(overheads)}
    cpp = run_tool(build, "rasr-bench-navigator", "--repeats", str(repeats), "--threads", "2")
    line = next(ln for ln in cpp.splitlines() if ln.startswith("{"))
    result["cpp_total_s"] = json.loads(line)["total_s"]
    return result


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--build", default=str(ROOT / "build"), help="build folder (its bin/ has the rasr-bench-* tools)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--rows", type=int, default=2773116, help="calibration rows")
    p.add_argument("--head-rows", type=int, default=200000, help="head rows")
    args = p.parse_args()
    build = pathlib.Path(args.build)
    sys.path.insert(0, str(build / "python"))
    import rasr

    report = {"load_average": os.getloadavg(), "cpus": os.cpu_count()}
    report["calibration"] = bench_calibration(rasr, build, args.repeats, args.rows)
    report["head_c"] = bench_head(rasr, build, args.repeats, args.head_rows)
    if rasr.has_navigator:
        report["navigator"] = bench_navigator(rasr, build, max(args.repeats, 5))
    report["load_average_after"] = os.getloadavg()
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
