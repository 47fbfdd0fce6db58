"""Control and actuation (issue 5): input-to-state behaviour, allocation accuracy,
collision handling with and without reaction, bad input."""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from spacebot.actuation.allocation import AllocationParams, ThrusterAllocator, VscmgSteering
from spacebot.actuation.allocator import CommandedThrust
from spacebot.control.controller import Controller
from spacebot.control.law import ControlParams, RobotState
from spacebot.control.margin import (joint_pd_spectral_radius, stable_up_to,
                                     worst_spectral_radius)
from spacebot.control.mode import HOLD, ModeState, ModeSwitcher, REACTION
from spacebot.model.robot import skew
from spacebot.model.vscmg import VscmgParams
from spacebot.plant.plant import ActuatorCommand, make_plant
from spacebot.plant.thrusters import ThrusterParams
from spacebot.runner.sim import Simulation
from spacebot.runner.sweeps import nominal_path_inertia
from spacebot.scenario import load_scenario, parse_scenario

from conftest import REPO

LINKS = ("base_link",) + tuple(f"link{i}" for i in range(1, 8))


def _angle(qa, qb):
    return np.linalg.norm(pin.log3((pin.Quaternion(qa).conjugate() * pin.Quaternion(qb)).toRotationMatrix()))


def test_iss_hold(cfg):
    """Hold, noise off: a bounded constant disturbance for 2 s keeps CoM, attitude and
    joint errors bounded; 20 s after it ends they are below 1 mm, 1e-4 rad, 1e-3 rad.
    Before it, the loop stays at rest."""
    doc = {"duration": 23.0, "noise": False, "actuator_nonidealities": False, "controller": "hold",
           "contacts": [{"type": "applied_force", "link": "link5", "point": [0.0222398, 0.0332474, 0.095],
                         "force": [-4, -10, -6], "start": 1.0, "duration": 2.0}]}
    sim = Simulation(cfg, parse_scenario(doc, "iss", link_names=LINKS))
    sim.keep_outputs = True
    sim.run()
    robot = sim.robot
    tr0 = sim.outputs[0][0]
    c0 = robot.com(robot.configuration(tr0.p_tb, tr0.quat_tb, tr0.q, tr0.gamma))

    def err(i):
        tr = sim.outputs[i][0]
        return (np.linalg.norm(robot.com(robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma)) - c0),
                _angle(tr0.quat_tb, tr.quat_tb), np.abs(tr.q - tr0.q).max())
    rest = err(199)
    assert max(rest) < 1e-9
    during = np.array([err(i) for i in range(200, 600, 10)])
    assert during[:, 0].max() < 0.2 and during[:, 1].max() < 0.1 and during[:, 2].max() < 0.1
    e = err(len(sim.outputs) - 1)
    assert e[0] < 1e-3 and e[1] < 1e-4 and e[2] < 1e-3


@pytest.mark.parametrize("f", [[2.0, 0.0, 0.0], [1.0, -3.0, 0.5], [0.3, 0.2, -6.0]])
def test_thruster_allocation_delivers_the_command(cfg, f):
    """Feasible force: the plant's thrusters (delay, rise/fall lag on) deliver the
    commanded mean force over the PWM periods within 2 %."""
    plant = make_plant(cfg, parse_scenario({"duration": 1, "controller": "none"}, "x"))
    alloc = ThrusterAllocator(ThrusterParams.from_config(cfg), AllocationParams.from_config(cfg))
    p0 = plant.momentum_world()[0]
    cmd = ActuatorCommand.zero(7, 4)
    periods = 4
    for k in range(periods * 10 + 10):
        cmd.thruster_on_time = alloc.allocate(np.asarray(f)).on_time if (k % 10 == 0 and k < periods * 10) else None
        plant.step_tick(cmd)
    R = pin.Quaternion(plant.q[3:7]).toRotationMatrix()
    delivered = R.T @ (plant.momentum_world()[0] - p0) / (periods * 0.05)
    np.testing.assert_allclose(delivered, f, atol=0.02 * np.linalg.norm(f))


def test_compiled_bvls_equals_scipys_bit_for_bit(cfg):
    """actuation/bvls_kernel.py against scipy's lsq_linear(method="bvls"), bit for bit:
    over the allocator's own problem (its weighted thruster matrix, bounds [0, f_max],
    forces from 0.01 N to beyond the thrusters' capacity) and over random dense
    problems of other shapes and bounds (both of scipy's loops, a free set emptied)."""
    from scipy.optimize import lsq_linear
    from spacebot.actuation.bvls_kernel import bvls
    alloc = ThrusterAllocator(ThrusterParams.from_config(cfg), AllocationParams.from_config(cfg))
    Aw, f_max = np.ascontiguousarray(alloc.Aw), alloc.tp.f_max
    rng = np.random.default_rng(21)
    for _ in range(1500):
        b = np.r_[rng.normal(size=3) * 10.0 ** rng.uniform(-2, 1.5), np.zeros(3)] * alloc.weights
        want = lsq_linear(Aw, b, bounds=(0.0, f_max), method="bvls").x
        assert np.array_equal(bvls(Aw, b, np.zeros(12), np.full(12, f_max), 1e-10), want), b
    for _ in range(1500):
        m, n = rng.integers(2, 9), rng.integers(2, 14)
        A, b = rng.normal(size=(m, n)), 3.0 * rng.normal(size=m)
        lo = rng.uniform(-1.0, 0.0, n)
        hi = lo + rng.uniform(0.1, 2.0, n)
        want = lsq_linear(A, b, bounds=(lo, hi), method="bvls").x
        assert np.array_equal(bvls(A, b, lo, hi, 1e-10), want), (m, n)
    with pytest.raises(ValueError, match="bvls"):
        bvls(Aw, np.zeros(5), np.zeros(12), np.full(12, f_max), 1e-10)


def test_zero_force_allocates_what_bvls_gives(cfg):
    """A zero base force skips the bounded least squares: its answer must be BVLS's own
    (no thrust, scale 1), and it must leave a remainder carried from the periods before
    as it is, to fire when later periods add to it."""
    from scipy.optimize import lsq_linear
    alloc = ThrusterAllocator(ThrusterParams.from_config(cfg), AllocationParams.from_config(cfg))
    u, alpha = alloc._solve(np.zeros(3))
    ref = lsq_linear(alloc.Aw, np.zeros(6), bounds=(0.0, alloc.tp.f_max), method="bvls").x
    assert alpha == 1.0 and np.array_equal(u, ref) and not u.any()
    first = alloc.allocate(np.r_[0.04, 0.0, 0.0])     # sub-minimum on-times: carried over
    carried = alloc.carry.copy()
    assert not first.on_time.any() and carried.any()
    a = alloc.allocate(np.zeros(3))                    # nothing added: the carry stays, unfired
    assert not a.clipped and a.scale == 1.0
    assert not a.on_time.any() and np.array_equal(alloc.carry, carried)
    # the small force's next periods add to the carry until it fires
    assert any(alloc.allocate(np.r_[0.04, 0.0, 0.0]).on_time.any() for _ in range(50))


