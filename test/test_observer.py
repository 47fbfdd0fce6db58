"""Momentum observer and isolation (issue 4): structural properties of the residuals,
exactness without noise, the paper's scenario VI.C.1 with noise, and bad input."""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from spacebot.observer.residuals import MomentumObserver, ObserverInput, ObserverParams
from spacebot.runner.sim import Simulation
from spacebot.scenario import load_scenario, parse_scenario

from conftest import REPO

VALIDATION = REPO / "config/scenarios/observer_validation.yaml"
EXCITE = parse_scenario({"duration": 1, "excitation": {
    "frequency": 0.5, "joint_torque": [0.5, 0.5, 0.3, 0.3, 0.02, 0.02, 0.005],
    "gimbal_rate": [0.05] * 4, "wheel_accel": [2.0] * 4}}, "x").excitation


def _input(robot, rng, t_ns=0, **kw):
    n, k = robot.n_arm, robot.vscmg.count
    d = dict(t_ns=t_ns, omega_b=rng.normal(scale=0.05, size=3), quat_tb=np.r_[0.1, -0.2, 0.3, 0.9],
             v_b=rng.normal(scale=0.1, size=3), q=rng.uniform(-1, 1, n), qdot=rng.normal(scale=0.3, size=n),
             tau=rng.normal(size=n), gamma=rng.uniform(-1, 1, k), gamma_dot=rng.normal(scale=0.1, size=k),
             omega_w=np.full(k, 500.0) + rng.normal(size=k), f_thr_b=rng.normal(size=3),
             m_thr_b=rng.normal(size=3))
    d.update(kw)
    return ObserverInput(**d)


def test_dTdq_is_the_paper_term(robot, rng):
    """(C^T nu_bar)_arm equals dT/dq of T = 1/2 w^T M*(q) w at fixed w (the 1/2(...)
    terms of eq. 20c), by central finite differences (step 1e-6, tolerance 1e-6)."""
    obs = MomentumObserver(ObserverParams(20, 20, 20, np.ones(10), 0.5), robot)
    # slow wheels: at 500 rad/s T is ~2e4 J and central differences lose 1e-6 to round-off
    u = _input(robot, rng, omega_w=rng.normal(scale=5.0, size=robot.vscmg.count))
    dTdq = obs.momenta(u)["dTdq"]
    def T(q_arm):
        qf = robot.configuration(np.zeros(3), u.quat_tb, q_arm, u.gamma)
        Ms = robot.centroidal(qf).M_star
        # reorder w to the model's internal DoF order
        nu = robot.velocity(np.zeros(3), u.omega_b, u.qdot, u.gamma_dot, u.omega_w)
        wm = nu[3:]
        return 0.5 * wm @ Ms @ wm
    fd = np.array([(T(u.q + 1e-6 * e) - T(u.q - 1e-6 * e)) / 2e-6 for e in np.eye(robot.n_arm)])
    np.testing.assert_allclose(dTdq, fd, rtol=1e-5, atol=1e-6)


def test_compiled_terms_match_the_numpy_forms(robot, rng):
    """observer/momentum_kernel.py against the same quantities from RobotModel's numpy
    forms (mass_matrix, com_terms; eqs. 9-11, 20c, 72-73), at random samples."""
    from spacebot.model.robot import cross
    obs = MomentumObserver(ObserverParams(20, 20, 20, np.ones(10), 0.5), robot)
    arm = robot.idx_v_arm
    for _ in range(5):
        u = _input(robot, rng)
        got = obs.momenta(u)
        q = robot.configuration(np.zeros(3), u.quat_tb, u.q, u.gamma)
        M = robot.mass_matrix(q)
        m, p_bc, R, Jv_bar = robot.com_terms(q, M)
        nu = robot.velocity(u.v_b, u.omega_b, u.qdot, u.gamma_dot, u.omega_w)
        v_c = R @ (u.v_b + cross(u.omega_b, p_bc) + Jv_bar @ nu[6:])
        nu[0:3] = cross(p_bc, u.omega_b) - Jv_bar @ nu[6:]
        p_bar = M @ nu
        C = pin.computeCoriolisMatrix(robot.model, robot.model.createData(), q, nu)
        want = {"h_c": p_bar[3:6], "h_j": p_bar[arm], "h_t": m * v_c, "gyro_r": -cross(u.omega_b, p_bar[3:6]),
                "dTdq": nu @ C[:, arm], "m_thr_c": u.m_thr_b - cross(p_bc, u.f_thr_b),
                "tau_star": u.tau - Jv_bar[:, arm - 6].T @ u.f_thr_b, "f_t": R @ u.f_thr_b}
        assert set(got) == set(want)
        for k, v in want.items():
            np.testing.assert_allclose(got[k], v, rtol=1e-12, atol=1e-12 * (1.0 + np.abs(v).max()), err_msg=k)


