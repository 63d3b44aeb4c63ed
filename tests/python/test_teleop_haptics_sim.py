"""The HD device simulator (cpp/haptics/hd_teleskill_sim.c) checked by a peer nobody here wrote:
pip `pyopenhaptics` loads it as `libHD.so` and drives it with its own constants, ctypes
signatures and callback wrapper, the way it drives a real Touch through the OpenHaptics SDK.

The servo-loop script (run in a child process, because pyopenhaptics dlopens `libHD.so` by name
at import) renders a virtual wall 10 mm below the start with 0.5 N/mm; the simulator's scripted
hand pushes the stylus to 30 mm below. The hand (300 N/m) must feel the rendered force: it stops
the stylus at the wall until the force reaches the 3.3 N motor limit, after which the stylus
sinks to where the hand spring alone carries 3.3 N (−30 + 3.3/0.3 = −19 mm).
"""
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SIM_SOURCE = REPO / "cpp" / "haptics" / "hd_teleskill_sim.c"


def build_sim(tmp: Path) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler found (needed to build the HD simulator)")
    lib = tmp / "libHD.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-o", str(lib), str(SIM_SOURCE), "-lpthread", "-lm"], check=True)
    return lib


SCRIPT = textwrap.dedent(r"""
    import ctypes, json, time
    import pyOpenHaptics.hd as hd
    from pyOpenHaptics.hd_define import *
    from pyOpenHaptics.hd_device import HapticDevice
    from pyOpenHaptics.hd_callback import hd_callback
    from pyOpenHaptics.hdu_matrix import hduVector3Dd

    sim = ctypes.CDLL("libHD.so")  # the same library pyopenhaptics loaded
    out = {}
    out["max_force"] = hd._get_doublev(HD_NOMINAL_MAX_FORCE, ctypes.c_double).value
    samples = []

    @hd_callback
    def servo():
        t = hd.get_transform()             # hduMatrix: 4 rows of 4 = column-major 4×4, mm
        p = hd._get_doublev(HD_CURRENT_POSITION, hduVector3Dd)
        z = p[2]
        f = [0.0, 0.0, 0.5 * (-10.0 - z) if z < -10.0 else 0.0]   # 0.5 N/mm wall at −10 mm
        hd.set_force(f)
        samples.append((t[3][0], t[3][1], t[3][2], p[0], p[1], p[2], t[0][0], t[1][1], t[2][2], t[3][3], hd.get_buttons()))

    dev = HapticDevice(callback=servo, scheduler_type="async")
    out["vendor"], out["model"] = hd.get_vendor(), hd.get_model()
    sim.teleskill_hd_sim_set_buttons(1)
    sim.teleskill_hd_sim_set_hand((ctypes.c_double * 3)(0.0, 0.0, -0.030), None, ctypes.c_double(300.0), ctypes.c_double(7.0))
    time.sleep(1.5)
    pos, vel, force = (ctypes.c_double * 3)(), (ctypes.c_double * 3)(), (ctypes.c_double * 3)()
    ticks, clamped = ctypes.c_ulong(), ctypes.c_ulong()
    sim.teleskill_hd_sim_state(pos, vel, force, ctypes.byref(ticks), ctypes.byref(clamped))
    out.update(position=list(pos), force=list(force), ticks=ticks.value, clamped=clamped.value, error=hd.get_error())
    out["last"] = samples[-1]
    out["n"] = len(samples)
    dev.close()
    # outside a frame, setting a force is an invalid operation the SDK reports via hdGetError
    hd.set_force([0.0, 0.0, 1.0])
    hd._lib_hd.hdGetError.restype = HDErrorInfo
    out["error_outside_frame"] = hd._lib_hd.hdGetError().errorCode
    out["HD_INVALID_OPERATION"] = HD_INVALID_OPERATION
    print("RESULT" + json.dumps(out))
""")


def test_pyopenhaptics_drives_the_simulator_like_a_touch(tmp_path):
    import importlib.util
    # not imported here: importing it dlopens libHD.so, which only the child process can find
    if importlib.util.find_spec("pyOpenHaptics") is None:
        pytest.fail("pip pyopenhaptics is required (tests/requirements.txt)")
    lib = build_sim(tmp_path)
    env = dict(os.environ, LD_LIBRARY_PATH=f"{lib.parent}:{os.environ.get('LD_LIBRARY_PATH', '')}")
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    import json
    line = next(l for l in proc.stdout.splitlines() if l.startswith("RESULT"))
    r = json.loads(line[len("RESULT"):])
    assert r["max_force"] == pytest.approx(3.3)
    assert "simulator" in r["vendor"] and "simulator" in r["model"]
    assert r["error"] is False
    assert r["n"] > 1000 and r["ticks"] >= r["n"], "the async callback runs at the servo rate"
    # the transform is column-major in mm: its translation row equals HD_CURRENT_POSITION
    tx, ty, tz, px, py, pz, r00, r11, r22, r33, buttons = r["last"]
    assert (tx, ty, tz) == pytest.approx((px, py, pz), abs=1e-9)
    assert (r00, r11, r22, r33) == (1.0, 1.0, 1.0, 1.0)
    assert buttons == 1
    # the hand felt the wall through the clamped motor force: −30 + 3.3 N / 0.3 N/mm = −19 mm
    assert r["position"][2] * 1e3 == pytest.approx(-19.0, abs=0.3)
    assert r["force"][2] == pytest.approx(3.3, abs=1e-9) and r["clamped"] > 0
    assert r["error_outside_frame"] == r["HD_INVALID_OPERATION"]


def test_the_simulator_servo_hand_off_is_lock_free_and_race_free(tmp_path):
    """No mutex in the simulator (its dynamic symbols import no pthread_mutex_* / rwlock /
    condition variable), and the concurrent stress program (servo callback, two scripting
    threads, a reader outside the servo loop, synchronous calls, schedule/unschedule churn)
    passes under ThreadSanitizer: no data race, no callback run after hdUnschedule returned."""
    lib = build_sim(tmp_path)
    nm = shutil.which("nm")
    if nm is None:
        pytest.fail("nm (binutils) is required")
    syms = subprocess.run([nm, "-D", "--undefined-only", str(lib)], capture_output=True, text=True, check=True).stdout
    locks = [l for l in syms.split() if any(k in l for k in ("pthread_mutex", "pthread_rwlock", "pthread_cond", "pthread_spin"))]
    assert not locks, f"the simulator takes locks: {locks}"
    assert "pthread_create" in syms, "the symbol check reads the right library"
    cc = shutil.which("cc") or shutil.which("gcc")
    exe = tmp_path / "hd_threads_tsan"
    src = REPO / "cpp" / "haptics"
    subprocess.run([cc, "-O1", "-g", "-fsanitize=thread", "-Wall", "-Werror", f"-I{src}", "-o", str(exe), str(src / "test_hd_sim_threads.c"), str(SIM_SOURCE), "-lpthread", "-lm"], check=True)
    env = dict(os.environ, TSAN_OPTIONS="halt_on_error=1 exitcode=66")
    proc = subprocess.run([str(exe)], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "ThreadSanitizer" not in proc.stderr, proc.stderr
    assert "late 0, failures 0" in proc.stdout