def test_commanded_thrust_mean_is_the_pulse_train_integral(cfg):
    """The observer's commanded thrust (CommandedThrust.mean_wrench): the mean base wrench
    over an interval is the integral of the ideal pulse train (f_max on [t0, t0 + t_on)
    of each period) divided by the interval, for intervals inside one pulse, across a
    valve closing, across a period start, and before any command (zero)."""
    tp = ThrusterParams.from_config(cfg)
    ct = CommandedThrust(tp)
    A = tp.wrench_matrix()
    f0, m0 = ct.mean_wrench(0.0, 0.005)
    assert not f0.any() and not m0.any()
    rng = np.random.default_rng(3)
    T = tp.pwm_period
    on = [rng.uniform(0.0, T, tp.count) for _ in range(4)]
    for k, o in enumerate(on):
        ct.command(k * T, o)
    fine = np.arange(0.0, 4 * T, 1e-5) + 0.5e-5            # midpoints of a 10 us grid
    open_ = np.array([(fine[:, None] >= k * T) & (fine[:, None] < k * T + on[k][None, :])
                      for k in range(4)]).any(axis=0)      # (samples, thrusters)
    for t_a, t_b in [(3 * T + 0.001, 3 * T + 0.006), (2.6 * T, 3.4 * T), (1.9 * T, 3.9 * T)]:
        sel = (fine >= t_a) & (fine < t_b)
        expected = A @ (open_[sel].sum(axis=0) * 1e-5 * tp.f_max) / (t_b - t_a)
        f, m = ct.mean_wrench(t_a, t_b)
        np.testing.assert_allclose(np.r_[f, m], expected, atol=2e-4 * tp.f_max * np.abs(A).max() / (t_b - t_a) * 2)


def test_commanded_thrust_takes_each_period_once_in_start_order(cfg):
    """A period given twice (a re-sent applied command) counts once, and one that comes
    after a later one (served late) neither displaces the later one nor is lost: the
    means are those of the periods given once, in order, bit for bit. Appending in
    arrival order, the duplicate doubled a period's thrust and the late one pushed the
    newest period out of the kept three."""
    tp = ThrusterParams.from_config(cfg)
    T = tp.pwm_period
    rng = np.random.default_rng(5)
    on = [rng.uniform(0.1 * T, 0.9 * T, tp.count) for _ in range(5)]
    ref = CommandedThrust(tp)
    for k, o in enumerate(on):
        ref.command(k * T, o)
    assert np.abs(ref.mean_wrench(4.0 * T, 4.5 * T)[0]).max() > 0.0     # (the newest fires)
    for seq in ([0, 1, 2, 3, 4, 4],               # the newest twice
                [0, 1, 2, 3, 4, 1],               # an old one late: 2 must stay
                [0, 1, 1, 3, 2, 2, 4, 3]):        # both, and 2 after 3
        got = CommandedThrust(tp)
        for k in seq:
            got.command(k * T, on[k])
        for t_a, t_b in [(2.2 * T, 2.4 * T), (2.9 * T, 3.3 * T), (4.0 * T, 4.5 * T), (2.0 * T, 5.0 * T)]:
            for a, b in zip(got.mean_wrench(t_a, t_b), ref.mean_wrench(t_a, t_b)):
                assert np.array_equal(a, b), (seq, t_a / T, t_b / T)


def test_infeasible_force_is_clipped_along_itself(cfg):
    alloc = ThrusterAllocator(ThrusterParams.from_config(cfg), AllocationParams.from_config(cfg))
    f = np.array([30.0, 10.0, 0.0])
    a = alloc.allocate(f)
    assert a.clipped and 0 < a.scale < 1
    np.testing.assert_allclose(np.cross(a.force_b, f), 0.0, atol=1e-6 * 30)
    assert a.force_b @ f > 0


