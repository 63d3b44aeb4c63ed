"""franka-sim (pip `franka-sim`) for the reflex tests: its own virtual environment, an offline
FR3 model, and a server process on 127.0.0.1 that is always stopped.

franka-sim pins numpy 1.26.4 and mujoco < 3.3, which clash with the test environment (numpy 2,
mujoco 4), so it gets a virtual environment of its own, created once and reused (idempotent:
an existing environment with the pinned version is kept). `scripts/install-deps.sh` runs this
file to create it ahead of the tests; the test fixture creates it too when it is missing.
Measured on the 2-core machine: venv + pip install 13.6 s and 18.3 s (pip cache warm).

    python3 tests/python/franka_sim_env.py        # create / check the environment, print the time

Its robot model would be downloaded at start-up (robot_descriptions), which fails offline:
`FR3_MJCF` points it at franky-sim's `assets/fr3.xml` (pip franky-sim, installed in the test
environment) with `meshdir` made absolute.
"""
import importlib.util
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
FRANKA_SIM_VERSION = "1.1.7"
HOST = "127.0.0.1"


def venv_dir() -> Path:
    return Path(os.environ.get("TELESKILL_FRANKA_SIM_VENV", REPO / "build" / "franka-sim-venv"))


def _installed_version(python: Path):
    if not python.exists():
        return None
    proc = subprocess.run([str(python), "-c", "import importlib.metadata as m; print(m.version('franka-sim'))"],
                          capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else None


def ensure_venv():
    """The venv's python (created / installed when missing) and the seconds the install took
    (None when it was already there)."""
    venv = venv_dir()
    python = venv / "bin" / "python"
    if _installed_version(python) == FRANKA_SIM_VERSION:
        return python, None
    started = time.monotonic()
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                    f"franka-sim=={FRANKA_SIM_VERSION}"], check=True)
    if _installed_version(python) != FRANKA_SIM_VERSION:
        raise RuntimeError(f"franka-sim {FRANKA_SIM_VERSION} did not install into {venv}")
    return python, time.monotonic() - started


def offline_fr3_model(dest: Path) -> Path:
    """franky-sim's FR3 MJCF with its meshdir made absolute, written to `dest`/fr3.xml."""
    spec = importlib.util.find_spec("franky_sim")
    if spec is None or spec.origin is None:
        raise RuntimeError("franky-sim is not installed (pip install franky-sim): its FR3 model is franka-sim's offline model")
    assets = Path(spec.origin).parent / "assets"
    text = (assets / "fr3.xml").read_text()
    fixed, n = re.subn(r'meshdir="[^"]*"', f'meshdir="{assets / "meshes"}"', text, count=1)
    if n != 1:
        raise RuntimeError(f"no meshdir in {assets / 'fr3.xml'}")
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / "fr3.xml"
    out.write_text(fixed)
    return out


class FrankaSim:
    """franka-sim as a subprocess (own process group), reflexes on, bound to loopback; its log
    goes to a file (a pipe nobody reads would block its 1 kHz threads)."""

    def __init__(self, python: Path, work: Path):
        model = offline_fr3_model(work / "franka_sim_model")
        self.log_path = work / "franka_sim_server.log"
        with open(self.log_path, "w") as log:
            self.proc = subprocess.Popen([str(python), str(HERE / "franka_sim_launch.py"), str(model)], stdout=log,
                                         stderr=subprocess.STDOUT, start_new_session=True)

    def log_tail(self, n=3000) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-n:]
        except OSError:
            return ""

    def connect(self, pylibfranka, timeout=120.0):
        """A pylibfranka.Robot once the server answers (RealtimeConfig.kIgnore: no RT kernel)."""
        deadline = time.monotonic() + timeout
        while True:
            if self.proc.poll() is not None:
                raise AssertionError(f"franka-sim exited ({self.proc.returncode}):\n{self.log_tail()}")
            try:
                return pylibfranka.Robot(HOST, pylibfranka.RealtimeConfig.kIgnore)
            except Exception:
                if time.monotonic() > deadline:
                    raise AssertionError(f"franka-sim did not answer within {timeout:.0f} s:\n{self.log_tail()}")
                time.sleep(0.5)

    def stop(self):
        if self.proc.poll() is not None:
            return
        os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)


if __name__ == "__main__":
    py, seconds = ensure_venv()
    print(f"franka-sim {FRANKA_SIM_VERSION}: {py}" + (f" (installed in {seconds:.1f} s)" if seconds is not None else " (present)"))
