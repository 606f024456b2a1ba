#!/usr/bin/env python3
"""The PyTorch side of rasr-bench-load: what `torch.load` of a MASt3R checkpoint costs.

Measures, in one fresh process per run, the seconds of torch.load(path, map_location="cpu")
(the reference's load_model reads its checkpoint this way before building the network), then of
a deep copy of every tensor of the state_dict into fresh memory, standing in for
load_state_dict's copy into a model's parameters (the network itself is not built here: its
code is MASt3R's, not ours), and the process's peak resident set (ru_maxrss). With --mmap
(PyTorch 2.1 or later) torch.load maps the file instead of reading it.

Prints one line like rasr-bench-load's:
  torch_load_seconds=<s> state_copy_seconds=<s> peak_rss_mb=<MB> tensors=<n> mb=<MB>

Needs PyTorch (Debian: python3-torch).
  python3 bench/torch_load.py /var/tmp/mast3r_random.pth
"""
import argparse
import resource
import sys
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--mmap", action="store_true", help="torch.load(mmap=True) (PyTorch >= 2.1)")
    args = parser.parse_args()
    start = time.perf_counter()
    try:
        import torch
    except ImportError:
        sys.exit("bench/torch_load.py: error: PyTorch is not installed (Debian: apt-get install python3-torch)")
    torch.set_num_threads(args.threads)
    imported = time.perf_counter()
    kwargs = {"map_location": "cpu"}
    if args.mmap:
        kwargs["mmap"] = True
    if "weights_only" in torch.load.__code__.co_varnames:
        kwargs["weights_only"] = False  # the checkpoint holds an argparse.Namespace
    t0 = time.perf_counter()
    ckpt = torch.load(args.checkpoint, **kwargs)
    loaded = time.perf_counter() - t0
    state = ckpt["model"]
    t1 = time.perf_counter()
    copies = {name: t.clone() for name, t in state.items()}
    copied = time.perf_counter() - t1
    size = sum(t.numel() * t.element_size() for t in copies.values())
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"torch_load_seconds={loaded:.3f} state_copy_seconds={copied:.3f} import_seconds={imported - start:.3f} "
          f"peak_rss_mb={peak:.0f} tensors={len(copies)} mb={size / 1e6:.0f} torch={torch.__version__}")


if __name__ == "__main__":
    main()