def test_compiled_residual_update_equals_numpy_form(robot, rng):
    """momentum_kernel.residual_update (eq. 21 over one interval) against the numpy form
    it replaced in MomentumObserver.step, bit for bit, with and without the wrist
    wrench's terms, over random terms vectors, intervals and residuals."""
    from spacebot.observer.momentum_kernel import residual_update, term_slices
    n = robot.n_arm
    S = term_slices(n)
    for k in range(200):
        m, m0 = rng.normal(scale=10.0, size=(2, 15 + 3 * n))
        dt = rng.uniform(1e-3, 0.05)
        a_m, a_t, a_f = np.exp(-rng.uniform(1.0, 100.0, 3) * dt)
        r_m, r_tau, r_f = rng.normal(size=3), rng.normal(size=n), rng.normal(size=3)
        extra = (rng.normal(size=3), rng.normal(size=3), rng.normal(size=n)) if k % 2 else None
        x_m = (m[S["h_c"]] - m0[S["h_c"]]) / dt - 0.5 * (m0[S["gyro_r"]] + m[S["gyro_r"]]) - m[S["m_thr_c"]]
        x_tau = (m[S["h_j"]] - m0[S["h_j"]]) / dt - 0.5 * (m0[S["dTdq"]] + m[S["dTdq"]]) - m[S["tau_star"]]
        x_f = (m[S["h_t"]] - m0[S["h_t"]]) / dt - m[S["f_t"]]
        if extra is not None:
            x_f, x_m, x_tau = x_f - extra[0], x_m - extra[1], x_tau - extra[2]
        want = (a_m * r_m + (1.0 - a_m) * x_m, a_t * r_tau + (1.0 - a_t) * x_tau, a_f * r_f + (1.0 - a_f) * x_f)
        got = (r_m.copy(), r_tau.copy(), r_f.copy())
        ex = extra if extra is not None else (np.zeros(3), np.zeros(3), np.zeros(n))
        residual_update(m, m0, dt, a_m, a_t, a_f, extra is not None, ex[0], ex[1], ex[2], *got)
        for g, w in zip(got, want):
            assert np.array_equal(g, w), (k, g - w)


def test_residuals_do_not_depend_on_v_b(robot, rng):
    """m_ext_c and tau_ext_star are the same to the last bit whatever v_b is fed."""
    outs = []
    for bias in (0.0, 0.3):
        obs = MomentumObserver(ObserverParams(20, 20, 20, np.ones(10), 0.5), robot)
        r = np.random.default_rng(7)
        for k in range(5):
            u = _input(robot, r, t_ns=k * 5_000_000)
            u.v_b = u.v_b + bias * k          # a drifting velocity error
            s = obs.step(u)
        outs.append(s)
    np.testing.assert_array_equal(outs[0].m_ext_c, outs[1].m_ext_c)
    np.testing.assert_array_equal(outs[0].tau_ext_star, outs[1].tau_ext_star)
    assert not np.allclose(outs[0].f_ext_t, outs[1].f_ext_t)


def test_exact_first_order_discretisation(robot):
    """A constant external generalized force x: r_k = (1 - exp(-K k dt)) x exactly,
    including a 3-sample gap (real elapsed time, not 5 ms)."""
    obs = MomentumObserver(ObserverParams(20, 20, 20, np.full(10, 1e9), 0.5), robot)
    n = robot.n_arm
    u0 = ObserverInput(0, np.zeros(3), np.r_[0, 0, 0, 1.0], np.zeros(3), np.zeros(n), np.zeros(n),
                       np.zeros(n), np.zeros(4), np.zeros(4), np.full(4, 500.0), np.zeros(3), np.zeros(3))
    # at rest with no motion, a sensed joint torque tau is balanced in eq. (20c) by an
    # external torque -tau: a constant x = -tau is the residual's input
    s = obs.step(u0)
    times = [5, 10, 15, 30, 35]          # ms, with a gap 15 -> 30
    x = np.r_[0.0, 0.0, 0.0, 0.7, -0.2, 0.0, 0.1, 0.0, 0.0, 0.0]
    for t in times:
        u = dataclasses.replace(u0, t_ns=t * 1_000_000, tau=-x[3:])   # joint torque sensed, no motion
        s = obs.step(u)
        expected = (1.0 - np.exp(-20.0 * t * 1e-3)) * (x[3:])
        np.testing.assert_allclose(s.tau_ext_star, expected, atol=1e-12)


