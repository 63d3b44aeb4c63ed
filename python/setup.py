"""Builds the Rust C ABI with cargo and ships libteleskill.so + teleskill.h inside the package.

Why cffi over the C ABI rather than PyO3: one stable ABI serves C, C++ and Python, so the
Python tests exercise the very entry points C++ users call, and there is no second binding
layer to keep in step with the core.
"""
import os
import shutil
import subprocess
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


class BuildWithCargo(build_py):
    def run(self):
        target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
        subprocess.run(["cargo", "build", "--release", "-p", "teleskill-ffi", "--manifest-path", str(REPO / "Cargo.toml")],
                       check=True, env={**os.environ, "CARGO_TARGET_DIR": str(target)})
        pkg = HERE / "teleskill"
        shutil.copy2(target / "release" / "libteleskill_ffi.so", pkg / "libteleskill.so")
        shutil.copy2(REPO / "include" / "teleskill" / "teleskill.h", pkg / "teleskill.h")
        super().run()


setup(cmdclass={"build_py": BuildWithCargo})