def test_clipping_lp_agrees_with_scipy_linprog(cfg):
    """The largest feasible scale of an over-capacity force (HiGHS through highspy) is
    scipy's ``linprog(method="highs")`` answer, an independent front end to the LP:
    alpha and every thruster force alike on 200 random forces of 20-200 N, each
    feasible (A u = alpha [f; 0], bounds kept) and maximal (a 1e-6 larger scale is not
    reachable by bounded least squares)."""
    from scipy.optimize import linprog, lsq_linear
    tp = ThrusterParams.from_config(cfg)
    alloc = ThrusterAllocator(tp, AllocationParams.from_config(cfg))
    n = tp.count
    rng = np.random.default_rng(4)
    for _ in range(200):
        f = rng.normal(size=3)
        f *= rng.uniform(20.0, 200.0) / np.linalg.norm(f)
        target = np.r_[f, np.zeros(3)]
        u, alpha = alloc._lp.solve(target)
        ref = linprog(np.r_[np.zeros(n), -1.0], A_eq=np.hstack([alloc.A, -target[:, None]]), b_eq=np.zeros(6),
                      bounds=[(0.0, tp.f_max)] * n + [(0.0, 1.0)], method="highs")
        assert ref.status == 0
        np.testing.assert_allclose(alpha, ref.x[n], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(u, ref.x[:n], atol=1e-9 * tp.f_max)
        assert 0.0 < alpha < 1.0 and np.all(u >= -1e-9) and np.all(u <= tp.f_max * (1 + 1e-9))
        np.testing.assert_allclose(alloc.A @ u, alpha * target, atol=1e-7 * np.linalg.norm(f))
        beyond = lsq_linear(alloc.A, (alpha + 1e-6) * target, bounds=(0.0, tp.f_max), method="bvls")
        assert np.linalg.norm(alloc.A @ beyond.x - (alpha + 1e-6) * target) > 1e-9 * np.linalg.norm(f)


def test_vscmg_torque_within_1_percent(cfg):
    """Away from singularity the steering law's commands produce the commanded torque
    (eq. 66) within 1 %."""
    vp, ap = VscmgParams.from_config(cfg), AllocationParams.from_config(cfg)
    st = VscmgSteering(vp, dataclasses.replace(ap, wheel_speed_gain=0.0, gimbal_null_gain=0.0))
    rng = np.random.default_rng(2)
    for _ in range(20):
        m_b = rng.normal(scale=5.0, size=3)
        w = rng.normal(scale=0.01, size=3)
        gamma = rng.uniform(-0.5, 0.5, 4)
        ww = np.full(4, vp.nominal_wheel_speed)
        gd, wd = st.command(m_b, w, gamma, ww)
        np.testing.assert_allclose(st.torque(gd, wd, w, gamma, ww), m_b, atol=0.01 * np.linalg.norm(m_b))


def _steering_numpy(st: VscmgSteering, m_b, omega_b, gamma, omega_w):
    """Eq. (67) in numpy from VscmgSteering's matrices and manipulability gradient (the
    form the compiled kernel replaced): the SR inverse, the null motion, the limits."""
    k = st.vp.count
    G, C, D, U_s = st.matrices(omega_b, gamma, omega_w)
    rhs = -(np.asarray(m_b, float) + skew(omega_b) @ (U_s @ (st.I_ws * omega_w)))
    GGt = G @ G.T
    h = st.I_ws * st.vp.nominal_wheel_speed
    lam = st.ap.sr_lambda0 * h ** 2 * np.exp(-st.ap.sr_mu * np.linalg.det(GGt) / h ** 6)
    Gsr = G.T @ np.linalg.inv(GGt + lam * np.eye(3))
    z = np.zeros(2 * k)
    if st.ap.wheel_speed_gain > 0:
        z[k:] = st.ap.wheel_speed_gain * (st.vp.nominal_wheel_speed - omega_w)
    if st.ap.gimbal_null_gain > 0:
        grad = st.manipulability_gradient(gamma, omega_w)
        z[:k] = st.ap.gimbal_null_gain * grad / np.linalg.norm(grad)
    x = Gsr @ rhs + (np.eye(2 * k) - Gsr @ G) @ z
    wlim = st.vp.wheel_torque_limit / st.I_ws
    return np.clip(x[:k], -st.vp.gimbal_rate_limit, st.vp.gimbal_rate_limit), np.clip(x[k:], -wlim, wlim)


@pytest.mark.parametrize("null_motion", [True, False])
def test_compiled_steering_equals_numpy_form(cfg, null_motion):
    """The compiled steering law (actuation/steering_kernel.py) equals its numpy form to
    rounding (closed-form 3x3 inverses against LAPACK's) over random torques, body rates,
    gimbal angles all round and wheel speeds from half to 1.5 times nominal, commands
    past the rate and torque limits included; a wrong-length input is a ValueError."""
    vp, ap = VscmgParams.from_config(cfg), AllocationParams.from_config(cfg)
    if not null_motion:
        ap = dataclasses.replace(ap, wheel_speed_gain=0.0, gimbal_null_gain=0.0)
    st = VscmgSteering(vp, ap)
    rng = np.random.default_rng(5)
    clipped = 0
    for _ in range(500):
        m_b = rng.normal(scale=rng.choice([0.1, 3.0, 300.0]), size=3)
        w = rng.normal(scale=0.05, size=3)
        gamma = rng.uniform(-np.pi, np.pi, 4)
        ww = vp.nominal_wheel_speed * rng.uniform(0.5, 1.5, 4)
        got, want = np.r_[st.command(m_b, w, gamma, ww)], np.r_[_steering_numpy(st, m_b, w, gamma, ww)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        clipped += np.isclose(np.abs(want[:4]), vp.gimbal_rate_limit).any()
    assert clipped > 10                                    # the limits were exercised
    with pytest.raises(ValueError, match="gamma must have 4 values"):
        st.command(m_b, w, gamma[:3], ww)


@pytest.mark.parametrize("gains, free_com, speed_limit", [("reaction", False, False), ("nominal", True, False),
                                                          ("reaction", False, True)])
def test_compiled_law_equals_numpy_form(cfg, robot, gains, free_com, speed_limit):
    """The compiled reaction law, actuator map (eqs. 35a-35b, 11) and rate limit
    (control/law_kernel.py) equal their numpy forms to rounding at random states and
    setpoints, read-only inputs (as a node's decoded messages are) included, with and
    without a CoM speed limit (control.com_speed_limit); the controller's single call
    (law.reaction_command) equals the three, bit for bit."""
    from spacebot.control.law import (Setpoint, kinematics, quaternion_error, reaction_command, reaction_law,
                                      to_actuator_space)
    from spacebot.control.law_kernel import rate_limited
    p = ControlParams.from_config(cfg, robot.n_arm)
    if speed_limit:
        # (0.1 m/s: v_ref = k_c e / d_c is over it for e > 0.25 m, here about half the time)
        p = dataclasses.replace(p, com_speed_limit=0.1)
    rng = np.random.default_rng(21 + free_com)
    limited = clipped = 0

    def ro(a):
        a = np.array(a, float)
        a.setflags(write=False)
        return a

    for _ in range(30):
        quat = rng.normal(size=4)
        s = RobotState(ro(rng.normal(size=3)), ro(quat / np.linalg.norm(quat)), ro(rng.normal(scale=0.1, size=3)),
                       ro(rng.normal(scale=0.05, size=3)), ro(rng.normal(scale=0.5, size=7)),
                       ro(rng.normal(scale=0.1, size=7)), ro(rng.normal(scale=0.3, size=4)),
                       ro(rng.normal(scale=0.1, size=4)), ro(np.full(4, 500.0)))
        qd = rng.normal(size=4)
        sp = Setpoint(None if free_com else ro(rng.normal(size=3)), ro(qd / np.linalg.norm(qd)),
                      ro(rng.normal(scale=0.5, size=7)), ro(rng.normal(scale=0.1, size=7)), gains)
        kin = kinematics(robot, s)
        c = kin.c
        f_t = np.zeros(3) if free_com else -p.k_c * (c.p_tc - sp.p_tc_d) - p.d_c * (c.Gamma[0:3, :] @ kin.nu)
        if speed_limit and not free_com:
            v_ref = p.k_c * (sp.p_tc_d - c.p_tc) / p.d_c
            if np.linalg.norm(v_ref) > p.com_speed_limit:
                f_t = p.d_c * (v_ref * (p.com_speed_limit / np.linalg.norm(v_ref)) - c.Gamma[0:3, :] @ kin.nu)
                clipped += 1
        eps, eta = quaternion_error(s.quat_tb, sp.quat_d)
        kq, dq = (p.nominal_k_q, p.nominal_d_q) if gains == "nominal" else (p.k_q, p.d_q)
        want = (f_t, -2.0 * p.k_att * eta * eps - p.d_att * s.omega_b, -kq * (s.q - sp.q_d) - dq * (s.qdot - sp.qdot_d))
        got = reaction_law(p, kin, s, sp)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-13 * max(1.0, np.abs(w).max()))
        f_b = c.R_tb.T @ want[0]
        want_b = (f_b, skew(c.p_bc) @ f_b + want[1], kin.Jv_bar_arm.T @ f_b + want[2])
        for g, w in zip(to_actuator_space(kin, *want), want_b):
            np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-13 * max(1.0, np.abs(w).max()))
        prev, x, d = rng.normal(size=7), rng.normal(size=7), 0.3
        np.testing.assert_array_equal(rate_limited(x, prev, d), prev + np.clip(x - prev, -d, d))
        # the controller's one call: the three stages' values bit for bit, with and
        # without a last command to limit the rate against
        dt = 0.005
        cmd = to_actuator_space(kin, *reaction_law(p, kin, s, sp))
        assert all(np.array_equal(g, w) for g, w in zip(reaction_command(p, kin, s, sp, None, dt), cmd))
        last = (ro(cmd[0] + rng.normal(size=3)), ro(cmd[1] + rng.normal(size=3)), ro(cmd[2] + rng.normal(size=7)))
        limits = (p.base_force_rate_limit * dt, p.base_torque_rate_limit * dt, p.joint_torque_rate_limit * dt)
        want_l = [rate_limited(x, prev, d) for x, prev, d in zip(cmd, last, limits)]
        got_l = reaction_command(p, kin, s, sp, last, dt)
        assert all(np.array_equal(g, w) for g, w in zip(got_l, want_l))
        limited += any(not np.array_equal(g, x) for g, x in zip(got_l, cmd))
    assert limited       # (the rate limit acted)
    assert bool(clipped) == (speed_limit and not free_com)     # (the speed limit acted)


