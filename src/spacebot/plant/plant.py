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

The steps themselves (servo torque, RK4 with pinocchio's ABA, the IMU's delta-velocity
sums) run compiled (native/plant_step.cpp through native.py); this module decides what
acts over each step: the thrusters' wrench and the contact forces (coal distances).
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from ..config import Config
from ..model.robot import RobotModel, load_robot
from ..scenario import Scenario
from ..timing import TimeParams
from .contacts import ContactModel, ContactSample
from .native import NativeStep
from .tick_kernel import actuator_inputs, warm_up as warm_up_tick_kernels
from .thrusters import ThrusterBank, ThrusterParams

# The point acceleration [m/s^2] the obstacle skip allows within a tick, beyond what
# twice the speed bound at the tick's start covers: it keeps 0.5 a T^2 in hand (4 mm at
# the 5 ms tick), for a robot that starts from rest at full joint torque next to an
# obstacle. The joint torque limits (config/actuators.yaml) give the collision geometry
# up to ~245 m/s^2 from rest (link7, sampled over 2000 arm configurations; the test
# test_plant_physics.test_skip_margin_covers_torque_limited_accelerations holds this to
# them). Until session 42 the skip kept 1 mm, enough for ~80 m/s^2 only. A scenario's
# applied force, whose acceleration has no such bound, turns the skip off for every
# tick it acts in (since session 43).
OBSTACLE_SKIP_ACCELERATION = 320.0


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


