"""One stage per node of the graph: the glue between a node's inputs and its core.

``Pipeline.tick`` calls these in the graph's order; each node calls exactly its stage
when the inputs of a tick are complete. Inputs and outputs are core dataclasses, so the
in-process loop and the DDS suite compute the same numbers from the same values.
"""
from __future__ import annotations

import numpy as np

from ..actuation.allocator import Allocator, CommandedThrust
from ..config import Config
from ..control.controller import ControlOutput, Controller
from ..control.law import ControlParams, RobotState
from ..control.mode import ModeState, ModeSwitcher
from ..estimation.attitude import AttitudeEstimate, AttitudeFilter, AttitudeFilterParams
from ..estimation.velocity import VelocityEstimate, VelocityFilter, VelocityFilterParams
from ..model.jit_util import quat_to_rotation
from ..model.robot import RobotModel
from ..observer.contact import ContactEstimate
from ..observer.residuals import MomentumObserver, ObserverInput, ObserverParams, ResidualSample
from ..plant.plant import ActuatorCommand
from ..plant.thrusters import ThrusterParams
from ..scenario import Scenario
from ..sensors.models import JointSample, SensorParams, VscmgSample
from ..timing import TimeParams


def base_position(quat_tb: np.ndarray, p_bt: np.ndarray) -> np.ndarray:
    """p_tb in T from the camera's p_bt in B (target at the origin of T): -R_tb p_bt,
    R_tb of quat_tb as given (pinocchio's toRotationMatrix, bit for bit: jit_util)."""
    return -quat_to_rotation(np.array(quat_tb, dtype=float)) @ p_bt


class AttitudeStage:
    def __init__(self, cfg: Config, time: TimeParams):
        self.core = AttitudeFilter(AttitudeFilterParams.from_sensors(SensorParams.from_config(cfg), time))

    def step(self, t_ns: int, omega_m: np.ndarray, quat_st: np.ndarray | None) -> AttitudeEstimate:
        self.core.predict(t_ns, omega_m)
        if quat_st is not None:
            self.core.update(t_ns, quat_st)
        return self.core.estimate()


class VelocityStage:
    def __init__(self, cfg: Config, time: TimeParams):
        self.core = VelocityFilter(VelocityFilterParams.from_sensors(SensorParams.from_config(cfg), time))

    def step(self, t_ns: int, omega_m, gyro_bias, f_m, p_bt_cam) -> tuple[VelocityEstimate, np.ndarray]:
        """Returns (estimate, bias-corrected omega_b)."""
        omega = np.asarray(omega_m, float) - np.asarray(gyro_bias, float)
        self.core.predict(t_ns, omega, f_m)
        if p_bt_cam is not None:
            self.core.update(t_ns, p_bt_cam)
        return self.core.estimate(), omega


class ObserverStage:
    def __init__(self, cfg: Config, robot: RobotModel, time: TimeParams):
        self.time = time
        self.core = MomentumObserver(ObserverParams.from_config(cfg, robot.n_arm), robot)
        tp = ThrusterParams.from_config(cfg)
        self.thrust = CommandedThrust(tp)
        # the plant fires a command's PWM period actuation_delay_ticks after its stamp;
        # CommandedThrust keeps 3 periods, enough while that is under one PWM period
        self.delay_ns = time.actuation_delay_ns
        if time.actuation_delay_ticks * time.tick >= tp.pwm_period - 1e-12:
            raise cfg.section("time").error("actuation_delay_ticks", f"{time.actuation_delay_ticks} ticks is not "
                                            f"under one thruster PWM period ({tp.pwm_period} s)")

    def on_command(self, t_ns: int, cmd: ActuatorCommand) -> None:
        """An allocator command stamped ``t_ns`` (the observer integrates its commanded
        thrust, from when the plant applies it: t_ns + time.actuation_delay_ticks)."""
        if cmd.thruster_on_time is not None:
            self.thrust.command((t_ns + self.delay_ns) * 1e-9, cmd.thruster_on_time)

    def step(self, t_ns: int, omega_b, quat_tb, v_b, js: JointSample, vs: VscmgSample,
             wrench_ee=None) -> ResidualSample:
        """``wrench_ee``: the wrist F/T sample (used when observer.use_wrist_wrench)."""
        t = t_ns * 1e-9
        if self.core.prev is not None:
            f_thr, m_thr = self.thrust.mean_wrench(self.core.prev[0] * 1e-9, t)
        else:
            f_thr, m_thr = np.zeros(3), np.zeros(3)
        return self.core.step(ObserverInput(t_ns, omega_b, quat_tb, v_b, js.q, js.qdot, js.tau,
                                            vs.gamma, vs.gamma_dot, vs.omega_w, f_thr, m_thr, wrench_ee))


