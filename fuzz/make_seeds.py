#!/usr/bin/env python3
"""Writes the small seed inputs of fuzz/corpus/<target>/seed_* (run from the repository root).

The seeds are cut from the fixtures (tests/data, models/) or built here in the fixtures' formats,
kept small so that libFuzzer mutates them quickly. Crashers found later are added beside them
as crash_* files and are never regenerated."""
import collections, io, json, os, pickle, struct, sys, types, zipfile

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
corpus = os.path.join(root, "fuzz", "corpus")


def put(target, name, data):
    os.makedirs(os.path.join(corpus, target), exist_ok=True)
    with open(os.path.join(corpus, target, "seed_" + name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def head_lines(path, n):
    with open(os.path.join(root, path), "rb") as f:
        return b"".join(f.readline() for _ in range(n))


# --- a torch.save-like pickle and zip, with stand-ins for torch's globals (no torch needed)
torch = types.ModuleType("torch"); utils = types.ModuleType("torch._utils")
sys.modules["torch"] = torch; sys.modules["torch._utils"] = utils
class FloatStorage: pass
class LongStorage: pass
FloatStorage.__module__ = LongStorage.__module__ = "torch"
torch.FloatStorage, torch.LongStorage = FloatStorage, LongStorage
def _rebuild_tensor_v2(*a): pass
_rebuild_tensor_v2.__module__ = "torch._utils"; utils._rebuild_tensor_v2 = _rebuild_tensor_v2

class Tensor:
    def __init__(self, storage_type, key, numel, size, stride, offset=0):
        self.storage = (storage_type, key, numel); self.size, self.stride, self.offset = size, stride, offset
    def __reduce__(self):
        return (_rebuild_tensor_v2, (self, self.offset, self.size, self.stride, False, collections.OrderedDict()))

def torch_pickle(obj):
    buf = io.BytesIO()
    p = pickle.Pickler(buf, protocol=2)
    def persistent_id(o):
        if isinstance(o, tuple) and len(o) == 3 and o[0] in (FloatStorage, LongStorage):
            return ("storage", o[0], o[1], "cpu", o[2])
        return None
    p.persistent_id = persistent_id
    # The storage travels as the tensor's first reduce argument.
    class T(Tensor):
        def __reduce__(self):
            return (_rebuild_tensor_v2, (self.storage, self.offset, tuple(self.size), tuple(self.stride), False,
                                         collections.OrderedDict()))
    def convert(x):
        if isinstance(x, Tensor):
            t = T.__new__(T); t.__dict__.update(x.__dict__); return t
        if isinstance(x, dict):
            return collections.OrderedDict((k, convert(v)) for k, v in x.items())
        return x
    p.dump(convert(obj))
    return buf.getvalue()

state = {"model_state_dict": {"proj.weight": Tensor(FloatStorage, "0", 6, [2, 3], [3, 1]),
                              "proj.bias": Tensor(FloatStorage, "1", 2, [2], [1]),
                              "transposed": Tensor(FloatStorage, "0", 6, [3, 2], [1, 3]),
                              "steps": Tensor(LongStorage, "2", 1, [], [])},
         "feature_names": ["f0", "f1", "f2"], "args": {"hidden": 2, "dropout": 0.1, "name": "x"}}
pkl = torch_pickle(state)
put("pickle", "state_dict.pkl", pkl)
zbuf = io.BytesIO()
with zipfile.ZipFile(zbuf, "w", zipfile.ZIP_STORED) as z:
    z.writestr("tiny/data.pkl", pkl)
    z.writestr("tiny/byteorder", "little")
    z.writestr("tiny/data/0", struct.pack("<6f", 1, 2, 3, 4, 5, 6))
    z.writestr("tiny/data/1", struct.pack("<2f", 0.5, -0.5))
    z.writestr("tiny/data/2", struct.pack("<q", 7))
    z.writestr("tiny/version", "3\n")
put("pickle", "tiny.pt", zbuf.getvalue())
zbuf = io.BytesIO()
with zipfile.ZipFile(zbuf, "w", zipfile.ZIP_DEFLATED) as z:
    z.writestr("tiny/data.pkl", pkl)
    z.writestr("tiny/data/0", struct.pack("<6f", 1, 2, 3, 4, 5, 6))
    z.writestr("tiny/data/1", struct.pack("<2f", 0.5, -0.5))
    z.writestr("tiny/data/2", struct.pack("<q", 7))
put("pickle", "tiny_deflated.pt", zbuf.getvalue())
with zipfile.ZipFile(os.path.join(root, "tests/data/heads/public_mlp.pt")) as z:
    put("pickle", "public_mlp.pkl", z.read("public_mlp/data.pkl"))

# --- safetensors
def safetensors(tensors, metadata=None):
    header, data = {}, b""
    if metadata: header["__metadata__"] = metadata
    for name, (dtype, shape, raw) in tensors.items():
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(data), len(data) + len(raw)]}
        data += raw
    text = json.dumps(header).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    return struct.pack("<Q", len(text)) + text + data
put("safetensors", "mixed.safetensors", safetensors({
    "a": ("F32", [2, 2], struct.pack("<4f", 1, 2, 3, 4)),
    "b": ("F16", [3], struct.pack("<3H", 0x3c00, 0x0001, 0x7c00)),
    "c": ("BF16", [1], struct.pack("<H", 0x3f80)),
    "d": ("F64", [1, 1], struct.pack("<d", 2.5)),
    "e": ("I64", [0], b""), "f": ("U8", [2], b"\x01\x02")}, {"format": "pt"}))

