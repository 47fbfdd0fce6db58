"""Plant physics acceptance (issue 2, section 4): conservation laws, energy/work,
agreement with MuJoCo, and the thruster pulse impulse."""
from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from spacebot.plant.plant import OBSTACLE_SKIP_ACCELERATION, ActuatorCommand, make_plant
from spacebot.plant.thrusters import ThrusterBank, ThrusterParams
from spacebot.scenario import parse_scenario
from spacebot.timing import TimeParams

from mujoco_model import mjcf_from_urdf

_KP = np.array([30.0, 30.0, 20.0, 20.0, 1.0, 1.0, 0.2])     # [N m/rad]
_KD = np.array([5.0, 5.0, 3.0, 3.0, 0.3, 0.3, 0.05])       # [N m s/rad]


def _scenario(**kw):
    doc = {"duration": 10.0, "controller": "none", "noise": False}
    doc.update(kw)
    return parse_scenario(doc, "test")


def _zero_linear_momentum(plant):
    """Choose v_b so that the system CoM is at rest: v_b = -(omega_b x p_bc + Jv_bar qdot)."""
    c = plant.robot.centroidal(plant.q)
    v = plant.v.copy()
    v[0:3] = -(np.cross(v[3:6], c.p_bc) + c.Jv_bar @ v[6:])
    plant.set_state(v=v)


def _drive(plant, seconds, k0=0):
    """Arbitrary arm and VSCMG motion: joints track sinusoids with a PD law, gimbal-rate
    and wheel-acceleration commands are sinusoids. Internal torques only."""
    q0 = plant.truth().q.copy()
    cmd = ActuatorCommand.zero(7, 4)
    for k in range(k0, k0 + int(round(seconds * 200))):
        t = k * 0.005
        tr = plant.truth()
        q_d = q0 + 0.3 * np.sin(2 * np.pi * 0.3 * t + np.arange(7))
        cmd.joint_torque = _KP * (q_d - tr.q) - _KD * tr.qdot
        cmd.gimbal_rate = 0.1 * np.cos(2 * np.pi * 0.3 * t + np.arange(4))
        cmd.wheel_accel = 3.0 * np.cos(2 * np.pi * 0.2 * t + np.arange(4))
        plant.step_tick(cmd)


@pytest.fixture(scope="module")
def free_run(cfg):
    """10 s of joint and VSCMG motion, thrusters off, no contact, initial spin."""
    plant = make_plant(cfg, _scenario(initial={"base_angular_velocity": [0.01, -0.02, 0.015]}))
    plant.track_work = True
    _zero_linear_momentum(plant)
    start = dict(com=plant.truth().p_tc, mom=plant.momentum_world(), ke=plant.kinetic_energy())
    _drive(plant, 10.0)
    return plant, start


def test_com_stays_put(free_run):
    """No external force: the system CoM drifts less than 1e-9 m over 10 s."""
    plant, start = free_run
    assert np.linalg.norm(plant.truth().p_tc - start["com"]) < 1e-9
    assert np.linalg.norm(plant.momentum_world()[0]) < 1e-9      # linear momentum [N s]


def test_angular_momentum_conserved(free_run):
    """Angular momentum about the CoM, in T, constant to 1e-9 relative over 10 s (the
    wheels hold 12.6 N m s each, so this also checks the rotor coupling)."""
    plant, start = free_run
    H0 = start["mom"][1]
    H1 = plant.momentum_world()[1]
    assert np.linalg.norm(H1 - H0) / np.linalg.norm(H0) < 1e-9


def test_energy_equals_work(free_run):
    """Torques only: Delta KE equals the work of joint, gimbal and wheel torques to 1e-6
    relative (work accumulated exactly as tau . Delta q per held-torque step)."""
    plant, start = free_run
    dke = plant.kinetic_energy() - start["ke"]
    assert abs(plant.work) > 1e-3
    assert abs(dke - plant.work) < 1e-6 * max(abs(plant.work), abs(dke))


def test_agrees_with_mujoco(cfg):
    """Free-floating base+arm (VSCMG welded to the base, gravity off) against MuJoCo
    (RK4, same 1 ms step, MJCF built independently from the URDF): base pose and joint
    angles agree to 1e-6 over 2 s of the same torque profile."""
    plant = make_plant(cfg, _scenario(), lock_vscmg=True)
    robot = plant.robot
    mj = mujoco.MjModel.from_xml_string(mjcf_from_urdf(robot.robot.urdf, robot.vscmg))
    md = mujoco.MjData(mj)
    q_init = plant.truth().q
    md.qpos[:] = 0.0
    md.qpos[3] = 1.0                       # w x y z
    md.qpos[7:] = q_init
    mujoco.mj_forward(mj, md)
    amp = np.array([2.0, 2.0, 1.0, 1.0, 0.05, 0.05, 0.01])
    cmd = ActuatorCommand.zero(7, 0)
    for k in range(400):
        tau = amp * np.sin(2 * np.pi * 0.5 * k * 0.005 + np.arange(7))
        cmd.joint_torque = tau
        plant.step_tick(cmd)
        md.qfrc_applied[:] = 0.0
        md.qfrc_applied[6:] = tau
        for _ in range(5):
            mujoco.mj_step(mj, md)
    tr = plant.truth()
    quat_mj = md.qpos[3:7]                 # w x y z
    quat_pin = np.r_[tr.quat_tb[3], tr.quat_tb[:3]]
    if quat_mj @ quat_pin < 0:
        quat_mj = -quat_mj
    assert np.abs(tr.q - q_init).max() > 0.05           # the arm really moved
    np.testing.assert_allclose(tr.p_tb, md.qpos[0:3], atol=1e-6)
    np.testing.assert_allclose(quat_pin, quat_mj, atol=1e-6)
    np.testing.assert_allclose(tr.q, md.qpos[7:], atol=1e-6)


def _pair_pulse(cfg, on_time, nonideal=True):
    """Fire the +x thruster pair (pure force) for one PWM period; |Delta p| [N s]."""
    plant = make_plant(cfg, _scenario(actuator_nonidealities=nonideal))
    p0 = plant.momentum_world()[0]
    on = np.zeros(plant.thrusters.p.count)
    on[[0, 1]] = on_time                   # t01, t02: +x force, symmetric about B
    cmd = ActuatorCommand.zero(7, 4)
    cmd.thruster_on_time = on
    plant.step_tick(cmd)
    cmd.thruster_on_time = None
    for _ in range(29):                    # 150 ms: > 30 tau_fall after the valve closes
        plant.step_tick(cmd)
    return plant, np.linalg.norm(plant.momentum_world()[0] - p0)


