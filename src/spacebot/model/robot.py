"""Robot model: the URDF loaded with pinocchio on a free-flyer root, the VSCMG rotors
added as gimbal and wheel bodies, and the centroidal quantities of paper sections II-III.

Generalized velocity (pinocchio's free-flyer convention, which is the paper's):
``nu = [v_b, omega_b, qdot]`` with v_b, omega_b the base linear/angular velocity in B
(B at the base CoM, the base_link frame) and qdot every internal joint rate: the arm
joints, then for each VSCMG its gimbal rate and its wheel rate (relative to the gimbal).
Use the ``idx_*`` index arrays rather than positions. Configuration
``q = [p_tb (T), quat_tb (x y z w), q_arm, (gamma_i, theta_w_i) per unit]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..config import Config, ConfigError
from .centroidal_kernel import (centroidal_from_crba, centroidal_terms, com_frame_from_crba, symmetric_from_upper,
                                warm_up)
from .jit_util import quat_normalized, quat_to_rotation
from .vscmg import VscmgParams


def skew(v: np.ndarray) -> np.ndarray:
    """[v]^ such that [v]^ w = v x w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_tb(quat) -> np.ndarray:
    """R_tb (3 x 3) of the attitude quaternion (x y z w), normalised first: pinocchio's
    ``Quaternion(quat).normalized().toRotationMatrix()`` bit for bit, compiled
    (model/jit_util.py; test_model compares them), without its ~5 us of wrapping."""
    # (a copy: contiguous, writable float64, the kernels' one compiled type)
    return quat_to_rotation(quat_normalized(np.array(quat, dtype=float)))


def norm(v: np.ndarray) -> float:
    """Euclidean norm of a vector: np.linalg.norm's value bit for bit (it computes
    sqrt(v . v) too), without its ~3 us of argument handling per call."""
    v = np.asarray(v, float).ravel()
    return math.sqrt(v.dot(v))


def _as_slice(idx: np.ndarray):
    """``idx`` (int array) as the slice that selects the same entries in the same order
    when they are evenly spaced and increasing, else ``idx`` itself."""
    if idx.size == 0:
        return idx
    step = int(idx[1] - idx[0]) if idx.size > 1 else 1
    if step > 0 and np.array_equal(idx, np.arange(idx[0], idx[0] + step * idx.size, step)):
        return slice(int(idx[0]), int(idx[0]) + step * idx.size, step)
    return idx


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~15 us of argument handling per call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class RobotParams:
    """Frozen robot description (config/robot.yaml)."""

    urdf: Path
    base_link: str
    arm_joints: tuple[str, ...]
    contact_links: tuple[str, ...]
    ee_link: str
    ee_offset: np.ndarray

    @classmethod
    def from_config(cls, cfg: Config) -> "RobotParams":
        s = cfg.section("robot")
        urdf = cfg.path(s.str("urdf"))
        if not urdf.exists():
            raise s.error("urdf", f"file not found: {urdf}")
        return cls(urdf=urdf, base_link=s.str("base_link"), arm_joints=s.str_list("arm_joints"),
                   contact_links=s.str_list("contact_links"), ee_link=s.str("ee_link"),
                   ee_offset=s.vector("ee_offset", 3))


@dataclass
class Centroidal:
    """Centroidal quantities at one configuration (paper eqs. 9-15, 33).

    n below is the number of internal DoF of the model (arm + VSCMG rotors).

    m : total mass [kg].  p_tc : system CoM in T [m].  p_bc : CoM relative to B, in B [m].
    R_tb : base attitude.  M : (6+n, 6+n) joint-space inertia (pinocchio crba).
    Gamma : eq. (9).  Jv_bar : (3, n) eq. (10).  Jw_bar : (3, n) eq. (14).
    Mm_tilde : (n, n) eq. (15).  I_c : (3, 3) inertia about C in C (parallel to B).
    M_star : (3+n, 3+n) eq. (33).
    """

    m: float
    p_tc: np.ndarray
    p_bc: np.ndarray
    R_tb: np.ndarray
    M: np.ndarray
    Gamma: np.ndarray
    Jv_bar: np.ndarray
    Jw_bar: np.ndarray
    Mm_tilde: np.ndarray
    I_c: np.ndarray
    M_star: np.ndarray


