"""Control laws in the decoupled coordinates of paper section III.

The reaction (and hold) law, eqs. (35a)-(37), regulates the system CoM (f_t), the
spacecraft attitude by the quaternion error (m_c) and the joint positions (tau*); the
commands are mapped back to base force, base torque and joint torques by eq. (11),
``[f_b; m_b; tau] = Gamma^T [f_t; m_c; tau*]``.

The nominal coordinated controller (section V.D, in the spirit of ref. [29]) moves the
end effector around the system CoM along the scenario's ``ee_trapezoid`` task: the
task velocity is resolved into joint rates through the circumcentroidal Jacobian
``J_plus = [R_tb (J_v,e - Jv_bar); R_tb J_w,e]`` (eq. 62 with the base attitude held),
by damped least squares with position/orientation error feedback; the joints track the
integrated reference with a PD law, the attitude is held with the same law as (35b),
and the CoM is left free (f_t = 0): the thrusters stay idle while nothing touches the
robot. Ref. [29] does the task-space control with a passivity-based law; ours is its
kinematic (resolved-rate) counterpart -- same coordinates, same free-CoM property.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..config import Config
from ..model.jit_util import quat_error
from ..model.robot import ComFrame, RobotModel
from .law_kernel import actuator_map, nominal_rates, reaction_terms
from .law_kernel import reaction_command as reaction_command_kernel


@dataclass(frozen=True)
class ControlParams:
    """Gains of section VI.A and the nominal controller (config/control.yaml)."""

    k_c: float
    d_c: float
    k_att: float
    d_att: float
    k_q: np.ndarray
    d_q: np.ndarray
    bounce_com: float
    bounce_joints: float
    retreat_time: float
    ik_gain: float
    ik_damping: float
    nominal_k_q: np.ndarray
    nominal_d_q: np.ndarray
    joint_torque_rate_limit: float
    base_force_rate_limit: float
    base_torque_rate_limit: float
    bad_input_hold_ticks: int
    com_speed_limit: float | None = None    # [m/s] on (35a)'s CoM approach; None: the paper's law

    @classmethod
    def from_config(cls, cfg: Config, n_arm: int) -> "ControlParams":
        s = cfg.section("control")
        return cls(k_c=s.float("k_c", positive=True), d_c=s.float("d_c", positive=True),
                   k_att=s.float("k_att", positive=True), d_att=s.float("d_att", positive=True),
                   k_q=s.vector("k_q", n_arm, positive=True), d_q=s.vector("d_q", n_arm, positive=True),
                   bounce_com=s.float("bounce_com", nonneg=True),
                   bounce_joints=s.float("bounce_joints", nonneg=True),
                   retreat_time=s.float("retreat_time", nonneg=True),
                   ik_gain=s.float("ik_gain", positive=True),
                   ik_damping=s.float("ik_damping", positive=True),
                   nominal_k_q=s.vector("nominal_k_q", n_arm, positive=True),
                   nominal_d_q=s.vector("nominal_d_q", n_arm, positive=True),
                   joint_torque_rate_limit=s.float("joint_torque_rate_limit", positive=True),
                   base_force_rate_limit=s.float("base_force_rate_limit", positive=True),
                   base_torque_rate_limit=s.float("base_torque_rate_limit", positive=True),
                   bad_input_hold_ticks=s.int("bad_input_hold_ticks", positive=True),
                   com_speed_limit=(s.float("com_speed_limit", positive=True)
                                    if s.raw("com_speed_limit") is not None else None))


@dataclass
class RobotState:
    """The controller's view of the robot at one tick (estimates and encoders only).

    p_tb : base position in T [m] (from the camera/velocity filter); quat_tb : R_tb
    (x y z w, attitude filter); v_b, omega_b : base velocities in B (velocity filter,
    bias-corrected gyro); q, qdot : arm encoders; gamma, gamma_dot, omega_w : VSCMG sensing.
    """

    p_tb: np.ndarray
    quat_tb: np.ndarray
    v_b: np.ndarray
    omega_b: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    omega_w: np.ndarray

    def finite(self) -> bool:
        return bool(np.isfinite(np.concatenate((self.p_tb, self.quat_tb, self.v_b, self.omega_b, self.q,
                                                self.qdot, self.gamma, self.gamma_dot, self.omega_w))).all())


@dataclass
class Setpoint:
    """p_tc_d [m] in T (None: CoM left free, f_t = 0); quat_d (x y z w) of R_tbd;
    q_d [rad], qdot_d [rad/s]; gains 'reaction' or 'nominal' for the joints."""

    p_tc_d: np.ndarray | None
    quat_d: np.ndarray
    q_d: np.ndarray
    qdot_d: np.ndarray
    joint_gains: str = "reaction"


@dataclass
class Kinematics:
    """What the laws need at the current configuration (one crba per tick)."""

    c: ComFrame
    q_full: np.ndarray
    nu: np.ndarray
    arm_cols: np.ndarray      # arm columns among the internal DoF

    @property
    def Jv_bar_arm(self) -> np.ndarray:
        return self.c.Jv_bar[:, self.arm_cols]


def kinematics(robot: RobotModel, s: RobotState) -> Kinematics:
    q = robot.configuration(s.p_tb, s.quat_tb, s.q, s.gamma if robot.idx_q_gimbal.size else None)
    nu = robot.velocity(s.v_b, s.omega_b, s.qdot, s.gamma_dot if robot.idx_v_gimbal.size else None,
                        s.omega_w if robot.idx_v_wheel.size else None)
    return Kinematics(robot.com_frame(q), q, nu, robot.idx_v_arm - 6)


def quaternion_error(quat_tb: np.ndarray, quat_d: np.ndarray) -> tuple[np.ndarray, float]:
    """(eps, eta) of R_bdb = R_tbd^T R_tb (vector part, scalar part >= 0), eq. (35b):
    normalized(quat_d)^* normalized(quat_tb), compiled (model/jit_util.quat_error: Eigen's
    quaternion arithmetic operation for operation, pinocchio's values bit for bit)."""
    e = quat_error(np.array(quat_d, dtype=float), np.array(quat_tb, dtype=float))     # x y z w
    return e[0:3].copy(), float(e[3])


def reaction_law(p: ControlParams, kin: Kinematics, s: RobotState, sp: Setpoint):
    """Eqs. (35a)-(35b): returns (f_t [N] in T, m_c [N m] in C, tau* [N m]), compiled
    (law_kernel.py; -(eta E - [eps]^) K_eps 2 eps = -2 K_eps eta eps is J_phi^T of eq. 37).
    With ``com_speed_limit`` (beyond the paper) f_t is (35a) written as a velocity loop,
    f_t = d_c (v_ref - v_c) with v_ref = k_c (p_tc_d - p_tc) / d_c, v_ref clipped to
    com_speed_limit in norm (law_kernel.reaction_terms): the same force while the
    setpoint is near, and a CoM that closes on a far one at that speed at most. The
    paper's 0.6 m escape (eq. 59) at its gains otherwise peaks at 0.6 m * omega_n / e
    ~ 0.17 m/s unsaturated (0.147 m/s measured on collision_handling: 24 N s of momentum
    the robot carries into anything in its way)."""
    c = kin.c
    eps, eta = quaternion_error(s.quat_tb, sp.quat_d)
    if sp.joint_gains == "nominal":
        kq, dq = p.nominal_k_q, p.nominal_d_q
    else:
        kq, dq = p.k_q, p.d_q
    has_target = sp.p_tc_d is not None
    # (copies: a decoded message's arrays are read-only, another type for numba)
    a = np.array
    return reaction_terms(has_target, c.p_tc, a(sp.p_tc_d, float) if has_target else c.p_tc, c.Gamma, kin.nu,
                          p.k_c, p.d_c, _speed_limit(p), eps, eta, p.k_att, p.d_att, a(s.omega_b, float), kq, dq,
                          a(s.q, float), a(sp.q_d, float), a(s.qdot, float), a(sp.qdot_d, float))


def _speed_limit(p: ControlParams) -> float:
    """The kernels' form of ``com_speed_limit``: 0.0 for none."""
    return 0.0 if p.com_speed_limit is None else float(p.com_speed_limit)


def to_actuator_space(kin: Kinematics, f_t, m_c, tau_star):
    """Eq. (11): [f_b; m_b; tau] = Gamma^T [f_t; m_c; tau*] (f_b, m_b in B, m_b about B),
    compiled (law_kernel.py)."""
    a = np.array
    # (Jv_bar_arm, a column selection, in Fortran order as numpy's indexing gives it: one
    # type for the kernel whatever numpy returns)
    return actuator_map(kin.c.R_tb, kin.c.p_bc, np.asfortranarray(kin.Jv_bar_arm), a(f_t, float), a(m_c, float),
                        a(tau_star, float))


def reaction_command(p: ControlParams, kin: Kinematics, s: RobotState, sp: Setpoint, last, dt: float):
    """:func:`reaction_law`, then :func:`to_actuator_space`, then the rate limit against
    ``last`` (the last (f_b, m_b, tau), or None) over dt [s] (prev + clip(x - prev, -r dt,
    r dt), config/control.yaml's rates): (f_b [N], m_b [N m], tau [N m]), in one compiled
    call (law_kernel.reaction_command: the same kernels on the same values)."""
    c = kin.c
    kq, dq = (p.nominal_k_q, p.nominal_d_q) if sp.joint_gains == "nominal" else (p.k_q, p.d_q)
    has_target = sp.p_tc_d is not None
    has_last = last is not None
    lf, lm, lt = last if has_last else (c.p_tc, c.p_tc, c.p_tc)      # (not read without a last command)
    # (copies: a decoded message's arrays are read-only, another type for numba)
    a = np.array
    return reaction_command_kernel(
        has_target, c.p_tc, a(sp.p_tc_d, float) if has_target else c.p_tc, c.Gamma, kin.nu, p.k_c, p.d_c,
        _speed_limit(p), a(s.quat_tb, float), a(sp.quat_d, float), p.k_att, p.d_att, a(s.omega_b, float), kq, dq,
        a(s.q, float), a(sp.q_d, float), a(s.qdot, float), a(sp.qdot_d, float), c.R_tb, c.p_bc, c.Jv_bar, kin.arm_cols,
        has_last, lf, lm, lt, p.base_force_rate_limit * dt, p.base_torque_rate_limit * dt,
        p.joint_torque_rate_limit * dt)


def reaction_setpoint(p: ControlParams, kin: Kinematics, p_tc_td: np.ndarray, q_td: np.ndarray,
                      quat_d: np.ndarray, f_hat_t: np.ndarray | None,
                      tau_hat_star: np.ndarray | None, qdot_switch: np.ndarray | None = None) -> Setpoint:
    """Eqs. (59)-(61) at the detection time: move the CoM by bounce_com along the
    estimated force and the joints by bounce_joints along tau_hat_ext = tau*_hat +
    Jv_bar^T R_tb^T f_hat_t (eq. 61). With zero bounce the robot stops where it is.
    p_tc_td, q_td: CoM [m] and joints [rad] at the detection time.

    Without an estimate yet (the mode switcher latches it ``escape_settle_time`` after
    detection) the CoM is held and the joints go back along the motion they had at the
    switch, ``qdot_switch`` [rad/s] (beyond the paper, which has the estimate at once):
    q_d = q_td - retreat_time qdot_switch. A contact the arm's own motion made ends
    while the estimate settles: the base's motion follows the arm's (the nominal
    controller leaves the CoM free, so the linear momentum stays zero, and the VSCMGs
    hold the attitude), so reversing the joint velocities reverses, to first order,
    every point's, the contact point's approach included. A robot hit at rest stays
    where it is. The retreat is never longer than the escape
    (norm at most bounce_joints [rad]: an encoder glitch in qdot cannot fling the arm).
    retreat_time = 0 (or no qdot_switch) holds the detection pose."""
    p_tc_d = np.asarray(p_tc_td, float).copy()
    q_d = np.asarray(q_td, float).copy()
    if f_hat_t is None and qdot_switch is not None and p.retreat_time > 0:
        dq = p.retreat_time * np.asarray(qdot_switch, float)
        n = float(np.linalg.norm(dq))
        if n > p.bounce_joints:
            dq = dq * (p.bounce_joints / n)
        q_d = q_d - dq
    if f_hat_t is not None and np.linalg.norm(f_hat_t) > 1e-9 and p.bounce_com > 0:
        p_tc_d = p_tc_d + p.bounce_com * f_hat_t / np.linalg.norm(f_hat_t)           # (59)
    if tau_hat_star is not None and f_hat_t is not None and p.bounce_joints > 0:
        tau_hat = tau_hat_star + kin.Jv_bar_arm.T @ kin.c.R_tb.T @ f_hat_t          # (61)
        if np.linalg.norm(tau_hat) > 1e-9:
            q_d = q_d + p.bounce_joints * tau_hat / np.linalg.norm(tau_hat)         # (60)
    return Setpoint(p_tc_d, np.asarray(quat_d, float), q_d, np.zeros_like(q_d), "reaction")


class EeTrapezoid:
    """Trapezoidal velocity profile of the end effector relative to the CoM (task)."""

    def __init__(self, task, p0_ce: np.ndarray, R0_te: np.ndarray):
        self.task = task
        self.p0 = p0_ce.copy()
        self.R0 = R0_te.copy()
        v, d, ta = task.max_speed, abs(task.distance), task.accel_time
        if d < v * ta:                     # triangular profile
            ta = np.sqrt(d / (v / ta)) if d > 0 else 0.0
            v = d / ta if ta > 0 else 0.0
        self.v, self.ta = v, ta
        self.tc = (d - v * ta) / v if v > 0 else 0.0      # cruise time
        self.sign = np.sign(task.distance) or 1.0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(p_ce desired in T [m], v_ce desired in T [m/s]) at time t."""
        tt = t - self.task.start
        v, ta, tc = self.v, self.ta, self.tc
        if tt <= 0 or v == 0:
            s, sd = 0.0, 0.0
        elif tt < ta:
            s, sd = 0.5 * v / ta * tt ** 2, v / ta * tt
        elif tt < ta + tc:
            s, sd = 0.5 * v * ta + v * (tt - ta), v
        elif tt < 2 * ta + tc:
            r = 2 * ta + tc - tt
            s, sd = abs(self.task.distance) - 0.5 * v / ta * r ** 2, v / ta * r
        else:
            s, sd = abs(self.task.distance), 0.0
        axis = self.task.axis * self.sign
        return self.p0 + s * axis, sd * axis


# the nominal joint reference's band about the measured joints [rad]
Q_REF_BAND = 0.05


class NominalController:
    """Nominal coordinated controller (see module docstring)."""

    def __init__(self, p: ControlParams, robot: RobotModel, task, dt: float):
        self.p = p
        self.robot = robot
        self.task = task
        self.dt = dt
        fid = robot.model.getBodyId(robot.robot.ee_link)
        frame = robot.model.frames[fid]
        self.ee_joint = frame.parentJoint
        self.ee_in_joint = frame.placement * pin.SE3(np.eye(3), robot.robot.ee_offset)
        self.data = robot.model.createData()
        self.profile: EeTrapezoid | None = None
        self.q_ref: np.ndarray | None = None

    def setpoint(self, t: float, kin: Kinematics, s: RobotState, quat_d: np.ndarray) -> Setpoint:
        """The joints' reference: the task's EE point and velocity relative to the CoM
        (EeTrapezoid) resolved into joint rates by damped least squares on J_plus (eq.
        62), integrated, and kept within Q_REF_BAND of the measured joints (no wind-up if
        the arm is blocked). The pinocchio calls here, the arithmetic compiled
        (law_kernel.nominal_rates; its numpy form, the test oracle, is in
        test/test_control.py)."""
        m, d = self.robot.model, self.data
        pin.computeJointJacobians(m, d, kin.q_full)
        oMj = d.oMi[self.ee_joint]
        X = oMj * self.ee_in_joint
        J = pin.getJointJacobian(m, d, self.ee_joint, pin.LOCAL_WORLD_ALIGNED)
        R_te = X.rotation.copy()
        if self.profile is None:
            self.profile = EeTrapezoid(self.task, X.translation - kin.c.p_tc, R_te)
            self.q_ref = s.q.copy()
        p_d, v_d = self.profile(t)
        e_R = pin.log3(self.profile.R0 @ R_te.T)
        self.q_ref, qdot_ref = nominal_rates(
            J, X.translation, oMj.translation, kin.c.p_tc, kin.c.R_tb, kin.c.Jv_bar, kin.arm_cols,
            self.robot.idx_v_arm, p_d, v_d, e_R, self.p.ik_gain, self.p.ik_damping, self.q_ref,
            np.array(s.q, float), self.dt, Q_REF_BAND)        # (a copy: a decoded message's is read-only)
        return Setpoint(None, np.asarray(quat_d, float), self.q_ref.copy(), qdot_ref, "nominal")