@pytest.mark.parametrize("on_time", [0.002, 0.02, 0.05])
def test_thruster_pulse_impulse(cfg, on_time):
    """A pulse delivers f_max [t_on - tau_r (1 - e^(-t_on/tau_r))] + f(t_on) tau_f, exactly
    (to 1e-6 relative), whatever the valve delay and the 1 ms step."""
    plant, J = _pair_pulse(cfg, on_time)
    expected = 2 * plant.thruster_params.pulse_impulse(on_time)
    assert J == pytest.approx(expected, rel=1e-6)


def test_thruster_dead_zone(cfg):
    """On-times below min_on_time produce nothing; ideal thrusters give f_max t_on."""
    p = ThrusterParams.from_config(cfg)
    _, J = _pair_pulse(cfg, 0.5 * p.min_on_time)
    assert J == 0.0
    _, J = _pair_pulse(cfg, 0.013, nonideal=False)
    assert J == pytest.approx(2 * p.f_max * 0.013, rel=1e-6)


def test_thruster_lag_against_fine_integration(cfg):
    """The exact piecewise-exponential mean force agrees with a 1 us forward-Euler
    integration of df/dt = (f_max u - f)/tau (first-order error ~1e-3 relative)."""
    p = ThrusterParams.from_config(cfg)
    bank = ThrusterBank(p)
    on = np.zeros(p.count)
    on[0] = 0.0137
    bank.command(0.0, on)
    means = [bank.advance(k * 1_000_000, 1e-3)[0][0, 0] for k in range(40)]
    dt, f, fine = 1e-6, 0.0, []
    for k in range(40):
        acc = 0.0
        for j in range(1000):
            t = k * 1e-3 + j * dt
            u = 1.0 if p.valve_delay <= t < p.valve_delay + 0.0137 else 0.0
            tau = p.tau_rise if u else p.tau_fall
            acc += f * dt
            f += dt * (p.f_max * u - f) / tau
        fine.append(acc / 1e-3)
    np.testing.assert_allclose(means, fine, atol=3e-3 * p.f_max)
    assert means[7] == 0.0 and means[8] > 0.0       # nothing before the 8 ms valve delay


def _sphere_off_base(cfg, gap, **obstacle):
    """A scenario (no control, noise off) with a 5 cm sphere ``gap`` [m] beyond the
    base's +x face, on its centre line; obstacle keys added (velocity, mass, damping)."""
    from spacebot.observer.isolation import link_geometries
    plant0 = make_plant(cfg, _scenario())
    geo = link_geometries(plant0.robot)["base_link"]
    X = plant0.robot.link_placements(plant0.q)["base_link"]
    center = X.act(geo.center + np.array([geo.half[0] + 0.05 + gap, 0.0, 0.0]))
    ob = {"type": "obstacle", "shape": "sphere", "center": center.tolist(), "radius": 0.05,
          "stiffness": 2000.0, "damping": 20.0}
    ob.update(obstacle)
    return lambda **kw: _scenario(contacts=[ob], **kw)


def _sphere_ahead_of_wrist(cfg, gap, joint_velocities):
    """A scenario (no control, noise off) whose arm starts at ``joint_velocities``
    [rad/s] with a fixed 5 cm sphere ``gap`` [m] beyond link7's bounding sphere, along
    the way its centre moves at t = 0."""
    plant0 = make_plant(cfg, _scenario(initial={"joint_velocities": joint_velocities}))
    r = plant0.robot
    pin.forwardKinematics(r.model, r.data, plant0.q, plant0.v)
    j = r.link_joint["link7"]
    go = next(g for g in r.geom.geometryObjects if g.parentJoint == j)
    go.geometry.computeLocalAABB()
    c_j = go.placement.act(np.asarray(go.geometry.aabb_center))      # in joint 7's frame
    X, vel = r.data.oMi[j], r.data.v[j]
    u = X.rotation @ (vel.linear + np.cross(vel.angular, c_j))
    center = X.act(c_j) + u / np.linalg.norm(u) * (float(go.geometry.aabb_radius) + 0.05 + gap)
    ob = {"type": "obstacle", "shape": "sphere", "center": center.tolist(), "radius": 0.05,
          "stiffness": 2000.0, "damping": 20.0}
    return _scenario(contacts=[ob], initial={"joint_velocities": joint_velocities})


def _coast(plant, ticks, counts=lambda c: True):
    """Zero commands for ``ticks`` ticks: (states [q, nu] after each tick, the summed
    force of the tick's last-step contacts that ``counts`` keeps [N, T])."""
    states, forces = [], []
    for _ in range(ticks):
        plant.step_tick(ActuatorCommand.zero(7, 4))
        states.append(np.r_[plant.q, plant.v])
        forces.append(sum((c.force_world for c in plant.truth().contacts if counts(c)), np.zeros(3)))
    return np.array(states), np.array(forces)


def _runs_with_and_without_skip(cfg, sc, ticks=160, counts=lambda c: True):
    """:func:`_coast` with the obstacle skip on, then off: per run (states, forces, how
    many contact evaluations computed the obstacle distances)."""
    runs = []
    for skip in (True, False):
        plant = make_plant(cfg, sc)
        plant.skip_far_obstacles = skip
        queries = []
        evaluate = plant.contacts.evaluate

        def counted(*a, obstacles=True, _ev=evaluate, _q=queries):
            _q.append(obstacles)
            return _ev(*a, obstacles=obstacles)
        plant.contacts.evaluate = counted
        runs.append((*_coast(plant, ticks, counts), sum(queries)))
    return runs


