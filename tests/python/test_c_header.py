"""The committed C header is exactly what the pinned cbindgen generates, and its version
macros equal the workspace version in Cargo.toml (rustls-ffi's header checks)."""
import re
import subprocess
import tomllib

from conftest import REPO

HEADER = REPO / "include" / "teleskill" / "teleskill.h"
PINNED = "0.29.0"


def test_cbindgen_is_the_pinned_version():
    out = subprocess.run(["cbindgen", "--version"], capture_output=True, text=True, check=True).stdout.strip()
    assert out == f"cbindgen {PINNED}", out
    install = (REPO / "scripts" / "install-deps.sh").read_text()
    assert f"CBINDGEN_VERSION={PINNED}" in install


def test_header_is_up_to_date(workdir):
    fresh = workdir / "teleskill.h"
    subprocess.run(["cbindgen", "--config", "cbindgen.toml", "--crate", "teleskill-ffi", "--output", str(fresh), "."],
                   cwd=REPO / "rust" / "teleskill-ffi", check=True, capture_output=True)
    assert fresh.read_text() == HEADER.read_text(), "include/teleskill/teleskill.h is stale: regenerate it with cbindgen"


def test_version_macros_match_cargo():
    version = tomllib.loads((REPO / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    major, minor, patch = version.split(".")
    text = HEADER.read_text()
    macros = dict(re.findall(r"#define TELESKILL_VERSION_(MAJOR|MINOR|PATCH|STRING) (\S+)", text))
    assert macros == {"MAJOR": major, "MINOR": minor, "PATCH": patch, "STRING": f'"{version}"'}
    cmake = (REPO / "CMakeLists.txt").read_text()
    assert f"project(teleskill VERSION {version}" in cmake
