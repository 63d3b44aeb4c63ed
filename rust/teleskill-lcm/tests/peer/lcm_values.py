"""Value builder and field dump shared by the LCM peer scripts (lcm-gen Python classes by reflection).

Field dump format, identical to teleskill's Rust test helper: every primitive in declaration order as
`path=value`, floats as IEEE bit patterns in hex (NaN payloads compare exactly), strings as hex UTF-8.
"""
import importlib
import os
import pkgutil
import random
import struct
import sys


def load_types(gen_py_dir, package):
    sys.path.insert(0, gen_py_dir)
    pkg = importlib.import_module(package)
    types = []
    for info in pkgutil.iter_modules(pkg.__path__):
        mod = importlib.import_module(f"{package}.{info.name}")
        types.append(getattr(mod, info.name))
    types.sort(key=lambda t: t.__name__)
    return types


INT_RANGE = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}
F64_EDGES = [0x0000000000000000, 0x8000000000000000, 0x7FF0000000000000, 0xFFF0000000000000,
             0x7FF8000000000000, 0x7FF8DEAD0000BEEF, 0xFFF4000000000001, 0x7FF0000000000001,
             0x0000000000000001, 0x7FEFFFFFFFFFFFFF, 0x3FF0000000000000, 0xBFD5555555555555]
# quiet NaNs only for float: Python converts float32 through double, which keeps quiet payloads
F32_EDGES = [0x00000000, 0x80000000, 0x7F800000, 0xFF800000, 0x7FC00000, 0x7FC0BEEF, 0xFFE00001,
             0x00000001, 0x7F7FFFFF, 0x3F800000]
STRINGS = ["", "a", "frame_ee", "sensor/ft 0", "ünïcødé→✓", "日本語のフレーム", "emoji 🤖🦾", "tab\tand\nnewline"]


class Value:
    """One primitive: its path, LCM type and the exact bits (ints/strings as themselves)."""

    def __init__(self, path, tname, bits):
        self.path, self.tname, self.bits = path, tname, bits

    def python(self):
        t = self.tname
        if t == "double":
            return struct.unpack(">d", self.bits.to_bytes(8, "big"))[0]
        if t == "float":
            return struct.unpack(">f", self.bits.to_bytes(4, "big"))[0]
        if t == "boolean":
            return bool(self.bits)
        return self.bits

    def dump(self):
        t = self.tname
        if t == "double":
            return f"{self.path}=d{self.bits:016x}"
        if t == "float":
            return f"{self.path}=f{self.bits:08x}"
        if t == "string":
            return f"{self.path}=s{self.bits.encode().hex()}"
        if t == "boolean":
            return f"{self.path}=b{int(self.bits)}"
        return f"{self.path}=i{self.bits}"


def gen_prim(rng, tname, mode):
    if tname == "double":
        if mode == "zero":
            return 0
        return rng.choice(F64_EDGES) if rng.random() < 0.5 else struct.unpack(">Q", struct.pack(">d", rng.uniform(-1e3, 1e3)))[0]
    if tname == "float":
        if mode == "zero":
            return 0
        return rng.choice(F32_EDGES) if rng.random() < 0.5 else struct.unpack(">I", struct.pack(">f", rng.uniform(-1e3, 1e3)))[0]
    if tname in INT_RANGE:
        b = INT_RANGE[tname]
        if mode == "zero":
            return 0
        return rng.choice([-(1 << (b - 1)), (1 << (b - 1)) - 1, -1, 1, rng.randrange(-(1 << (b - 1)), 1 << (b - 1))])
    if tname == "byte":
        return 0 if mode == "zero" else rng.randrange(256)
    if tname == "boolean":
        return False if mode == "zero" else rng.random() < 0.5
    if tname == "string":
        if mode == "zero":
            return ""
        if mode == "max":
            return "ü✓日" * 400
        return rng.choice(STRINGS)
    raise ValueError(tname)


def max_length(cls):
    return getattr(cls, "MAX_JOINTS", 64)


def build(cls, rng, mode, path=""):
    """Fills an instance of cls; returns (instance, [Value in declaration order])."""
    msg = cls()
    values = []
    sizers = {d for dims in cls.__dimensions__ if dims for d in dims if isinstance(d, str)}
    lengths = {}
    for name in sizers:
        lengths[name] = {"zero": 0, "max": max_length(cls)}.get(mode, rng.choice([0, 1, 7, rng.randrange(0, max_length(cls) + 1)]))
    for name, tname, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        full = f"{path}{name}"
        if name in lengths:
            v = Value(full, tname, lengths[name])
            values.append(v)
            setattr(msg, name, v.python())
            continue
        shape = [d if isinstance(d, int) else lengths[d] for d in (dims or [])]

        def fill(level, idx):
            if level == len(shape):
                p = full + ("[" + ",".join(map(str, idx)) + "]" if idx else "")
                if "." in tname:
                    sub_cls = getattr(importlib.import_module(tname), tname.split(".")[-1])
                    sub, sub_values = build(sub_cls, rng, mode, p + ".")
                    values.extend(sub_values)
                    return sub
                v = Value(p, tname, gen_prim(rng, tname, mode))
                values.append(v)
                return v.python()
            items = [fill(level + 1, idx + [i]) for i in range(shape[level])]
            return bytes(items) if tname == "byte" and level == len(shape) - 1 else items

        setattr(msg, name, fill(0, []))
    return msg, values




def _prim_dump(path, tname, v):
    if tname == "double":
        return Value(path, tname, struct.unpack(">Q", struct.pack(">d", v))[0]).dump()
    if tname == "float":
        return Value(path, tname, struct.unpack(">I", struct.pack(">f", v))[0]).dump()
    return Value(path, tname, v).dump()


def dump_obj(obj, prefix=""):
    """Dump of a decoded lcm-gen object, in declaration order."""
    out = []
    cls = type(obj)
    for name, tname, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        def walk(v, level, idx):
            if dims is None or level == len(dims):
                p = prefix + name + ("[" + ",".join(map(str, idx)) + "]" if idx else "")
                if "." in tname:
                    out.extend(dump_obj(v, p + "."))
                else:
                    out.append(_prim_dump(p, tname, v))
                return
            for i, x in enumerate(v):
                walk(x, level + 1, idx + [i])
        walk(getattr(obj, name), 0, [])
    return out


def fingerprint_map(types):
    return {cls._get_packed_fingerprint(): cls for cls in types}
