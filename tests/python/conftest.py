"""Shared fixtures for the cross-language and peer tests.

The tests drive the `teleskill` CLI (built by scripts/test.sh, path in TELESKILL_BIN) and
compare with peers installed by scripts/install-deps.sh.
"""
import json
import os
import subprocess
import sysconfig
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
WORK = REPO / "tests" / ".work"


def teleskill_bin() -> str:
    return os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))


def run_teleskill(*args, check=True, **kw):
    """Runs the CLI; returns the CompletedProcess (text mode)."""
    proc = subprocess.run([teleskill_bin(), *map(str, args)], capture_output=True, text=True, **kw)
    if check and proc.returncode != 0:
        raise AssertionError(f"teleskill {' '.join(map(str, args))} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


def panda_urdf_path() -> Path:
    """The franka_description Panda URDF shipped by pip example-robot-data."""
    for base in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        p = Path(base) / "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"
        if p.exists():
            return p
    raise FileNotFoundError("example-robot-data's panda.urdf not found (pip install example-robot-data)")


@pytest.fixture(scope="session")
def workdir() -> Path:
    WORK.mkdir(parents=True, exist_ok=True)
    return WORK


@pytest.fixture(scope="session")
def panda_urdf() -> Path:
    return panda_urdf_path()


PANDA_FINGER_LOCKS = ["--lock", "panda_finger_joint1=0", "--lock", "panda_finger_joint2=0"]


def teleskill_dynamics(model_args, cases, workdir: Path, tag: str):
    """Evaluates `cases` ([(q, dq)]) with `teleskill dynamics`; returns the parsed case list."""
    cases_path = workdir / f"{tag}_cases.json"
    out_path = workdir / f"{tag}_out.json"
    cases_path.write_text(json.dumps([{"q": list(map(float, q)), "dq": list(map(float, dq))} for q, dq in cases]))
    run_teleskill("dynamics", *model_args, "--cases", cases_path, "--out", out_path)
    return [{k: (np.array(v) if isinstance(v, list) else v) for k, v in c.items()} for c in json.loads(out_path.read_text())["cases"]]


@pytest.fixture(scope="session")
def kdl_peer(workdir) -> Path:
    """Builds tests/peers/kdl_peer.cpp against Debian's KDL and kdl_parser."""
    src = REPO / "tests" / "peers" / "kdl_peer.cpp"
    exe = workdir / "kdl_peer"
    if not exe.exists() or exe.stat().st_mtime < src.stat().st_mtime:
        subprocess.run(["g++", "-O2", "-std=c++17", str(src), "-I/usr/include/eigen3", "-o", str(exe),
                        "-lkdl_parser", "-lorocos-kdl", "-lurdfdom_model"], check=True)
    return exe


def kdl_dynamics(exe: Path, urdf: Path, root: str, tip: str, cases):
    """Runs the KDL peer; returns [{mass_matrix, gravity_torque, coriolis_torque, jacobian_base, o_t_tip}] per case."""
    text = "\n".join(" ".join(f"{x:.17g}" for x in [*q, *dq]) for q, dq in cases) + "\n"
    proc = subprocess.run([str(exe), str(urdf), root, tip], input=text, capture_output=True, text=True, check=True)
    lines = proc.stdout.split("\n")
    n = int(lines[0].split()[1])
    out = []
    for k in range(len(cases)):
        block = {ln.split()[0]: np.array(list(map(float, ln.split()[1:]))) for ln in lines[1 + 5 * k: 6 + 5 * k]}
        out.append(dict(mass_matrix=block["M"].reshape(n, n), gravity_torque=block["g"], coriolis_torque=block["c"],
                        jacobian_base=block["J"].reshape(6, n), o_t_tip=block["T"].reshape(4, 4)))
    return out


def random_chain_urdf(seed: int) -> str:
    """A 6-joint test robot with every joint type, skewed axes, fixed joints in between and
    random physically valid inertias (principal moments from a box, rotated)."""
    rng = np.random.default_rng(seed)
    kinds = ["revolute", "continuous", "prismatic", "revolute", "revolute", "prismatic"]
    parts = ['<?xml version="1.0"?>', '<robot name="mixed">', '<link name="base"/>']

    def inertial():
        m = rng.uniform(0.2, 3.0)
        a, b, c = rng.uniform(0.05, 0.3, 3)
        ixx, iyy, izz = m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        I = R @ np.diag([ixx, iyy, izz]) @ R.T
        com = rng.uniform(-0.1, 0.1, 3)
        rpy = rng.uniform(-1, 1, 3)
        return (f'<inertial><origin xyz="{com[0]:.17g} {com[1]:.17g} {com[2]:.17g}" rpy="{rpy[0]:.17g} {rpy[1]:.17g} {rpy[2]:.17g}"/>'
                f'<mass value="{m:.17g}"/><inertia ixx="{I[0,0]:.17g}" ixy="{I[0,1]:.17g}" ixz="{I[0,2]:.17g}" '
                f'iyy="{I[1,1]:.17g}" iyz="{I[1,2]:.17g}" izz="{I[2,2]:.17g}"/></inertial>')

    parent = "base"
    for i, kind in enumerate(kinds):
        xyz = rng.uniform(-0.3, 0.3, 3)
        rpy = rng.uniform(-np.pi, np.pi, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        link = f"link{i + 1}"
        parts.append(f'<link name="{link}">{inertial()}</link>')
        limit = '' if kind == "continuous" else '<limit lower="-2" upper="2" effort="50" velocity="3"/>'
        parts.append(f'<joint name="j{i + 1}" type="{kind}"><parent link="{parent}"/><child link="{link}"/>'
                     f'<origin xyz="{xyz[0]:.17g} {xyz[1]:.17g} {xyz[2]:.17g}" rpy="{rpy[0]:.17g} {rpy[1]:.17g} {rpy[2]:.17g}"/>'
                     f'<axis xyz="{axis[0]:.17g} {axis[1]:.17g} {axis[2]:.17g}"/>{limit}</joint>')
        parent = link
        if i in (1, 4):  # a fixed link in between, with mass
            fixed = f"fixed{i + 1}"
            parts.append(f'<link name="{fixed}">{inertial()}</link>')
            parts.append(f'<joint name="f{i + 1}" type="fixed"><parent link="{parent}"/><child link="{fixed}"/>'
                         f'<origin xyz="0.05 -0.02 0.1" rpy="0.3 -0.2 0.7"/></joint>')
            parent = fixed
    parts.append('<link name="tool"/>')
    parts.append(f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/><child link="tool"/>'
                 '<origin xyz="0.02 0.03 0.12" rpy="0.1 0.2 -0.3"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)


# ---- In CI a skip is a failure ---------------------------------------------------------------
# A peer test that skips because its tool (scipy, cv2, KDL, MuJoCo, …) is missing would let a
# claim of verification silently not run. When CI is set (CI=true / 1 / yes, as CI services do),
# every skip — a test's own `pytest.skip`, a `skipif`, or a module-level `importorskip` during
# collection — is reported as a failure naming the reason. Locally skips stay skips.
def ci_requires_everything() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no", "off")


def _skip_reason(report) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_skip(report, where: str):
    reason = _skip_reason(report)
    report.outcome = "failed"
    report.longrepr = f"skipped {where} while CI is set (a skip in CI is a failure): {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if ci_requires_everything() and report.skipped and not hasattr(report, "wasxfail"):
        _fail_skip(report, f"test {item.nodeid}")


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if ci_requires_everything() and report.skipped:
        _fail_skip(report, f"module {collector.nodeid}")


def lcmgen_python_types(out_dir) -> dict:
    """lcm-gen's Python classes of every type in lcm_types/ (a codec nobody here wrote), keyed by
    type name. lcm-gen's package is also called `teleskill`, so it is imported aside the bindings,
    which are restored afterwards."""
    import importlib
    import sys
    files = sorted(str(p) for p in (REPO / "lcm_types").glob("*.lcm"))
    subprocess.run(["lcm-gen", "-p", "--ppath", str(out_dir), *files], check=True)
    names = [Path(f).stem for f in files]
    ours = lambda m: m == "teleskill" or m.startswith("teleskill.")  # noqa: E731
    saved = {m: sys.modules.pop(m) for m in list(sys.modules) if ours(m)}
    sys.path.insert(0, str(out_dir))
    try:
        return {n: getattr(importlib.import_module(f"teleskill.{n}"), n) for n in names}
    finally:
        sys.path.remove(str(out_dir))
        for m in [m for m in sys.modules if ours(m)]:
            del sys.modules[m]
        sys.modules.update(saved)