@pytest.mark.parametrize("mover", ["base", "obstacle", "free_obstacle", "arm"])
def test_far_obstacle_skip_is_exact(cfg, mover):
    """The plant skips an obstacle's distances for the rest of a tick when no point of
    the robot can reach it (speed bound, plus the obstacle's speed): a base moving at
    0.2 m/s into a sphere 10 cm beyond its +x face, the sphere moving so into the base
    at rest (infinitely heavy, or a free 2 kg one), or the arm swung by joint 2 at
    0.5 rad/s into a sphere ahead of the wrist (the per-joint lever arms of
    contacts._reach_bounds) gives bit for bit the same states and contact forces as
    evaluating the distances at every plant step, with fewer evaluations."""
    if mover == "base":
        sc = _sphere_off_base(cfg, 0.10)(initial={"base_linear_velocity": [0.2, 0.0, 0.0]})
    elif mover == "arm":
        sc = _sphere_ahead_of_wrist(cfg, 0.05, [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    else:
        sc = _sphere_off_base(cfg, 0.10, velocity=[-0.2, 0.0, 0.0],
                              **({"mass": 2.0} if mover == "free_obstacle" else {}))()
    (s1, f1, n1), (s2, f2, n2) = _runs_with_and_without_skip(cfg, sc)   # 0.8 s: closing in, bounce, away
    assert np.abs(f2).max() > 5.0                     # the contact happened
    assert np.array_equal(s1, s2) and np.array_equal(f1, f2)
    assert n2 == 160 * 5 and n1 < 0.45 * n2           # every plant step vs most skipped (337 of 800
    # for the base, 303 for the arm; with 1 mm in hand instead of skip_margin's 4 mm 322
    # and 262, the arm's 689 with the whole robot's reach as every joint's lever arm,
    # and the base's 412 with the skip within a tick only)


def test_obstacle_skip_is_exact_under_an_applied_force(cfg):
    """A scenario's applied force has no acceleration bound, so the plant does not skip
    an obstacle's distances in a tick in which one acts: a 1 kN, 5 ms blow on link7 at
    rest (~1100 m/s^2 along its most mobile direction, M^-1 through the point's
    Jacobian) drives it into a sphere 6 mm away within that first tick. The states and
    forces are bit for bit those of evaluating the distances at every step, with fewer
    evaluations. (The skip's bound alone, 4 mm for 320 m/s^2, let the tick's later
    steps skip them: the contact began a tick late, and joint 6's rate was 8.4 rad/s
    off 0.8 s later.)"""
    plant0 = make_plant(cfg, _scenario())
    r = plant0.robot
    j = r.link_joint["link7"]
    go = next(g for g in r.geom.geometryObjects if g.parentJoint == j)
    go.geometry.computeLocalAABB()
    c_j = go.placement.act(np.asarray(go.geometry.aabb_center))      # in joint 7's frame
    pin.computeJointJacobians(r.model, r.data, plant0.q)
    X = r.data.oMi[j]
    J = pin.getJointJacobian(r.model, r.data, j, pin.LOCAL_WORLD_ALIGNED)
    J_p = J[0:3] - np.cross(X.rotation @ c_j, J[3:6].T).T     # the point's linear velocity
    mobility, axes = np.linalg.eigh(J_p @ np.linalg.solve(r.mass_matrix(plant0.q), J_p.T))   # [1/kg]
    u, gap = axes[:, -1], 0.006
    ob = {"type": "obstacle", "shape": "sphere", "radius": 0.05, "stiffness": 2000.0, "damping": 20.0,
          "center": (X.act(c_j) + u * (float(go.geometry.aabb_radius) + 0.05)).tolist()}
    probe = make_plant(cfg, _scenario(contacts=[ob]))
    pin.forwardKinematics(probe.robot.model, probe.robot.data, probe.q)
    d0 = min(probe.contacts.link_clearances(0.0, probe.robot.data).values())
    ob["center"] = (np.array(ob["center"]) - u * (d0 - gap)).tolist()     # 6 mm from link7's geometry
    blow = {"type": "applied_force", "link": "link7", "point": c_j.tolist(), "force": (1000.0 * u).tolist(),
            "frame": "world", "start": 0.0, "duration": 0.005}
    # a blow far beyond the skip's acceleration bound, at a gap the bound alone passes over
    assert mobility[-1] * 1000.0 > 3 * OBSTACLE_SKIP_ACCELERATION and gap > plant0.skip_margin
    (s1, f1, n1), (s2, f2, n2) = _runs_with_and_without_skip(
        cfg, _scenario(contacts=[ob, blow]), counts=lambda c: not np.array_equal(c.point_link, c_j))
    assert np.abs(f2[0]).max() > 5.0                  # the obstacle pushes back within the blow's tick
    assert np.array_equal(s1, s2) and np.array_equal(f1, f2)
    assert n2 == 160 * 5 and n1 < 0.45 * n2           # (207 of 800)


def test_set_state_checks_its_input_and_the_state_views_are_read_only(cfg):
    """q and v are read-only views (a state written in place would leave the obstacle
    skip's clearance stale); set_state refuses a wrong length, a NaN or a quaternion
    off unit norm with one ValueError line and leaves the state as it was."""
    plant = make_plant(cfg, _scenario())
    with pytest.raises(ValueError, match="read-only"):
        plant.q[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        plant.v[0] = 1.0
    x0, nq, nv = np.r_[plant.q, plant.v], plant.q.size, plant.v.size
    with pytest.raises(ValueError, match=rf"v must be {nv} finite values, got shape \({nv - 1},\)"):
        plant.set_state(q=plant.q + np.r_[0.1, np.zeros(nq - 1)], v=np.zeros(nv - 1))
    bad = plant.v.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        plant.set_state(v=bad)
    q = plant.q.copy()
    q[3:7] *= 1.01
    with pytest.raises(ValueError, match=r"unit norm, got \|quat\| = 1.01$"):
        plant.set_state(q=q, v=np.zeros(nv))
    assert np.array_equal(np.r_[plant.q, plant.v], x0)       # nothing written, q neither
    plant.set_state(v=np.arange(float(nv)))
    assert np.array_equal(plant.v, np.arange(float(nv))) and np.array_equal(plant.q, x0[:nq])


def test_set_state_makes_the_obstacle_skip_look_again(cfg):
    """A base at rest 10 cm from a sphere: the skip stops computing its distance. Placed
    1 cm into it with set_state, the robot feels the contact at the next tick, bit for
    bit as with the skip off; with the clearance of before the move kept (what writing
    q in place would have left), the skip would not have looked."""
    sc = _sphere_off_base(cfg, 0.10)()
    runs = []
    for skip, stale in ((True, False), (False, False), (True, True)):
        plant = make_plant(cfg, sc)
        plant.skip_far_obstacles = skip
        for _ in range(20):
            plant.step_tick(ActuatorCommand.zero(7, 4))
        q = plant.q.copy()
        q[0:3] += 0.11 * pin.Quaternion(q[3:7]).toRotationMatrix()[:, 0]    # the base's +x face 1 cm in
        clearance = plant._clearance
        plant.set_state(q=q)
        if stale:
            plant._clearance = clearance
        runs.append((*_coast(plant, 40), clearance))
    (s1, f1, c1), (s2, f2, _), (_, f3, _) = runs
    assert c1 is not None and c1 > 0.09               # the skip had stopped looking
    assert np.abs(f2[0]).max() > 5.0                  # the contact, at once
    assert np.array_equal(s1, s2) and np.array_equal(f1, f2)
    assert not np.abs(f3[0]).any()                    # a stale clearance: unseen


def _geometry_box_corners(robot):
    """(joint id, the 8 corners of the geometry's local bounding box in that joint's
    frame) for every collision geometry of ``robot``."""
    corners = []
    for go in robot.geom.geometryObjects:
        go.geometry.computeLocalAABB()
        lo, hi = np.asarray(go.geometry.aabb_local.min_), np.asarray(go.geometry.aabb_local.max_)
        box = np.array([[(lo, hi)[b >> i & 1][i] for i in range(3)] for b in range(8)])
        corners.append((go.parentJoint, np.array([go.placement.act(p) for p in box])))
    return corners


def test_point_speed_bound_bounds_every_geometry_point(cfg):
    """ContactModel.point_speed_bound(v) against the speeds of the corners of every
    collision geometry's bounding box (pinocchio's joint velocities; the largest speed
    over a box is at a corner, a point's velocity being affine in it), over random
    configurations and velocities of every joint, VSCMG rotors included: never below
    them. And the per-joint lever arms are what make it tight: with only joint 7
    turning, the bound is joint 7's lever arm (link7's bounding sphere, 6.7 cm) times
    its rate, within 1.5x of the fastest corner (1.19x), where the whole robot's reach
    gave 49x."""
    plant = make_plant(cfg, _sphere_off_base(cfg, 0.10)())
    r, c = plant.robot, plant.contacts
    corners = _geometry_box_corners(r)
    rng = np.random.default_rng(11)

    def fastest_corner(q, v):
        pin.forwardKinematics(r.model, r.data, q, v)
        return max(np.linalg.norm(r.data.v[j].linear + np.cross(r.data.v[j].angular, pts), axis=1).max()
                   for j, pts in corners)
    for _ in range(300):
        quat = rng.normal(0.0, 1.0, 4)
        q = np.r_[rng.uniform(-1.0, 1.0, 3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, r.nq - 7)]
        v = rng.normal(0.0, 1.0, r.nv) * 10.0 ** rng.uniform(-3, 0.5, r.nv)
        assert c.point_speed_bound(v) >= fastest_corner(q, v) * (1.0 - 1e-12)
    v = np.zeros(r.nv)
    v[r.idx_v_arm[6]] = 0.3
    ratio = c.point_speed_bound(v) / fastest_corner(plant.q, v)
    assert 1.0 <= ratio < 1.5


def test_skip_margin_covers_torque_limited_accelerations(cfg):
    """The obstacle skip's margin (plant.OBSTACLE_SKIP_ACCELERATION, 0.5 a T^2) against
    the largest acceleration the joint torque limits give any collision-geometry point
    from rest (what twice the speed bound cannot cover: a robot at rest next to an
    obstacle, then full torque): at 200 random arm configurations, the joints' torques
    at every corner of their limits' box (a point's acceleration is linear in them, so
    its largest norm is at a corner), through M^-1 and each joint's Jacobian, at the
    corners of each geometry's bounding box. Above them all, by at most 2x (the margin
    is not a blanket: ~245 m/s^2 on link7 over 2000 configurations, 320 allowed)."""
    import itertools
    plant = make_plant(cfg, _sphere_off_base(cfg, 0.10)())
    r, m, d = plant.robot, plant.robot.model, plant.robot.data
    tick = plant.h * plant.substeps
    assert plant.skip_margin == pytest.approx(0.5 * OBSTACLE_SKIP_ACCELERATION * tick ** 2)
    lim = np.broadcast_to(plant.p.joint_torque_limit, (r.n_arm,)).astype(float)
    taus = (np.array(list(itertools.product([-1.0, 1.0], repeat=r.n_arm))) * lim).T     # (n_arm, 2^n)
    corners = _geometry_box_corners(r)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        q = plant.q.copy()
        q[r.idx_q_arm] = rng.uniform(-np.pi, np.pi, r.n_arm)
        qdd = np.linalg.solve(r.mass_matrix(q), np.eye(r.nv)[:, r.idx_v_arm]) @ taus     # at rest: no velocity terms
        pin.computeJointJacobians(m, d, q)
        for j, pts in corners:
            a6 = pin.getJointJacobian(m, d, j, pin.LOCAL) @ qdd           # spatial accelerations, local
            for p in pts:
                worst = max(worst, float(np.linalg.norm(a6[0:3] + np.cross(a6[3:6].T, p).T, axis=0).max()))
    assert 0.5 * OBSTACLE_SKIP_ACCELERATION < worst < OBSTACLE_SKIP_ACCELERATION


def _sphere_run(cfg, scenario, ticks, rate=None):
    """Step a plant with zero commands; the totals of robot + free sphere (mass from the
    scenario's obstacle) at the start and the end: linear momentum [N s], angular
    momentum about T's origin [N m s], kinetic energy minus the internal torques' work
    [J]; the first contact tick and its force."""
    if rate is not None:
        cfg = cfg.with_overrides([("time.plant_rate", rate)])
    plant = make_plant(cfg, scenario)
    plant.track_work = True
    c, m = plant.contacts, scenario.obstacles[0].mass or 0.0

    def totals():
        P, H_c = plant.momentum_world()
        v_o, p_o = c.obstacle_v[0], c.obstacle_center(0, plant.t)
        return (P + m * v_o, H_c + np.cross(plant.truth().p_tc, P) + m * np.cross(p_o, v_o),
                plant.kinetic_energy() + 0.5 * m * v_o @ v_o - plant.work)
    start, first = totals(), None
    for k in range(ticks):
        plant.step_tick(ActuatorCommand.zero(7, 4))
        if first is None and plant.truth().contacts:
            first = (k, plant.truth().contacts[0].force_world)
    return plant, start, totals(), first


def test_free_sphere_exchanges_momentum(cfg):
    """A free-flying 2 kg sphere at 0.1 m/s hits the base at rest (penalty contact with
    damping; nothing else acts): robot + sphere keep their linear momentum to 1e-6 of the
    impulse exchanged and their angular momentum about T's origin to 1e-6 of its moment
    at 1 m (the normal force on a sphere passes through its centre; the robot's share
    is held in the base frame over each step, hence the 1e-7 both come to), while the sphere is slowed to
    a restitution below 1 and the energy falls."""
    sc = _sphere_off_base(cfg, 0.01, velocity=[-0.1, 0.0, 0.0], mass=2.0)()
    plant, (P0, H0, E0), (P1, H1, E1), first = _sphere_run(cfg, sc, 80)
    v_o = plant.contacts.obstacle_v[0]
    impulse = 2.0 * np.linalg.norm(v_o - [-0.1, 0.0, 0.0])
    assert first is not None and not plant.truth().contacts         # hit, and apart again
    assert 0.0 < v_o[0] < 0.1 and impulse > 0.2                    # bounced back, some energy lost
    assert np.linalg.norm(P1 - P0) < 1e-6 * impulse
    assert np.linalg.norm(H1 - H0) < 1e-6 * impulse * 1.0        # (the moment of the impulse 1 m away)
    assert E1 < E0 - 1e-3


def test_elastic_sphere_rebound_converges_to_impulse_theory(cfg):
    """Damping 0: the free sphere's rebound against the base at rest, at the 1 ms plant
    step and at 0.5 ms. The contact force is held over each step from its start, so the
    bounce gains energy at first order in the step: 5 % of the sphere's 0.01 J at 1 ms,
    half of that at 0.5 ms. Richardson's extrapolation of the rebound speeds to zero
    step agrees within 2.5e-5 m/s with rigid-body impact theory, m_eff from the robot's
    inverse inertia at the contact point (J M^-1 J^T, pinocchio), v' = -(m_eff - m) /
    (m_eff + m) v."""
    import pinocchio as pin
    sc = _sphere_off_base(cfg, 0.01, velocity=[-0.1, 0.0, 0.0], mass=2.0, damping=0.0)()
    out = {}
    for rate in (1000, 2000):
        plant, (_, _, E0), (_, _, E1), _ = _sphere_run(cfg, sc, 80, rate=rate)
        assert not plant.truth().contacts
        out[rate] = (plant.contacts.obstacle_v[0][0], E1 - E0)
    assert 0.04 * 0.01 < out[1000][1] < 0.06 * 0.01                 # [J]
    assert 0.45 < out[2000][1] / out[1000][1] < 0.55                 # first order
    probe = make_plant(cfg, _scenario())
    model, data, q = probe.model, probe.data, probe.q.copy()
    pin.computeJointJacobians(model, data, q)
    pin.crba(model, data, q)
    M = np.triu(data.M) + np.triu(data.M, 1).T
    jid = probe.robot.base_joint
    p_hit = np.array(sc.obstacles[0].center) - [0.05 + 0.01, 0.0, 0.0]      # the face's point hit
    J = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)
    J_p = J[:3] - pin.skew(p_hit - data.oMi[jid].translation) @ J[3:]
    m_eff = 1.0 / (J_p @ np.linalg.solve(M, J_p.T))[0, 0]
    theory = (m_eff - 2.0) / (m_eff + 2.0) * 0.1
    assert 150.0 < m_eff < 164.0                                       # about the robot's mass
    assert abs(2.0 * out[2000][0] - out[1000][0] - theory) < 2.5e-5


def test_moving_obstacle_arrives_on_time(cfg):
    """An infinitely heavy sphere moving at 0.1 m/s, 1 cm from the base at rest: its
    first contact force is in the tick that holds t = 0.1 s, k delta + c v with the
    depth delta = v t - gap the sphere has travelled into the base (the robot has
    barely moved), and it keeps pushing: the robot leaves with at least the sphere's speed
    (restitution of the spring-damper against an infinite mass)."""
    sc = _sphere_off_base(cfg, 0.01, velocity=[-0.1, 0.0, 0.0])()
    plant, _, _, (k, F) = _sphere_run(cfg, sc, 240)
    assert k == 20                                  # t in [0.100, 0.105): the tick ending at 0.105
    t_eval = 0.104                                  # the force shown: its last step's, from 104 ms
    expect = 2000.0 * (0.1 * t_eval - 0.01) + 20.0 * 0.1
    # (the base it has pushed for 4 ms moves at ~6e-5 m/s: 1e-3 N less damping)
    assert F[0] == pytest.approx(-expect, abs=2e-3) and np.abs(F[1:]).max() < 1e-6
    v_com = plant.momentum_world()[0] / plant.robot.mass
    assert v_com[0] < -0.1 and not plant.truth().contacts


def test_bench_dynamics_floor_bounds_the_plant_tick(cfg):
    """``bench plant``'s ``dynamics_floor``: RK4's four ABA calls per plant step, and the
    measured ABA cost per tick is a lower bound of the measured plant tick (the tick
    makes those calls and more), so the ceiling it reports is above the plant's factor."""
    from spacebot.bench import bench_plant
    out = bench_plant(cfg, seconds=0.2, repeats=1)
    floor = out["dynamics_floor"]
    t = TimeParams.from_config(cfg)
    assert floor["aba_calls_per_tick"] == 4 * t.plant_rate // t.control_rate
    assert 0.0 < floor["aba_ms_per_tick"] < out["idle_thrusters"]["per_tick_ms"]
    assert floor["aba_only_real_time_factor"] > out["idle_thrusters"]["real_time_factor"]


def test_compiled_thruster_lag_equals_python_loop(cfg):
    """The compiled thruster lag (plant/thruster_kernel.py) against the Python loop it
    replaced (plant_reference.ReferenceThrusterBank), bit for bit over 1.5 s of random
    PWM commands (windows that merge across periods, on-times past the period and in
    the dead zone), in runs of 1 to 5 steps: the mean forces, the forces, the pending
    windows, and the steps taken as the bank comes to rest after the commands stop."""
    from plant_reference import ReferenceThrusterBank
    p = ThrusterParams.from_config(cfg)
    bank, ref = ThrusterBank(p), ReferenceThrusterBank(p)
    rng = np.random.default_rng(11)
    step_ns, h = 1_000_000, 1e-3
    period_ns = int(round(p.pwm_period * 1e9))
    t_ns, rests, merged = 0, 0, 0
    while t_ns < 1_500_000_000:
        if t_ns % period_ns < step_ns and t_ns < 600_000_000:
            on = rng.uniform(0.0, 1.2 * p.pwm_period, p.count) * (rng.random(p.count) < 0.4)
            pending = sum(len(w) for w in ref.windows)
            bank.command(t_ns * 1e-9, on)
            ref.command(t_ns * 1e-9, on)
            merged += sum(len(w) for w in ref.windows) < pending + np.count_nonzero(p.effective_on_time(on))
        n = int(rng.integers(1, 6))
        mean, taken = bank.advance(t_ns, h, n, step_ns)
        expect = [ref.advance_py((t_ns + j * step_ns) * 1e-9, h) for j in range(n) if ref.active]
        assert taken == len(expect)
        assert np.array_equal(mean[:taken], np.array(expect).reshape(taken, p.count)), f"t {t_ns} ns"
        assert not mean[taken:].any()
        assert np.array_equal(bank.force, ref.force) and bank.windows == ref.windows
        assert bank.active == ref.active
        rests += taken < n
        t_ns += n * step_ns
    assert merged and rests and not bank.active      # windows merged; the bank came to rest


def test_thruster_wrench_in_one_call_equals_its_kernels(cfg):
    """ThrusterBank.advance_wrenches (one compiled call: thruster_kernel.thruster_fext)
    against advance then base_wrenches on a twin bank, bit for bit over 1 s of random PWM
    commands in runs of 1 to 5 steps: the fext blocks (zero but the base joint's, and
    for the steps after the bank comes to rest), the forces, the windows, whether
    active. A buffer too short for the run is refused."""
    from spacebot.plant.thruster_kernel import base_wrenches
    plant = make_plant(cfg, _scenario())
    p, base, nj = plant.thruster_params, plant.robot.base_joint, plant.model.njoints
    dir_T, mom_T = plant._thr_dir_T, plant._thr_mom_T
    bank, twin = ThrusterBank(p), ThrusterBank(p)
    rng = np.random.default_rng(3)
    step_ns, h = 1_000_000, 1e-3
    period_ns = int(round(p.pwm_period * 1e9))
    t_ns, rests = 0, 0
    fext = np.full((5, nj, 6), np.nan)
    while t_ns < 1_000_000_000:
        if t_ns % period_ns < step_ns and t_ns < 500_000_000:
            on = rng.uniform(0.0, 1.2 * p.pwm_period, p.count) * (rng.random(p.count) < 0.5)
            bank.command(t_ns * 1e-9, on)
            twin.command(t_ns * 1e-9, on)
        n = int(rng.integers(1, 6))
        fext[:] = np.nan                       # (every block the run owns is written)
        bank.advance_wrenches(t_ns, h, n, step_ns, dir_T, mom_T, base, fext)
        mean, taken = twin.advance(t_ns, h, n, step_ns)
        expect = np.zeros((n, nj, 6))
        base_wrenches(mean, taken, dir_T, mom_T, base, expect)
        assert np.array_equal(fext[:n], expect), f"t {t_ns} ns"
        assert np.isnan(fext[n:]).all()        # (the blocks past the run untouched)
        assert np.array_equal(bank.force, twin.force) and bank.windows == twin.windows
        assert bank.active == twin.active
        rests += taken < n
        t_ns += n * step_ns
    assert rests and not bank.active
    with pytest.raises(ValueError, match="advance_wrenches: fext of shape"):
        bank.advance_wrenches(t_ns, h, 6, step_ns, dir_T, mom_T, base, fext)


def test_tick_kernels_equal_numpy_form(cfg):
    """The plant's per-tick glue, compiled (plant/tick_kernel.py), against the numpy
    form it replaced, bit for bit: the saturated joint torques, gimbal rates and wheel
    torques (with and without the non-idealities' clip; inputs past the limits, NaN),
    and ContactModel.closing_speed_bound against 2 point_speed_bound + obstacle_speed_bound
    over random velocities (an obstacle moving or not; NaN stays NaN)."""
    from spacebot.plant.tick_kernel import actuator_inputs, closing_speed_bound
    plant = make_plant(cfg, _scenario())
    r, vs = plant.robot, plant.robot.vscmg
    n, k = r.n_arm, plant.k
    lim = plant.p.joint_torque_limit
    rng = np.random.default_rng(8)
    for trial in range(300):
        jt = rng.normal(0.0, 2.0, n) * lim
        rate = rng.normal(0.0, 2.0, k) * vs.gimbal_rate_limit
        accel = rng.normal(0.0, 2.0, k) * vs.wheel_torque_limit / vs.wheel_inertia_stg[0]
        if trial % 10 == 0:
            jt[trial % n], rate[trial % k], accel[(trial + 1) % k] = np.nan, np.nan, np.nan
        clip = bool(trial % 2)
        tau, rc, tw = np.full(r.nv, 7.0), np.empty(k), np.empty(k)
        actuator_inputs(jt, lim, r.idx_v_arm, tau, rate, accel, vs.wheel_inertia_stg[0], clip,
                        vs.gimbal_rate_limit, vs.wheel_torque_limit, rc, tw)
        tau_ref = np.full(r.nv, 7.0)
        tau_ref[r.idx_v_arm] = np.minimum(np.maximum(jt, -lim), lim)
        rc_ref, tw_ref = rate.copy(), np.multiply(vs.wheel_inertia_stg[0], accel)
        if clip:
            rc_ref = np.minimum(np.maximum(rc_ref, -vs.gimbal_rate_limit), vs.gimbal_rate_limit)
            tw_ref = np.minimum(np.maximum(tw_ref, -vs.wheel_torque_limit), vs.wheel_torque_limit)
        for got, ref in ((tau, tau_ref), (rc, rc_ref), (tw, tw_ref)):
            assert np.array_equal(got, ref, equal_nan=True)
    for velocity in ([-0.2, 0.0, 0.0], None):      # a moving obstacle, one at rest
        c = make_plant(cfg, _sphere_off_base(cfg, 0.10, **({"velocity": velocity} if velocity else {}))()).contacts
        for _ in range(1000):
            v = rng.normal(0.0, 1.0, r.nv) * 10.0 ** rng.uniform(-4, 1, r.nv)
            c.obstacle_v[:] = rng.normal(0.0, 0.1, c.obstacle_v.shape) if velocity else 0.0
            assert c.closing_speed_bound(v) == 2.0 * c.point_speed_bound(v) + c.obstacle_speed_bound()
        assert c.closing_speed_bound(np.full(r.nv, np.nan)) != c.closing_speed_bound(np.full(r.nv, np.nan))


def test_compiled_pulse_impulses_equal_numpy_form(cfg):
    """ThrusterParams.on_time_for_impulse and pulse_impulses (compiled, thruster_kernel.py)
    against the numpy and scalar forms they replaced (plant_reference.py), bit for bit:
    impulses from none to beyond a full period, on-times in the dead zone, past the period
    and <= 0; and each fired on-time's pulse delivers its impulse (Newton converged)."""
    from plant_reference import reference_on_time_for_impulse, reference_pulse_impulse, reference_pulse_impulses
    p = ThrusterParams.from_config(cfg)
    rng = np.random.default_rng(5)
    full = p.pulse_impulse(p.pwm_period)
    for _ in range(200):
        J = rng.uniform(0.0, 1.3 * full, p.count) * (rng.random(p.count) < 0.7)
        t_on = p.on_time_for_impulse(J)
        assert np.array_equal(t_on, reference_on_time_for_impulse(p, J))
        on = np.r_[t_on[:-3], -0.01, 0.5 * p.min_on_time, 2.0 * p.pwm_period]
        assert np.array_equal(p.pulse_impulses(on), reference_pulse_impulses(p, on))
        assert [p.pulse_impulse(x) for x in on] == [reference_pulse_impulse(p, x) for x in on]
        inside = (t_on >= p.min_on_time) & (t_on < p.pwm_period)
        assert np.allclose(p.pulse_impulses(t_on)[inside], J[inside], rtol=1e-12, atol=1e-15)


def _random_commands(plant, ticks, seed=3):
    """A command per tick: arm, gimbal and wheel commands past their limits, thruster
    pulses at every PWM period start (every 10 ticks)."""
    rng = np.random.default_rng(seed)
    n_thr = plant.thrusters.p.count
    for k in range(ticks):
        cmd = ActuatorCommand.zero(7, plant.k)
        cmd.joint_torque = rng.normal(0.0, 30.0, 7)
        cmd.gimbal_rate = rng.normal(0.0, 2.0, plant.k)
        cmd.wheel_accel = rng.normal(0.0, 50.0, plant.k)
        cmd.thruster_on_time = rng.uniform(0.0, 0.05, n_thr) * (rng.random(n_thr) < 0.3) if k % 10 == 0 else None
        yield cmd


@pytest.mark.parametrize("nonideal, lock_vscmg", [(True, False), (False, False), (True, True)])
def test_compiled_step_equals_numpy_reference(cfg, nonideal, lock_vscmg):
    """The compiled plant step (plant/native/plant_step.cpp) against the numpy code it
    replaced (plant_reference.py), bit for bit at every tick for 0.8 s: arm, gimbal and
    wheel commands past their limits, thruster pulses (valve delay and lag with the
    non-idealities), an obstacle the base runs into and an applied force that starts and
    ends between plant steps, so ticks run as one call, as single contact steps and as
    runs split by the applied force."""
    from spacebot.observer.isolation import link_geometries
    from plant_reference import ReferencePlant
    from spacebot.plant.plant import PlantParams
    probe = make_plant(cfg, _scenario())
    geo = link_geometries(probe.robot)["base_link"]
    X = probe.robot.link_placements(probe.q)["base_link"]
    center = X.act(geo.center + np.array([geo.half[0] + 0.05 + 0.04, 0.0, 0.0]))
    sc = _scenario(initial={"base_linear_velocity": [0.2, 0.0, 0.0], "base_angular_velocity": [0.01, -0.02, 0.0]},
                   actuator_nonidealities=nonideal,
                   contacts=[{"type": "obstacle", "shape": "sphere", "center": center.tolist(), "radius": 0.05,
                              "stiffness": 2000.0, "damping": 20.0},
                             {"type": "applied_force", "link": "link3", "point": [0.0, 0.02, 0.05],
                              "force": [3.0, -2.0, 1.0], "frame": "link", "start": 0.3123, "duration": 0.2071}])
    plant = make_plant(cfg, sc, lock_vscmg=lock_vscmg)
    ref = ReferencePlant(PlantParams.from_config(cfg), plant.robot, sc)
    for p in (plant, ref):
        p.track_work = True
    contact_ticks = 0
    for k, cmd in enumerate(_random_commands(plant, 160)):
        plant.step_tick(cmd)
        ref.step_tick(cmd)
        a, b = plant.truth(), ref.truth()
        assert plant.t_ns == ref.t_ns
        assert np.array_equal(plant._x, ref._x), f"tick {k}: states differ by {np.abs(plant._x - ref._x).max()}"
        assert np.array_equal(plant.tau, ref.tau) and np.array_equal(a.a_b, b.a_b)
        assert np.array_equal(a.omega_dot_b, b.omega_dot_b) and np.array_equal(a.thruster_force, b.thruster_force)
        assert [(c.link, c.force_world.tolist()) for c in a.contacts] == \
            [(c.link, c.force_world.tolist()) for c in b.contacts]
        contact_ticks += bool(a.contacts)
    assert 20 < contact_ticks < 140                      # the contacts happened, and ended
    assert plant.work == pytest.approx(ref.work, rel=1e-12, abs=1e-12)   # (a sum in another order)


def test_background_tick_equals_step_tick(cfg):
    """Plant.begin_tick (the tick's last run of steps on the compiled step's own thread,
    as `spacebot sim` runs it) gives step_tick's state bit for bit, with contact ticks
    (single steps before the last) among them; the steps are under way after
    begin_tick, and reading the state waits for them."""
    sc = _scenario(initial={"base_angular_velocity": [0.01, -0.02, 0.0]},
                   contacts=[{"type": "applied_force", "link": "link3", "point": [0.0, 0.02, 0.05],
                              "force": [3.0, -2.0, 1.0], "frame": "link", "start": 0.1123, "duration": 0.1071}])
    a, b = make_plant(cfg, sc), make_plant(cfg, sc)
    for p in (a, b):
        p.track_work = True
    under_way = 0
    for cmd in _random_commands(a, 60):
        a.step_tick(cmd)
        b.begin_tick(cmd)
        under_way += b._native.running
        tb = b.truth()                    # (waits for the steps)
        assert not b._native.running
        ta = a.truth()
        assert a.t_ns == b.t_ns and np.array_equal(a._x, b._x) and np.array_equal(a.tau, b.tau)
        assert np.array_equal(ta.a_b, tb.a_b) and np.array_equal(ta.omega_dot_b, tb.omega_dot_b)
        assert [c.force_world.tolist() for c in ta.contacts] == [c.force_world.tolist() for c in tb.contacts]
    assert under_way == 60 and a.work == b.work


def test_background_tick_after_fork(cfg):
    """A fork's child (a process pool's worker) steps a plant it inherited in the
    background as its parent does: it starts its own thread for the compiled steps (the
    parent's is not in the child), and gets the parent's state bit for bit."""
    import multiprocessing as mp
    plant = make_plant(cfg, _scenario(initial={"base_angular_velocity": [0.01, -0.02, 0.015]}))
    cmds = list(_random_commands(plant, 20, seed=5))
    plant.begin_tick(cmds[0])
    plant.end_tick()                      # (the parent's thread exists now)
    ctx = mp.get_context("fork")
    out = ctx.Queue()

    def child():
        for c in cmds[1:]:
            plant.begin_tick(c)
        plant.end_tick()
        out.put(plant._x.copy())
    proc = ctx.Process(target=child)
    proc.start()
    try:
        x_child = out.get(timeout=30)    # (a child waiting for the parent's thread: queue.Empty)
        proc.join(timeout=30)
    finally:
        proc.kill()
    assert proc.exitcode == 0
    for c in cmds[1:]:
        plant.begin_tick(c)
    plant.end_tick()
    assert np.array_equal(plant._x, x_child)


def test_compiled_step_copies_and_refuses_bad_arrays(cfg):
    """A copied (pickled, deep-copied) compiled step has its own C++ state and steps as
    the original does; arrays of the wrong size or type are a ValueError, not a read
    past their end."""
    import copy
    import pickle
    plant = make_plant(cfg, _scenario(initial={"base_angular_velocity": [0.01, -0.02, 0.015]}))
    step = plant._native
    rate, tw, lim = np.full(4, 0.1), np.full(4, 0.01), np.full(4, 5.0)
    outs = []
    for s in (step, copy.deepcopy(step), pickle.loads(pickle.dumps(step))):
        x, tau, acc = plant._x.copy(), np.zeros(plant.model.nv), np.zeros(6)
        s.advance(x, tau, rate, tw, plant._gimbal_gain, lim, 5, plant.h, None, acc)
        outs.append(np.r_[x, tau, acc])
    assert not np.array_equal(outs[0][: plant._x.size], plant._x)        # it moved
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])
    x, tau, acc = plant._x.copy(), np.zeros(plant.model.nv), np.zeros(6)
    bad = [dict(x=x[:-1]), dict(tau=tau[:5]), dict(acc=np.zeros(6, np.float32)), dict(rate=rate[:3]), dict(rate=None),
           dict(fext=np.zeros((5, plant.model.njoints - 1, 6))), dict(x=np.repeat(x, 2)[::2])]           # (a strided view)
    for b in bad:
        a = dict(x=x, tau=tau, rate=rate, acc=acc, fext=None) | b
        with pytest.raises(ValueError, match="NativeStep.advance"):
            step.advance(a["x"], a["tau"], a["rate"], tw, plant._gimbal_gain, lim, 5, plant.h, a["fext"], a["acc"])


