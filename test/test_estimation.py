"""Attitude MEKF and velocity KF (issue 3): accuracy, consistency, dropouts, bad input.

The truth used here (plant state, the sensors' bias and correlated-noise states) is read
for the error statistics only (spacebot/runner/filters.py); the filters never see it.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spacebot.estimation.attitude import AttitudeFilter, AttitudeFilterParams
from spacebot.estimation.velocity import VelocityFilter, VelocityFilterParams
from spacebot.runner.filters import monte_carlo, run_filters
from spacebot.scenario import SensorDropout, load_scenario
from spacebot.sensors.models import SensorParams

from conftest import REPO

FREE = str(REPO / "config/scenarios/free_floating.yaml")


@pytest.fixture(scope="module")
def mc():
    """4 seeds x 20 s of free floating with noise (the full 20-seed run is
    ``spacebot filters --seeds 20``)."""
    return monte_carlo(FREE, [1, 2, 3, 4], skip_s=5.0, config_dir=REPO / "config", jobs=2)


def test_attitude_beats_the_star_tracker(mc):
    """RMS per-axis attitude error after 5 s <= 0.6 sigma_ST; the raw star tracker,
    measured the same way, is ~1 sigma_ST; the gyro bias ends within 3 sigma."""
    sig = mc["star_tracker_sigma_rad"]
    for seed, r in mc["per_seed"].items():
        assert r["attitude_rms_per_axis_rad"] <= 0.6 * sig, seed
        assert 0.7 * sig < r["star_tracker_rms_per_axis_rad"] < 1.3 * sig, seed
        assert r["bias_within_3sigma"], seed


def test_velocity_error_and_its_claim(mc):
    """v_b RMS (per axis) <= 3 mm/s after 5 s, and the filter's own sqrt(trace P_vv)
    agrees with the realised error within a factor 2 on every seed."""
    for seed, r in mc["per_seed"].items():
        assert r["v_b_rms_m_s"] / np.sqrt(3.0) <= 3e-3, seed
        assert 0.5 < r["v_b_rms_m_s"] / r["v_b_rms_claimed_m_s"] < 2.0, seed


@pytest.mark.parametrize("name", ["attitude", "velocity"])
def test_nees_inside_chi2_bounds(mc, name):
    """Mean NEES over runs and time inside the two-sided 95 % chi-square bounds, and
    the per-tick ensemble NEES inside them on most ticks."""
    n = mc[f"nees_{name}"]
    lo, hi = n["bounds_95"]
    assert lo <= n["anees_time_mean"] <= hi, n
    assert n["fraction_of_ticks_inside"] > 0.8, n


def test_dropout_covariance_grows_and_recovers(cfg):
    """Camera and star tracker silent from 6 s to 10 s: both covariances grow while they
    are out, the errors stay within 3 sigma, and after they return covariance and error
    come back down."""
    sc = dataclasses.replace(load_scenario(FREE), duration=16.0, sensor_dropouts=(
        SensorDropout("camera", 6.0, 4.0), SensorDropout("star_tracker", 6.0, 4.0)))
    r = run_filters(cfg, sc, seed=2)

    def at(t):
        return int(np.searchsorted(r.t, t))
    assert r.st_t[(r.st_t >= 6.0) & (r.st_t < 10.0)].size == 0
    blind = slice(at(6.0), at(9.99))
    assert np.all(np.diff(r.v_sigma[blind]) > 0) and np.all(np.diff(r.att_sigma[blind]) > 0)
    assert r.v_sigma[at(9.99)] > 1.2 * r.v_sigma[at(6.0)]
    assert r.v_sigma[at(15.9)] < 0.8 * r.v_sigma[at(9.99)]
    # the gyro is so good that the attitude sigma grows by little more than its angle
    # random walk: trace P_thth rises by at least 3 sigma_w^2 * 4 s
    sw = SensorParams.from_config(cfg).gyro_arw
    assert r.att_sigma[at(9.99)] ** 2 - r.att_sigma[at(6.0)] ** 2 > 3 * sw ** 2 * 3.99
    assert r.att_sigma[at(15.9)] < r.att_sigma[at(9.99)]
    v_err = np.linalg.norm(r.v_err, axis=1)
    a_err = np.linalg.norm(r.att_err, axis=1)
    w = r.t >= 5.0
    assert np.all(v_err[w] < 3.0 * r.v_sigma[w] + 1e-4)
    assert np.all(a_err[w] < 3.0 * r.att_sigma[w] + 1e-6)
    assert np.all(np.isfinite(r.v_err)) and np.all(np.isfinite(r.att_err))


def _attitude(cfg):
    from spacebot.timing import TimeParams
    return AttitudeFilter(AttitudeFilterParams.from_sensors(SensorParams.from_config(cfg),
                                                            TimeParams.from_config(cfg)))


def _velocity(cfg):
    from spacebot.timing import TimeParams
    return VelocityFilter(VelocityFilterParams.from_sensors(SensorParams.from_config(cfg),
                                                            TimeParams.from_config(cfg)))


def test_attitude_bad_input_keeps_state(cfg):
    f = _attitude(cfg)
    assert f.update(0, [0, 0, 0.1, 1.0])
    assert f.predict(5_000_000, [1e-3, 0, 0]) and f.predict(10_000_000, [1e-3, 0, 0])
    before = (f.q.coeffs().copy(), f.b.copy(), f.P.copy())
    bad = [lambda: f.update(10_000_000, [0, 0, 0, 0.0]),          # zero-norm quaternion
           lambda: f.update(10_000_000, [np.inf, 0, 0, 1.0]),      # Inf
           lambda: f.update(10_000_000, [0, 0, 1.0]),              # wrong size
           lambda: f.predict(15_000_000, [np.nan, 0, 0]),          # NaN
           lambda: f.predict(15_000_000, [0, 0]),                  # wrong size
           lambda: f.predict(15_000_000, ["a", "b", "c"]),         # not numbers
           lambda: f.predict(10_000_000, [0, 0, 0]),               # same stamp
           lambda: f.predict(5_000_000, [0, 0, 0])]                # older stamp
    for call in bad:
        assert call() is False
    assert f.rej.total == len(bad)
    assert set(f.rej.counts) == {"zero_quaternion", "non_finite", "wrong_size", "not_numeric", "stale_stamp"}
    np.testing.assert_array_equal(f.q.coeffs(), before[0])
    np.testing.assert_array_equal(f.b, before[1])
    np.testing.assert_array_equal(f.P, before[2])


def test_attitude_sign_ambiguity(cfg):
    """q and -q from the star tracker are the same attitude: identical updates."""
    a, b = _attitude(cfg), _attitude(cfg)
    q0 = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    for f in (a, b):
        f.update(0, q0)
        f.predict(5_000_000, [0, 0, 0])
        f.predict(10_000_000, [0, 0, 0])
    dq = np.array([1e-4, 0, 0, 1.0])
    qm = (a.q * __import__("pinocchio").Quaternion(dq / np.linalg.norm(dq))).coeffs()
    a.update(10_000_000, qm)
    b.update(10_000_000, -qm)
    np.testing.assert_allclose(a.q.coeffs(), b.q.coeffs(), atol=1e-15)
    assert abs(np.linalg.norm(a.q.coeffs()) - 1.0) < 1e-15


def test_velocity_bad_input_keeps_state(cfg):
    f = _velocity(cfg)
    assert f.update(0, [1.0, 0.2, -0.3])
    assert f.predict(5_000_000, np.zeros(3), [0.01, 0, 0])
    assert f.predict(10_000_000, np.zeros(3), [0.01, 0, 0])
    x, P = f.x.copy(), f.P.copy()
    bad = [lambda: f.update(10_000_000, [np.nan, 0, 0]),
           lambda: f.update(10_000_000, [1.0, 0.0]),
           lambda: f.predict(15_000_000, np.zeros(3), [np.inf, 0, 0]),
           lambda: f.predict(15_000_000, np.zeros(4), [0, 0, 0]),
           lambda: f.predict(10_000_000, np.zeros(3), [0, 0, 0])]
    for call in bad:
        assert call() is False
    assert f.rej.total == len(bad)
    np.testing.assert_array_equal(f.x, x)
    np.testing.assert_array_equal(f.P, P)


def test_compiled_predictions_equal_numpy_forms():
    """The filters' compiled prediction steps (estimation/filter_kernel.py) equal the
    numpy forms they replaced to rounding, over random rates, specific forces, steps
    and covariances (Phi by the 4th-order series, Gam, Q_d to 3rd order in dt)."""
    import pinocchio as pin
    from spacebot.estimation.filter_kernel import attitude_covariance_predict, velocity_predict
    from spacebot.model.robot import skew
    rng = np.random.default_rng(8)
    sa2, sba2, sw2, sb2 = 4e-6, 1e-9, 1e-8, 1e-12
    Qc = np.zeros((12, 12))
    Qc[3:6, 3:6] = sa2 * np.eye(3)
    Qc[6:9, 6:9] = sba2 * np.eye(3)
    A0 = np.zeros((12, 12))
    A0[0:3, 3:6] = A0[3:6, 6:9] = -np.eye(3)
    I = np.eye(12)
    for _ in range(50):
        w, f = rng.normal(scale=0.3, size=3), rng.normal(scale=0.5, size=3)
        dt = rng.uniform(1e-3, 2e-2)
        L = rng.normal(size=(12, 12))
        x, P = rng.normal(size=12), L @ L.T * 1e-4
        # velocity filter, the numpy form
        A = A0.copy()
        A[0:3, 0:3] = A[3:6, 3:6] = -skew(w)
        B = np.r_[np.zeros(3), f, np.zeros(6)]
        Ad = A * dt
        Phi = I + Ad + Ad @ Ad / 2.0 + Ad @ Ad @ Ad / 6.0 + Ad @ Ad @ Ad @ Ad / 24.0
        Gam = dt * (I + Ad / 2.0 + Ad @ Ad / 6.0 + Ad @ Ad @ Ad / 24.0)
        AQ = A @ Qc
        Qd = Qc * dt + (AQ + AQ.T) * dt ** 2 / 2.0 + (A @ AQ + 2.0 * AQ @ A.T + (A @ AQ).T) * dt ** 3 / 6.0
        x_np, P_np = Phi @ x + Gam @ B, Phi @ P @ Phi.T + 0.5 * (Qd + Qd.T)
        x_k, P_k = velocity_predict(A0.copy(), Qc, I, x, P, w, f, dt, dt ** 2, dt ** 3)
        np.testing.assert_allclose(x_k, x_np, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(P_k, P_np, rtol=1e-12, atol=1e-12 * np.abs(P_np).max())
        # attitude filter, the numpy form
        P9 = P[0:9, 0:9]
        R = pin.exp3(-w * dt)
        Phi9 = np.eye(9)
        Phi9[0:3, 0:3] = R
        Phi9[0:3, 3:6] = -dt * np.eye(3)
        Q = np.zeros((9, 9))
        Q[0:3, 0:3] = (sw2 * dt + sb2 * dt ** 3 / 3.0) * np.eye(3)
        Q[0:3, 3:6] = Q[3:6, 0:3] = -sb2 * dt ** 2 / 2.0 * np.eye(3)
        Q[3:6, 3:6] = sb2 * dt * np.eye(3)
        P9_np = Phi9 @ P9 @ Phi9.T + Q
        P9_k = attitude_covariance_predict(np.ascontiguousarray(P9), R, dt, dt ** 2, dt ** 3, sw2, sb2)
        np.testing.assert_allclose(P9_k, P9_np, rtol=1e-12, atol=1e-12 * np.abs(P9_np).max())