class IsolatorStage:
    def __init__(self, cfg: Config, robot: RobotModel):
        self.robot = robot
        from ..observer.isolation import Isolator, IsolatorParams    # (its numba kernels load only where an isolator runs)
        self.core = Isolator(robot, IsolatorParams.from_config(cfg, robot.n_arm))
        self.k_vs = robot.idx_q_gimbal.size
        self._episode_open = False

    def configuration(self, quat_tb, p_bt, q, gamma) -> np.ndarray:
        return self.robot.configuration(base_position(quat_tb, p_bt), quat_tb, q,
                                        gamma if self.k_vs else None)

    def step(self, res: ResidualSample, quat_tb, p_bt, q, gamma) -> ContactEstimate:
        if not res.alarm_active:
            # forget the episode at the first sample without the alarm (its alarm_changed
            # sample, unless a --realtime node skipped it)
            if self._episode_open:
                self.core.reset()
                self._episode_open = False
            self.core.observe_quiet(res.t_ns, res.f_ext_t)     # (f_ext_t's bias, period_mean)
            return ContactEstimate(False)
        self._episode_open = True
        return self.core.isolate(self.configuration(quat_tb, p_bt, q, gamma), res.m_ext_c,
                                 res.tau_ext_star, res.t_ns, res.f_ext_t)


class ModeStage:
    def __init__(self, cfg: Config, robot: RobotModel, scenario: Scenario):
        self.robot = robot
        sec = cfg.section("mode_switcher")
        self.core = ModeSwitcher(scenario.controller, sec.float("escape_settle_time", nonneg=True),
                                 sec.bool("react_to_new_alarm"), sec.float("escape_period_mean_wait", nonneg=True))
        self.k_vs = robot.idx_q_gimbal.size

    def step(self, t_ns: int, alarm_active: bool, detection_ns: int | None,
             est: ContactEstimate, tau_ext_star, quat_tb, p_bt, q, gamma) -> ModeState:
        p_tc = None
        if self.core.switches(alarm_active):       # (the CoM is latched at the switch only)
            p_tc = self.robot.com(self.robot.configuration(base_position(quat_tb, p_bt), quat_tb, q,
                                                           gamma if self.k_vs else None))
        return self.core.step(t_ns * 1e-9, alarm_active,
                              None if detection_ns is None else detection_ns * 1e-9,
                              est.f_hat_t if est.valid else None, tau_ext_star, p_tc, q,
                              est.period_means_for_latch)


class ControllerStage:
    def __init__(self, cfg: Config, robot: RobotModel, scenario: Scenario, time: TimeParams):
        self.core = (Controller(ControlParams.from_config(cfg, robot.n_arm), robot, scenario, time.tick)
                     if scenario.controller != "none" else None)

    def step(self, t_ns: int, quat_tb, omega_b, v_b, p_bt, js: JointSample, vs: VscmgSample,
             mode: ModeState) -> ControlOutput | None:
        if self.core is None:
            return None
        state = RobotState(base_position(quat_tb, p_bt), quat_tb, v_b, omega_b, js.q, js.qdot,
                           vs.gamma, vs.gamma_dot, vs.omega_w)
        return self.core.step(t_ns * 1e-9, state, mode)

    def reject(self, reason: str) -> ControlOutput | None:
        """The command of a tick whose inputs were refused (Controller.reject)."""
        return None if self.core is None else self.core.reject(reason)


class Excitation:
    """Scenario ``excitation``: sinusoidal commands added to the allocator's output."""

    def __init__(self, scenario: Scenario):
        self.e = scenario.excitation

    def apply(self, t: float, cmd: ActuatorCommand) -> ActuatorCommand:
        if self.e is None:
            return cmd
        w = 2.0 * np.pi * self.e.frequency * t
        n, k = self.e.joint_torque.size, self.e.gimbal_rate.size
        cmd.joint_torque = cmd.joint_torque + self.e.joint_torque * np.sin(w + np.arange(n))
        cmd.gimbal_rate = cmd.gimbal_rate + self.e.gimbal_rate * np.sin(w + 0.5 + np.arange(k))
        cmd.wheel_accel = cmd.wheel_accel + self.e.wheel_accel * np.cos(w + np.arange(k))
        return cmd


class AllocatorStage:
    def __init__(self, cfg: Config, robot: RobotModel, scenario: Scenario, time: TimeParams):
        self.time = time
        self.n_arm = robot.n_arm
        self.k_vs = robot.vscmg.count if robot.vscmg is not None else 0
        self.core = Allocator(cfg, time, robot.n_arm)
        self.excitation = Excitation(scenario)

    def step(self, k: int, out: ControlOutput | None, omega_b, vs: VscmgSample | None) -> ActuatorCommand:
        """The actuator command of tick k; no control output (no controller, or refused
        inputs): the zero command (vs unused then)."""
        if out is None:
            cmd = ActuatorCommand.zero(self.n_arm, self.k_vs)
        else:
            cmd = self.core.step(k, out.f_b, out.m_b, out.tau, omega_b, vs.gamma, vs.omega_w).command
        return self.excitation.apply(self.time.tick_time_ns(k) * 1e-9, cmd)