@dataclass
class ComFrame:
    """The part of :class:`Centroidal` the controller needs (RobotModel.com_frame), the
    same values: m [kg], p_tc in T [m], p_bc in B [m], R_tb, Gamma (eq. 9), Jv_bar
    (3, n) (eq. 10)."""

    m: float
    p_tc: np.ndarray
    p_bc: np.ndarray
    R_tb: np.ndarray
    Gamma: np.ndarray
    Jv_bar: np.ndarray


class RobotModel:
    """pinocchio Model + Data of base, arm and (optionally) VSCMG rotors.

    Parameters
    ----------
    robot : RobotParams
    vscmg : VscmgParams or None
        None builds base + arm only.
    lock_vscmg : bool
        Weld the rotors to the base (their inertia at gamma = 0 added to base_link):
        the rigid base+arm model used to compare against an independent engine.
    """

    def __init__(self, robot: RobotParams, vscmg: VscmgParams | None = None,
                 lock_vscmg: bool = False):
        self.robot = robot
        self.vscmg = vscmg
        model = pin.buildModelFromUrdf(str(robot.urdf), pin.JointModelFreeFlyer())
        model.gravity = pin.Motion.Zero()   # free flyer in orbit: no gravity (paper II.A)
        if not model.existBodyName(robot.base_link):
            raise ConfigError(f"{robot.urdf}: base link '{robot.base_link}' not in the URDF")
        self.base_joint = model.getJointId("root_joint")
        self.arm_joint_ids = []
        for name in robot.arm_joints:
            if not model.existJointName(name):
                raise ConfigError(f"{robot.urdf}: arm joint '{name}' not in the URDF")
            jid = model.getJointId(name)
            if model.joints[jid].nv != 1 or model.joints[jid].nq != 1:
                raise ConfigError(f"{robot.urdf}: joint '{name}' must be revolute (1 DoF)")
            self.arm_joint_ids.append(jid)
        if vscmg is not None:
            self._add_vscmg(model, vscmg, lock_vscmg)
        k = vscmg.count if (vscmg is not None and not lock_vscmg) else 0
        self.gimbal_joint_ids = [model.getJointId(f"gimbal_{i + 1}") for i in range(k)]
        self.wheel_joint_ids = [model.getJointId(f"wheel_{i + 1}") for i in range(k)]
        self.model = model
        self.data = model.createData()
        warm_up()           # compile or load the centroidal kernel now, not at the first tick
        self.geom = pin.buildGeomFromUrdf(model, str(robot.urdf), pin.COLLISION)
        self.n_arm = len(self.arm_joint_ids)
        self.idx_v_arm = np.array([model.joints[j].idx_v for j in self.arm_joint_ids])
        self.idx_q_arm = np.array([model.joints[j].idx_q for j in self.arm_joint_ids])
        self.idx_v_gimbal = np.array([model.joints[j].idx_v for j in self.gimbal_joint_ids], int)
        self.idx_q_gimbal = np.array([model.joints[j].idx_q for j in self.gimbal_joint_ids], int)
        self.idx_v_wheel = np.array([model.joints[j].idx_v for j in self.wheel_joint_ids], int)
        self.idx_q_wheel = np.array([model.joints[j].idx_q for j in self.wheel_joint_ids], int)
        # the same index sets as slices for configuration() and velocity(), where they
        # are evenly spaced (the arm's run, the interleaved gimbals and wheels): a slice
        # assignment writes the same entries without fancy indexing's ~1 us a call
        self._packing = tuple(_as_slice(i) for i in (self.idx_q_arm, self.idx_q_gimbal, self.idx_q_wheel,
                                                     self.idx_v_arm, self.idx_v_gimbal, self.idx_v_wheel))
        self.link_joint = {}
        for link in robot.contact_links:
            if not model.existBodyName(link):
                raise ConfigError(f"{robot.urdf}: contact link '{link}' not in the URDF")
            fid = model.getBodyId(link)
            self.link_joint[link] = model.frames[fid].parentJoint
        self.mass = float(sum(model.inertias[j].mass for j in range(model.njoints)))

    @staticmethod
    def _add_vscmg(model: pin.Model, p: VscmgParams, lock: bool) -> None:
        ws, wt, wg = p.wheel_inertia_stg
        gs, gt, gg = p.gimbal_inertia_stg
        # Gimbal frame: x = spin, y = transverse, z = gimbal axis. Masses are zero: the
        # rotor CoMs lie on both rotation axes, so their mass belongs to the base (eq. 65).
        I_gimbal = pin.Inertia(0.0, np.zeros(3), np.diag([gs, gt, gg]))
        I_wheel = pin.Inertia(0.0, np.zeros(3), np.diag([ws, wt, wg]))
        base = model.getJointId("root_joint")
        placements = [pin.SE3(p.frame_rotation(i), p.position_b) for i in range(p.count)]
        if lock:
            for X in placements:
                model.appendBodyToJoint(base, I_gimbal, X)
                model.appendBodyToJoint(base, I_wheel, X)
            return
        # Depth-first order (gimbal_i, then its wheel_i): pinocchio's crba assumes every
        # subtree spans a contiguous range of velocity indices.
        for i, X in enumerate(placements):
            gid = model.addJoint(base, pin.JointModelRZ(), X, f"gimbal_{i + 1}")
            model.appendBodyToJoint(gid, I_gimbal, pin.SE3.Identity())
            wid = model.addJoint(gid, pin.JointModelRX(), pin.SE3.Identity(), f"wheel_{i + 1}")
            model.appendBodyToJoint(wid, I_wheel, pin.SE3.Identity())

    # Indices ---------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def n_int(self) -> int:
        """Internal DoF (arm + gimbals + wheels) = nv - 6."""
        return self.model.nv - 6

    def configuration(self, p_tb, quat_tb, q_arm, gamma=None, theta_w=None) -> np.ndarray:
        """Pack q; quat_tb is (x, y, z, w) of R_tb, normalised here."""
        q = np.zeros(self.nq)
        q[0:3] = p_tb
        quat = np.asarray(quat_tb, float)
        nrm = norm(quat)
        if not math.isfinite(nrm) or nrm < 1e-12:
            raise ValueError(f"attitude quaternion of zero or non-finite norm: {quat.tolist()}")
        q[3:7] = quat / nrm
        arm, gimbal, wheel = self._packing[0:3]
        q[arm] = q_arm
        if self.idx_q_gimbal.size:
            q[gimbal] = 0.0 if gamma is None else gamma
            q[wheel] = 0.0 if theta_w is None else theta_w
        return q

    def velocity(self, v_b, omega_b, qdot_arm, gamma_dot=None, omega_w=None) -> np.ndarray:
        """Pack nu = [v_b, omega_b, qdot_arm, gamma_dot, omega_w] (B frame, rad/s)."""
        v = np.zeros(self.nv)
        v[0:3] = v_b
        v[3:6] = omega_b
        arm, gimbal, wheel = self._packing[3:6]
        v[arm] = qdot_arm
        if self.idx_v_gimbal.size:
            v[gimbal] = 0.0 if gamma_dot is None else gamma_dot
            v[wheel] = 0.0 if omega_w is None else omega_w
        return v

    # Centroidal quantities -------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) of eq. (2), symmetric (pinocchio crba)."""
        # (crba fills the upper triangle; the copy, compiled, is C-ordered and writable)
        return symmetric_from_upper(pin.crba(self.model, self.data, q))

    def com_terms(self, q: np.ndarray, M: np.ndarray):
        """(m, p_bc, R_tb, Jv_bar) from M(q): the part of :meth:`centroidal` that eq. (9)
        needs (v_c = R_tb (v_b - [p_bc]^ omega_b + Jv_bar qdot))."""
        m = M[0, 0]
        M_tr = M[0:3, 3:6]           # -m [p_bc]^  (linear momentum m (v_b + omega_b x p_bc) in B)
        p_bc = -np.array([M_tr[2, 1], M_tr[0, 2], M_tr[1, 0]]) / m
        R = rotation_tb(q[3:7])
        return m, p_bc, R, M[0:3, 6:] / m                     # Jv_bar: eq. (10)

    def centroidal(self, q: np.ndarray, M: np.ndarray | None = None) -> Centroidal:
        """Quantities of eqs. (9)-(15) and (33) at q (M from crba unless given), the
        algebra compiled (centroidal_kernel.py)."""
        if M is None:
            # crba, then the symmetric M, R_tb and the terms in one compiled call (q
            # copied: a read-only array would make numba compile the kernel again)
            M, R, m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star = centroidal_from_crba(
                pin.crba(self.model, self.data, q), np.array(q, dtype=float))
        else:
            # contiguous and writable (a read-only array would make numba compile the
            # kernel again for that type)
            M = np.require(M, float, "CW")
            R = rotation_tb(q[3:7])
            m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star = centroidal_terms(
                M, R, np.array(q[0:3], dtype=float))
        return Centroidal(m=m, p_tc=p_tc, p_bc=p_bc, R_tb=R, M=M, Gamma=Gamma,
                          Jv_bar=Jv_bar, Jw_bar=Jw_bar, Mm_tilde=Mm_tilde, I_c=I_c,
                          M_star=M_star)

    def com_frame(self, q: np.ndarray) -> ComFrame:
        """:meth:`centroidal`'s m, p_tc, p_bc, R_tb, Gamma and Jv_bar at q, the same
        values, in one compiled call after crba (centroidal_kernel.com_frame_from_crba:
        none of eqs. 14, 15, 33; ~half the cost)."""
        R, m, p_tc, p_bc, Gamma, Jv_bar = com_frame_from_crba(pin.crba(self.model, self.data, q),
                                                             np.array(q, dtype=float))
        return ComFrame(m=m, p_tc=p_tc, p_bc=p_bc, R_tb=R, Gamma=Gamma, Jv_bar=Jv_bar)

    @staticmethod
    def gamma_inv_T(com_terms) -> np.ndarray:
        """Gamma^-T (eq. 9) from (m, p_bc, R_tb, Jv_bar) of :meth:`com_terms` (or a
        Centroidal): Gamma^-1 = [[R^T, [p_bc]^, -Jv_bar], [0, E, 0], [0, 0, E]]. It maps a
        generalized force of pinocchio's coordinates to [f_t (T); m_c; tau*] (eq. 12)."""
        c = com_terms
        _, p_bc, R_tb, Jv_bar = (c.m, c.p_bc, c.R_tb, c.Jv_bar) if hasattr(c, "Jv_bar") else c
        Gi = np.eye(Jv_bar.shape[1] + 6)
        Gi[0:3, 0:3] = R_tb.T
        Gi[0:3, 3:6] = skew(p_bc)
        Gi[0:3, 6:] = -Jv_bar
        return Gi.T

    def link_placements(self, q: np.ndarray) -> dict:
        """Contact link name -> pin.SE3 placement in T at q."""
        pin.forwardKinematics(self.model, self.data, q)
        return {l: self.data.oMi[j].copy() for l, j in self.link_joint.items()}

    def com(self, q: np.ndarray) -> np.ndarray:
        """System CoM p_tc in T [m] (pinocchio centerOfMass)."""
        return pin.centerOfMass(self.model, self.data, q, False).copy()

    def momentum_world(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(linear momentum [N s], angular momentum about the system CoM [N m s]), both in T."""
        hg = pin.computeCentroidalMomentum(self.model, self.data, q, v)
        return hg.linear.copy(), hg.angular.copy()

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Total kinetic energy [J] (pinocchio computeKineticEnergy)."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))


def load_robot(cfg: Config, with_vscmg: bool = True, lock_vscmg: bool = False) -> RobotModel:
    """RobotModel from a Config (robot.yaml, actuators.yaml)."""
    vs = VscmgParams.from_config(cfg) if with_vscmg else None
    return RobotModel(RobotParams.from_config(cfg), vs, lock_vscmg=lock_vscmg)