def _nominal_numpy(nc, t, kin, s):
    """law.NominalController.setpoint's numpy form (before session 28 compiled its
    arithmetic, law_kernel.nominal_rates): (q_ref, qdot_ref), nc.q_ref advanced."""
    m, d = nc.robot.model, nc.data
    pin.computeJointJacobians(m, d, kin.q_full)
    X = d.oMi[nc.ee_joint] * nc.ee_in_joint
    J = pin.getJointJacobian(m, d, nc.ee_joint, pin.LOCAL_WORLD_ALIGNED)
    r = X.translation - d.oMi[nc.ee_joint].translation
    J = np.vstack([J[0:3] - skew(r) @ J[3:6], J[3:6]])
    cols = nc.robot.idx_v_arm
    J_plus = np.vstack([J[0:3, cols] - kin.c.R_tb @ kin.Jv_bar_arm, J[3:6, cols]])
    p_ce, R_te = X.translation - kin.c.p_tc, X.rotation.copy()
    p_d, v_d = nc.profile(t)
    e_R = pin.log3(nc.profile.R0 @ R_te.T)
    xdot = np.r_[v_d + nc.p.ik_gain * (p_d - p_ce), nc.p.ik_gain * e_R]
    qdot_ref = J_plus.T @ np.linalg.solve(J_plus @ J_plus.T + nc.p.ik_damping * np.eye(6), xdot)
    q_ref = nc.q_ref + nc.dt * qdot_ref
    nc.q_ref = s.q + np.clip(q_ref - s.q, -0.05, 0.05)
    return nc.q_ref.copy(), qdot_ref


def test_compiled_nominal_setpoint_equals_numpy_form(cfg, robot):
    """The nominal controller's resolved rates, compiled (law_kernel.nominal_rates),
    equal their numpy form bit for bit along 40 ticks of random states (read-only
    inputs, as a node's decoded messages are; the joints jumping by up to 0.1 rad, so
    the 0.05 rad band about them acts), and a NaN in the reference comes out as NaN, as
    numpy's clip keeps it (the controller then holds: non-finite setpoint)."""
    from spacebot.control.law import NominalController, kinematics
    p = ControlParams.from_config(cfg, robot.n_arm)
    task = load_scenario(REPO / "config/scenarios/contact_free_motion.yaml").nominal_task
    rng = np.random.default_rng(28)

    def ro(a):
        a = np.array(a, float)
        a.setflags(write=False)
        return a

    def state(q):
        quat = rng.normal(size=4)
        return RobotState(ro(rng.normal(size=3)), ro(quat / np.linalg.norm(quat)), ro(rng.normal(scale=0.1, size=3)),
                          ro(rng.normal(scale=0.05, size=3)), ro(q), ro(rng.normal(scale=0.1, size=7)),
                          ro(rng.normal(scale=0.3, size=4)), ro(rng.normal(scale=0.1, size=4)), ro(np.full(4, 500.0)))
    got_nc, want_nc = NominalController(p, robot, task, 0.005), NominalController(p, robot, task, 0.005)
    q, banded = rng.normal(scale=0.5, size=7), 0
    for k in range(40):
        s = state(q)
        kin = kinematics(robot, s)
        got = got_nc.setpoint(task.start + 0.05 * k, kin, s, s.quat_tb)
        if k == 0:
            want_nc.profile, want_nc.q_ref = got_nc.profile, s.q.copy()      # (set at the first tick)
        want = _nominal_numpy(want_nc, task.start + 0.05 * k, kin, s)
        assert np.array_equal(got.q_d, want[0]) and np.array_equal(got.qdot_d, want[1]), k
        banded += int(np.any(np.abs(got.q_d - s.q) == 0.05))
        q = q + rng.uniform(-0.1, 0.1, size=7)
    assert banded                                   # (the band acted)
    # a NaN reference (the state is checked before the controller gets here) stays NaN
    got_nc.q_ref = got_nc.q_ref.copy()
    got_nc.q_ref[3] = np.nan
    got = got_nc.setpoint(task.start + 2.0, kin, s, s.quat_tb)
    assert np.isnan(got.q_d[3]) and np.isfinite(np.delete(got.q_d, 3)).all()


def test_manipulability_gradient_matches_finite_differences(cfg):
    """The null-motion gradient of det(C0 C0^T) (Jacobi's formula) equals central
    differences of the manipulability at random gimbal angles and wheel speeds."""
    vp, ap = VscmgParams.from_config(cfg), AllocationParams.from_config(cfg)
    st = VscmgSteering(vp, ap)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(10):
        gamma = rng.uniform(-np.pi, np.pi, 4)
        ww = vp.nominal_wheel_speed * rng.uniform(0.8, 1.2, 4)
        fd = np.array([(st.manipulability(gamma + h * e, ww) - st.manipulability(gamma - h * e, ww)) / (2 * h)
                       for e in np.eye(4)])
        np.testing.assert_allclose(st.manipulability_gradient(gamma, ww), fd, rtol=1e-6,
                                   atol=1e-8 * np.abs(fd).max())


def test_non_finite_estimate_holds_then_zeroes(cfg, robot):
    sc = load_scenario(REPO / "config/scenarios/observer_validation.yaml")
    ctl = Controller(ControlParams.from_config(cfg, 7), robot, sc, 0.005)
    z3 = np.zeros(3)
    good = RobotState(z3, np.r_[0, 0, 0, 1.0], z3, np.r_[0.01, 0, 0], np.r_[0, .6, 0, -1.2, 0, .6, 0],
                      np.zeros(7), np.zeros(4), np.zeros(4), np.full(4, 500.0))
    mode = ModeState(HOLD, 0.0, "start")
    out = ctl.step(0.0, good, mode)
    bad = dataclasses.replace(good, omega_b=np.r_[np.nan, 0, 0])
    held = ctl.step(0.005, bad, mode)
    np.testing.assert_array_equal(held.m_b, out.m_b)
    assert held.fault
    zero = ctl.step(0.010, bad, mode)
    assert np.all(zero.f_b == 0) and np.all(zero.tau == 0)
    # inputs refused before a state exists (the node's conversions): the same policy
    ctl.step(0.015, good, mode)
    out = ctl.step(0.020, good, mode)
    held = ctl.reject("JointState.position: expected 7 values, got 6")
    np.testing.assert_array_equal(held.m_b, out.m_b)
    assert "expected 7 values" in held.fault
    zero = ctl.reject("JointState.position: expected 7 values, got 6")
    assert np.all(zero.f_b == 0) and np.all(zero.tau == 0)


def test_non_finite_setpoint_zero_force_attitude_held(cfg, robot):
    sc = load_scenario(REPO / "config/scenarios/observer_validation.yaml")
    ctl = Controller(ControlParams.from_config(cfg, 7), robot, sc, 0.005)
    z3 = np.zeros(3)
    s = RobotState(z3, np.r_[0, 0, 0, 1.0], z3, z3, np.r_[0, .6, 0, -1.2, 0, .6, 0],
                   np.zeros(7), np.zeros(4), np.zeros(4), np.full(4, 500.0))
    mode = ModeState(HOLD, 0.0, "start")
    ctl.step(0.0, s, mode)
    ctl.hold_sp.q_d = ctl.hold_sp.q_d * np.nan            # a corrupted setpoint
    tilted = dataclasses.replace(s, quat_tb=np.r_[0.01, 0, 0, 1.0] / np.linalg.norm([0.01, 0, 0, 1.0]))
    ctl.step(0.005, tilted, mode)                         # holds the last command one tick
    out = ctl.step(0.010, tilted, mode)
    assert "attitude held" in out.fault
    np.testing.assert_allclose(out.f_b, 0.0, atol=1e-12)
    assert out.m_b[0] < 0                                 # restoring torque about x