def test_copied_plant_steps_its_own_buffers(cfg):
    """The compiled step writes into buffers bound once (NativeStep.bind): a plant copied
    mid-run (deepcopy, pickle) binds its copy to its own, so it steps as the original
    does, bit for bit, without writing into the original's state or torques."""
    import copy
    import pickle
    sc = _scenario(initial={"base_angular_velocity": [0.01, -0.02, 0.015]})
    plant = make_plant(cfg, sc)
    cmds = list(_random_commands(plant, 30, seed=7))
    for c in cmds[:10]:
        plant.begin_tick(c)
    plant.end_tick()
    copies = [copy.deepcopy(plant), pickle.loads(pickle.dumps(plant))]
    x10, tau10 = plant._x.copy(), plant.tau.copy()
    for c in cmds[10:]:
        for p in copies:
            p.begin_tick(c)
        for p in copies:
            p.end_tick()
    assert np.array_equal(plant._x, x10) and np.array_equal(plant.tau, tau10)    # (untouched)
    for c in cmds[10:]:
        plant.begin_tick(c)
    plant.end_tick()
    for p in copies:
        assert p.t_ns == plant.t_ns and np.array_equal(p._x, plant._x) and np.array_equal(p.tau, plant.tau)


def test_command_of_the_wrong_length_is_refused(cfg):
    """A command with the wrong number of joints or VSCMG units is a ValueError naming
    the field, before anything moves, not broadcast (a 1-element array would fill all)."""
    from spacebot.plant.plant import ActuatorCommand
    plant = make_plant(cfg, _scenario())
    x0 = plant._x.copy()
    n, k = plant.robot.n_arm, plant.k
    on = np.full(plant.thrusters.p.count, 0.01)
    for bad in (ActuatorCommand(np.array([1.0]), np.zeros(k), np.zeros(k), on),
                ActuatorCommand(np.zeros(n), np.array([0.1]), np.zeros(k), on),
                ActuatorCommand(np.zeros(n), np.zeros(k), np.zeros(k + 1), on)):
        with pytest.raises(ValueError, match=r"ActuatorCommand\.(joint_torque|gimbal_rate|wheel_accel) has shape"):
            plant.step_tick(bad)
    assert plant.thrusters.windows == [[] for _ in on]          # (no pulse commanded either)
    assert np.array_equal(plant._x, x0) and plant.t_ns == 0