# --- npy
def npy(descr, shape, raw, fortran=False, version=1):
    d = "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (descr, fortran, repr(tuple(shape)))
    pre = 10 if version == 1 else 12
    pad = (64 - (pre + len(d) + 1) % 64) % 64
    d = (d + " " * pad + "\n").encode()
    return b"\x93NUMPY" + bytes([version, 0]) + (struct.pack("<H", len(d)) if version == 1 else struct.pack("<I", len(d))) + d + raw
put("npy", "f4.npy", npy("<f4", [2, 3], struct.pack("<6f", *range(6))))
put("npy", "f8_fortran.npy", npy("<f8", [2, 2], struct.pack("<4d", 1, 2, 3, 4), fortran=True))
put("npy", "i8_be.npy", npy(">i8", [2], struct.pack(">2q", 1, -1), version=2))
put("npy", "b1.npy", npy("|b1", [3], b"\x00\x01\x01"))
put("npy", "u1_scalar.npy", npy("|u1", [], b"\x07"))

# --- CSV tables: head files, heading file, feature table
put("csv", "distance_head.csv", head_lines("tests/data/calibration/distance_head_a.csv", 6))
put("csv", "heading.csv", head_lines("tests/data/calibration/heading_predictions.csv", 6))
put("csv", "features.csv", b"manifest_index,scene_id,pair_id,is_valid,f0,f1\r\n0,s0,p0,True,0.5,-1e3\r\n"
                           b"1,\"s,1\",p1,False,nan,\r\n2,\"s\"\"2\",p2,1,inf,2\r\n")
put("csv", "quoted.csv", b"a,b,range_pred,heading_pred\n\"x\ny\",\"2\",1.5,3\n,,\"4\",5\r\n")

# --- calibration config and heading transform
for name in ("lastmeter_config.json", "heading_transform.json", "heading_transform_identity.json"):
    with open(os.path.join(root, "models/rasr-pairuav-2026", name), "rb") as f:
        put("config", name, f.read())

# --- Python-literal model strings and relaxed JSON
put("literal", "released_call.txt",
    "AsymmetricMASt3R(enc_depth=24, dec_depth=12, enc_embed_dim=1024, dec_embed_dim=768, enc_num_heads=16, "
    "dec_num_heads=12, pos_embed='RoPE100', patch_embed_cls='ManyAR_PatchEmbed', img_size=(512, 512), "
    "head_type='catmlp+dpt', output_mode='pts3d+desc24', depth_mode=('exp', -inf, inf), "
    "conf_mode=('exp', 1, inf), two_confs=True, desc_conf_mode=('exp', 0, inf), landscape_only=False)")
put("literal", "old_call.txt", "AsymmetricMASt3R(depth_mode=(\"exp\", -float('inf'), float('inf')), "
                               "desc_conf_mode=None, mlp_ratio=4.0, s='a\\tb\\u00e9\\ud83d\\ude00', d={'k': [1, 2.5e-3]},)")
with open(os.path.join(root, "tests/data/mast3r/config.json"), "rb") as f:
    put("literal", "config.json", f.read())

# --- pair JSONs
put("pair_json", "labelled.json", json.dumps({"image_a": "scene0/img_00000.jpeg", "image_b": "scene0/img_00003.jpeg",
                                              "heading_num": -12.0, "range_num": "6.5"}))
put("pair_json", "unlabelled.json", json.dumps({"image_a": "a.jpg", "image_b": 17, "heading_num": None}))

# --- JSON configs at depth: two bytes of depth, then the value that sits that deep
put("config_depth", "shallow.bin", b"\x00\x02" + b'{"note": "fitted 2026", "k": [1, 2.5]}')
put("config_depth", "at_limit.bin", b"\x00\xfe" + b"0")
put("config_depth", "past_limit.bin", b"\x01\x00" + b"[]")
put("config_depth", "deep.bin", b"\xff\xff" + b"{}")

# --- shard identities: one of a real split's shards, and files beside the bounds
identity = {"num_shards": 4, "shard_id": 1, "total_pairs": 20118, "shard_rows": 5030,
            "pair_list_sha256": "9f2c6c1f5b1e4f0e8a3b7d2c4e6f8a0b1c3d5e7f9a1b3c5d7e9f0a2b4c6d8e0f"}
put("shard_identity", "shard.json", json.dumps(identity, indent=2) + "\n")
put("shard_identity", "many_shards.json", json.dumps(dict(identity, num_shards=10**12)) + "\n")
put("shard_identity", "not_hex.json", json.dumps(dict(identity, pair_list_sha256="z" * 64)) + "\n")
put("shard_identity", "deep.json", '{"num_shards": ' + "[" * 5000 + "]" * 5000 + "}\n")

# --- frozen artifact manifests: the fixture's, and one nested past the limit
with open(os.path.join(root, "tests/data/calibration/frozen_artifacts_manifest.json"), "rb") as f:
    put("frozen_manifest", "fixture.json", f.read())
put("frozen_manifest", "input_named.json", json.dumps({"name": "one entry", "files": [
    {"path": "dir/input.csv", "bytes": 31, "sha256": "0" * 64, "required_columns": ["range_pred"]}]}))
put("frozen_manifest", "deep.json", '{"files": ' + "[" * 5000 + "]" * 5000 + "}")
