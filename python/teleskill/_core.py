"""The cffi loader and the helpers every module shares."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from cffi import FFI

_HERE = Path(__file__).resolve().parent


def _cdef_from_header(text: str) -> str:
    """The declarations of teleskill.h without preprocessor lines, comments or extern "C"."""
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    lines = []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#") or s in ('extern "C" {', '}  // extern "C"'):
            continue
        lines.append(line)
    return "\n".join(lines)


def _constants_from_header(text: str) -> dict:
    """The header's integer #define constants (TSK_SAFETY_*, TSK_FRAME_*, …), evaluated: cffi's
    cdef accepts only plain literals, and these are written as shifts (or negative, like
    TSK_DMP_NON_FINITE)."""
    out = {}
    for name, expr in re.findall(r"^#define (TSK_\w+) (-?\(?[0-9 <|()]+\)?)\s*$", text, flags=re.M):
        out[name] = int(eval(expr, {"__builtins__": {}}))  # digits, spaces, <<, |, a leading minus and parentheses only
    return out


_HEADER = (_HERE / "teleskill.h").read_text()
constants = _constants_from_header(_HEADER)
ffi = FFI()
# array sizes written as a header constant (`double x[TSK_POLICY_MAX_STEPS]`): cffi wants the number
ffi.cdef(re.sub(r"\[(TSK_\w+)\]", lambda m: f"[{constants[m.group(1)]}]", _cdef_from_header(_HEADER)))
lib = ffi.dlopen(str(_HERE / "libteleskill.so"))


class TeleskillError(RuntimeError):
    """A teleskill call failed; `status` is the tsk_status number."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def _check(status: int) -> None:
    if status != lib.TSK_OK:
        text = ffi.string(lib.tsk_status_str(status)).decode()
        buf = ffi.new("char[]", 1024)
        if lib.tsk_last_error_message(buf, 1024, ffi.NULL) == lib.TSK_OK:
            detail = ffi.string(buf).decode(errors="replace")
            if detail:
                text = f"{text}: {detail}"
        raise TeleskillError(int(status), text)


def version() -> str:
    return ffi.string(lib.tsk_version()).decode()


def _vector(x, n: int, name: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1 or a.shape[0] != n:
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected {n} values, got shape {a.shape}")
    return a


def _buffer_check(a, name: str) -> None:
    # A real check, not an assert: it must hold under `python -O` too (C reads len(a) doubles).
    if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous):
        what = f"{type(a).__name__} {getattr(a, 'dtype', '')}".strip()
        raise TypeError(f"{name}: internal error, expected a C-contiguous float64 ndarray, got {what}")


def _ptr(a: np.ndarray):
    """A `double[]` over the contiguous float64 array `a`, for a `const double *` parameter.

    The cdata keeps `a` alive for as long as it exists itself (here: until the C call it is an
    argument of returns), so `_ptr(_vector(x, …))` written inline is safe even when `_vector`
    made a fresh array from a list or a float32/int array. (A `ffi.cast` of `ffi.from_buffer(a)`
    is not: the cast pointer drops that reference and the temporary could be freed before C
    reads it.)"""
    _buffer_check(a, "_ptr")
    return ffi.from_buffer("double[]", a)


def _out_ptr(a: np.ndarray):
    """A writable `double[]` over the contiguous float64 array `a` (kept alive like `_ptr`)."""
    _buffer_check(a, "_out_ptr")
    return ffi.from_buffer("double[]", a, require_writable=True)


def _out_type(fn, index: int):
    """A new C object of the type the output parameter `index` of `fn` points to (so an output
    declared `bool *` or `tsk_bool *` is allocated with the header's own type)."""
    return ffi.new(ffi.typeof(fn).args[index])


def _payload_arrays(com, inertia):
    """A libfranka-style payload's centre of mass (3 values) and its 3×3 inertia, column-major
    as the C payload calls read it; both arrays stay referenced by the caller for the call."""
    c = _vector(com, 3, "com")
    i = np.ascontiguousarray(np.asarray(inertia, dtype=np.float64).reshape(3, 3).ravel(order="F"))
    return c, i
