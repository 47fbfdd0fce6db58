"""Controller core: mode -> setpoint -> law -> base wrench and joint torques.

Modes: HOLD regulates the CoM, attitude and joints of the start (reaction law, zero
bounce: the section VI.C.1 set-up); NOMINAL runs the nominal coordinated controller
(CoM free, thrusters idle); REACTION runs the reaction law with the setpoints of eqs.
(59)-(61), retreating along the joint motion of the switch until the escape estimate is
latched (law.reaction_setpoint). Outputs are rate limited (documented limits in
config/control.yaml), so a mode switch never makes the commanded torque jump. A
non-finite estimate or setpoint holds the last command for ``bad_input_hold_ticks``
ticks, then commands zero base force, the attitude held at the last valid desired
attitude, and the joints damped in place (non-finite setpoint); with a non-finite
*state* estimate no feedback can be computed, so after the hold the base force, base
torque and joint torques are zero.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel
from .law import (ControlParams, NominalController, RobotState, Setpoint, kinematics,
                  quaternion_error, reaction_command, reaction_setpoint)
from .law_kernel import warm_up
from .mode import HOLD, REACTION, ModeState


@dataclass
class ControlOutput:
    f_b: np.ndarray          # base force, B [N]
    m_b: np.ndarray          # base torque about B, B [N m]
    tau: np.ndarray          # arm joint torques [N m]
    quat_d: np.ndarray       # desired attitude (x y z w)
    setpoint: Setpoint | None
    fault: str = ""          # non-empty when an input was rejected this tick


class Controller:
    def __init__(self, p: ControlParams, robot: RobotModel, scenario, dt: float):
        self.p = p
        self.robot = robot
        self.dt = dt
        self.scenario = scenario
        self.nominal = (NominalController(p, robot, scenario.nominal_task, dt)
                        if scenario.nominal_task is not None else None)
        self.hold_sp: Setpoint | None = None
        self.reaction_sp: Setpoint | None = None
        self.quat_d: np.ndarray | None = None
        self.last = None                # last (f_b, m_b, tau)
        self.bad_ticks = 0
        self._latch_id = None
        self._qdot_switch: np.ndarray | None = None     # joint velocities at the switch to REACTION [rad/s]
        warm_up()           # compile or load the law's kernels now, not at the first tick

    def _held(self, reason: str) -> ControlOutput | None:
        """Count a bad tick; the last command while within ``bad_input_hold_ticks``."""
        self.bad_ticks += 1
        if self.last is not None and self.bad_ticks <= self.p.bad_input_hold_ticks:
            f_b, m_b, tau = self.last
            return ControlOutput(f_b.copy(), m_b.copy(), tau.copy(),
                                 self.quat_d if self.quat_d is not None else np.r_[0, 0, 0, 1.0], None, reason)
        return None

    def reject(self, reason: str) -> ControlOutput:
        """The command for a tick whose inputs were refused before a state could be
        built (e.g. a JointState of the wrong length): the last command while within
        ``bad_input_hold_ticks``, then zero force and torque."""
        return self._fallback(reason)

    def _fallback(self, reason: str) -> ControlOutput:
        held = self._held(reason)
        if held is not None:
            return held
        # zero base force and joint torque; attitude hold needs a valid state: none now
        n = self.robot.n_arm
        self.last = (np.zeros(3), np.zeros(3), np.zeros(n))
        return ControlOutput(np.zeros(3), np.zeros(3), np.zeros(n),
                             self.quat_d if self.quat_d is not None else np.r_[0, 0, 0, 1.0], None, reason)

    def step(self, t: float, s: RobotState, mode: ModeState) -> ControlOutput:
        if not s.finite():
            return self._fallback("non-finite state estimate")
        kin = kinematics(self.robot, s)
        if self.quat_d is None:      # attitude kept or moved to: the initial one
            self.quat_d = s.quat_tb / np.linalg.norm(s.quat_tb)
            self.hold_sp = Setpoint(kin.c.p_tc.copy(), self.quat_d.copy(), s.q.copy(),
                                    np.zeros(self.robot.n_arm), "reaction")
        if mode.mode == HOLD:
            sp = self.hold_sp
        elif mode.mode == REACTION:
            latch = mode.latch
            # keyed by value (a node rebuilds the latch from messages every tick)
            key = (latch.t_detect, latch.f_hat_t is not None) if latch else None
            if self.reaction_sp is None or key != self._latch_id:
                if self._latch_id is None or key is None or key[0] != self._latch_id[0]:
                    # a new reaction: the joint velocities it retreats along (law.reaction_setpoint)
                    self._qdot_switch = np.asarray(s.qdot, float).copy()
                p_td = latch.p_tc if latch is not None and latch.p_tc is not None else kin.c.p_tc
                q_td = latch.q if latch is not None and latch.q is not None else s.q
                self.reaction_sp = reaction_setpoint(
                    self.p, kin, p_td, q_td, self.quat_d, latch.f_hat_t if latch else None,
                    latch.tau_hat_star if latch else None, self._qdot_switch)
                self._latch_id = key
            sp = self.reaction_sp
        else:
            if self.nominal is None:
                sp = Setpoint(None, self.quat_d, self.hold_sp.q_d, np.zeros(self.robot.n_arm))
            else:
                sp = self.nominal.setpoint(t, kin, s, self.quat_d)
        if not (np.isfinite(sp.q_d).all() and np.isfinite(sp.quat_d).all()
                and (sp.p_tc_d is None or np.isfinite(sp.p_tc_d).all())):
            held = self._held("non-finite setpoint: holding the last command")
            if held is not None:
                return held
            # zero base force, hold the attitude (last valid quat_d), joints damped in place
            sp = Setpoint(None, self.quat_d, s.q.copy(), np.zeros(self.robot.n_arm))
            f_b, m_b, tau = reaction_command(self.p, kin, s, sp, self.last, self.dt)
            self.last = (f_b, m_b, tau)
            return ControlOutput(f_b, m_b, tau, self.quat_d, sp,
                                 "non-finite setpoint: zero base force, attitude held")
        # eqs. (35a)-(35b), (11) and the rate limit (config/control.yaml), compiled
        f_b, m_b, tau = reaction_command(self.p, kin, s, sp, self.last, self.dt)
        self.last = (f_b, m_b, tau)
        self.bad_ticks = 0
        return ControlOutput(f_b, m_b, tau, self.quat_d, sp)

    def attitude_error(self, quat_tb) -> float:
        eps, eta = quaternion_error(quat_tb, self.quat_d)
        return 2.0 * float(np.arctan2(np.linalg.norm(eps), eta))