def test_long_gap_decays_instead_of_integrating(robot):
    """A gap longer than max_gap: the residual decays over it by exp(-K dt) (no update
    from the one torque sample at its end, whatever it says), is counted, and the
    integration restarts from there: the next samples follow eq. (21) from the decayed
    value. A shorter gap is still integrated (test above)."""
    p = ObserverParams(20, 20, 20, np.full(10, 1e9), 0.5, max_gap=0.05)
    obs = MomentumObserver(p, robot)
    n = robot.n_arm
    u0 = ObserverInput(0, np.zeros(3), np.r_[0, 0, 0, 1.0], np.zeros(3), np.zeros(n), np.zeros(n),
                       np.zeros(n), np.zeros(4), np.zeros(4), np.full(4, 500.0), np.zeros(3), np.zeros(3))
    x = np.r_[0.7, -0.2, 0.0, 0.1, 0.0, 0.0, 0.0]
    obs.step(u0)
    for t in (5, 10, 15):
        s = obs.step(dataclasses.replace(u0, t_ns=t * 1_000_000, tau=-x))
    r15 = s.tau_ext_star.copy()
    # 200 ms later, one sample with a very different torque (a noisy or changed input)
    s = obs.step(dataclasses.replace(u0, t_ns=215_000_000, tau=-5.0 * x))
    np.testing.assert_allclose(s.tau_ext_star, np.exp(-20.0 * 0.2) * r15, atol=1e-12)
    assert obs.gaps == 1 and obs.last_gap_s == pytest.approx(0.2)
    s = obs.step(dataclasses.replace(u0, t_ns=220_000_000, tau=-x))
    a = np.exp(-20.0 * 0.005)
    np.testing.assert_allclose(s.tau_ext_star, a * np.exp(-20.0 * 0.2) * r15 + (1 - a) * x, atol=1e-12)
    assert obs.gaps == 1


def test_observer_rejects_bad_samples_and_resets(robot, rng):
    """NaN/Inf, wrong sizes, strings, zero quaternion and stale stamps are counted and leave the
    integrator untouched (the next good sample integrates over the real elapsed time);
    reset() zeroes residuals and alarm."""
    p = ObserverParams(20, 20, 20, np.full(10, 0.01), 0.5)
    obs = MomentumObserver(p, robot)
    ref = MomentumObserver(p, robot)
    good = [_input(robot, rng, t_ns=k * 5_000_000) for k in range(4)]
    for u in good[:2]:
        obs.step(u), ref.step(u)
    bad = [dataclasses.replace(good[2], v_b=np.array([np.nan, 0, 0])),
           dataclasses.replace(good[2], tau=np.ones(6)),
           dataclasses.replace(good[2], omega_w=np.array([np.inf, 0, 0, 0])),
           dataclasses.replace(good[2], quat_tb=np.zeros(4)),
           dataclasses.replace(good[2], q=np.array(["a"] * good[2].q.size, dtype=object)),
           dataclasses.replace(good[2], t_ns=good[1].t_ns)]
    for u in bad:
        s = obs.step(u)
        assert np.all(np.isfinite(s.m_ext_c)) and np.all(np.isfinite(s.tau_ext_star))
    assert obs.rej.total == len(bad)
    assert set(obs.rej.counts) == {"non_finite", "wrong_size", "zero_quaternion", "not_numeric", "stale_stamp"}
    for u in good[2:]:
        a, b = obs.step(u), ref.step(u)
        np.testing.assert_array_equal(a.tau_ext_star, b.tau_ext_star)
        np.testing.assert_array_equal(a.m_ext_c, b.m_ext_c)
    assert a.alarm_active          # random motion against a 0.01 threshold
    obs.reset()
    s = obs.step(dataclasses.replace(good[3], t_ns=good[3].t_ns + 5_000_000))
    assert not s.alarm_active and np.all(s.m_ext_c == 0) and np.all(s.tau_ext_star == 0)


