"""read_checkpoint gives the C++ reader's tensors bit for bit; write -> read is identical."""
import argparse
import collections

import numpy as np
import pytest

from conftest import RELEASE_DIR, TEST_DATA

CHECKPOINTS = sorted((TEST_DATA / "heads").glob("*.pt")) + [
    RELEASE_DIR / "distance_head_c.pt", TEST_DATA / "mast3r" / "model.pth", TEST_DATA / "mast3r" / "model.safetensors"]
SAFETENSORS_DTYPES = {"F64": "float64", "F32": "float32", "F16": "float16", "BF16": "bfloat16", "I64": "int64",
                      "I32": "int32", "I16": "int16", "I8": "int8", "U8": "uint8", "BOOL": "bool"}


def arrays(tree, path=""):
    """(key path, array) of every array below `tree`, in tree order (the C++ list_arrays order)."""
    if isinstance(tree, (np.ndarray, np.generic)):
        yield path, tree
    elif isinstance(tree, (list, tuple)):
        for i, item in enumerate(tree):
            yield from arrays(item, f"{path}/{i}" if path else str(i))
    elif isinstance(tree, (dict, argparse.Namespace)):
        for k, v in (vars(tree) if isinstance(tree, argparse.Namespace) else tree).items():
            yield from arrays(v, f"{path}/{k}" if path else k)


def dtype_name(rasr, a):
    return "bfloat16" if isinstance(a, rasr.BFloat16Tensor) else np.asarray(a).dtype.name


def assert_same_tree(a, b, path="<root>"):
    assert type(a) is type(b), f"{path}: {type(a)} vs {type(b)}"
    if isinstance(a, (np.ndarray, np.generic)):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), path
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_tree(x, y, f"{path}/{i}")
    elif isinstance(a, (dict, argparse.Namespace)):
        da, db = (vars(a), vars(b)) if isinstance(a, argparse.Namespace) else (a, b)
        assert list(da) == list(db), path
        for k in da:
            assert_same_tree(da[k], db[k], f"{path}/{k}")
    else:
        assert a == b or (a != a and b != b), path


@pytest.mark.parametrize("path", CHECKPOINTS, ids=[p.name for p in CHECKPOINTS])
def test_same_tensors_as_the_cpp_reader(rasr, path):
    tree = rasr.read_checkpoint(path)
    got = [(p, a) for p, a in arrays(tree) if p != "__metadata__"]
    want = rasr._rasr._checkpoint_arrays(path)
    assert len(got) == len(want) > 0
    for (name, a), (cname, cdtype, cshape, cbytes) in zip(got, want):
        assert name == cname
        assert dtype_name(rasr, a) == SAFETENSORS_DTYPES.get(cdtype, cdtype), name
        assert list(np.shape(a)) == list(cshape), name
        assert np.asarray(a).tobytes() == cbytes, name


def test_classes_and_zero_copy(rasr):
    tree = rasr.read_checkpoint(RELEASE_DIR / "distance_head_c.pt")
    assert isinstance(tree, dict)
    state = tree["model_state_dict"]
    assert isinstance(state, collections.OrderedDict)
    w = next(iter(state.values()))
    assert isinstance(w, rasr.Tensor) and isinstance(w, np.ndarray) and not w.flags.writeable
    assert isinstance(tree["feature_names"], list) and len(tree["feature_names"]) == 422
    assert type(tree["bucket_centers"]) is np.ndarray  # a NumPy array in the file, not a tensor


@pytest.mark.parametrize("path", CHECKPOINTS, ids=[p.name for p in CHECKPOINTS])
def test_write_read_round_trip(rasr, path, tmp_path):
    tree = rasr.read_checkpoint(path)
    out = tmp_path / path.name
    rasr.write_checkpoint(out, tree)
    again = rasr.read_checkpoint(out)
    assert_same_tree(tree, again)
    if path.suffix != ".safetensors":
        assert rasr._rasr._checkpoint_difference(path, out) == ""


def test_built_tree_round_trip(rasr, tmp_path):
    tree = {
        "w": rasr.Tensor(np.arange(6, dtype=np.float32).reshape(2, 3)),
        "idx": np.array([1, -2], dtype=np.int64),
        "scalar": np.float32(1.5),
        "d64": np.float64(2.25),
        "flags": np.array([True, False]),
        "half": rasr.Tensor(np.array([1.0, -2.0], dtype=np.float16)),
        "bf16": rasr.BFloat16Tensor(np.array([0x3F80, 0xC000], dtype=np.uint16)),
        "state": collections.OrderedDict([("b", 1), ("a", 2.5)]),
        "args": argparse.Namespace(lr=0.1, name="x", layers=[1, 2]),
        "misc": [None, True, "s", b"\x00\x01", (1.0, -3), 2 ** 62],
        "strided": rasr.Tensor(np.arange(12, dtype=np.int32).reshape(3, 4)[:, ::2]),
    }
    out = tmp_path / "built.pt"
    rasr.write_checkpoint(out, tree)
    again = rasr.read_checkpoint(out)
    tree["strided"] = rasr.Tensor(np.ascontiguousarray(tree["strided"]))  # written in C order
    assert_same_tree(tree, again)
    st = {"a": rasr.Tensor(np.ones((2, 2), np.float32)), "b": rasr.BFloat16Tensor(np.array([1], np.uint16)),
          "__metadata__": {"format": "pt"}}
    rasr.write_checkpoint(tmp_path / "x.safetensors", st)
    assert_same_tree(rasr.read_checkpoint(tmp_path / "x.safetensors"), st)


def test_unwritable_values(rasr, tmp_path):
    with pytest.raises(rasr.InputError, match="a/0: cannot write a set"):
        rasr.write_checkpoint(tmp_path / "bad.pt", {"a": [{1, 2}]})
    with pytest.raises(rasr.InputError, match="is not a str"):
        rasr.write_checkpoint(tmp_path / "bad.pt", {1: 2})
    assert not (tmp_path / "bad.pt").exists()
