"""CMake never drops a peer test quietly: with TELESKILL_REQUIRE_PEERS (on in CI and in
scripts/test-cmake.sh) a missing KDL/Panda URDF or OpenCV is a configure error naming it;
with it OFF the configure succeeds and warns."""
import os
import subprocess

import pytest

from conftest import REPO


def configure(tmp_path, *defs, ci=None):
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci is not None:
        env["CI"] = ci
    return subprocess.run(["cmake", "-S", str(REPO), "-B", str(tmp_path / "b"), *defs],
                          capture_output=True, text=True, env=env)


MISSING_KDL = "-DTELESKILL_PANDA_URDF=" + "no-such-dir/panda.urdf"
MISSING_OPENCV = "-DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON"


@pytest.mark.parametrize("missing,word", [(MISSING_KDL, "KDL"), (MISSING_OPENCV, "OpenCV")])
def test_missing_peer_is_fatal_when_required(tmp_path, missing, word):
    other = MISSING_OPENCV if missing == MISSING_KDL else MISSING_KDL
    # the option given explicitly, and implied by CI=true
    for defs, ci in [(["-DTELESKILL_REQUIRE_PEERS=ON"], None), ([], "true")]:
        proc = configure(tmp_path, missing, *defs, ci=ci)
        assert proc.returncode != 0, proc.stdout
        assert "CMake Error" in proc.stderr and word in proc.stderr and "TELESKILL_REQUIRE_PEERS" in proc.stderr, proc.stderr
        (tmp_path / "b" / "CMakeCache.txt").unlink(missing_ok=True)
    proc = configure(tmp_path, missing, other, "-DTELESKILL_REQUIRE_PEERS=OFF")
    assert proc.returncode == 0, proc.stderr
    assert "CMake Warning" in proc.stderr and word in proc.stderr, proc.stderr