def test_bad_input_rejected_by_filters():
    from spacebot.estimation.attitude import AttitudeFilter, AttitudeFilterParams
    f = AttitudeFilter(AttitudeFilterParams(3e-7, 3e-10, 5e-7, 1e-4, 0.7))
    assert f.update(0, [0, 0, 0, 1.0])
    assert not f.update(1, [0, 0, 0, 0.0])                 # zero-norm quaternion
    assert not f.predict(5_000_000, [np.nan, 0, 0])        # NaN
    assert not f.predict(5_000_000, [0, 0])                # wrong size
    assert f.predict(5_000_000, [0, 0, 0])
    assert not f.predict(5_000_000, [0, 0, 0])             # stale stamp
    assert f.rej.total == 4 and np.all(np.isfinite(f.P))


@pytest.fixture(scope="module")
def exact_run(cfg):
    """Noise and non-idealities off, hold with extra arm and VSCMG motion, 10 s, the
    paper's constant force on link5 from 1.5 s to 2.5 s."""
    sc = dataclasses.replace(load_scenario(VALIDATION), noise=False, actuator_nonidealities=False,
                             excitation=EXCITE, duration=10.0)
    sim = Simulation(cfg, sc)
    sim.keep_outputs = True
    res = sim.run()
    return sim, res


def test_no_contact_residuals_stay_small(cfg):
    """No contact, hold with extra arm and VSCMG motion, noise and non-idealities off:
    every residual component (m_ext_c, tau*, f_ext_t) stays below 0.02 over 10 s."""
    sc = dataclasses.replace(load_scenario(VALIDATION), noise=False, actuator_nonidealities=False,
                             excitation=EXCITE, duration=10.0, applied_forces=())
    sim = Simulation(cfg, sc)
    sim.keep_outputs = True
    sim.run()
    r = np.array([np.r_[o.residual.m_ext_c, o.residual.tau_ext_star, o.residual.f_ext_t]
                  for _, o in sim.outputs])
    assert np.abs(r).max() < 0.02


def test_exactness_with_contact(exact_run):
    """After 0.25 s of contact, [m_ext_c, tau*] match the true generalized external
    force (eqs. 3, 12, from the true point and force) within 1 %, the reconstructed
    force within 1 % and the isolated point within 2 mm."""
    sim, res = exact_run
    robot, iso = sim.pipeline.robot, sim.pipeline.isolator.core
    for tr, o in sim.outputs:
        t = tr.t_ns * 1e-9
        if not (1.75 <= t <= 2.5):
            continue
        c = tr.contacts[0]
        q = robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma)
        pin.computeJointJacobians(robot.model, iso.data, q)
        A = iso.residual_map(robot.link_joint[c.link], c.point_world, robot.gamma_inv_T(robot.centroidal(q)))
        true = A[:, :3] @ c.force_world
        r = np.r_[o.residual.m_ext_c, o.residual.tau_ext_star]
        assert np.linalg.norm(r - true) <= 0.01 * np.linalg.norm(true)
        assert o.contact.link == "link5"
        assert np.linalg.norm(o.contact.force_world - c.force_world) <= 0.01 * np.linalg.norm(c.force_world)
        X = robot.link_placements(robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))["link5"]
        assert np.linalg.norm(X.act(o.contact.point_link) - c.point_world) <= 0.002


@pytest.mark.parametrize("seed", [1, 2])
def test_paper_scenario_vi_c1(cfg, seed):
    """Section VI.C.1 with noise and actuator non-idealities: detected within 20 ms,
    isolated on link5 within 1 cm (paper: 1.4 cm), force error RMS <= 5 %."""
    m = Simulation(cfg, load_scenario(VALIDATION), seed=seed).run().metrics
    assert m["detected"] and m["false_alarms"] == 0
    assert m["detection_delay_s"] <= 0.020
    assert m["isolated_link"] == "link5"
    assert m["isolation_error_max_m"] <= 0.010
    assert m["force_error_rel_rms"] <= 0.05