class Plant:
    """Plant state and its step. ``step_tick(cmd)`` advances one control tick."""

    def __init__(self, params: PlantParams, robot: RobotModel, scenario: Scenario):
        self.p = params
        self.robot = robot
        # (the compiled tick glue reads it per joint without checking: its length here)
        self._joint_lim = np.array(params.joint_torque_limit, dtype=float)
        if self._joint_lim.shape != (robot.n_arm,):
            raise ValueError(f"PlantParams.joint_torque_limit (actuators.joints.torque_limit) has shape "
                             f"{np.shape(params.joint_torque_limit)}, expected ({robot.n_arm},)")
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
        # (3, N): base force and torque about B, in B, per unit thruster force
        self._thr_dir_T = tp.direction_b.T
        self._thr_mom_T = np.cross(tp.position_b, tp.direction_b).T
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
        self._work = 0.0
        self.track_work = False   # accumulate the work of the internal torques (tests)
        self.skip_far_obstacles = True   # skip obstacle distances while out of reach (step_tick)
        self._clearance = None           # obstacle distance left after the ticks skipped since the last evaluation [m]
        tick = self.h * self.substeps
        self.skip_margin = 0.5 * OBSTACLE_SKIP_ACCELERATION * tick * tick   # [m] (OBSTACLE_SKIP_ACCELERATION)
        self.t_ns = 0
        self.tau = np.zeros(self.model.nv)
        self._last_contacts: list[ContactSample] = []
        self._gimbal_gain = 0.0
        self._i_ws = 0.0
        if self.k:
            ig_total = vs.gimbal_inertia_stg[2] + vs.wheel_inertia_stg[2]
            self._gimbal_gain = ig_total * vs.gimbal_rate_bandwidth
            self._i_ws = vs.wheel_inertia_stg[0]
            self._gimbal_torque_limit = np.full(self.k, float(vs.gimbal_torque_limit))   # [N m]
        self._native = NativeStep(self.model, robot.idx_v_gimbal[: self.k], robot.idx_v_wheel[: self.k])
        # the compiled step's inputs and outputs, filled in place each tick (tau: the torque
        # applied over the last tick, its rotor entries the servo's of its last step)
        self._rate_cmd = np.zeros(self.k)           # gimbal rate command [rad/s]
        self._wheel_torque = np.zeros(self.k)       # [N m]
        self._acc = np.zeros(6)                     # the tick's delta-velocity sums
        self._work_tick = np.zeros(1)               # [J]
        self._fext = np.zeros((self.substeps, self.model.njoints, 6))   # per step, per joint [f, m]
        self._bound = self._native.bind(
            self._x, self.tau, self._rate_cmd if self.k else None, self._wheel_torque if self.k else None,
            self._gimbal_torque_limit if self.k and nonideal else None, self._fext, self._acc, self._work_tick)
        self._running = None      # (time [ns], acc, work) of the last run begin_tick left under way
        warm_up_tick_kernels()    # (compile or load the kernels now, not at the first tick)

    def __getstate__(self):
        # a copy (deepcopy, pickle) is of the tick's end, not of a state being stepped;
        # its compiled step is bound to its own copies of the buffers (native.BoundStep)
        self.end_tick()
        return self.__dict__

    # -- time ---------------------------------------------------------------------
    @property
    def t(self) -> float:
        self.end_tick()
        return self.t_ns * 1e-9

    # state views (after the tick under way, if any: begin_tick), read-only: the
    # obstacle skip keeps the clearance the state had (step_tick), so a state written
    # in place would leave it stale and a contact unseen; set_state writes one
    @property
    def q(self) -> np.ndarray:
        """Configuration [p_tb (T) [m], quat_tb (x y z w), arm, gimbal and wheel angles
        [rad]] in pinocchio's order: a read-only view (write with :meth:`set_state`)."""
        self.end_tick()
        view = self._x[:self._nq]
        view.flags.writeable = False
        return view

    @property
    def v(self) -> np.ndarray:
        """Velocity nu [v_b (B) [m/s], omega_b (B), arm, gimbal and wheel rates [rad/s]]:
        a read-only view (write with :meth:`set_state`)."""
        self.end_tick()
        view = self._x[self._nq:]
        view.flags.writeable = False
        return view

    def set_state(self, q=None, v=None) -> None:
        """Overwrite the configuration and/or the velocity (layouts of :attr:`q` and
        :attr:`v`), e.g. to place the robot between ticks; written as given (the
        quaternion must be of unit norm within 1e-6: the steps take it as a rotation, and
        the tick's end renormalises it, as every tick's). The obstacle skip forgets its
        clearance, so the next tick computes the obstacles' distances again. Wrong
        lengths, non-finite values and a non-unit quaternion raise ValueError and leave
        the state as it was."""
        self.end_tick()
        new = []
        for name, x, size, at in (("q", q, self._nq, 0), ("v", v, self._nv, self._nq)):
            if x is None:
                continue
            a = np.array(x, dtype=float)
            if a.shape != (size,) or not np.isfinite(a).all():
                raise ValueError(f"Plant.set_state: {name} must be {size} finite values, got shape {a.shape}"
                                 + ("" if a.shape != (size,) else " with non-finite entries"))
            if name == "q":
                quat_norm = float(np.sqrt(a[3:7] @ a[3:7]))
                if abs(quat_norm - 1.0) > 1e-6:
                    raise ValueError(f"Plant.set_state: quat_tb (q[3:7], x y z w) must be of unit norm, "
                                     f"got |quat| = {quat_norm:.9g}")
            new.append((at, a))
        for at, a in new:
            self._x[at:at + a.size] = a
        self._clearance = None

    @property
    def work(self) -> float:
        """Work done by joint, gimbal and wheel torques since the start [J]."""
        self.end_tick()
        return self._work

    def step_tick(self, cmd: ActuatorCommand) -> None:
        """Advance one control tick (``plant_steps_per_tick`` RK4 steps) under cmd.

        The steps run in the compiled step (native.py) a run of them at a time: the
        whole tick in one call unless a contact can act, then one step per call, the
        contact forces evaluated at each step's start."""
        self._tick(cmd, background=False)

    def begin_tick(self, cmd: ActuatorCommand) -> None:
        """:meth:`step_tick`, its last run of steps left running on the compiled step's
        own thread (outside the GIL) while the caller goes on; :meth:`end_tick` ends the
        tick. Reading the state (``q``, ``v``, ``t``, :meth:`truth`, ...) ends it too,
        so the two calls give the state :meth:`step_tick` does, bit for bit (``t_ns``,
        an attribute, holds the time before the last run until then). A tick's run of
        steps costs ~0.09 ms (session 37's machine), handing it over a few us: the thread
        polls for 1 ms after each run before it sleeps, so one tick's run after another
        finds it awake (a sleeping one took ~30 us to wake, and the futex wake ~16 us of
        the caller's). Worth it when the caller has other work meanwhile, as `spacebot
        sim` has (README, How time works)."""
        self._tick(cmd, background=True)

    def end_tick(self) -> None:
        """Ends the tick :meth:`begin_tick` began (at once if none is under way). If the
        compiled step failed, its RuntimeError is raised here, once."""
        if self._running is not None:
            running, self._running = self._running, None
            self._native.wait()
            self._finish_tick(*running)

    def _tick(self, cmd: ActuatorCommand, background: bool) -> None:
        self.end_tick()
        if background:
            self._native.prepare()      # (its thread wakes while this tick's inputs are made)
        r = self.robot
        # (float64 copies, the compiled kernel's type whatever the caller's arrays: lists,
        # a decoded message's read-only ones; lengths checked before anything moves: the
        # kernel does not check its indices, and numpy would broadcast a 1-element array)
        jt = np.array(cmd.joint_torque, dtype=float)
        if self.k:
            rate, accel = np.array(cmd.gimbal_rate, dtype=float), np.array(cmd.wheel_accel, dtype=float)
        else:
            rate = accel = self._rate_cmd
        for name, a, size in (("joint_torque", jt, r.n_arm), ("gimbal_rate", rate, self.k), ("wheel_accel", accel, self.k)):
            if a.shape != (size,):
                raise ValueError(f"ActuatorCommand.{name} has shape {np.shape(getattr(cmd, name))}, "
                                 f"expected ({size},)")
        if cmd.thruster_on_time is not None:
            self.thrusters.command(self.t_ns * 1e-9, cmd.thruster_on_time)
        # the tau, servo rate and wheel torque buffers of the compiled step, in place
        vs = self.robot.vscmg
        actuator_inputs(jt, self._joint_lim, r.idx_v_arm, self.tau, rate, accel, self._i_ws,
                        bool(self.nonideal), vs.gimbal_rate_limit if self.k else 0.0,
                        vs.wheel_torque_limit if self.k else 0.0, self._rate_cmd, self._wheel_torque)
        self._last_contacts = []
        gain = self._gimbal_gain
        acc = self._acc
        acc.fill(0.0)
        track_work = self.track_work
        if track_work:
            self._work_tick.fill(0.0)
        contacts = self.contacts
        has_contacts = contacts.has_any
        applied = contacts.applied
        step_ns = self.p.time.plant_step_ns
        check_obstacles = True
        # the most any robot point can close on an obstacle this tick: twice the speed
        # bound at its start, plus the fastest obstacle's speed (it changes only while a
        # contact acts, when the distances are evaluated at every step), plus skip_margin
        # for the tick's accelerations (OBSTACLE_SKIP_ACCELERATION)
        travel = (contacts.closing_speed_bound(self._x[self._nq:]) * self.h * self.substeps
                  if contacts.obstacles else 0.0)
        # no skip in a tick in which a scenario's applied force acts at some step: its
        # acceleration has no bound here (a force is the scenario's to choose), and the
        # speed it leaves is in the next tick's bound
        skip = self.skip_far_obstacles and not (contacts.obstacles and contacts.applied_active_in_steps(
            self.t_ns, step_ns, self.substeps))
        if self._clearance is not None and skip:
            # no obstacle in reach at the last distance evaluation: skip this tick's too
            # while the robot cannot have closed the clearance left (the same bound)
            if self._clearance - travel > self.skip_margin:
                self._clearance -= travel
                check_obstacles = False
            else:
                self._clearance = None
        bound, h = self._bound, self.h
        i_sub = 0
        while i_sub < self.substeps:
            t = self.t_ns * 1e-9
            # contacts to evaluate at this step: obstacles in reach, or an applied force on
            # (otherwise none can act, and ABA without f_ext equals ABA with zero f_ext)
            if has_contacts and (check_obstacles or contacts.applied_active(t)):
                fext = self._fext[:1]
                self._thruster_wrenches(1, fext)
                q, v = self._x[:self._nq], self._x[self._nq:]
                pin.forwardKinematics(self.model, self.data, q, v)
                self._last_contacts = contacts.evaluate(t, q, v, self.data, fext[0], h,
                                                        obstacles=check_obstacles)
                if check_obstacles and i_sub == 0 and contacts.obstacles:
                    # obstacles out of reach for the rest of the tick (twice the speed
                    # bound at its start, plus skip_margin): their distances need not be computed
                    # again this tick (no force either way), nor in the next ticks while
                    # their travel bounds add up to less than the clearance left
                    check_obstacles = contacts.min_distance <= travel + self.skip_margin or not skip
                    self._clearance = None if check_obstacles else contacts.min_distance - travel
                n, with_fext = 1, True
            else:
                self._last_contacts = []
                # the run of steps from here in which no contact can act
                n = self.substeps - i_sub
                if applied:
                    n = 1
                    while i_sub + n < self.substeps and not contacts.applied_active((self.t_ns + n * step_ns) * 1e-9):
                        n += 1
                with_fext = self.thrusters.active
                if with_fext:
                    self._thruster_wrenches(n, self._fext)
            if background and i_sub + n == self.substeps:     # the tick's last run: end_tick ends it
                bound.start(n, gain, h, with_fext, track_work)
                self._running = (n * step_ns, acc, self._work_tick if track_work else None)
                return
            bound.advance(n, gain, h, with_fext, track_work)
            self.t_ns += n * step_ns
            i_sub += n
        self._finish_tick(0, acc, self._work_tick if track_work else None)

    def _finish_tick(self, dt_ns: int, acc: np.ndarray, work: np.ndarray | None) -> None:
        """The tick's bookkeeping after its steps (dt_ns: the time of a run still to add)."""
        self.t_ns += dt_ns
        if work is not None:
            self._work += float(work[0])
        self._tick_accel = acc / (self.substeps * self.h)
        # renormalise the quaternion once per tick (its RK4 drift is O(h^5) per step)
        self._x[3:7] *= 1.0 / np.sqrt(self._x[3:7] @ self._x[3:7])

    def _thruster_wrenches(self, n: int, fext: np.ndarray) -> None:
        """Advance the thrusters over the n plant steps from now, in one call of the
        compiled lag, and put each step's mean thrust, as a wrench on the base joint in
        B, into the first n blocks of ``fext`` (>= n, njoints, 6), zero elsewhere; the
        steps after the bank comes to rest (no force, no window left) get none, and a
        bank at rest none at all."""
        if not self.thrusters.active:
            fext[:n].fill(0.0)
            return
        self.thrusters.advance_wrenches(self.t_ns, self.h, n, self.p.time.plant_step_ns, self._thr_dir_T,
                                        self._thr_mom_T, self.robot.base_joint, fext)

    # -- outputs ------------------------------------------------------------------
    def truth(self) -> PlantTruth:
        r = self.robot
        q, v = self.q, self.v
        accel = self._tick_accel       # mean over the last tick (a delta-velocity IMU's view)
        return PlantTruth(
            t_ns=self.t_ns, p_tb=q[0:3].copy(), quat_tb=q[3:7].copy(), v_b=v[0:3].copy(),
            omega_b=v[3:6].copy(),
            a_b=accel[0:3].copy(), omega_dot_b=accel[3:6].copy(),
            # (indexing with the index arrays makes copies already)
            q=q[r.idx_q_arm], qdot=v[r.idx_v_arm], tau=self.tau[r.idx_v_arm],
            gamma=q[r.idx_q_gimbal], gamma_dot=v[r.idx_v_gimbal],
            omega_w=v[r.idx_v_wheel], p_tc=r.com(q),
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

    def due(self) -> ActuatorCommand:
        """With D > 0, the command to apply over the coming tick k, known before tick k's
        is computed (that of k - D), taken off the queue; :meth:`put` then queues tick
        k's. ``due()`` then ``put(cmd)`` is ``push(cmd)``."""
        if not self.d:
            raise RuntimeError("ActuationDelay.due: with D = 0 the coming tick's command is its own (push)")
        return self._queue.popleft()

    def put(self, cmd: ActuatorCommand) -> None:
        if not self.d:
            raise RuntimeError("ActuationDelay.put: with D = 0 a command is applied at once (push)")
        self._queue.append(cmd)


def make_plant(cfg: Config, scenario: Scenario, lock_vscmg: bool = False) -> Plant:
    robot = load_robot(cfg, with_vscmg=True, lock_vscmg=lock_vscmg)
    return Plant(PlantParams.from_config(cfg), robot, scenario)