def test_joint_torque_limit_of_the_wrong_length_is_refused(cfg):
    """A joint torque limit that is not one value per arm joint (e.g. a plant node's
    config with a joint too few, or a scalar) is a ValueError naming it when the plant
    is built: the compiled saturation reads it per joint and would not check."""
    from dataclasses import replace
    from spacebot.model.robot import load_robot
    from spacebot.plant.plant import Plant, PlantParams
    robot = load_robot(cfg, with_vscmg=True)
    p = PlantParams.from_config(cfg)
    for bad in (p.joint_torque_limit[:-1], np.r_[p.joint_torque_limit, 1.0], 50.0):
        with pytest.raises(ValueError, match=rf"joint_torque_limit .* has shape .*, expected \({robot.n_arm},\)"):
            Plant(replace(p, joint_torque_limit=bad), robot, _scenario())


def test_prepared_thread_steps_or_sleeps_again(cfg):
    """NativeStep.prepare wakes the compiled step's thread ahead of a run (it polls for
    the job up to 1 ms, then sleeps again): a run started after its poll timed out, or
    right after it, gives step_tick's state bit for bit; a step destroyed while its thread
    polls joins it at once (no hang)."""
    import time
    sc = _scenario(initial={"base_angular_velocity": [0.01, -0.02, 0.015]})
    a, b = make_plant(cfg, sc), make_plant(cfg, sc)
    for i, cmd in enumerate(_random_commands(a, 12, seed=9)):
        a.step_tick(cmd)
        if i % 3 == 0:
            b._native.prepare()
            time.sleep(0.005)             # (the poll times out: the thread sleeps again)
        b.begin_tick(cmd)                 # (prepare again, then the run)
        b.end_tick()
        assert np.array_equal(a._x, b._x) and a.t_ns == b.t_ns
    c = make_plant(cfg, sc)
    c._native.prepare()
    t0 = time.perf_counter()
    del c
    import gc
    gc.collect()
    assert time.perf_counter() - t0 < 0.5


