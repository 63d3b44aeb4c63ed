"""Builds test messages for every lcm-gen Python type in a package and encodes them with lcm-gen's Python
AND C code (the peers), so teleskill's generated Rust codec can be compared byte for byte.

usage: lcmgen_cases.py GEN_DIR PACKAGE RANDOM_CASES SEED > cases.tsv
GEN_DIR holds `lcm-gen -p` output (GEN_DIR/py) and `lcm-gen -c` output (GEN_DIR/c).
Each output line: type, case name, hex of the Python encoding, hex of the C encoding, field dump.
The field dump lists every primitive in declaration order as `path=value` joined by ';' where floats are
their IEEE bit patterns in hex (so NaN payloads are compared exactly) and strings are hex UTF-8.
"""
import os
import random
import subprocess
import sys

import lcm  # noqa: F401  (the wheel also locates headers and liblcm)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lcm_values import build, dump_obj, load_types  # noqa: E402

GEN_DIR, PACKAGE, RANDOM_CASES, SEED = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
TYPES = load_types(os.path.join(GEN_DIR, "py"), PACKAGE)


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
            assert dump_obj(cls.decode(msg.encode())) == [v.dump() for v in values], "dump helper disagrees"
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