def test_mode_switcher_latch_and_requests():
    m = ModeSwitcher("nominal_with_reaction")
    s = m.step(1.0, True, 0.995, np.r_[0, -5.0, 0], np.zeros(7), np.zeros(3), np.zeros(7))
    assert s.mode == REACTION and s.latch.t_detect == 0.995
    ok, why = m.request("resume", 1.1)
    assert not ok and "alarm" in why
    m.step(2.0, False, None, None, None, np.zeros(3), np.zeros(7))
    assert m.state.mode == REACTION                      # latched
    s = m.step(2.005, False, None, None, None, np.zeros(3), np.zeros(7))
    assert not s.changed
    ok, _ = m.request("hold", 2.1)
    assert ok and m.state.mode == HOLD
    # a granted request is reported as the next step's change (published on change), once
    s = m.step(2.105, False, None, None, None, np.zeros(3), np.zeros(7))
    assert s.mode == HOLD and s.changed
    assert not m.step(2.110, False, None, None, None, np.zeros(3), np.zeros(7)).changed


@pytest.mark.parametrize("again", [False, True])
def test_new_alarm_in_reaction_starts_a_new_reaction_only_when_asked(again):
    """mode_switcher.react_to_new_alarm: an alarm that rises again in REACTION (the last
    one cleared: another contact) latches a new reaction, its own detection time, CoM
    and joints, its escape estimate escape_settle_time later; the alarm lasting does not,
    nor does any alarm without the option (the paper's one-shot reaction)."""
    m = ModeSwitcher("nominal_with_reaction", escape_settle_time=0.01, react_to_new_alarm=again)
    z = np.zeros(7)
    m.step(1.0, True, 0.995, None, None, np.r_[1.0, 0, 0], z)
    m.step(1.01, True, 0.995, np.r_[0, -5.0, 0], z, None, z)
    first = m.state.latch
    assert first.f_hat_t is not None and not m.switches(True)        # the alarm lasting: no new one
    m.step(1.5, False, None, None, None, None, z)
    assert m.switches(True) == again
    s = m.step(2.0, True, 1.995, np.r_[4.0, 0, 0], z, np.r_[2.0, 0, 0] if again else None, np.ones(7))
    assert s.mode == REACTION
    if not again:
        assert s.latch is first and not s.changed
        return
    assert s.changed and s.reason == "new collision alarm" and s.latch is not first
    assert s.latch.t_detect == 1.995 and s.latch.p_tc[0] == 2.0 and s.latch.q[0] == 1.0
    assert s.latch.f_hat_t is None                                     # 5 ms after detection: not yet
    s = m.step(2.005, True, 1.995, np.r_[4.0, 0, 0], z, None, np.ones(7))
    np.testing.assert_array_equal(s.latch.f_hat_t, [4.0, 0, 0])       # settled: the new estimate
    assert not m.switches(True)


def test_escape_latch_waits_for_a_period_mean_only_when_asked():
    """mode_switcher.escape_period_mean_wait: at escape_settle_time an estimate with no
    f_ext_t period mean (ContactEstimate.force_period_means 0) is passed over until the
    first estimate that has one, or until the wait runs out (then the estimate of that
    tick is latched, whatever it holds); one that has a period mean, or an unknown count
    (None), is latched at escape_settle_time as without the option (wait 0)."""
    z = np.zeros(7)

    def run(wait, counts):
        """The latch time and force for estimates every 5 ms from detection (0.995 s)
        with these period-mean counts; the force is the tick's index."""
        m = ModeSwitcher("nominal_with_reaction", escape_settle_time=0.1, escape_period_mean_wait=wait)
        m.step(0.995, True, 0.995, None, None, np.r_[1.0, 0, 0], z)
        for k, n in enumerate(counts, start=1):
            t = 0.995 + 0.005 * k
            s = m.step(t, True, 0.995, np.r_[float(k), 0, 0], z, None, z, n)
            if s.latch.f_hat_t is not None:
                return round(t - 0.995, 6), s.latch.f_hat_t[0]
        return None

    settle = 20                                    # ticks of 5 ms to escape_settle_time
    assert run(0.0, [0] * 40) == (0.1, settle)                         # the option off
    assert run(0.05, [1] * 40) == (0.1, settle)                        # a period mean already
    assert run(0.05, [None] * 40) == (0.1, settle)                     # not known: no wait
    assert run(0.05, [0] * 23 + [1] * 17) == (0.12, 24)                # the first with one
    assert run(0.05, [0] * 40) == (0.15, 30)                           # the wait runs out
    assert run(0.05, [0] * 10 + [1] * 30) == (0.1, settle)             # one before the settle time


def test_mode_stage_waits_only_for_an_isolator_that_keeps_period_means():
    """ModeStage passes the estimate's period-mean count only when the estimate says its
    isolator keeps f_ext_t period means (ContactEstimate.force_period_means_kept; the
    mode switcher reads no isolator config): from an isolator that keeps none (e.g.
    f_ext_t_rows: filtered) the count is always 0, and the latch would wait the whole
    escape_period_mean_wait for nothing."""
    from spacebot.config import Config
    from spacebot.model.robot import load_robot
    from spacebot.observer.contact import ContactEstimate
    from spacebot.runner.stages import ModeStage
    sc = load_scenario(REPO / "config/scenarios/collision_handling.yaml")
    z = np.zeros(7)
    latched = {}
    cfg = Config()
    stage = ModeStage(cfg, load_robot(cfg), sc)
    assert stage.core.escape_period_mean_wait > 0.0
    for kept in (True, False):
        stage = ModeStage(cfg, stage.robot, sc)
        est = ContactEstimate(True, "link1", np.zeros(3), np.zeros(3), np.r_[1.0, 0, 0], f_hat_t=np.r_[1.0, 0, 0],
                              force_period_means=0, force_period_means_kept=kept)
        for k in range(60):
            t_ns = 1_000_000_000 + 5_000_000 * k
            st = stage.step(t_ns, True, 1_000_000_000, est, z, np.r_[0.0, 0, 0, 1], np.zeros(3), z, np.zeros(4))
            if st.latch.f_hat_t is not None:
                latched[kept] = k
                break
    settle, wait = (round(stage.core.escape_settle_time / 0.005), round(stage.core.escape_period_mean_wait / 0.005))
    assert latched == {True: settle + wait, False: settle}


