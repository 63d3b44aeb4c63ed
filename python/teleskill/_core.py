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
    cdef accepts only plain literals, and these are written as shifts."""
    out = {}
    for name, expr in re.findall(r"^#define (TSK_\w+) (\(?[0-9 <|()]+\)?)\s*$", text, flags=re.M):
        out[name] = int(eval(expr, {"__builtins__": {}}))  # digits, spaces, <<, | and parentheses only
    return out


_HEADER = (_HERE / "teleskill.h").read_text()
ffi = FFI()
ffi.cdef(_cdef_from_header(_HEADER))
lib = ffi.dlopen(str(_HERE / "libteleskill.so"))
constants = _constants_from_header(_HEADER)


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


def _ptr(a: np.ndarray):
    return ffi.cast("const double *", ffi.from_buffer(a))




def _out_ptr(a: np.ndarray):
    """A writable double* into a contiguous float64 array."""
    return ffi.cast("double *", ffi.from_buffer(a))
