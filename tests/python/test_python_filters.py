"""teleskill.filters (cffi over the C ABI) against peers on identical data: scipy.signal
(butter/lfilter/lfilter_zi/sosfilt, savgol_filter/savgol_coeffs), filterpy's Kalman filter,
OpenCV (moments, contourArea, getPerspectiveTransform) and numpy (least squares, statistics,
wrench transforms); closed forms for the reference filters. Bad input raises TeleskillError."""
import math
from fractions import Fraction

import numpy as np
import pytest

import teleskill  # noqa: E402  (a missing binding is an error, never a skip)
from teleskill import TeleskillError, lib  # noqa: E402

signal = pytest.importorskip("scipy.signal")
cv2 = pytest.importorskip("cv2")
filterpy_kalman = pytest.importorskip("filterpy.kalman")

TOL = 1e-9


def noisy(rng, n, channels):
    t = np.arange(n)
    return np.stack([np.sin(0.01 * (c + 1) * t) + 0.3 * rng.normal(size=n) for c in range(channels)], axis=1)


def rel_err(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(1.0, np.max(np.abs(b)))


def rotation(a, b, c):
    """Rz(c)·Ry(b)·Rx(a)."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rz @ ry @ rx


def pose(r, p=(0.0, 0.0, 0.0)):
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = r, p
    return t


def random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


# ---------------------------------------------------------------- Butterworth, biquad, moving average

@pytest.mark.parametrize("fs,fc,channels", [(1000.0, 30.0, 6), (1000.0, 200.0, 3), (200.0, 4.0, 8), (500.0, 1.0, 1)])
def test_butterworth_matches_scipy(fs, fc, channels):
    rng = np.random.default_rng(int(fc * 10) + channels)
    x = noisy(rng, 2000, channels)
    b, a = signal.butter(2, fc / (fs / 2))
    f = teleskill.Biquad.butterworth(1 / fs, fc, channels=channels)
    fb, fa = f.coefficients
    assert np.max(np.abs(fb - b)) < 1e-14 and np.max(np.abs(fa - a)) < 1e-14
    out = f.filter(x)
    assert rel_err(out, signal.lfilter(b, a, x, axis=0)) <= TOL
    # The same design as second-order sections.
    sos = signal.butter(2, fc / (fs / 2), output="sos")
    assert rel_err(out, signal.sosfilt(sos, x, axis=0)) <= TOL
    # First-sample start: scipy's steady-state initial conditions.
    g = teleskill.Biquad.butterworth(1 / fs, fc, channels=channels, init="first_sample")
    zi = signal.lfilter_zi(b, a)
    ref = np.stack([signal.lfilter(b, a, x[:, c], zi=zi * x[0, c])[0] for c in range(channels)], axis=1)
    assert rel_err(g.filter(x), ref) <= TOL
    # reset() restarts the zero-state response.
    f.reset()
    assert rel_err(f.filter(x[:100]), signal.lfilter(b, a, x[:100], axis=0)) <= TOL


def test_biquad_from_scipy_coefficients():
    rng = np.random.default_rng(3)
    x = noisy(rng, 1500, 2)
    for b, a in [signal.butter(2, 0.2, "high"), signal.iirpeak(0.1, 5.0), signal.butter(1, 0.3)]:
        b3, a3 = np.zeros(3), np.zeros(3)
        b3[: len(b)], a3[: len(a)] = b, a
        f = teleskill.Biquad(b3, a3, channels=2)
        assert rel_err(f.filter(x), signal.lfilter(b, a, x, axis=0)) <= TOL


def test_biquad_errors():
    with pytest.raises(TeleskillError) as e:
        teleskill.Biquad.butterworth(1e-3, 500.0)
    assert e.value.status == lib.TSK_ERR_FILTER_CONFIG and "Nyquist" in str(e.value)
    with pytest.raises(TeleskillError) as e:
        teleskill.Biquad.butterworth(1e-3, 50.0, channels=teleskill.FILTER_MAX_CHANNELS + 1)
    assert e.value.status == lib.TSK_ERR_FILTER_CONFIG
    with pytest.raises(TeleskillError) as e:
        teleskill.Biquad([1, 0, 0], [2, 0, 0])
    assert e.value.status == lib.TSK_ERR_FILTER_CONFIG
    with pytest.raises(TeleskillError):
        teleskill.Biquad.butterworth(1e-3, 50.0, init="warm")
    f = teleskill.Biquad.butterworth(1e-3, 50.0, channels=2)
    y = f.step([1.0, 2.0])
    with pytest.raises(TeleskillError) as e:
        f.step([np.nan, 0.0])
    assert e.value.status == lib.TSK_ERR_NON_FINITE
    with pytest.raises(TeleskillError) as e:
        f.step([1.0, 2.0, 3.0])
    assert e.value.status == lib.TSK_ERR_SIZE_MISMATCH
    # The rejected sample left the state alone: the next output continues the zero-state response.
    b, a = signal.butter(2, 0.1)
    assert np.allclose(f.step([1.0, 2.0]), signal.lfilter(b, a, [[1.0, 2.0], [1.0, 2.0]], axis=0)[1], atol=1e-15)
    assert np.allclose(y, b[0] * np.array([1.0, 2.0]))


@pytest.mark.parametrize("window", [1, 5, 64])
def test_moving_average_matches_numpy(window):
    rng = np.random.default_rng(window)
    x = noisy(rng, 700, 7) * 10 + 50
    f = teleskill.MovingAverage(window, channels=7)
    out = f.filter(x)
    ref = np.stack([x[max(0, k - window + 1): k + 1].mean(axis=0) for k in range(len(x))])
    assert rel_err(out, ref) <= 1e-12
    f.reset()
    assert np.allclose(f.step(x[5]), x[5], rtol=0, atol=1e-12)
    with pytest.raises(TeleskillError):
        teleskill.MovingAverage(0)
    with pytest.raises(TeleskillError):
        f.step(np.full(7, np.inf))


def test_franka_lowpass_matches_libfranka():
    # libfranka test/lowpass_filter_tests.cpp "DoesFilter": one step from 0 towards 1.
    for fc, expect in [(100.0, 0.3859), (500.0, 0.7585), (900.0, 0.8497)]:
        f = teleskill.FrankaLowPass(1e-3, fc)
        f.step(np.zeros(6))
        assert np.allclose(f.step(np.ones(6)), expect, atol=1e-4)
    rng = np.random.default_rng(9)
    x = noisy(rng, 500, 6)
    gain = 1e-3 / (1e-3 + 1 / (2 * np.pi * 50.0))
    ref = np.empty_like(x)
    ref[0] = x[0]
    for k in range(1, len(x)):
        ref[k] = gain * x[k] + (1 - gain) * ref[k - 1]
    f = teleskill.FrankaLowPass(1e-3, 50.0)
    assert rel_err(f.filter(x), ref) <= 1e-12
    with pytest.raises(TeleskillError) as e:
        f.step([np.nan, 0, 0, 0, 0, 0])
    assert e.value.status == lib.TSK_ERR_NON_FINITE
    with pytest.raises(TeleskillError) as e:
        teleskill.FrankaLowPass(1e-3, 2000.0)
    assert e.value.status == lib.TSK_ERR_FILTER_CONFIG


def test_emg_chain_matches_scipy():
    rng = np.random.default_rng(8)
    fs, n = 200.0, 800
    raw = 2 * rng.normal(size=(n, 8))
    raw[: n // 2, :4] += 60 * rng.normal(size=(n // 2, 4))
    raw[n // 2:] += 45 * rng.normal(size=(n - n // 2, 8))
    rest, mvc = np.full(8, 1.6), np.array([50.0, 48, 52, 47, 40, 42, 39, 41])
    ag = [True] * 4 + [False] * 4
    emg = teleskill.Emg(rest, mvc, ag, [not a for a in ag], sample_time=1 / fs, envelope_cutoff_hz=4.0, min_scale=0.25)
    outs = [emg.step(r) for r in raw]
    b, a = signal.butter(2, 4.0 / (fs / 2))
    env = signal.lfilter(b, a, np.abs(raw), axis=0)
    norm = np.clip((env - rest) / (mvc - rest), 0, 1)
    cc = np.minimum(norm[:, :4].mean(axis=1), norm[:, 4:].mean(axis=1))
    scale = 0.25 + 0.75 * np.clip((cc - 0.1) / 0.5, 0, 1)
    assert rel_err([o.envelope for o in outs], env) <= TOL
    assert np.max(np.abs(np.array([o.normalised for o in outs]) - norm)) <= TOL
    assert np.max(np.abs(np.array([o.cocontraction for o in outs]) - cc)) <= TOL
    assert np.max(np.abs(np.array([o.stiffness_scale for o in outs]) - scale)) <= TOL
    assert outs[n // 2 - 1].stiffness_scale < 0.3 and outs[-1].stiffness_scale > 0.6
    with pytest.raises(TeleskillError) as e:
        emg.step([np.nan] + [0.0] * 7)
    assert e.value.status == lib.TSK_ERR_NON_FINITE
    with pytest.raises(TeleskillError):
        teleskill.Emg(mvc, rest, ag, [not a for a in ag])  # MVC below rest
    with pytest.raises(TeleskillError):
        teleskill.Emg(rest, mvc, ag[:7], ag)


# ---------------------------------------------------------------- Savitzky–Golay and reference filters

@pytest.mark.parametrize("window,order,deriv", [(11, 3, 0), (21, 2, 0), (7, 4, 0), (15, 3, 1), (9, 2, 2), (31, 5, 0)])
def test_savgol_matches_scipy(window, order, deriv):
    rng = np.random.default_rng(window * 10 + order)
    x = noisy(rng, 300, 3) * 3.0
    delta = 0.01
    out = teleskill.savgol_filter(x, window, order, deriv=deriv, delta=delta, axis=0)
    ref = signal.savgol_filter(x, window, order, deriv=deriv, delta=delta, axis=0, mode="interp")
    assert rel_err(out, ref) <= TOL
    for pos in [None, 0, window // 3, window - 1]:
        w = teleskill.savgol_weights(window, order, deriv, delta, pos)
        exact = exact_savgol_weights(window, order, deriv, delta, (window - 1) // 2 if pos is None else pos)
        assert np.max(np.abs(w - exact)) <= 1e-13 * max(1.0, np.max(np.abs(exact)))
        # scipy fits unscaled abscissae, so its off-centre weights lose digits for wide windows.
        assert rel_err(w, signal.savgol_coeffs(window, order, deriv=deriv, delta=delta, pos=pos, use="dot")) <= 1e-8


def exact_savgol_weights(window, order, deriv, delta, pos):
    """Least-squares polynomial weights in exact rational arithmetic: with x_j = j − pos, row
    `deriv` of (AᵀA)⁻¹Aᵀ times deriv!/delta^deriv."""
    a = [[Fraction(j - pos) ** k for k in range(order + 1)] for j in range(window)]
    n = order + 1
    # Gauss–Jordan on [AᵀA | Aᵀ].
    m = [[sum(a[j][r] * a[j][c] for j in range(window)) for c in range(n)] + [a[j][r] for j in range(window)] for r in range(n)]
    for col in range(n):
        piv = next(r for r in range(col, n) if m[r][col] != 0)
        m[col], m[piv] = m[piv], m[col]
        inv = 1 / m[col][col]
        m[col] = [v * inv for v in m[col]]
        for r in range(n):
            if r != col and m[r][col] != 0:
                f = m[r][col]
                m[r] = [v - f * u for v, u in zip(m[r], m[col])]
    return np.array([float(v) for v in m[deriv][n:]]) * math.factorial(deriv) / delta ** deriv


def test_savgol_errors():
    x = np.arange(5.0)
    for args in [(7, 2), (4, 2), (5, 5)]:
        with pytest.raises(TeleskillError):
            teleskill.savgol_filter(x, *args)
    with pytest.raises(TeleskillError) as e:
        teleskill.savgol_filter([0.0, np.nan, 1.0, 2.0, 3.0], 5, 2)
    assert e.value.status == lib.TSK_ERR_NON_FINITE
    with pytest.raises(TeleskillError):
        teleskill.savgol_weights(5, 2, delta=0.0)


def test_critically_damped_closed_form_and_limits():
    w, dt = 25.0, 1e-3
    r = np.array([0.3, -0.2, 0.05])
    f = teleskill.CriticallyDamped(dt, w, np.zeros(3))
    for k in range(1, 400):
        p, v = f.step(r)
        t = k * dt
        assert np.max(np.abs(p - r * (1 - (1 + w * t) * np.exp(-w * t)))) < 1e-12
        assert np.max(np.abs(v - r * w * w * t * np.exp(-w * t))) < 1e-10
    g = teleskill.CriticallyDamped(dt, w, np.zeros(2), max_velocity=0.4, max_acceleration=3.0)
    v_prev = np.zeros(2)
    for _ in range(6000):
        p, v = g.step([1.0, -1.0])
        assert np.all(np.abs(v) <= 0.4 + 1e-12) and np.all(np.abs(v - v_prev) / dt <= 3.0 + 1e-9)
        v_prev = v
    assert np.allclose(p, [1.0, -1.0], atol=1e-3)
    g.reset([5.0, 5.0])
    assert np.array_equal(g.step([5.0, 5.0])[0], [5.0, 5.0])
    with pytest.raises(TeleskillError):
        teleskill.CriticallyDamped(dt, 0.0, np.zeros(2))
    with pytest.raises(TeleskillError):
        g.step([np.nan, 0.0])


def test_jerk_limited_follows_triple_pole_and_limits():
    w, dt = 10.0, 1e-3
    f = teleskill.JerkLimited(dt, w, [0.0], max_jerk=1e9)
    worst = 0.0
    for k in range(1, 3001):
        p, _, _ = f.step([1.0])
        wt = w * k * dt
        worst = max(worst, abs(p[0] - (1 - np.exp(-wt) * (1 + wt + wt * wt / 2))))
    assert worst < 2e-3 and abs(p[0] - 1.0) < 1e-4
    g = teleskill.JerkLimited(dt, 10.0, np.zeros(7), max_jerk=20.0, max_velocity=0.4, max_acceleration=1.5)
    target = np.linspace(-0.5, 0.6, 7)
    a_prev = np.zeros(7)
    peak_v = 0.0
    for _ in range(8000):
        p, v, a = g.step(target)
        assert np.all(np.abs(a - a_prev) / dt <= 20.0 * (1 + 1e-12)) and np.all(np.abs(a) <= 1.5 + 1e-12)
        peak_v = max(peak_v, np.max(np.abs(v)))
        a_prev = a
    assert peak_v > 0.36 and np.allclose(p, target, atol=1e-3)
    with pytest.raises(TeleskillError) as e:
        teleskill.JerkLimited(dt, 10.0, np.zeros(2), max_jerk=np.inf)
    assert e.value.status == lib.TSK_ERR_NON_FINITE


# ---------------------------------------------------------------- Kalman filters

def filterpy_peer(F, Q, R, P0, zs):
    kf = filterpy_kalman.KalmanFilter(dim_x=F.shape[0], dim_z=6)
    kf.F, kf.Q, kf.R = F, Q, R
    kf.H = np.hstack([np.eye(6), np.zeros((6, F.shape[0] - 6))])
    kf.x = np.zeros((F.shape[0], 1))
    kf.P = P0.copy()
    xs, ps, d2 = [], [], []
    for z in zs:
        kf.predict()
        kf.update(z.reshape(-1, 1))
        xs.append(kf.x.ravel().copy())
        ps.append(kf.P.copy())
        d2.append(kf.mahalanobis ** 2)
    return np.array(xs), np.array(ps), np.array(d2)


@pytest.mark.parametrize("model", ["constant", "constant_rate"])
def test_ft_kalman_matches_filterpy(model):
    rng = np.random.default_rng(7)
    dt, n = 1e-3, 800
    t = np.arange(n) * dt
    truth = np.stack([3 * np.sin(2 * np.pi * (0.5 + i) * t) + i for i in range(6)], axis=1)
    zs = truth + rng.normal(0, 0.2, truth.shape)
    q = np.array([5.0, 4.0, 3.0, 0.2, 0.3, 0.1])
    r = np.array([0.04, 0.05, 0.03, 0.004, 0.005, 0.003])
    f = teleskill.FtFilter.with_config(sample_time=dt, model=model, process_noise=q, measurement_noise=r, initial_variance=2.0)
    if model == "constant":
        F, Q = np.eye(6), np.diag(q) * dt
    else:
        F = np.block([[np.eye(6), dt * np.eye(6)], [np.zeros((6, 6)), np.eye(6)]])
        Q = np.block([[np.diag(q) * dt ** 3 / 3, np.diag(q) * dt ** 2 / 2], [np.diag(q) * dt ** 2 / 2, np.diag(q) * dt]])
    xs, ps, d2 = filterpy_peer(F, Q, np.diag(r), 2.0 * np.eye(F.shape[0]), zs)
    est = np.array([f.step(z)[0] for z in zs])
    assert rel_err(est, xs[:, :6]) <= TOL
    assert np.max(np.abs(f.covariance() - ps[-1][:6, :6])) <= 1e-12
    d = f.diagnostics()
    assert d["updated"] == n and d["state_size"] == F.shape[0]
    assert abs(d["last_mahalanobis_sq"] - d2[-1]) <= 1e-9 * max(1.0, d2[-1])
    if model == "constant_rate":
        assert rel_err(f.rate(), xs[-1, 6:]) <= TOL
    else:
        with pytest.raises(TeleskillError) as e:
            f.rate()
        assert e.value.status == lib.TSK_ERR_INVALID_PARAMETER


def test_ft_kalman_gate_and_errors():
    f = teleskill.FtFilter.with_config(gate=teleskill.FT_GATE_CHI2_999)
    for _ in range(200):
        f.step(np.ones(6))
    assert f.step(np.full(6, np.nan))[1] == 1
    assert f.step(np.array([1, 1, 80, 1, 1, 1.0]))[1] == 2
    d = f.diagnostics()
    assert (d["updated"], d["rejected_non_finite"], d["rejected_outlier"]) == (200, 1, 1)
    assert d["last_mahalanobis_sq"] > teleskill.FT_GATE_CHI2_999
    for kw, status in [({"model": "cubic"}, lib.TSK_ERR_INVALID_PARAMETER), ({"measurement_noise": 0.0}, lib.TSK_ERR_FILTER_CONFIG),
                       ({"sample_time": -1.0}, lib.TSK_ERR_FILTER_CONFIG), ({"process_noise": np.nan}, lib.TSK_ERR_NON_FINITE)]:
        with pytest.raises(TeleskillError) as e:
            teleskill.FtFilter.with_config(**kw)
        assert e.value.status == status, kw


# ---------------------------------------------------------------- wrench pipeline, O_F_ext_hat_K, tool identification

def wrench_transform(r, p):
    x = np.zeros((6, 6))
    px = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    x[:3, :3] = x[3:, 3:] = r
    x[3:, :3] = px @ r
    return x


def sensor_reading(o_r_s, mass, com_s, bias, contact_s=np.zeros(3), g=np.array([0.0, 0.0, -9.81])):
    f = o_r_s.T @ g * mass
    return np.concatenate([f + contact_s, np.cross(com_s, f)]) + bias


def test_wrench_pipeline_frames_against_numpy_and_filterpy():
    rng = np.random.default_rng(11)
    f_t_s = pose(rotation(0, 0, 0.3), [0, 0, 0.02])
    f_t_ee = pose(rotation(0, 0, -np.pi / 4), [0, 0, 0.1034])
    mass, com_f = 0.7, np.array([0.01, -0.005, 0.06])
    com_s = f_t_s[:3, :3].T @ (com_f - f_t_s[:3, 3])
    bias = np.array([3.1, -2.4, 5.7, 0.12, -0.08, 0.05])
    r = np.array([0.01, 0.01, 0.01, 1e-4, 1e-4, 1e-4])
    q = 10 * r
    pipe = teleskill.WrenchPipeline(f_t_s, f_t_ee, mass, com_f, kalman={"measurement_noise": r, "process_noise": q})
    o_r_s = lambda o_r_ee: o_r_ee @ f_t_ee[:3, :3].T @ f_t_s[:3, :3]  # noqa: E731
    tare_pose = pose(rotation(0.6, -0.4, 1.1), [0.4, 0, 0.5])
    pipe.tare(sensor_reading(o_r_s(tare_pose[:3, :3]), mass, com_s, bias), tare_pose)
    assert np.allclose(pipe.bias, bias, atol=1e-12)
    # A contact moving over the surface, the robot changing pose; numpy computes the compensated
    # sensor-frame wrench, filterpy filters it, numpy transforms the result into EE and base.
    n = 600
    poses = [pose(rotation(np.pi + 0.2 * np.sin(0.01 * k), 0.1, 0.3 + 0.002 * k), [0.5, 0.1, 0.2]) for k in range(n)]
    contacts_s, outs = [], []
    for k, t in enumerate(poses):
        c_base = np.array([0.5 * np.sin(0.02 * k), 0.0, -10.0]) + rng.normal(0, 0.1, 3)
        c_s = o_r_s(t[:3, :3]).T @ c_base
        contacts_s.append(np.concatenate([c_s, np.zeros(3)]))
        outs.append(pipe.step(sensor_reading(o_r_s(t[:3, :3]), mass, com_s, bias, c_s), t))
    xs, ps, _ = filterpy_peer(np.eye(6), np.diag(q) * 1e-3, np.diag(r), np.eye(6), np.array(contacts_s))
    ee_r_s = f_t_ee[:3, :3].T @ f_t_s[:3, :3]
    ee_p_s = f_t_ee[:3, :3].T @ (f_t_s[:3, 3] - f_t_ee[:3, 3])
    ee_x_s = wrench_transform(ee_r_s, ee_p_s)
    for k in [0, 17, n // 2, n - 1]:
        o = outs[k]
        o_x_ee = wrench_transform(poses[k][:3, :3], np.zeros(3))
        assert o.sample_status == 0
        assert rel_err(o.in_sensor, xs[k]) <= TOL
        assert rel_err(o.in_ee, ee_x_s @ xs[k]) <= TOL
        assert rel_err(o.in_base, o_x_ee @ ee_x_s @ xs[k]) <= TOL
        assert np.max(np.abs(o.cov_sensor - ps[k])) <= 1e-12
        assert np.max(np.abs(o.cov_base - o_x_ee @ ee_x_s @ ps[k] @ ee_x_s.T @ o_x_ee.T)) <= 1e-12
    assert pipe.diagnostics()["updated"] == n
    # Bad input: a row-major pose with a translation, NaN, a non-rotation.
    with pytest.raises(TeleskillError) as e:
        pipe.step(np.zeros(6), poses[0].T)
    assert e.value.status == lib.TSK_ERR_NOT_A_TRANSFORM
    with pytest.raises(TeleskillError) as e:
        pipe.tare(np.full(6, np.nan), poses[0])
    assert e.value.status == lib.TSK_ERR_NON_FINITE
    est = pipe.step(np.full(6, np.nan), poses[-1])
    assert est.sample_status == 1 and np.allclose(est.in_base, outs[-1].in_base, rtol=0, atol=1e-12)
    with pytest.raises(TeleskillError) as e:
        teleskill.WrenchPipeline(flange_t_ee=2 * np.eye(4))
    assert e.value.status == lib.TSK_ERR_NOT_A_TRANSFORM
    with pytest.raises(TeleskillError) as e:
        teleskill.WrenchPipeline(tool_mass=-1.0)
    assert e.value.status == lib.TSK_ERR_FILTER_CONFIG
    with pytest.raises(TeleskillError):
        pipe.bias = [0, 0, 0, 0, 0]


def test_constant_rate_pipeline_tracks_a_ramp():
    pipe = teleskill.WrenchPipeline(kalman={"model": "constant_rate", "process_noise": 50.0, "measurement_noise": 0.01})
    t = pose(rotation(np.pi, 0, 0))
    for k in range(1, 2001):
        out = pipe.step(np.array([0, 0, 5.0 * k * 1e-3, 0, 0, 0]), t)  # sensor z points down: base −z
    assert abs(out.in_base[2] + 10.0) < 1e-3
    assert pipe.diagnostics()["state_size"] == 12


def test_franka_front_end_removes_the_offset():
    f = teleskill.FrankaWrenchFilter()
    offset = np.array([1.2, -0.7, 2.5, 0.1, 0.0, -0.2])
    contact = np.array([0, 0, -10.0, 0, 0, 0])
    f.tare(offset)
    t = pose(rotation(np.pi, 0, 0), [0.4, 0, 0.3])
    for _ in range(2000):
        out = f.step(offset + contact, t)
    assert np.allclose(out.in_base, contact, atol=1e-3) and abs(out.in_ee[2] - 10.0) < 1e-3
    assert np.array_equal(out.in_sensor, out.in_ee)
    with pytest.raises(TeleskillError):
        f.tare([np.nan] * 6)
    with pytest.raises(TeleskillError) as e:
        f.step(offset, 2 * np.eye(4))
    assert e.value.status == lib.TSK_ERR_NOT_A_TRANSFORM


def numpy_two_stage(raw, o_r_s, g):
    """The two-stage linear least squares of the tool identification, written with numpy."""
    gs = [r.T @ g for r in o_r_s]
    a = np.vstack([np.hstack([gi.reshape(3, 1), np.eye(3)]) for gi in gs])
    theta = np.linalg.lstsq(a, raw[:, :3].ravel(), rcond=None)[0]
    m = theta[0]
    skew = lambda v: np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])  # noqa: E731
    a2 = np.vstack([np.hstack([-skew(m * gi), np.eye(3)]) for gi in gs])
    phi = np.linalg.lstsq(a2, raw[:, 3:].ravel(), rcond=None)[0]
    return m, theta[1:], phi[:3], phi[3:]


def test_identify_tool_matches_numpy_least_squares():
    rng = np.random.default_rng(5)
    f_t_s = pose(rotation(0.1, 0, 0.3), [0.0, 0.01, 0.02])
    f_t_ee = pose(rotation(0, 0, -np.pi / 4), [0, 0, 0.1034])
    mass, com_s = 0.9, np.array([0.012, -0.004, 0.055])
    bias = np.array([-1.5, 0.8, 4.2, 0.03, -0.06, 0.02])
    poses = np.array([pose(random_rotation(rng), rng.normal(0, 0.2, 3)) for _ in range(15)])
    o_r_s = [t[:3, :3] @ f_t_ee[:3, :3].T @ f_t_s[:3, :3] for t in poses]
    raw = np.array([sensor_reading(r, mass, com_s, bias) + rng.normal(0, 0.02, 6) for r in o_r_s])
    id_ = teleskill.identify_tool(raw, poses, f_t_s, f_t_ee)
    m, b_f, c, b_t = numpy_two_stage(raw, o_r_s, np.array([0, 0, -9.81]))
    assert abs(id_["mass"] - m) < 1e-9 and np.allclose(id_["com_in_sensor"], c, atol=1e-9)
    assert np.allclose(id_["bias"], np.concatenate([b_f, b_t]), atol=1e-9)
    assert np.allclose(id_["com_in_flange"], f_t_s[:3, :3] @ c + f_t_s[:3, 3], atol=1e-12)
    assert abs(m - mass) < 0.01 and 0.005 < id_["rms_force_residual"] < 0.05
    with pytest.raises(TeleskillError) as e:
        teleskill.identify_tool(raw[:2], poses[:2])
    assert e.value.status == lib.TSK_ERR_DEGENERATE
    with pytest.raises(TeleskillError) as e:
        teleskill.identify_tool(raw[:4], np.repeat(poses[:1], 4, axis=0))
    assert e.value.status == lib.TSK_ERR_DEGENERATE
    with pytest.raises(TeleskillError):
        teleskill.identify_tool(raw, poses[:-1])


# ---------------------------------------------------------------- perception geometry and metrics

def test_contour_properties_match_opencv():
    rng = np.random.default_rng(21)
    for _ in range(5):
        pts = rng.integers(0, 400, size=(30, 2)).astype(np.int32)
        hull = cv2.convexHull(pts).reshape(-1, 2)
        p = teleskill.contour_properties(hull)
        m = cv2.moments(hull.reshape(-1, 1, 2))
        for k in ["m00", "m10", "m01", "m20", "m11", "m02", "mu20", "mu11", "mu02"]:
            assert abs(getattr(p, k) - m[k]) <= 1e-9 * max(1.0, abs(m[k])), k
        assert abs(p.area - cv2.contourArea(hull)) <= 1e-9 * p.area
        assert np.allclose(p.centroid, [m["m10"] / m["m00"], m["m01"] / m["m00"]], rtol=1e-12)
        assert abs(p.orientation - 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])) < 1e-12
    with pytest.raises(TeleskillError) as e:
        teleskill.contour_properties([[0, 0], [1, 1], [2, 2]])
    assert e.value.status == lib.TSK_ERR_DEGENERATE
    with pytest.raises(TeleskillError):
        teleskill.contour_properties([[0, 0, 0], [1, 1, 1], [2, 2, 2]])


def test_mask_properties_match_opencv():
    img = np.zeros((240, 320), np.uint8)
    cv2.ellipse(img, (150, 110), (80, 35), 25.0, 0, 360, 255, -1)
    p = teleskill.mask_properties(img)
    m = cv2.moments(img, binaryImage=True)
    for k in ["m00", "m10", "m01", "m20", "m11", "m02", "mu20", "mu11", "mu02"]:
        assert abs(getattr(p, k) - m[k]) <= 1e-9 * max(1.0, abs(m[k])), k
    assert abs(np.degrees(p.orientation) - 25.0) < 1.0
    assert p.major_axis > 2 * p.minor_axis
    with pytest.raises(TeleskillError) as e:
        teleskill.mask_properties(np.zeros((4, 4)))
    assert e.value.status == lib.TSK_ERR_DEGENERATE


def test_table_mapping_matches_opencv():
    markers = np.array([[102.0, 95.0], [88.0, 610.0], [640.0, 580.0], [600.0, 120.0]])
    tm = teleskill.TableMapping(markers)
    corners = np.array([[0, 0], [0, 500], [500, 500], [500, 0]], np.float64)
    h_cv = cv2.getPerspectiveTransform(markers.astype(np.float32), corners.astype(np.float32))
    # OpenCV solves in float32 inputs; compare with the float64 DLT at its precision.
    assert np.max(np.abs(tm.homography - h_cv / h_cv[2, 2]) / np.maximum(1e-3, np.abs(h_cv))) < 1e-4
    assert tm.metres_per_px == 0.125 / 500
    rng = np.random.default_rng(2)
    px = rng.uniform(100, 600, size=(50, 2))
    table = tm.to_table(px)
    hom = np.hstack([px, np.ones((50, 1))]) @ tm.homography.T
    assert np.allclose(table, hom[:, :2] / hom[:, 2:] * tm.metres_per_px, rtol=1e-12)
    cv_rect = cv2.perspectiveTransform(px.reshape(-1, 1, 2), tm.homography).reshape(-1, 2)
    assert np.allclose(table, cv_rect * tm.metres_per_px, rtol=1e-12)
    assert np.allclose(tm.to_table(markers), corners * 0.125 / 500, atol=1e-12)
    assert tm.to_table(markers[2]).shape == (2,)
    with pytest.raises(TeleskillError) as e:
        teleskill.TableMapping([[0, 0], [1, 1], [2, 2], [0, 1]])
    assert e.value.status == lib.TSK_ERR_DEGENERATE
    with pytest.raises(TeleskillError):
        tm.to_table([[np.nan, 1.0]])


def test_shape_metrics_against_numpy():
    n = 720
    t = 2 * np.pi * np.arange(n) / n
    xy = np.stack([10 + 51 * np.cos(t), -5 + 49 * np.sin(t)], axis=1)
    s = teleskill.shape_metrics(xy, [10, -5], 50)
    area = 0.5 * abs(np.dot(xy[:, 0], np.roll(xy[:, 1], -1)) - np.dot(xy[:, 1], np.roll(xy[:, 0], -1)))
    assert abs(s["area"] - area) < 1e-9 * area and abs(s["area_ratio"] - area / (np.pi * 2500)) < 1e-12
    assert abs(s["x_extent"] - np.ptp(xy[:, 0])) < 1e-12 and abs(s["x_error"] - abs(np.ptp(xy[:, 0]) - 100)) < 1e-12
    assert s["centre_offset"] < 1e-9 and np.allclose(s["centroid"], [10, -5], atol=1e-9)


def test_statistics_against_numpy():
    rng = np.random.default_rng(4)
    ratings = rng.integers(0, 22, 6).astype(float)
    weights = np.array([5, 1, 3, 2, 4, 0.0])
    assert abs(teleskill.tlx_raw(ratings) - ratings.mean()) < 1e-12
    assert abs(teleskill.tlx_weighted(ratings, weights) - ratings @ weights / 15) < 1e-12
    for bad_w in [[5, 5, 5, 0, 0, 1], [6, 5, 4, 0, 0, 0], [4.5, 4.5, 3, 3, 0, 0]]:
        with pytest.raises(TeleskillError) as e:
            teleskill.tlx_weighted(ratings, bad_w)
        assert e.value.status == lib.TSK_ERR_INVALID_PARAMETER
    with pytest.raises(TeleskillError):
        teleskill.tlx_raw([22, 0, 0, 0, 0, 0])
    with pytest.raises(TeleskillError):
        teleskill.tlx_raw([1, 2, 3])
    forces = rng.normal(10, 1.5, 500)
    fs = teleskill.force_statistics(forces, desired=10.0)
    assert abs(fs["mean"] - forces.mean()) < 1e-12 and abs(fs["variance"] - forces.var(ddof=1)) < 1e-12
    assert abs(fs["mean_abs_error"] - np.abs(forces - 10).mean()) < 1e-12 and fs["samples"] == 500
    assert np.isnan(teleskill.force_statistics(forces)["mean_abs_error"])
    with pytest.raises(TeleskillError) as e:
        teleskill.force_statistics([])
    assert e.value.status == lib.TSK_ERR_SIZE_MISMATCH
    with pytest.raises(TeleskillError):
        teleskill.force_statistics([1.0], desired=np.nan)
    h = rng.normal(3.0, 0.3, 200)
    ts = teleskill.thickness_statistics(h)
    assert abs(ts["variance"] - h.var(ddof=1)) < 1e-12 and abs(ts["std_dev"] - h.std(ddof=1)) < 1e-12
    assert ts["min"] == h.min() and ts["max"] == h.max()
    with pytest.raises(TeleskillError):
        teleskill.thickness_statistics([1.0])
    assert teleskill.ultrasound_centre_deviation(640, 320) == 0.0
    assert abs(teleskill.ultrasound_centre_deviation(640, 480) - abs(640 - 960) / 640) < 1e-15
    with pytest.raises(TeleskillError) as e:
        teleskill.ultrasound_centre_deviation(0, 1)
    assert e.value.status == lib.TSK_ERR_INVALID_PARAMETER
