"""Sensor models (issue 3): sample statistics of each process against Table 3."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spacebot.plant.plant import PlantTruth
from spacebot.sensors.models import BlockDraws, ExpCorrelated, SensorParams, Sensors
from spacebot.timing import TimeParams

N = 100_000


def _truth(t_ns=0):
    z3 = np.zeros(3)
    return PlantTruth(t_ns, z3, np.r_[0, 0, 0, 1.0], z3, z3, z3, z3, np.zeros(7), np.zeros(7),
                      np.zeros(7), np.zeros(4), np.zeros(4), np.full(4, 500.0), z3, np.zeros(12), [])


@pytest.fixture(scope="module")
def samples(cfg):
    p = SensorParams.from_config(cfg)
    tp = TimeParams.from_config(cfg)
    s = Sensors(p, tp, seed=3, noise=True)
    tr = _truth()
    gyro, bias, acc, ab, q, qd, tau = [], [], [], [], [], [], []
    for _ in range(N):
        imu = s.imu(tr)
        js = s.joints(tr)
        gyro.append(imu.omega_m)
        bias.append(s.b_g.copy())
        acc.append(imu.f_m)
        ab.append(s.b_a.copy())
        q.append(js.q)
        qd.append(js.qdot)
        tau.append(js.tau)
    return p, tp, {k: np.array(v) for k, v in dict(gyro=gyro, bias=bias, acc=acc, ab=ab, q=q, qd=qd,
                                                     tau=tau).items()}


def test_white_processes(samples):
    """Each white process: sample sigma within 3 % of its (discretised) sigma."""
    p, tp, d = samples
    dt = tp.tick
    np.testing.assert_allclose(d["q"].std(axis=0), p.sigma_q, rtol=0.03)
    np.testing.assert_allclose(d["qd"].std(axis=0), p.sigma_qdot, rtol=0.03)
    np.testing.assert_allclose(d["tau"].std(axis=0), p.sigma_tau, rtol=0.03)
    assert np.abs(d["tau"]).max() <= p.sigma_tau * np.sqrt(3.0)          # uniform half-width
    np.testing.assert_allclose((d["gyro"] - d["bias"]).std(axis=0), p.gyro_arw / np.sqrt(dt), rtol=0.03)
    np.testing.assert_allclose((d["acc"] - d["ab"]).std(axis=0), p.accel_vrw / np.sqrt(dt), rtol=0.03)


def test_bias_random_walks(samples):
    """Bias increments have sigma_b sqrt(dt) (eq. 74), and start at the Table 3 magnitude."""
    p, tp, d = samples
    dt = tp.tick
    np.testing.assert_allclose(np.diff(d["bias"], axis=0).std(axis=0), p.gyro_bias_rw * np.sqrt(dt), rtol=0.03)
    np.testing.assert_allclose(np.diff(d["ab"], axis=0).std(axis=0), p.accel_bias_rw * np.sqrt(dt), rtol=0.03)
    np.testing.assert_allclose(np.abs(d["bias"][0]), p.gyro_bias_0, rtol=1e-3)


def _adev(x, m):
    """Overlapping Allan deviation of rate samples x at cluster size m."""
    c = np.cumsum(np.r_[0.0, x])
    avg = (c[m:] - c[:-m]) / m
    d = avg[m:] - avg[:-m]
    return np.sqrt(0.5 * np.mean(d ** 2))


def test_gyro_allan_deviation(samples):
    """Short averaging times: slope -1/2 and ADEV(tau) sqrt(tau) = sigma_omega (ARW) within 10 %."""
    p, tp, d = samples
    x = d["gyro"][:, 0] - d["gyro"][0, 0]
    taus = np.array([2, 4, 8, 16, 32, 64, 128]) * tp.tick
    ad = np.array([_adev(x, int(round(t / tp.tick))) for t in taus])
    slope = np.polyfit(np.log(taus), np.log(ad), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.05)
    np.testing.assert_allclose(ad * np.sqrt(taus), p.gyro_arw, rtol=0.10)


def test_gyro_allan_rate_random_walk(cfg):
    """Long averaging times: the bias random walk makes ADEV rise again, as
    ADEV^2(tau) = sigma_w^2 / tau + sigma_b^2 tau / 3 (IEEE Std 952: ARW + rate random
    walk; the crossover is at sqrt(3) sigma_w / sigma_b ~ 1700 s), i.e. consistent with
    sigma_b_omega. The same Sensors code sampled at 1 Hz (its discretisation takes the
    sample time as a parameter) reaches tau = 1e4 s with 1e5 samples; the three axes are
    pooled (few clusters that long: the single-axis estimate scatters by ~30 %)."""
    p = SensorParams.from_config(cfg)
    tp = dataclasses.replace(TimeParams.from_config(cfg), plant_rate=1, control_rate=1,
                             slow_rate=1, alarm_rate=1, diagnostics_rate=1)
    s = Sensors(p, tp, seed=11, noise=True)
    tr = _truth()
    X = np.array([s.imu(tr).omega_m for _ in range(N)])

    def pooled(tau):
        return np.sqrt(np.mean([_adev(X[:, i], int(tau)) ** 2 for i in range(3)]))

    def model(tau):
        return np.sqrt(p.gyro_arw ** 2 / tau + p.gyro_bias_rw ** 2 * tau / 3.0)
    assert pooled(1e4) / pooled(1e3) > 1.0        # rises; ARW alone would give 0.32
    for tau in (1e3, 3e3, 1e4):
        assert pooled(tau) == pytest.approx(model(tau), rel=0.3), tau


def test_exponentially_correlated_eq77():
    """Eq. (77): lag-one autocorrelation K within 2 %, stationary sigma within 5 %."""
    rng = np.random.default_rng(5)
    e = ExpCorrelated(0.005, 1.0, 3.0, 1, rng)
    x = np.array([e.sample()[0] for _ in range(N)])
    K = np.exp(-1.0 / 3.0)
    r1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert r1 == pytest.approx(K, rel=0.02)
    assert x.std() == pytest.approx(0.005, rel=0.05)


def test_noise_off_is_exact(cfg):
    s = Sensors(SensorParams.from_config(cfg), TimeParams.from_config(cfg), seed=1, noise=False)
    imu, js, vs, slow = s.sample(_truth(), 0)
    assert np.all(imu.omega_m == 0) and np.all(js.q == 0) and np.all(slow.p_bt == 0)


def test_reproducible(cfg):
    a = Sensors(SensorParams.from_config(cfg), TimeParams.from_config(cfg), seed=9, noise=True)
    b = Sensors(SensorParams.from_config(cfg), TimeParams.from_config(cfg), seed=9, noise=True)
    for k in range(5):
        np.testing.assert_array_equal(a.sample(_truth(k * 5_000_000), k)[0].omega_m,
                                      b.sample(_truth(k * 5_000_000), k)[0].omega_m)


def test_slow_rate_counts(cfg):
    """3 Hz samples: exactly 3 per simulated second, spacing 66/67 ticks."""
    tp = TimeParams.from_config(cfg)
    ticks = [k for k in range(4000) if tp.is_slow_sample(k)]
    assert len(ticks) == 60
    assert set(np.diff(ticks)) <= {66, 67}


def test_noise_drawn_ahead_equals_noise_drawn_at_sampling(cfg):
    """Sensors.prepare (`spacebot sim` draws the next tick's noise while the plant steps)
    gives the samples of drawing at sampling time bit for bit: every sensor, the slow
    ticks and the wrist F/T among them; a sample of another tick than the one drawn
    for is an error, not a silent shift of the streams."""
    p = dataclasses.replace(SensorParams.from_config(cfg), wrist_enabled=True, wrist_sigma_force=0.1,
                            wrist_sigma_torque=0.01)
    tp = TimeParams.from_config(cfg)
    a, b = Sensors(p, tp, seed=4, noise=True), Sensors(p, tp, seed=4, noise=True)
    slow_ticks = 0
    for k in range(150):
        tr = _truth(tp.tick_time_ns(k))
        b.prepare(k, tr.q.size, tr.gamma.size)
        sa, sb = a.sample(tr, k), b.sample(tr, k)
        for x, y in zip(sa[:3], sb[:3]):
            for f in dataclasses.fields(x):
                assert np.array_equal(getattr(x, f.name), getattr(y, f.name)), (k, f.name)
        assert (sa[3] is None) == (sb[3] is None)
        if sa[3] is not None:
            slow_ticks += 1
            assert np.array_equal(sa[3].p_bt, sb[3].p_bt) and np.array_equal(sa[3].quat_tb, sb[3].quat_tb)
        assert np.array_equal(a.wrist(tr), b.wrist(tr))
    assert slow_ticks == 3                  # (ticks 0, 67, 134 at 3 Hz)
    b.prepare(150, 7, 4)
    with pytest.raises(RuntimeError, match="tick 151's sample, but the noise drawn is tick 150's"):
        b.sample(_truth(tp.tick_time_ns(151)), 151)


def test_block_draws_equal_the_generator_calls_they_replace():
    """BlockDraws.normal(sigma, n) and .uniform(h, n) give rng.normal(0, sigma, n) and
    rng.uniform(-h, h, n) bit for bit, call after call, across block refills (sizes that
    do not divide the block; a draw larger than a block), and refuse the other kind."""
    sizes = [3, 7, 4, 1, 1500, 3, 7] * 60          # (BLOCK 1024: refills mid-call, leftovers)
    sigmas = [1.3e-5, 0.02, 3.7, 1e-9, 0.5, 2.0, 1e-3] * 60
    ref, blk = np.random.default_rng(np.random.SeedSequence([7, 1])), np.random.default_rng(np.random.SeedSequence([7, 1]))
    d = BlockDraws(blk, "normal")
    for n, s in zip(sizes, sigmas):
        a, b = ref.normal(0.0, s, n), d.normal(s, n)
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
    ref, blk = np.random.default_rng(3), np.random.default_rng(3)
    d = BlockDraws(blk, "uniform")
    for n in sizes:
        h = 0.01 * np.sqrt(3.0) * (1 + n % 5)
        a, b = ref.uniform(-h, h, n), d.uniform(h, n)
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
    with pytest.raises(ValueError, match="normal draw from a uniform stream"):
        d.normal(1.0, 3)
    with pytest.raises(ValueError, match="kind must be"):
        BlockDraws(blk, "gamma")


def test_imu_kernel_equals_its_numpy_form(cfg):
    """Sensors.imu (imu_kernel, compiled) against the numpy form it replaced, bit for bit,
    on random truths and noise, read-only inputs (a decoded message's) included:
    omega_m = omega_b + b_g + white_g, f_m = a_b + omega_dot x r + omega x (omega x r)
    + b_a + white_a (model.robot.cross); a wrong-sized input is refused."""
    from spacebot.model.robot import cross
    p = SensorParams.from_config(cfg)
    sensors = Sensors(p, TimeParams.from_config(cfg), seed=3, noise=True)
    rng = np.random.default_rng(11)
    r = p.imu_position_b
    for i in range(200):
        tr = dataclasses.replace(_truth(), a_b=rng.normal(0, 0.3, 3), omega_dot_b=rng.normal(0, 0.05, 3),
                                 omega_b=rng.normal(0, 0.2, 3))
        if i % 2:
            for name in ("a_b", "omega_dot_b", "omega_b"):
                getattr(tr, name).setflags(write=False)
        noise = (None, (rng.normal(0, 1e-3, 3), rng.normal(0, 1e-2, 3)))
        s = sensors.imu(tr, noise)
        a_imu = tr.a_b + cross(tr.omega_dot_b, r) + cross(tr.omega_b, cross(tr.omega_b, r))
        assert np.array_equal(s.omega_m, tr.omega_b + sensors.b_g + noise[1][0])
        assert np.array_equal(s.f_m, a_imu + sensors.b_a + noise[1][1])
    with pytest.raises(ValueError, match="3 values"):
        sensors.imu(dataclasses.replace(_truth(), a_b=np.zeros(2)), noise)