def test_mode_snapshot_is_a_full_independent_copy():
    """The controller gets the switcher's state of escape_delay_ticks earlier: its
    snapshot must equal the state in every field (a field added to ModeState or
    ReactionLatch and left out of the copy fails here) and keep its values when the
    switcher changes the state in place; the CoM is read at the switch only."""
    m = ModeSwitcher("nominal_with_reaction", escape_settle_time=0.01)
    assert m.switches(True) and not m.switches(False)
    with pytest.raises(ValueError, match="p_tc"):
        m.step(1.0, True, 0.995, None, None, None, np.zeros(7))
    m = ModeSwitcher("nominal_with_reaction", escape_settle_time=0.01)
    s0 = m.step(1.0, True, 0.995, None, None, np.r_[1.0, 2.0, 3.0], np.arange(7.0))
    assert not m.switches(True)                          # latched: no CoM needed any more
    snap = s0.snapshot()
    for f in dataclasses.fields(ModeState):
        a, b = getattr(snap, f.name), getattr(s0, f.name)
        assert (a is None) == (b is None) and (f.name == "latch" or a == b)
    for f in dataclasses.fields(type(s0.latch)):
        a, b = getattr(snap.latch, f.name), getattr(s0.latch, f.name)
        assert (a is None and b is None) or np.array_equal(a, b)
    assert snap.latch is not s0.latch
    m.step(1.02, True, 0.995, np.r_[0, -5.0, 0], np.ones(7), None, np.zeros(7))   # the latch fills in place
    assert s0.latch.f_hat_t is not None and snap.latch.f_hat_t is None
    m.step(1.03, True, 0.995, np.r_[0, -5.0, 0], np.ones(7), None, np.zeros(7))   # no change this step
    assert snap.changed and not s0.changed                # the snapshot keeps its own step's flag