def _push_through_com(cfg, force_threshold):
    """An infinitely heavy sphere drifting at 2 cm/s into the base's +x face on the line
    through the system CoM (noise on, the robot at rest, its CoM free): the push makes
    no moment about the CoM and no joint torque. The run's metrics and the triggering
    components of its first alarm."""
    c = cfg.with_value("observer.force_threshold", force_threshold)
    probe = Simulation(c, parse_scenario({"duration": 1.0, "controller": "nominal"}, "probe"))
    p_c = probe.plant.truth().p_tc
    sc = parse_scenario({"duration": 1.2, "controller": "nominal", "noise": True, "contacts": [
        {"type": "obstacle", "shape": "sphere", "radius": 0.05, "stiffness": 2000.0, "damping": 20.0,
         "center": [0.6 + 0.05 + 0.01, float(p_c[1]), float(p_c[2])], "velocity": [-0.02, 0.0, 0.0]}]}, "push")
    sim = Simulation(c, sc)
    first = []
    sim.on_tick = lambda tr, out: first.append(out.residual.triggering) if (
        out.residual.alarm_changed and out.residual.alarm_active and not first) else None
    return sim.run().metrics, first


def test_force_detection_sees_a_push_through_the_com(cfg):
    """observer.force_threshold (beyond the paper): a 2 cm/s push on the base through the
    CoM (peak 11 N) makes no moment about it, and reaches tau* only through the arm's
    share of the CoM motion (-Jv_bar^T f, eq. 11). f_ext_t's PWM-period mean catches it
    first (triggering component ``f_ext_t``) within three PWM periods of its start
    (measured 150 ms); the isolator names base_link. With the option off (null) eq. (22)
    sees it only through tau*, over three times later (measured 495 ms)."""
    m, first = _push_through_com(cfg, 3.0)
    assert m["true_link"] == "base_link" and m["peak_contact_force_N"] > 5.0
    assert m["detected"] and first == [["f_ext_t"]] and m["false_alarms"] == 0
    assert m["detection_delay_s"] <= 0.15 + 1e-9
    assert m["isolated_link"] == "base_link"
    off, first_off = _push_through_com(cfg, None)
    assert off["peak_contact_force_N"] == pytest.approx(m["peak_contact_force_N"], rel=1e-9)   # (same run until then)
    assert not off["detected"] or (off["detection_delay_s"] > 3 * m["detection_delay_s"]
                                   and all(c.startswith("tau_ext_star") for c in first_off[0]))


@pytest.mark.parametrize("delay", [0, 1])
def test_unfired_pwm_periods_are_no_external_force(cfg, delay):
    """Every second thruster PWM period left unfired (what a --realtime plant node does
    with a command that came late, Simulation.actuator_fault): the observer integrates
    the thrust the actuators applied (/actuators/applied), so 6 s of contact_free_hold
    raise no alarm, at D = 0 and D = 1 (the applied command's stamp, t_k - D, is
    checked in test_actuation_delay.py). Fed the allocator's command instead, the same
    run raises one: each
    unfired period is a missing impulse of up to f_max * T the observer takes for an
    external push."""
    cfg = cfg.with_value("time.actuation_delay_ticks", delay)
    sc = load_scenario(REPO / "config/scenarios/contact_free_hold.yaml")

    def run(commanded: bool):
        sim = Simulation(cfg, sc, duration=6.0)
        periods = []

        def fault(k, cmd):
            if cmd.thruster_on_time is not None and cmd.thruster_on_time.any():
                periods.append(k)
                if len(periods) % 2 == 0:
                    return dataclasses.replace(cmd, thruster_on_time=None)
            return cmd
        sim.actuator_fault = fault
        if commanded:          # the observer's input before /actuators/applied
            finish = sim.pipeline.finish
            sim.pipeline.finish = lambda tick, applied: finish(tick, (tick.t_ns, tick.command))
        alarm_ticks = []
        sim.on_tick = lambda tr, out: alarm_ticks.append(out.residual.alarm_active)
        sim.run()
        return len(periods), sum(alarm_ticks)

    fired, alarm = run(commanded=False)
    assert fired > 50                 # (the hold controller fires: there are periods to leave out)
    assert alarm == 0
    if delay == 0:
        assert run(commanded=True)[1] > 20      # (ticks with the alarm on)
