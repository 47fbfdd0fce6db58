"""The node graph's cores, called in the graph's order for one tick.

Order at tick t_k (the same as the DDS suite, see README "How time works"):
sensors -> attitude_filter, velocity_filter -> observer -> isolator -> mode_switcher
-> controller -> allocator (+ scenario excitation) -> plant (the velocity filter on the
attitude filter's gyro bias of t_{k-1}). Each stage uses only what
its node would receive on its topics; the plant's truth enters through the sensors. The
controller takes the mode switcher's output of t_{k-E} (``time.escape_delay_ticks`` = E;
the initial mode before t_E), as its node's ``/control/escape`` input does.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..model.robot import RobotModel
from ..control.controller import ControlOutput
from ..control.mode import ModeState
from ..estimation.attitude import AttitudeEstimate
from ..estimation.velocity import VelocityEstimate
from ..observer.contact import ContactEstimate
from ..observer.residuals import ResidualSample
from ..plant.plant import ActuatorCommand, PlantTruth
from ..scenario import Scenario
from ..sensors.models import ImuSample, JointSample, Sensors, SensorParams, SlowSample, VscmgSample
from ..timing import TimeParams


@dataclass
class TickOutputs:
    """A tick's samples, estimates and stage outputs. :meth:`Pipeline.begin` returns it
    with the detection branch's (``residual``, ``contact``, ``mode``) still None when
    E > 0; :meth:`Pipeline.finish` fills them in."""
    t_ns: int
    imu: ImuSample
    joints: JointSample
    vscmg: VscmgSample
    slow: SlowSample | None
    attitude: AttitudeEstimate
    velocity: VelocityEstimate
    omega_b: np.ndarray
    wrist: np.ndarray | None = None      # wrist F/T sample (sensors.wrist_ft.enabled)
    residual: ResidualSample | None = None
    contact: ContactEstimate | None = None
    mode: ModeState | None = None
    control: ControlOutput | None = None
    command: ActuatorCommand | None = None


class Pipeline:
    """The stages of the node graph in its order, for one tick (see module docstring)."""

    def __init__(self, cfg: Config, robot: RobotModel, scenario: Scenario, seed: int):
        from . import stages as st
        self.cfg = cfg
        self.robot = robot
        self.scenario = scenario
        self.time = TimeParams.from_config(cfg)
        self.sensors = Sensors(SensorParams.from_config(cfg), self.time, seed, scenario.noise,
                               scenario.sensor_dropouts)
        self.attitude = st.AttitudeStage(cfg, self.time)
        self.velocity = st.VelocityStage(cfg, self.time)
        self.observer = st.ObserverStage(cfg, robot, self.time)
        self.isolator = st.IsolatorStage(cfg, robot)
        self.modes = st.ModeStage(cfg, robot, scenario)
        self.controller = st.ControllerStage(cfg, robot, scenario, self.time)
        self.allocator = st.AllocatorStage(cfg, robot, scenario, self.time)
        # the mode switcher's outputs on their way to the controller (escape_delay_ticks)
        self._escapes = collections.deque([self.modes.core.state.snapshot()] * self.time.escape_delay_ticks)
        self._gyro_bias = np.zeros(3)          # the attitude filter's of the tick before [rad/s]

    def estimate(self, k: int, tr: PlantTruth):
        """Sensors and both filters at tick k: ``(imu, joints, vscmg, slow, attitude,
        velocity, omega_b)``. The velocity filter corrects the gyro with the attitude
        filter's bias estimate of t_{k-1} (zero at t_0), as its node's
        ``/estimation/gyro_bias`` input does, so the two filters run side by side; the bias
        estimate only changes at star-tracker updates (3 Hz), so the two agree but on the
        tick of each update."""
        t_ns = self.time.tick_time_ns(k)
        imu, js, vs, slow = self.sensors.sample(tr, k)
        ae = self.attitude.step(t_ns, imu.omega_m, slow.quat_tb if slow else None)
        ve, omega = self.velocity.step(t_ns, imu.omega_m, self._gyro_bias, imu.f_m,
                                       slow.p_bt if slow else None)
        self._gyro_bias = ae.gyro_bias        # (AttitudeFilter.estimate's copy)
        return imu, js, vs, slow, ae, ve, omega

    def tick(self, k: int, tr: PlantTruth) -> TickOutputs:
        """Every stage at tick k, on the plant's truth at t_k; the actuators apply the
        tick's command at once (no actuation delay, no deadline to miss)."""
        tick = self.begin(k, tr)
        return self.finish(tick, (tick.t_ns, tick.command))

    def begin(self, k: int, tr: PlantTruth) -> TickOutputs:
        """The stages the tick's actuator command needs (``.command``): the sensors, the
        filters, the controller and the allocator, and with ``escape_delay_ticks`` = 0
        the detection branch before them (the controller then takes its mode of this
        tick). :meth:`finish` runs the rest: the same stages in the same order as far as
        each stage's inputs go, so begin + finish = :meth:`tick` bit for bit, and the
        plant can step on the command meanwhile (`spacebot sim`)."""
        t_ns = self.time.tick_time_ns(k)
        imu, js, vs, slow, ae, ve, omega = self.estimate(k, tr)
        wrist = self.sensors.wrist(tr)
        tick = TickOutputs(t_ns, imu, js, vs, slow, ae, ve, omega, wrist)
        if self.time.escape_delay_ticks == 0:     # the controller needs this tick's mode
            self._detect(tick)
            mode_ctl = tick.mode
        else:                                     # the mode switcher's of t_{k-E}
            mode_ctl = self._escapes.popleft()
        tick.control = self.controller.step(t_ns, ae.quat_tb, omega, ve.v_b, ve.p_bt, js, vs, mode_ctl)
        tick.command = self.allocator.step(k, tick.control, omega, vs)
        return tick

    def finish(self, tick: TickOutputs, applied: tuple[int, ActuatorCommand] | None) -> TickOutputs:
        """The rest of the tick :meth:`begin` began: the detection branch (observer,
        isolator, mode switcher; E > 0), then the observer takes what the actuators
        applied over the coming tick (the node's /actuators/applied, from the plant):
        ``applied`` = (stamp [ns], command), the command due then, stamped as it was
        computed (t_k - D), or None when none is due yet (the first D ticks: the plant
        node publishes none)."""
        if tick.mode is None:
            self._detect(tick)
            self._escapes.append(tick.mode)
        if applied is not None:
            self.observer.on_command(*applied)
        return tick

    def draw_ahead(self, k: int) -> None:
        """Draw tick k's sensor noise now (`spacebot sim`: while the plant steps to t_k),
        the same draws in the same order as at its sampling (Sensors.prepare)."""
        self.sensors.prepare(k, self.robot.n_arm, self.robot.idx_q_gimbal.size)

    def _detect(self, tick: TickOutputs) -> None:
        """The detection branch: residuals, isolation, mode."""
        js, vs, ae, ve = tick.joints, tick.vscmg, tick.attitude, tick.velocity
        res = self.observer.step(tick.t_ns, tick.omega_b, ae.quat_tb, ve.v_b, js, vs, tick.wrist)
        est = self.isolator.step(res, ae.quat_tb, ve.p_bt, js.q, vs.gamma)
        # (a snapshot: the switcher changes its state in place at later ticks)
        tick.mode = self.modes.step(tick.t_ns, res.alarm_active, res.detection_time_ns, est, res.tau_ext_star,
                                    ae.quat_tb, ve.p_bt, js.q, vs.gamma).snapshot()
        tick.residual, tick.contact = res, est