def test_reaction_retreats_along_the_switch_motion_until_the_latch(cfg, robot):
    """Until the escape estimate is latched the joint setpoint is q_td - retreat_time
    qdot, qdot the joints' velocity at the controller's first REACTION tick (later ticks'
    velocities do not move it); the CoM is held at its detection value. With the latch,
    eqs. (59)-(60) from the detection pose, the retreat gone; retreat_time 0 holds the
    detection pose."""
    from spacebot.control.mode import ReactionLatch
    sc = load_scenario(REPO / "config/scenarios/collision_handling.yaml")
    p = ControlParams.from_config(cfg, 7)
    assert p.retreat_time > 0
    z3 = np.zeros(3)
    q_td = np.r_[0, .6, 0, -1.2, 0, .6, 0]
    qdot = np.r_[0.1, -0.2, 0.05, 0.3, 0.0, -0.1, 0.02]
    s = RobotState(z3, np.r_[0, 0, 0, 1.0], z3, z3, q_td + 0.001, qdot, np.zeros(4), np.zeros(4), np.full(4, 500.0))
    p_td = np.r_[0.1, 0.2, 0.3]
    waiting = ModeState(REACTION, 1.0, "collision alarm", ReactionLatch(0.995, p_td, q_td))
    ctl = Controller(p, robot, sc, 0.005)
    out = ctl.step(1.0, s, waiting)
    np.testing.assert_allclose(out.setpoint.q_d, q_td - p.retreat_time * qdot, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out.setpoint.p_tc_d, p_td)
    out = ctl.step(1.005, dataclasses.replace(s, qdot=-3 * qdot), waiting)      # the switch's qdot kept
    np.testing.assert_allclose(out.setpoint.q_d, q_td - p.retreat_time * qdot, rtol=0, atol=1e-15)
    f = np.r_[0.0, -5.0, 0.0]
    latched = ModeState(REACTION, 1.0, "collision alarm", ReactionLatch(0.995, p_td, q_td, f, np.zeros(7)))
    out = ctl.step(1.1, s, latched)
    np.testing.assert_allclose(out.setpoint.p_tc_d, p_td + p.bounce_com * f / 5.0, rtol=0, atol=1e-15)   # (59)
    dq = out.setpoint.q_d - q_td                                            # (60): bounce_joints long
    assert np.linalg.norm(dq) == pytest.approx(p.bounce_joints, rel=1e-12)
    hold = Controller(dataclasses.replace(p, retreat_time=0.0), robot, sc, 0.005)
    np.testing.assert_array_equal(hold.step(1.0, s, waiting).setpoint.q_d, q_td)
    # a glitch of 100 rad/s at the switch: the retreat is capped at the escape's length
    far = Controller(p, robot, sc, 0.005).step(1.0, dataclasses.replace(s, qdot=100 * qdot), waiting)
    dq = q_td - far.setpoint.q_d
    assert np.linalg.norm(dq) == pytest.approx(p.bounce_joints, rel=1e-12)
    np.testing.assert_allclose(dq / np.linalg.norm(dq), qdot / np.linalg.norm(qdot), rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def handling(cfg):
    out = {}
    for name in ("collision_handling", "collision_handling_no_reaction"):
        sim = Simulation(cfg, load_scenario(REPO / f"config/scenarios/{name}.yaml"))
        sim.keep_outputs = True
        out[name] = (sim, sim.run().metrics)
    return out


def test_collision_handling_with_and_without_reaction(handling):
    """Paper VI.C.2: with reaction one contact episode, impulse at least 50 % smaller and
    peak no higher than without; the CoM moves ~bounce (0.60 m) along the estimated force;
    the attitude error stays bounded and is below 1e-3 rad 10 s after separation."""
    sim, r = handling["collision_handling"]
    _, n = handling["collision_handling_no_reaction"]
    assert r["detected"] and r["isolated_link"] == "link5" and r["false_alarms"] == 0
    assert r["contact_episodes"] == 1
    assert r["contact_impulse_Ns"] <= 0.5 * n["contact_impulse_Ns"]
    assert r["peak_contact_force_N"] <= n["peak_contact_force_N"]
    assert np.linalg.norm(r["com_displacement_m"]) == pytest.approx(0.60, abs=0.1)
    latch = sim.pipeline.modes.core.state.latch
    d = np.asarray(r["com_displacement_m"])
    assert d @ latch.f_hat_t / (np.linalg.norm(d) * np.linalg.norm(latch.f_hat_t)) > 0.9
    assert r["max_attitude_error_rad"] < 0.02
    q0 = sim.outputs[0][0].quat_tb
    t_sep = max(tr.t_ns for tr, _ in sim.outputs if tr.contacts) * 1e-9
    after = [_angle(q0, tr.quat_tb) for tr, _ in sim.outputs if tr.t_ns * 1e-9 >= min(t_sep + 10, 12.0)]
    assert max(after) < 1e-3
    # thrusters idle in nominal mode while nothing touches the robot
    t_det = r["mode_switch_time_s"]
    assert all(np.all(tr.thruster_force == 0) for tr, _ in sim.outputs if tr.t_ns * 1e-9 < t_det)
    # bumpless: the commanded joint torque never changes faster than the documented limit
    p = sim.pipeline.controller.core.p
    tau = np.array([o.control.tau for _, o in sim.outputs])
    assert np.abs(np.diff(tau, axis=0)).max() <= p.joint_torque_rate_limit * 0.005 + 1e-9
    # without reaction the robot keeps pushing: the force builds up
    assert n["peak_contact_force_N"] > 4 * r["peak_contact_force_N"]


def test_com_speed_limit_bounds_the_robots_momentum(cfg, handling):
    """control.com_speed_limit (beyond the paper) on collision_handling: with (35a) as
    written the escape to eq. (59)'s point carries the CoM at over 0.12 m/s (the
    critically damped step of 0.6 m peaks at 0.6 omega_n / e = 0.17 m/s unsaturated,
    0.147 m/s measured); at 0.1 m/s the CoM never moves faster than that (5 %: the loop
    runs on the velocity filter's estimate; 2.4 % measured), the contact is the same bit
    for bit (the thrusters saturate at first either way), and the CoM still ends up 0.6 m
    along the estimate, at rest, without overshoot."""
    def com_speed(sim):
        p = np.array([tr.p_tc for tr, _ in sim.outputs])
        return np.linalg.norm(np.diff(p, axis=0), axis=1) / sim.time.tick
    step, r_step = handling["collision_handling"]
    sim = Simulation(cfg.with_value("control.com_speed_limit", 0.1),
                     load_scenario(REPO / "config/scenarios/collision_handling.yaml"), duration=16.0)
    sim.keep_outputs = True
    r = sim.run().metrics
    assert com_speed(step).max() > 0.12
    v = com_speed(sim)
    assert v.max() <= 0.105 and v[-40:].max() < 0.005
    for k in ("peak_contact_force_N", "contact_impulse_Ns", "contact_episodes", "isolated_link"):
        assert r[k] == r_step[k], k
    f_hat = sim.pipeline.modes.core.state.latch.f_hat_t
    u = f_hat / np.linalg.norm(f_hat)
    p0 = sim.outputs[0][0].p_tc
    along = np.array([(tr.p_tc - p0) @ u for tr, _ in sim.outputs])
    assert along[-1] == pytest.approx(0.60, abs=0.02) and along.max() <= along[-1] + 0.005


def test_debris_strike_with_and_without_reaction(cfg):
    """Beyond the paper: a free 13 kg sphere drifting into the arm at rest
    (debris_strike.yaml). Both runs meet the same contact (link4, detected in 35 ms, no
    false alarm); the robot and the sphere exchange the impulse, so the sphere leaves
    slower than it came. Without reaction the held arm meets it twice; with the reaction
    once, the impulse at least 40 % smaller (measured 0.431 against 0.972 N s)."""
    out = {}
    for name in ("debris_strike", "debris_strike_no_reaction"):
        sim = Simulation(cfg, load_scenario(REPO / f"config/scenarios/{name}.yaml"))
        out[name] = (sim, sim.run().metrics)
    (sim, r), (_, n) = out["debris_strike"], out["debris_strike_no_reaction"]
    for m in (r, n):
        assert m["detected"] and m["true_link"] == m["isolated_link"] == "link4" and m["false_alarms"] == 0
        assert m["detection_delay_s"] <= 0.05
    assert n["contact_episodes"] == 2 and r["contact_episodes"] == 1
    assert r["contact_impulse_Ns"] <= 0.6 * n["contact_impulse_Ns"]
    v0 = np.asarray(sim.scenario.obstacles[0].velocity)
    assert np.linalg.norm(sim.plant.contacts.obstacle_v[0]) < 0.9 * np.linalg.norm(v0)


def _first_tick(outputs, pred):
    return next(k for k, (_, o) in enumerate(outputs) if pred(o))


@pytest.mark.parametrize("escape_delay", [0, 1, 2])
def test_reaction_starts_escape_delay_ticks_after_the_mode_switch(cfg, escape_delay):
    """time.escape_delay_ticks = E: the controller at t_k acts on the mode switcher's
    output of t_{k-E}; collision_handling up to just after the detection (2.995 s): the
    controller's first reaction setpoint comes exactly E ticks after the switch to
    REACTION, which itself does not move (the detection branch is upstream of the delay)."""
    c = cfg.with_value("time.escape_delay_ticks", escape_delay)
    sim = Simulation(c, load_scenario(REPO / "config/scenarios/collision_handling.yaml"), duration=3.05)
    sim.keep_outputs = True
    r = sim.run().metrics
    assert r["mode_switch_time_s"] == pytest.approx(2.995, abs=1e-9)
    k_mode = _first_tick(sim.outputs, lambda o: o.mode.mode == REACTION)
    k_ctl = _first_tick(sim.outputs, lambda o: o.control.setpoint.joint_gains == "reaction")
    assert k_mode == 599 and k_ctl - k_mode == escape_delay
    # before it the controller tracked the nominal path, on the initial mode at t < t_E too
    assert all(o.control.setpoint.joint_gains == "nominal" for _, o in sim.outputs[:k_ctl])


@pytest.mark.parametrize("delay_ticks", [0, 1, 2])
def test_nominal_controller_tracks_the_ee_trapezoid(cfg, delay_ticks):
    """Section V.D / ref. [29], contact_free_motion (noise on, excitation on), first 10 s
    (the whole 0.30 m move and its stop): the true end effector relative to the true CoM
    follows the trapezoid the controller set at its first tick within 1 mm, its
    orientation within 3e-3 rad, and the arm moves smoothly (joint-rate change per tick,
    RMS over the last 2 s, below 0.02 rad/s: a 25 Hz oscillation of 0.025 rad/s
    amplitude would exceed it) with 0, 1 and 2 ticks of actuation delay. The nominal
    damping of config/control.yaml was chosen for that margin (control/margin.py): with
    the earlier 30, 30, 20, 20, 1, 1, 0.2 the arm oscillated from 6.4 s at one tick of
    delay (orientation error 1.0e-2 rad, joint-rate change 0.20 rad/s per tick), with
    15, 30, 10, 10, 1, 1, 0.2 from 1.7 s at two ticks (false alarm at 8.7 s)."""
    c = cfg.with_value("time.actuation_delay_ticks", delay_ticks)
    sim = Simulation(c, load_scenario(REPO / "config/scenarios/contact_free_motion.yaml"), duration=10.0)
    r, ee = sim.robot, sim.robot.robot.ee_link
    err_p, err_r, qdot = [], [], []

    def on_tick(tr, out):
        profile = sim.pipeline.controller.core.nominal.profile     # set at the first tick
        X = r.link_placements(r.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))[ee]
        p_d, _ = profile(tr.t_ns * 1e-9)
        err_p.append(np.linalg.norm(X.act(r.robot.ee_offset) - tr.p_tc - p_d))
        err_r.append(np.linalg.norm(pin.log3(profile.R0 @ X.rotation.T)))
        qdot.append(tr.qdot.copy())
    sim.on_tick = on_tick
    m = sim.run().metrics
    dqdot_rms = np.sqrt(np.mean(np.diff(np.array(qdot), axis=0)[-400:] ** 2, axis=0))   # [rad/s per tick]
    print(f"D={delay_ticks}: EE {max(err_p) * 1e3:.3f} mm, orientation {max(err_r):.2e} rad, "
          f"joint-rate change {dqdot_rms.max():.2e} rad/s per tick")
    assert m["false_alarms"] == 0
    assert max(err_p) < 1e-3
    assert max(err_r) < 3e-3
    p_end, _ = sim.pipeline.controller.core.nominal.profile(10.0)
    assert np.linalg.norm(p_end - sim.pipeline.controller.core.nominal.profile.p0) == pytest.approx(0.30)
    assert dqdot_rms.max() < 0.02


