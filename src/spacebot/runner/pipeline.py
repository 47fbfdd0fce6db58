"""The node graph's cores, called in the graph's order for one tick.

Order at tick t_k (the same as the DDS suite, see README "How time works"):
sensors -> attitude_filter -> velocity_filter -> observer -> isolator -> mode_switcher
-> controller -> allocator (+ scenario excitation) -> plant. Each stage uses only what
its node would receive on its topics; the plant's truth enters through the sensors.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..actuation.allocator import Allocator, CommandedThrust
from ..config import Config
from ..control.controller import ControlOutput, Controller
from ..control.law import ControlParams, RobotState
from ..control.mode import ModeState, ModeSwitcher
from ..estimation.attitude import AttitudeEstimate, AttitudeFilter, AttitudeFilterParams
from ..estimation.velocity import VelocityEstimate, VelocityFilter, VelocityFilterParams
from ..model.robot import RobotModel
from ..observer.isolation import ContactEstimate, Isolator, IsolatorParams
from ..observer.residuals import MomentumObserver, ObserverInput, ObserverParams, ResidualSample
from ..plant.plant import ActuatorCommand, PlantTruth
from ..plant.thrusters import ThrusterParams
from ..scenario import Scenario
from ..sensors.models import ImuSample, JointSample, Sensors, SensorParams, SlowSample, VscmgSample
from ..timing import TimeParams


@dataclass
class TickOutputs:
    imu: ImuSample
    joints: JointSample
    vscmg: VscmgSample
    slow: SlowSample | None
    attitude: AttitudeEstimate
    velocity: VelocityEstimate
    omega_b: np.ndarray
    residual: ResidualSample
    contact: ContactEstimate
    mode: ModeState
    control: ControlOutput | None
    command: ActuatorCommand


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


class Pipeline:
    def __init__(self, cfg: Config, robot: RobotModel, scenario: Scenario, seed: int):
        self.cfg = cfg
        self.robot = robot
        self.scenario = scenario
        self.time = TimeParams.from_config(cfg)
        sp = SensorParams.from_config(cfg)
        self.sensors = Sensors(sp, self.time, seed, scenario.noise)
        self.att = AttitudeFilter(AttitudeFilterParams.from_sensors(sp, self.time))
        self.vel = VelocityFilter(VelocityFilterParams.from_sensors(sp, self.time))
        self.observer = MomentumObserver(ObserverParams.from_config(cfg, robot.n_arm), robot)
        self.isolator = Isolator(robot, IsolatorParams.from_config(cfg, robot.n_arm))
        self.modes = ModeSwitcher(scenario.controller)
        self.controller = (Controller(ControlParams.from_config(cfg, robot.n_arm), robot, scenario,
                                      self.time.tick) if scenario.controller != "none" else None)
        self.allocator = Allocator(cfg, self.time, robot.n_arm)
        self.thrust = CommandedThrust(ThrusterParams.from_config(cfg))
        self.excitation = Excitation(scenario)
        self.k_vs = robot.vscmg.count if robot.vscmg is not None else 0

    def tick(self, k: int, tr: PlantTruth) -> TickOutputs:
        t_ns = self.time.tick_time_ns(k)
        t = t_ns * 1e-9
        imu, js, vs, slow = self.sensors.sample(tr, k)
        # attitude_filter
        self.att.predict(t_ns, imu.omega_m)
        if slow is not None:
            self.att.update(t_ns, slow.quat_tb)
        ae = self.att.estimate()
        omega = imu.omega_m - ae.gyro_bias
        # velocity_filter
        self.vel.predict(t_ns, omega, imu.f_m)
        if slow is not None:
            self.vel.update(t_ns, slow.p_bt)
        ve = self.vel.estimate()
        # observer: commanded thrust over the interval ending now
        if k > 0:
            f_thr, m_thr = self.thrust.mean_wrench(t - self.time.tick, t)
        else:
            f_thr, m_thr = np.zeros(3), np.zeros(3)
        res = self.observer.step(ObserverInput(t_ns, omega, ae.quat_tb, ve.v_b, js.q, js.qdot, js.tau,
                                               vs.gamma, vs.gamma_dot, vs.omega_w, f_thr, m_thr))
        # isolator (while the alarm is active)
        R_tb = pin.Quaternion(ae.quat_tb).toRotationMatrix()
        p_tb = -R_tb @ ve.p_bt
        q_full = self.robot.configuration(p_tb, ae.quat_tb, js.q, vs.gamma if self.k_vs else None)
        if res.alarm_active:
            est = self.isolator.isolate(q_full, res.m_ext_c, res.tau_ext_star)
        else:
            est = ContactEstimate(False)
            if res.alarm_changed:
                self.isolator.reset()
        # mode_switcher
        state = RobotState(p_tb, ae.quat_tb, ve.v_b, omega, js.q, js.qdot, vs.gamma, vs.gamma_dot,
                           vs.omega_w)
        p_tc = self.robot.centroidal(q_full).p_tc
        mode = self.modes.step(t, res.alarm_active,
                               None if res.detection_time_ns is None else res.detection_time_ns * 1e-9,
                               est.f_hat_t if est.valid else None, res.tau_ext_star, p_tc, js.q)
        # controller + allocator
        if self.controller is None:
            out = None
            cmd = ActuatorCommand.zero(self.robot.n_arm, self.k_vs)
        else:
            out = self.controller.step(t, state, mode)
            cmd = self.allocator.step(k, out.f_b, out.m_b, out.tau, omega, vs.gamma, vs.omega_w).command
        cmd = self.excitation.apply(t, cmd)
        if cmd.thruster_on_time is not None:
            self.thrust.command(t, cmd.thruster_on_time)
        return TickOutputs(imu, js, vs, slow, ae, ve, omega, res, est, mode, out, cmd)
