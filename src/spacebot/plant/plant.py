"""The plant: base + arm + VSCMG rotors (pinocchio), thrusters and contacts, RK4.

Integration. The state is ``x = (q, nu, W)`` with q in ambient coordinates (position,
unit quaternion, joint angles), nu the generalized velocity and W the work done by the
joint, gimbal and wheel torques. Each plant step (``1 / time.plant_rate``) applies the
classical 4th-order Runge-Kutta method to

    dp_tb/dt = R_tb v_b,   dquat/dt = 1/2 quat (x) [omega_b, 0],   dq_int/dt = qdot,
    dnu/dt = ABA(q, nu, tau, f_ext),   dW/dt = tau_int . qdot,

which is a true 4th-order scheme (no Lie-group frame mixing); the quaternion is
renormalised after each step. Inputs are held over a step (zero-order hold): joint
torques over the 200 Hz tick, VSCMG servo torques (a digital inner loop at the plant
rate) and contact forces evaluated at the step start, and the thruster forces as their
*exact mean over the step* from the exactly integrated lag (plant/thrusters.py), so
every thruster pulse delivers its exact impulse.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from ..config import Config
from ..model.robot import RobotModel, cross, load_robot
from ..scenario import Scenario
from ..timing import TimeParams
from .contacts import ContactModel, ContactSample
from .thrusters import ThrusterBank, ThrusterParams


@dataclass(frozen=True)
class PlantParams:
    """Frozen plant parameters: time scheme, actuators, initial state defaults.

    initial : dict of the config/sim.yaml ``plant.initial`` vectors (SI units).
    joint_torque_limit : (n_arm,) saturation of the arm joint torques [N m].
    """

    time: TimeParams
    thrusters: ThrusterParams
    joint_torque_limit: np.ndarray
    initial: dict

    @classmethod
    def from_config(cls, cfg: Config) -> "PlantParams":
        ini = cfg.section("plant").section("initial")
        keys = ["joint_positions", "attitude", "joint_velocities", "base_angular_velocity",
                "base_linear_velocity", "base_position", "gimbal_angles"]
        ini.check_keys(keys)
        initial = {k: ini.vector(k) for k in keys}
        return cls(time=TimeParams.from_config(cfg), thrusters=ThrusterParams.from_config(cfg),
                   joint_torque_limit=cfg.section("actuators").section("joints").vector(
                       "torque_limit", positive=True),
                   initial=initial)


@dataclass
class ActuatorCommand:
    """Commands for one 200 Hz tick (pure-core twin of spacebot_msgs/ActuatorCommand).

    thruster_on_time : (N,) on-times [s] of a PWM period starting this tick, or None.
    base_force_b, base_torque_b : the wrench the allocation intends (observer input).
    """

    joint_torque: np.ndarray
    gimbal_rate: np.ndarray
    wheel_accel: np.ndarray
    thruster_on_time: np.ndarray | None = None
    base_force_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_torque_b: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def zero(cls, n_arm: int, k: int) -> "ActuatorCommand":
        return cls(np.zeros(n_arm), np.zeros(k), np.zeros(k))


@dataclass
class PlantTruth:
    """What the plant knows at a tick time (truth topics; sensors sample from it)."""

    t_ns: int
    p_tb: np.ndarray          # base position in T [m]
    quat_tb: np.ndarray       # x y z w
    v_b: np.ndarray           # base linear velocity in B [m/s]
    omega_b: np.ndarray       # base angular velocity in B [rad/s]
    a_b: np.ndarray           # base classical acceleration in B, mean over the last tick [m/s^2]
    omega_dot_b: np.ndarray   # mean over the last tick [rad/s^2]
    q: np.ndarray             # arm joints [rad]
    qdot: np.ndarray          # [rad/s]
    tau: np.ndarray           # applied arm joint torque [N m]
    gamma: np.ndarray         # gimbal angles [rad]
    gamma_dot: np.ndarray     # [rad/s]
    omega_w: np.ndarray       # wheel speed relative to gimbal [rad/s]
    p_tc: np.ndarray          # system CoM in T [m]
    thruster_force: np.ndarray  # [N] per thruster, at t
    contacts: list            # list[ContactSample] active during the last step
    wrist_wrench: np.ndarray | None = None   # contacts on the EE link: (f, m about its origin) in its frame


def quat_rotate(qx, qy, qz, qw, vx, vy, vz):
    """R(quat) v for a unit quaternion (x, y, z, w), plain floats (hot path)."""
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (vx + qw * tx + (qy * tz - qz * ty),
            vy + qw * ty + (qz * tx - qx * tz),
            vz + qw * tz + (qx * ty - qy * tx))


class Plant:
    """Plant state and its step. ``step_tick(cmd)`` advances one control tick."""

    def __init__(self, params: PlantParams, robot: RobotModel, scenario: Scenario):
        self.p = params
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        vs = robot.vscmg
        self.k = vs.count if robot.idx_v_gimbal.size else 0
        nonideal = scenario.actuator_nonidealities
        tp = params.thrusters
        if not nonideal:   # ideal valves: no delay, no dead zone, instantaneous force
            tp = replace(tp, valve_delay=0.0, min_on_time=0.0, tau_rise=1e-12, tau_fall=1e-12)
        self.thruster_params = tp
        self.thrusters = ThrusterBank(tp)
        self._thr_dir = tp.direction_b
        self._thr_mom = np.cross(tp.position_b, tp.direction_b)
        self.nonideal = nonideal
        self.contacts = ContactModel(robot, scenario)
        self.h = params.time.plant_step
        self.substeps = params.time.plant_steps_per_tick
        ini = dict(params.initial)
        ini.update(scenario.initial)
        q0 = robot.configuration(ini["base_position"], ini["attitude"], ini["joint_positions"],
                                 ini["gimbal_angles"][: self.k] if self.k else None)
        w0 = np.full(self.k, vs.nominal_wheel_speed) if self.k else None
        v0 = robot.velocity(ini["base_linear_velocity"], ini["base_angular_velocity"],
                            ini["joint_velocities"], np.zeros(self.k) if self.k else None, w0)
        self._nq, self._nv = robot.nq, robot.nv
        self._x = np.concatenate([q0, v0])               # [q, nu]
        self._tick_accel = np.zeros(6)
        self._nx = self._x.shape[0]
        self._work = 0.0
        self.track_work = False   # accumulate the work of the internal torques (tests)
        self.skip_far_obstacles = True   # skip obstacle distances out of reach within a tick (step_tick)
        self._idx_gimbal_rate = self._nq + robot.idx_v_gimbal
        self.t_ns = 0
        self.tau = np.zeros(self.model.nv)
        self._last_contacts: list[ContactSample] = []
        self._fext_zero = [pin.Force.Zero() for _ in range(self.model.njoints)]
        if self.k:
            ig_total = vs.gimbal_inertia_stg[2] + vs.wheel_inertia_stg[2]
            self._gimbal_gain = ig_total * vs.gimbal_rate_bandwidth
            self._i_ws = vs.wheel_inertia_stg[0]

    # -- time ---------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.t_ns * 1e-9

    # -- dynamics -----------------------------------------------------------------
    def _deriv(self, x, tau, fext):
        """dx/dt for the stacked state x = [q, nu] (hot path: plain floats)."""
        nq = self._nq
        dx = np.empty(self._nx)
        if fext is None:
            dx[nq:] = pin.aba(self.model, self.data, x[:nq], x[nq:], tau)
        else:
            dx[nq:] = pin.aba(self.model, self.data, x[:nq], x[nq:], tau, fext)
        qx, qy, qz, qw = x[3:7].tolist()
        vx, vy, vz, wx, wy, wz = x[nq:nq + 6].tolist()
        tx, ty, tz = 2.0 * (qy * vz - qz * vy), 2.0 * (qz * vx - qx * vz), 2.0 * (qx * vy - qy * vx)
        dx[0:7] = (vx + qw * tx + (qy * tz - qz * ty),          # R_tb v_b
                   vy + qw * ty + (qz * tx - qx * tz),
                   vz + qw * tz + (qx * ty - qy * tx),
                   0.5 * (qw * wx + qy * wz - qz * wy),         # 1/2 quat (x) [omega_b, 0]
                   0.5 * (qw * wy + qz * wx - qx * wz),
                   0.5 * (qw * wz + qx * wy - qy * wx),
                   -0.5 * (qx * wx + qy * wy + qz * wz))
        dx[7:nq] = x[nq + 6:]
        return dx

    def _rk4(self, tau, fext):
        h = self.h
        x0 = self._x
        k1 = self._deriv(x0, tau, fext)
        k2 = self._deriv(x0 + (0.5 * h) * k1, tau, fext)
        k3 = self._deriv(x0 + (0.5 * h) * k2, tau, fext)
        k4 = self._deriv(x0 + h * k3, tau, fext)
        x = x0 + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if self.track_work:
            # torques are held over the step, so their work is exactly tau . (q1 - q0)
            self._work += float(tau[6:] @ (x[7:self._nq] - x0[7:self._nq]))
        self._x = x

    # state views
    @property
    def q(self) -> np.ndarray:
        return self._x[:self._nq]

    @property
    def v(self) -> np.ndarray:
        return self._x[self._nq:]

    @property
    def work(self) -> float:
        """Work done by joint, gimbal and wheel torques since the start [J]."""
        return self._work

    def _vscmg_torques(self, rate_cmd: np.ndarray, tw: np.ndarray, tau: np.ndarray) -> None:
        tg = self._gimbal_gain * (rate_cmd - self._x[self._idx_gimbal_rate])
        if self.nonideal:
            lim = self.robot.vscmg.gimbal_torque_limit
            tg = np.minimum(np.maximum(tg, -lim), lim)
        tau[self.robot.idx_v_gimbal] = tg
        tau[self.robot.idx_v_wheel] = tw

    def step_tick(self, cmd: ActuatorCommand) -> None:
        """Advance one control tick (``plant_steps_per_tick`` RK4 steps) under cmd."""
        r = self.robot
        if cmd.thruster_on_time is not None:
            self.thrusters.command(self.t, cmd.thruster_on_time)
        tau = np.zeros(self.model.nv)
        tau[r.idx_v_arm] = np.clip(cmd.joint_torque, -self.p.joint_torque_limit,
                                   self.p.joint_torque_limit)
        self._last_contacts = []
        if self.k:
            vs = self.robot.vscmg
            rate_cmd = np.asarray(cmd.gimbal_rate, float)
            tw = self._i_ws * np.asarray(cmd.wheel_accel, float)
            if self.nonideal:
                rate_cmd = np.clip(rate_cmd, -vs.gimbal_rate_limit, vs.gimbal_rate_limit)
                tw = np.clip(tw, -vs.wheel_torque_limit, vs.wheel_torque_limit)
        self.tau = tau
        acc = np.zeros(6)
        has_contacts = self.contacts.has_any
        step_ns = self.p.time.plant_step_ns
        check_obstacles = True
        for i_sub in range(self.substeps):
            if self.k:
                self._vscmg_torques(rate_cmd, tw, tau)
            fext = None
            thrusting = self.thrusters.active
            t = self.t_ns * 1e-9
            # contacts to evaluate at this step: obstacles in reach, or an applied force on
            # (otherwise none can act, and ABA without f_ext equals ABA with zero f_ext)
            contacts_now = has_contacts and (check_obstacles or self.contacts.applied_active(t))
            if not contacts_now:
                self._last_contacts = []
            if thrusting or contacts_now:
                forces = list(self._fext_zero)
                if thrusting:
                    f = self.thrusters.advance(t, self.h)
                    forces[r.base_joint] = pin.Force(self._thr_dir.T @ f, self._thr_mom.T @ f)
                if contacts_now:
                    pin.forwardKinematics(self.model, self.data, self.q, self.v)
                    self._last_contacts = self.contacts.evaluate(t, self.q, self.v, self.data,
                                                                 forces, obstacles=check_obstacles)
                    if i_sub == 0 and self.contacts.obstacles:
                        # obstacles out of reach for the rest of the tick (twice the
                        # speed bound, plus 1 mm): their distances need not be computed
                        # again until the next tick (no force either way)
                        reach = 2.0 * self.contacts.point_speed_bound(self.v) * self.h * self.substeps + 1e-3
                        check_obstacles = self.contacts.min_distance <= reach or not self.skip_far_obstacles
                fext = pin.StdVec_Force()
                fext.extend(forces)
            v0 = self._x[self._nq:self._nq + 6].copy()
            self._rk4(tau, fext)
            v1 = self._x[self._nq:self._nq + 6]
            # delta-velocity over the step, in B: dv_b + omega x v_b (midpoint) dt
            acc[0:3] += (v1[0:3] - v0[0:3]) + self.h * cross(0.5 * (v0[3:6] + v1[3:6]),
                                                                 0.5 * (v0[0:3] + v1[0:3]))
            acc[3:6] += v1[3:6] - v0[3:6]
            self.t_ns += step_ns
        self._tick_accel = acc / (self.substeps * self.h)
        # renormalise the quaternion once per tick (its RK4 drift is O(h^5) per step)
        self._x[3:7] *= 1.0 / np.sqrt(self._x[3:7] @ self._x[3:7])

    # -- outputs ------------------------------------------------------------------
    def truth(self) -> PlantTruth:
        r = self.robot
        q, v = self.q, self.v
        accel = self._tick_accel       # mean over the last tick (a delta-velocity IMU's view)
        return PlantTruth(
            t_ns=self.t_ns, p_tb=q[0:3].copy(), quat_tb=q[3:7].copy(), v_b=v[0:3].copy(),
            omega_b=v[3:6].copy(),
            a_b=accel[0:3].copy(), omega_dot_b=accel[3:6].copy(),
            q=q[r.idx_q_arm].copy(), qdot=v[r.idx_v_arm].copy(), tau=self.tau[r.idx_v_arm].copy(),
            gamma=q[r.idx_q_gimbal].copy(), gamma_dot=v[r.idx_v_gimbal].copy(),
            omega_w=v[r.idx_v_wheel].copy(), p_tc=r.com(q),
            thruster_force=self.thrusters.force.copy(), contacts=list(self._last_contacts),
            wrist_wrench=self._wrist_wrench(q))

    def _wrist_wrench(self, q: np.ndarray) -> np.ndarray:
        """What a wrist force/torque sensor at the EE link's origin feels: the contact
        forces on the EE link and their moments about its origin, in the EE link frame."""
        w = np.zeros(6)
        ee = self.robot.robot.ee_link
        on_ee = [c for c in self._last_contacts if c.link == ee]
        if on_ee:
            R = self.robot.link_placements(q)[ee].rotation
            for c in on_ee:
                f_l = R.T @ c.force_world
                w[0:3] += f_l
                w[3:6] += np.cross(c.point_link, f_l)
        return w

    def kinetic_energy(self) -> float:
        return self.robot.kinetic_energy(self.q, self.v)

    def momentum_world(self):
        return self.robot.momentum_world(self.q, self.v)


class ActuationDelay:
    """The flight computer's output latency (``time.actuation_delay_ticks`` = D): ``push``
    takes the command computed at tick k and returns the one to apply over the coming
    tick, the command of tick k - D (zero for the first D ticks). D = 0 returns ``cmd``."""

    def __init__(self, delay_ticks: int, n_arm: int, k_vscmg: int):
        self.d = int(delay_ticks)
        self._queue: collections.deque[ActuatorCommand] = collections.deque(
            ActuatorCommand.zero(n_arm, k_vscmg) for _ in range(self.d))

    def push(self, cmd: ActuatorCommand) -> ActuatorCommand:
        if not self.d:
            return cmd
        self._queue.append(cmd)
        return self._queue.popleft()


def make_plant(cfg: Config, scenario: Scenario, lock_vscmg: bool = False) -> Plant:
    robot = load_robot(cfg, with_vscmg=True, lock_vscmg=lock_vscmg)
    return Plant(PlantParams.from_config(cfg), robot, scenario)
