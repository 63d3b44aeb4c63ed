"""teleskill.OperatorGate (tsk_operator_gate, the controller side of the console's commands) and
RobotLoop.set_stiffness from Python: the ramp follows the configured rate (computed here from
the documented rule k(t) = target + sign * max(0, |k0 - target| - rate * t)), refusals carry the
reason and change nothing, custom bounds are honoured; RobotLoop.set_stiffness checks its input."""
import math

import pytest

import teleskill


def test_ramp_follows_the_configured_rate():
    g = teleskill.OperatorGate(stiffness=(2000.0, 2000.0, 2000.0), bounds={"stiffness": (500.0, 2500.0), "stiffness_rate": 1000.0})
    assert g.apply(1, "stiffness", 2500.0, now=0.0) == "set_point"
    for k in range(1, 700):
        g.ramp(1e-3)
        want = 2500.0 - max(0.0, 500.0 - 1000.0 * k * 1e-3)
        assert g.state()["stiffness"][0] == pytest.approx(want, abs=1e-9), k
    assert g.state()["stiffness"] == [2500.0] * 3


def test_refusals_carry_the_reason_and_change_nothing():
    g = teleskill.OperatorGate(force_scale=0.2, bounds={"force_scale": (0.1, 0.8), "min_interval": 0.1})
    assert g.apply(3, "record", 1.0, now=-5.0) == "record_start"
    cases = [(4, "force_scale", 0.9, 0.0, "outside"), (5, "force_scale", math.nan, 1.0, "not finite"), (6, "mode", 5, 2.0, "mode"), (3, "stiffness", 1000.0, 3.0, "not newer")]
    for seq, kind, value, now, why in cases:
        with pytest.raises(teleskill.TeleskillError) as e:
            g.apply(seq, kind, value, now=now)
        assert e.value.status == teleskill.lib.TSK_ERR_OPERATOR_REFUSED and why in str(e.value), (kind, value, str(e.value))
        s = g.state()
        assert s["force_scale"] == 0.2 and s["stiffness_target"] == [2000.0] * 3 and not s["last_accepted"]
    assert g.apply(10, "force_scale", 0.8, now=10.0) == "set_point"
    with pytest.raises(teleskill.TeleskillError, match="rate limited"):
        g.apply(11, "mode", "teleoperation", now=10.05)
    assert g.apply(12, "mode", "teleoperation", now=10.2) == "mode" and g.state()["mode"] == "teleoperation"
    assert g.apply(13, "stop", now=10.21) == "stop" and g.state()["stopped"]
    with pytest.raises(ValueError):
        teleskill.OperatorGate(bounds={"speed": 1})
    with pytest.raises(teleskill.TeleskillError):
        teleskill.OperatorGate(bounds={"stiffness": (3000.0, 100.0)})


def test_set_stiffness_is_checked():
    """(The physical effect — no pull without translational stiffness — is checked in C on the
    built-in simulator, tests/c/test_abi_operator.c.)"""
    core = teleskill.RobotLoop(teleskill.Model.panda())
    with pytest.raises(teleskill.TeleskillError):
        core.set_stiffness([math.nan, 1, 1, 1, 1, 1])
    with pytest.raises(teleskill.TeleskillError):
        core.set_stiffness([-1, 1, 1, 1, 1, 1])
    with pytest.raises(ValueError):
        core.set_stiffness([1, 2, 3])
    core.set_stiffness([1500, 1500, 1500, 150, 150, 150])