def test_thruster_windows_move_to_the_front_of_a_full_row_and_a_stuck_bank_is_an_error(cfg):
    """ThrusterBank.command (thruster_kernel.schedule_pulses) when a thruster's row of
    valve windows fills up: the pending windows move to the front of the row and the
    new one follows them, as the Python loop's list (plant_reference) has them, bit for
    bit; with every row's windows pending (the plant not advancing), the next command
    is a RuntimeError naming the thruster, not a write past the row."""
    from plant_reference import ReferenceThrusterBank
    p = ThrusterParams.from_config(cfg)
    bank, ref = ThrusterBank(p), ReferenceThrusterBank(p)
    on = np.zeros(p.count)
    on[[2, 7]] = 0.003                       # short pulses: no window touches the next
    period_ns = int(round(p.pwm_period * 1e9))
    for j in range(ThrusterBank._CAP):
        bank.command(j * p.pwm_period, on)
        ref.command(j * p.pwm_period, on)
    # the first three windows over (advanced past, 1 ms steps), then three more periods
    t_ns = 0
    while t_ns < 3 * period_ns:
        bank.advance(t_ns, 1e-3, 1, 1_000_000)
        ref.advance_py(t_ns * 1e-9, 1e-3)
        t_ns += 1_000_000
    for j in range(ThrusterBank._CAP, ThrusterBank._CAP + 3):
        bank.command(j * p.pwm_period, on)
        ref.command(j * p.pwm_period, on)
    assert bank.windows == ref.windows and len(bank.windows[2]) == ThrusterBank._CAP
    with pytest.raises(RuntimeError, match=f"thruster {p.names[2]}: {ThrusterBank._CAP} valve windows pending"):
        bank.command((ThrusterBank._CAP + 3) * p.pwm_period, on)