def _joint_rate_onset(qdot: np.ndarray, h: float, level: float = 0.01) -> float | None:
    """First time [s] a 0.5 s window's RMS joint-rate change per tick passes ``level``
    [rad/s per tick] on any joint (the onset of a sampled-loop oscillation)."""
    d = np.diff(qdot, axis=0)
    w = 100
    for i in range(0, len(d) - w + 1, w // 4):
        if np.sqrt(np.mean(d[i:i + w] ** 2, axis=0)).max() > level:
            return (i + w) * h
    return None


def test_joint_pd_delay_model_agrees_with_the_simulation(cfg):
    """control/margin.py, the linearised sampled joint PD loop on the free-floating arm
    inertia S(q), against the closed loop (contact_free_motion, first 10 s):

    - with the config's nominal damping it is stable up to two ticks of actuation delay
      at every configuration of the path (spectral radius <= 0.985; the simulations of
      test_nominal_controller_tracks_the_ee_trapezoid at 0, 1, 2 ticks are smooth) and
      unstable at three everywhere (the margin is two ticks, not more); at one tick it
      stays stable with the arm inertia scaled by 0.6 and 1.2 (model error, payload);
    - with the earlier damping 30, 30, 20, 20, 1, 1, 0.2 at one tick it turns unstable
      part-way along the path, and the simulation of those gains starts to oscillate
      within 0.75 s after that point (not before the model's crossing - 0.25 s, and not
      never)."""
    h = 0.005
    path, _, p = nominal_path_inertia(cfg)             # the nominal motion (smooth: D = 0)
    S_path = [S for _, S in path]
    k_q, d_q = p.nominal_k_q, p.nominal_d_q
    worst = worst_spectral_radius(S_path, k_q, d_q, h, range(4))
    assert max(worst[D] for D in (0, 1, 2)) <= 0.985 and stable_up_to(worst) == 2
    assert min(joint_pd_spectral_radius(S, k_q, d_q, h, 3) for S in S_path) > 1.0
    for scale in (0.6, 1.2):
        assert worst_spectral_radius(S_path, k_q, d_q, h, [1], inertia_scale=scale)[1] < 1.0, scale

    old_d_q = [30.0, 30.0, 20.0, 20.0, 1.0, 1.0, 0.2]
    old_path, qdot, _ = nominal_path_inertia(cfg.with_value("time.actuation_delay_ticks", 1)
                                             .with_value("control.nominal_d_q", old_d_q))
    # (up to the crossing the old run follows the nominal path: it has not started to oscillate)
    t_cross = next(t for t, S in old_path if joint_pd_spectral_radius(S, k_q, np.array(old_d_q), h, 1) > 1.0)
    t_onset = _joint_rate_onset(qdot, h)
    print(f"old damping, one tick: model unstable from {t_cross:.2f} s, simulated oscillation from {t_onset} s")
    assert 1.0 < t_cross < 9.0
    assert t_onset is not None and t_cross - 0.25 <= t_onset <= t_cross + 0.75


def test_joint_pd_spectral_radius_matches_the_transfer_function():
    """control/margin.py (state space, exact ZOH by the matrix exponential) against an
    independent derivation on one joint: the ZOH transfer functions of I qddot = u,
    q/u = (h^2 / 2I)(z + 1)/(z - 1)^2 and qdot/u = (h / I)/(z - 1), under
    u_k = -(k q_{k-D} + d qdot_{k-D}), give the characteristic polynomial
    z^D (z - 1)^2 + (k h^2 / 2I)(z + 1) + (d h / I)(z - 1); the radius is its largest
    root's modulus, stable and unstable cases alike. With a diagonal inertia the joints
    decouple: the radius is the largest of the joints' own."""
    h = 0.005
    cases = [(0.02, 10.0, 0.5), (0.003, 2.0, 0.3), (1.44, 300.0, 28.0), (0.21, 300.0, 30.0)]
    for D in range(4):
        radii = []
        for inertia, k, d in cases:
            rho = joint_pd_spectral_radius(np.array([[inertia]]), np.array([k]), np.array([d]), h, D)
            poly = np.polymul(np.r_[1.0, np.zeros(D)], [1.0, -2.0, 1.0])
            poly = np.polyadd(poly, np.polyadd(k * h * h / (2 * inertia) * np.array([1.0, 1.0]),
                                               d * h / inertia * np.array([1.0, -1.0])))
            assert rho == pytest.approx(max(abs(np.roots(poly))), rel=1e-7), (D, inertia, k, d)
            radii.append(rho)
        I, K, Dd = (np.array(c) for c in zip(*cases))
        assert joint_pd_spectral_radius(np.diag(I), K, Dd, h, D) == pytest.approx(max(radii), rel=1e-9)
    # both sides of 1 occur among these cases (the check covers stable and unstable loops)
    assert joint_pd_spectral_radius(np.array([[0.003]]), np.array([2.0]), np.array([0.3]), h, 3) > 1.0
    assert joint_pd_spectral_radius(np.array([[1.44]]), np.array([300.0]), np.array([28.0]), h, 0) < 1.0
    assert stable_up_to({0: 0.9, 1: 0.99, 2: 1.01, 3: 0.95}) == 1
    assert stable_up_to({0: 1.2, 1: 0.9}) is None
    with pytest.raises(ValueError):
        joint_pd_spectral_radius(np.array([[0.02]]), np.array([1.0]), np.array([0.1]), h, -1)


def test_compiled_pwm_pulses_equal_the_numpy_form(cfg):
    """ThrusterAllocator.allocate's pulses (thruster_kernel.pwm_pulses, compiled) against
    the numpy form they replaced, bit for bit, over 300 PWM periods of random forces
    (feasible, beyond capacity: the LP, and none) with the carry running on: impulse =
    u T + carry, on = t_on where t_on >= min_on_time else 0 (t_on from
    on_time_for_impulse), delivered = pulse_impulses(on) where fired, carry =
    min(impulse - delivered, f_max T), the mean wrench A delivered / T."""
    tp = ThrusterParams.from_config(cfg)
    alloc = ThrusterAllocator(tp, AllocationParams.from_config(cfg))
    rng = np.random.default_rng(4)
    carry = alloc.carry.copy()
    for i in range(300):
        f_b = rng.normal(0.0, (0.5, 3.0, 30.0)[i % 3], 3) * (i % 7 != 0)
        u, _ = alloc._solve(np.asarray(f_b, float))
        T, fmax = tp.pwm_period, tp.f_max
        impulse = u * T + carry
        t_on = tp.on_time_for_impulse(impulse)
        fire = t_on >= tp.min_on_time
        on = np.where(fire, t_on, 0.0)
        delivered = np.where(fire, tp.pulse_impulses(on), 0.0)
        carry = np.minimum(impulse - delivered, fmax * T)
        mean = alloc.A @ (delivered / T)
        a = alloc.allocate(f_b)
        assert np.array_equal(a.on_time, on) and np.array_equal(alloc.carry, carry)
        assert np.array_equal(a.force_b, mean[0:3]) and np.array_equal(a.torque_b, mean[3:6])
    assert carry.any()          # (sub-minimum remainders were carried)
