"""Builds test messages for every lcm-gen Python type in a package and encodes them with lcm-gen's Python
AND C code (the peers), so teleskill's generated Rust codec can be compared byte for byte.

usage: lcmgen_cases.py GEN_DIR PACKAGE RANDOM_CASES SEED > cases.tsv
GEN_DIR holds `lcm-gen -p` output (GEN_DIR/py) and `lcm-gen -c` output (GEN_DIR/c).
Each output line: type, case name, hex of the Python encoding, hex of the C encoding, field dump.
The field dump lists every primitive in declaration order as `path=value` joined by ';' where floats are
their IEEE bit patterns in hex (so NaN payloads are compared exactly) and strings are hex UTF-8.
"""
import importlib
import os
import pkgutil
import random
import struct
import subprocess
import sys

import lcm  # noqa: F401  (the wheel also locates headers and liblcm)

GEN_DIR, PACKAGE, RANDOM_CASES, SEED = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
sys.path.insert(0, os.path.join(GEN_DIR, "py"))
pkg = importlib.import_module(PACKAGE)
TYPES = []
for info in pkgutil.iter_modules(pkg.__path__):
    mod = importlib.import_module(f"{PACKAGE}.{info.name}")
    TYPES.append(getattr(mod, info.name))
TYPES.sort(key=lambda t: t.__name__)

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


def c_lvalue(path):
    # "a.b[1,2]" -> "a.b[1][2]"
    out = ""
    for part in path.split("."):
        if "[" in part:
            name, idx = part[:-1].split("[")
            part = name + "".join(f"[{i}]" for i in idx.split(","))
        out += ("." if out else "") + part
    return out


def c_string(s):
    return '"' + "".join(f"\\{b:03o}" for b in s.encode()) + '"'


def c_case(cls, values, fn):
    ctype = f"{PACKAGE}_{cls.__name__}"
    lines = [f"static void {fn}(void) {{", f"    {ctype} m; memset(&m, 0, sizeof m);"]
    lengths = {}
    for name, dims in zip(cls.__slots__, cls.__dimensions__):
        pass
    # allocate variable arrays first (one level: teleskill types use 1-D variable arrays)
    by_name = {v.path: v for v in values}
    for name, tname, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        if dims and isinstance(dims[0], str):
            n = by_name[dims[0]].bits
            assert len(dims) == 1, "conformance generator handles 1-D variable arrays"
            elem = {"double": "double", "float": "float", "int8_t": "int8_t", "int16_t": "int16_t", "int32_t": "int32_t",
                    "int64_t": "int64_t", "boolean": "int8_t", "byte": "uint8_t", "string": "char*"}[tname]
            lines.append(f"    m.{name} = ({elem}*)calloc({max(n, 1)}, sizeof({elem}));")
    for v in values:
        lv = "m." + c_lvalue(v.path)
        if v.tname == "double":
            lines.append(f"    {{ uint64_t b = 0x{v.bits:016x}ULL; memcpy(&{lv}, &b, 8); }}")
        elif v.tname == "float":
            lines.append(f"    {{ uint32_t b = 0x{v.bits:08x}U; memcpy(&{lv}, &b, 4); }}")
        elif v.tname == "string":
            lines.append(f"    {lv} = (char*){c_string(v.bits)};")
        elif v.tname == "int64_t":
            lines.append(f"    {lv} = (int64_t){v.bits}LL;" if v.bits != -(1 << 63) else f"    {lv} = INT64_MIN;")
        elif v.tname == "int32_t" and v.bits == -(1 << 31):
            lines.append(f"    {lv} = INT32_MIN;")
        else:
            lines.append(f"    {lv} = {int(v.bits)};")
    lines += [f"    int n = {ctype}_encoded_size(&m);", "    uint8_t *buf = malloc(n);",
              f"    if ({ctype}_encode(buf, 0, n, &m) != n) {{ printf(\"ENCODE-FAILED\\n\"); }}",
              "    for (int i = 0; i < n; i++) printf(\"%02x\", buf[i]);", "    printf(\"\\n\"); free(buf);", "}"]
    return "\n".join(lines)


def main():
    rng = random.Random(SEED)
    cases = []
    for cls in TYPES:
        modes = ["zero", "max"] + ["random"] * RANDOM_CASES
        for i, mode in enumerate(modes):
            msg, values = build(cls, rng, mode)
            cases.append((cls, f"{mode}{i}", msg.encode().hex(), values))
    c_dir = os.path.join(GEN_DIR, "c")
    src = ["#include <stdint.h>", "#include <stdio.h>", "#include <stdlib.h>", "#include <string.h>"]
    src += [f'#include "{PACKAGE}_{cls.__name__}.h"' for cls in TYPES]
    for k, (cls, name, _, values) in enumerate(cases):
        src.append(c_case(cls, values, f"case_{k}"))
    src.append("int main(void) {")
    src += [f"    case_{k}();" for k in range(len(cases))]
    src += ["    return 0;", "}"]
    main_c = os.path.join(c_dir, "conformance_main.c")
    with open(main_c, "w") as f:
        f.write("\n".join(src) + "\n")
    prefix = os.path.dirname(os.path.dirname(lcm.__file__))
    inc, lib = os.path.join(prefix, "include"), os.path.join(prefix, "lib")
    exe = os.path.join(c_dir, "conformance")
    cfiles = [os.path.join(c_dir, f"{PACKAGE}_{cls.__name__}.c") for cls in TYPES]
    subprocess.run(["cc", "-O1", "-w", "-I", c_dir, "-I", inc, main_c, *cfiles, "-L", lib, "-llcm",
                    f"-Wl,-rpath,{lib}", "-o", exe], check=True)
    c_out = subprocess.run([exe], check=True, capture_output=True, text=True).stdout.split()
    assert len(c_out) == len(cases), (len(c_out), len(cases))
    for (cls, name, py_hex, values), c_hex in zip(cases, c_out):
        print(f"{PACKAGE}.{cls.__name__}\t{name}\t{py_hex}\t{c_hex}\t{';'.join(v.dump() for v in values)}")


main()
