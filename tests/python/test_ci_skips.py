"""The conftest rule "in CI a skip is a failure", checked by running pytest on small files that
skip in each way a peer test can (inside a test, skipif, module-level importorskip)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

CASES = {
    "in_test": "import pytest\n\ndef test_x():\n    pytest.skip('tool missing')\n",
    "skipif": "import pytest\n\n@pytest.mark.skipif(True, reason='tool missing')\ndef test_x():\n    pass\n",
    "module": "import pytest\n\npytest.importorskip('no_such_module_teleskill_ci')\n\ndef test_x():\n    pass\n",
}


def run_pytest(tmp_path: Path, source: str, ci: str):
    (tmp_path / "conftest.py").write_text((HERE / "conftest.py").read_text())
    (tmp_path / "test_case.py").write_text(source)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                          capture_output=True, text=True, env=env, cwd=tmp_path)


@pytest.mark.parametrize("kind", sorted(CASES))
def test_skip_fails_in_ci(kind, tmp_path):
    proc = run_pytest(tmp_path, CASES[kind], "true")
    assert proc.returncode in (1, 2), proc.stdout  # 1 = a test failed, 2 = a module failed to collect
    assert "a skip in CI is a failure" in proc.stdout, proc.stdout
    assert ("tool missing" in proc.stdout) or ("no_such_module_teleskill_ci" in proc.stdout), proc.stdout


@pytest.mark.parametrize("kind", sorted(CASES))
def test_skip_stays_skip_outside_ci(kind, tmp_path):
    proc = run_pytest(tmp_path, CASES[kind], None)
    assert proc.returncode in (0, 5), proc.stdout  # 5 = nothing left to run (module skipped)
    assert "1 skipped" in proc.stdout, proc.stdout
