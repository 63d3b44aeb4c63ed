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


def exported_functions() -> list[str]:
    """Every function the header declares (tsk_…(…) at the start of a declaration)."""
    text = re.sub(r"/\*.*?\*/", "", HEADER.read_text(), flags=re.S)
    return sorted(set(re.findall(r"^\S[^\n(]*?\b(tsk_\w+)\(", text, flags=re.M)))


def test_every_export_is_called_by_the_c_contract_tests():
    """Issue 6: a C test calls every exported function (with bad inputs); a new export without
    a C test fails here."""
    sources = "\n".join(p.read_text() for p in sorted((REPO / "tests" / "c").glob("test_abi*.c")))
    names = exported_functions()
    assert len(names) > 60
    missing = [n for n in names if not re.search(rf"\b{n}\(", sources)]
    assert not missing, f"exports no C test calls: {missing}"


def test_every_export_is_reachable_from_python():
    """The Python package calls every export except the few C-only conveniences listed here."""
    c_only = {
        "tsk_last_error_message",  # read by the package's error path (_core._check)
    }
    sources = "\n".join(p.read_text() for p in sorted((REPO / "python" / "teleskill").glob("*.py")))
    missing = [n for n in exported_functions() if n not in c_only and not re.search(rf"\blib\.{n}\b", sources)]
    assert not missing, f"exports the Python bindings do not reach: {missing}"
