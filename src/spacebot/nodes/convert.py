"""Conversions between pure-core dataclasses and ROS messages (no computation here).

Used by the nodes and by the recorder of the in-process runner, so a ``sim`` bag and a
``launch`` bag carry the same messages.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped, Vector3, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg
from spacebot_msgs.msg import ContactTruth, ThrusterState, VscmgState

from ..plant.plant import ActuatorCommand, PlantTruth
from ..timing import ns_to_stamp, stamp_to_ns

WORLD_FRAME = "world"     # frame T
BASE_FRAME = "base_link"  # frame B


def time_msg(t_ns: int) -> Time:
    s, ns = ns_to_stamp(t_ns)
    return Time(sec=s, nanosec=ns)


def time_ns(msg: Time) -> int:
    return stamp_to_ns(msg.sec, msg.nanosec)


def _point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _vec3(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def clock_msg(t_ns: int) -> Clock:
    return Clock(clock=time_msg(t_ns))


def sensed_truth_msgs(tr: PlantTruth, joint_names) -> dict:
    """The truth topics the sensors node samples (what the chain waits for) -> message."""
    stamp = time_msg(tr.t_ns)
    odo = Odometry()
    odo.header.stamp, odo.header.frame_id, odo.child_frame_id = stamp, WORLD_FRAME, BASE_FRAME
    p = odo.pose.pose
    p.position = _point(tr.p_tb)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(x) for x in tr.quat_tb)
    odo.twist.twist.linear = _vec3(tr.v_b)
    odo.twist.twist.angular = _vec3(tr.omega_b)
    js = JointState()
    js.header.stamp = stamp
    js.name = list(joint_names)
    js.position, js.velocity, js.effort = tr.q.tolist(), tr.qdot.tolist(), tr.tau.tolist()
    vs = VscmgState()
    vs.header.stamp = stamp
    vs.gimbal_angle, vs.gimbal_rate, vs.wheel_speed = (tr.gamma.tolist(), tr.gamma_dot.tolist(),
                                                       tr.omega_w.tolist())
    return {"/plant/base_odometry": odo, "/plant/joint_states": js, "/plant/vscmg_state": vs,
            "/plant/accel": accel_msg(tr),
            "/plant/wrist_wrench": ee_wrench_msg(tr.t_ns, tr.wrist_wrench if tr.wrist_wrench is not None
                                              else np.zeros(6))}


def recorded_truth_msgs(tr: PlantTruth) -> dict:
    """The other truth topics (/clock and what only the recorder and users take) -> message."""
    stamp = time_msg(tr.t_ns)
    com = PointStamped()
    com.header.stamp, com.header.frame_id = stamp, WORLD_FRAME
    com.point = _point(tr.p_tc)
    ct = ContactTruth()
    ct.header.stamp, ct.header.frame_id = stamp, WORLD_FRAME
    if tr.contacts:
        c = max(tr.contacts, key=lambda s: float(np.linalg.norm(s.force_world)))
        ct.active, ct.link = True, c.link
        ct.point_link, ct.point_world = _point(c.point_link), _point(c.point_world)
        ct.force_world = _vec3(c.force_world)
    th = ThrusterState()
    th.header.stamp = stamp
    th.force = tr.thruster_force.tolist()
    return {"/clock": clock_msg(tr.t_ns), "/plant/com": com, "/plant/contact_truth": ct,
            "/plant/thruster_state": th}


def plant_truth_msgs(tr: PlantTruth, joint_names) -> dict:
    """Truth topic name -> message, for one tick (the sensed ones first)."""
    return {**sensed_truth_msgs(tr, joint_names), **recorded_truth_msgs(tr)}


EE_FRAME = "ee"


def ee_wrench_msg(t_ns: int, w) -> WrenchStamped:
    """(f, m) -> WrenchStamped in the EE link frame."""
    m = WrenchStamped()
    m.header.stamp, m.header.frame_id = time_msg(t_ns), EE_FRAME
    m.wrench.force, m.wrench.torque = _vec3(w[0:3]), _vec3(w[3:6])
    return m


def ee_wrench_from_msg(m) -> np.ndarray:
    return np.r_[vec(m.wrench.force), vec(m.wrench.torque)]


def actuator_command_msg(t_ns: int, cmd: ActuatorCommand) -> ActuatorCommandMsg:
    m = ActuatorCommandMsg()
    m.header.stamp = time_msg(t_ns)
    m.joint_torque = np.asarray(cmd.joint_torque, float).tolist()
    m.thruster_on_time = ([] if cmd.thruster_on_time is None
                          else np.asarray(cmd.thruster_on_time, float).tolist())
    m.gimbal_rate = np.asarray(cmd.gimbal_rate, float).tolist()
    m.wheel_accel = np.asarray(cmd.wheel_accel, float).tolist()
    m.base_force_b = np.asarray(cmd.base_force_b, float)
    m.base_torque_b = np.asarray(cmd.base_torque_b, float)
    return m


def actuator_command_from_msg(m: ActuatorCommandMsg, n_arm: int, k: int,
                              n_thrusters: int) -> ActuatorCommand:
    """Validate and convert; raises ValueError with one line on a bad message."""
    jt = np.asarray(m.joint_torque, float)
    gr = np.asarray(m.gimbal_rate, float)
    wa = np.asarray(m.wheel_accel, float)
    on = np.asarray(m.thruster_on_time, float)
    for name, arr, n in (("joint_torque", jt, n_arm), ("gimbal_rate", gr, k), ("wheel_accel", wa, k)):
        if arr.shape != (n,):
            raise ValueError(f"ActuatorCommand.{name}: expected {n} values, got {arr.size}")
    if on.size not in (0, n_thrusters):
        raise ValueError(f"ActuatorCommand.thruster_on_time: expected 0 or {n_thrusters} values, got {on.size}")
    for name, arr in (("joint_torque", jt), ("gimbal_rate", gr), ("wheel_accel", wa),
                      ("thruster_on_time", on)):
        if not np.isfinite(arr).all():
            raise ValueError(f"ActuatorCommand.{name}: non-finite value")
    return ActuatorCommand(jt, gr, wa, on if on.size else None,
                           np.asarray(m.base_force_b, float), np.asarray(m.base_torque_b, float))


# --- plant truth -> sensors ---------------------------------------------------------
from geometry_msgs.msg import AccelStamped, QuaternionStamped, TwistStamped, Vector3Stamped  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from spacebot_msgs.msg import (CollisionAlarm, ContactEstimate as ContactEstimateMsg,  # noqa: E402
                               ControlMode, ControlWrench, EscapeDirections, Residual)

from ..control.controller import ControlOutput  # noqa: E402
from ..control.mode import MODE_NAMES, ModeState, ReactionLatch  # noqa: E402
from ..observer.contact import ContactEstimate  # noqa: E402
from ..observer.residuals import ResidualSample  # noqa: E402
from ..sensors.models import ImuSample, JointSample, VscmgSample  # noqa: E402


def vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], float)


def quat(q) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], float)


def _quat_msg(m, qv):
    m.x, m.y, m.z, m.w = (float(x) for x in qv)
    return m


def accel_msg(tr: PlantTruth) -> AccelStamped:
    m = AccelStamped()
    m.header.stamp, m.header.frame_id = time_msg(tr.t_ns), BASE_FRAME
    m.accel.linear, m.accel.angular = _vec3(tr.a_b), _vec3(tr.omega_dot_b)
    return m


def truth_from_msgs(t_ns: int, odo: Odometry, js: JointState, vs: VscmgState, acc: AccelStamped,
                    wrist=None) -> PlantTruth:
    """The part of PlantTruth the sensors sample (no contact, no CoM)."""
    p = odo.pose.pose
    return PlantTruth(t_ns=t_ns, p_tb=vec(p.position), quat_tb=quat(p.orientation),
                      v_b=vec(odo.twist.twist.linear), omega_b=vec(odo.twist.twist.angular),
                      a_b=vec(acc.accel.linear), omega_dot_b=vec(acc.accel.angular),
                      q=np.asarray(js.position, float), qdot=np.asarray(js.velocity, float),
                      tau=np.asarray(js.effort, float), gamma=np.asarray(vs.gimbal_angle, float),
                      gamma_dot=np.asarray(vs.gimbal_rate, float), omega_w=np.asarray(vs.wheel_speed, float),
                      p_tc=np.zeros(3), thruster_force=np.zeros(0), contacts=[],
                      wrist_wrench=None if wrist is None else ee_wrench_from_msg(wrist))


# --- sensors -------------------------------------------------------------------------
def imu_msg(s: ImuSample) -> Imu:
    m = Imu()
    m.header.stamp, m.header.frame_id = time_msg(s.t_ns), BASE_FRAME
    m.orientation_covariance[0] = -1.0          # no orientation from this IMU
    m.angular_velocity, m.linear_acceleration = _vec3(s.omega_m), _vec3(s.f_m)
    return m


def imu_from_msg(m: Imu) -> ImuSample:
    return ImuSample(time_ns(m.header.stamp), vec(m.angular_velocity), vec(m.linear_acceleration))


def joints_msg(s: JointSample, names) -> JointState:
    m = JointState()
    m.header.stamp = time_msg(s.t_ns)
    m.name = list(names)
    m.position, m.velocity, m.effort = s.q.tolist(), s.qdot.tolist(), s.tau.tolist()
    return m


def joints_from_msg(m: JointState, n: int) -> JointSample:
    q, qd, tau = (np.asarray(x, float) for x in (m.position, m.velocity, m.effort))
    for name, a in (("position", q), ("velocity", qd), ("effort", tau)):
        if a.shape != (n,):
            raise ValueError(f"JointState.{name}: expected {n} values, got {a.size}")
        if not np.isfinite(a).all():
            raise ValueError(f"JointState.{name}: non-finite value")
    return JointSample(time_ns(m.header.stamp), q, qd, tau)


def vscmg_msg(s: VscmgSample) -> VscmgState:
    m = VscmgState()
    m.header.stamp = time_msg(s.t_ns)
    m.gimbal_angle, m.gimbal_rate, m.wheel_speed = s.gamma.tolist(), s.gamma_dot.tolist(), s.omega_w.tolist()
    return m


def vscmg_from_msg(m: VscmgState, k: int) -> VscmgSample:
    a = [np.asarray(x, float) for x in (m.gimbal_angle, m.gimbal_rate, m.wheel_speed)]
    for arr in a:
        if arr.shape != (k,) or not np.isfinite(arr).all():
            raise ValueError(f"VscmgState: expected {k} finite values per field")
    return VscmgSample(time_ns(m.header.stamp), *a)


def star_tracker_msg(t_ns: int, q) -> QuaternionStamped:
    m = QuaternionStamped()
    m.header.stamp, m.header.frame_id = time_msg(t_ns), WORLD_FRAME
    _quat_msg(m.quaternion, q)
    return m


def point_msg(t_ns: int, p, frame: str) -> PointStamped:
    m = PointStamped()
    m.header.stamp, m.header.frame_id = time_msg(t_ns), frame
    m.point = _point(p)
    return m


def vector_msg(t_ns: int, v, frame: str) -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.stamp, m.header.frame_id = time_msg(t_ns), frame
    m.vector = _vec3(v)
    return m


def twist_msg(t_ns: int, v_b, omega_b) -> TwistStamped:
    m = TwistStamped()
    m.header.stamp, m.header.frame_id = time_msg(t_ns), BASE_FRAME
    m.twist.linear, m.twist.angular = _vec3(v_b), _vec3(omega_b)
    return m


# --- observer, isolator, mode, controller -------------------------------------------------
def residual_msg(r: ResidualSample, thresholds) -> Residual:
    m = Residual()
    m.header.stamp = time_msg(r.t_ns)
    m.m_ext_c, m.f_ext_t = np.asarray(r.m_ext_c, float), np.asarray(r.f_ext_t, float)
    m.tau_ext_star = np.asarray(r.tau_ext_star, float).tolist()
    m.thresholds = np.asarray(thresholds, float).tolist()
    m.exceeded = [bool(x) for x in r.exceeded]
    m.alarm_active, m.alarm_changed = bool(r.alarm_active), bool(r.alarm_changed)
    if r.detection_time_ns is not None:
        m.detection_time = time_msg(r.detection_time_ns)
    return m


def residual_from_msg(m: Residual, n: int | None = None, f_ext_t: bool = False) -> ResidualSample:
    """ResidualSample of a Residual message; with ``n`` (arm joints) the residuals that
    the isolator and the mode switcher use are checked: 3 and n finite values, and 3
    finite f_ext_t values too when ``f_ext_t`` (an isolator that fits them) (ValueError
    naming the field)."""
    det = time_ns(m.detection_time) if m.alarm_active else None
    m_c, tau, f_t = (np.asarray(x, float) for x in (m.m_ext_c, m.tau_ext_star, m.f_ext_t))
    if n is not None:
        checks = (("m_ext_c", m_c, 3), ("tau_ext_star", tau, n)) + ((("f_ext_t", f_t, 3),) if f_ext_t else ())
        for name, a, size in checks:
            sized_finite(f"Residual.{name}", a, size)
    return ResidualSample(time_ns(m.header.stamp), m_c, tau, f_t,
                          np.asarray(m.exceeded, bool), bool(m.alarm_active), bool(m.alarm_changed), det)


def sized(what: str, a: np.ndarray, n: int) -> np.ndarray:
    """``a``, or ValueError naming ``what`` unless it holds ``n`` values."""
    if a.shape != (n,):
        raise ValueError(f"{what}: expected {n} values, got {a.size}")
    return a


def sized_finite(what: str, a: np.ndarray, n: int) -> np.ndarray:
    """``a``, or ValueError naming ``what`` unless it holds ``n`` finite values."""
    if a.shape != (n,) or not np.isfinite(a).all():
        raise ValueError(f"{what}: expected {n} finite values, got {a.tolist()}")
    return a


def finite(a: np.ndarray, what: str) -> np.ndarray:
    """``a``, or ValueError naming ``what`` when any value is not finite."""
    if not np.isfinite(a).all():
        raise ValueError(f"{what}: non-finite value in {a.tolist()}")
    return a


def alarm_msg(r: ResidualSample) -> CollisionAlarm:
    m = CollisionAlarm()
    m.header.stamp = time_msg(r.t_ns)
    m.active = bool(r.alarm_active)
    if r.detection_time_ns is not None:
        m.detection_time = time_msg(r.detection_time_ns)
    m.triggering_components = list(r.triggering)
    return m


def contact_msg(t_ns: int, e: ContactEstimate) -> ContactEstimateMsg:
    m = ContactEstimateMsg()
    m.header.stamp, m.header.frame_id = time_msg(t_ns), WORLD_FRAME
    m.valid = bool(e.valid)
    if e.valid:
        m.link = e.link
        m.point_link, m.point_world = _point(e.point_link), _point(e.point_world)
        m.force_world = _vec3(e.force_world)
        m.residual_norm = float(e.residual_norm)
        m.candidate_links = [c[0] for c in e.candidates]
        m.candidate_residuals = [float(c[1]) for c in e.candidates]
        m.point_sigma = float(e.point_sigma)
        m.force_covariance = np.asarray(e.force_covariance, float).reshape(9)
        m.force_period_means = int(e.force_period_means)
        m.force_period_means_kept = bool(e.force_period_means_kept)
    else:
        m.point_sigma = float("nan")
        m.force_covariance = np.full(9, np.nan)
    return m


def contact_from_msg(m: ContactEstimateMsg) -> ContactEstimate:
    if not m.valid:
        return ContactEstimate(False)
    f = finite(vec(m.force_world), "ContactEstimate.force_world")
    return ContactEstimate(True, m.link, finite(vec(m.point_link), "ContactEstimate.point_link"),
                           finite(vec(m.point_world), "ContactEstimate.point_world"), f, m.residual_norm,
                           list(zip(m.candidate_links, m.candidate_residuals)), f.copy(), None,
                           point_sigma=float(m.point_sigma),
                           force_covariance=np.asarray(m.force_covariance, float).reshape(3, 3),
                           force_period_means=int(m.force_period_means),
                           force_period_means_kept=bool(m.force_period_means_kept))


def mode_msg(t_ns: int, s: ModeState) -> ControlMode:
    m = ControlMode()
    m.header.stamp = time_msg(t_ns)
    m.mode = int(s.mode)
    m.since = time_msg(int(round(s.since * 1e9)))
    m.reason = s.reason
    return m


def escape_msg(t_ns: int, s: ModeState) -> EscapeDirections:
    m = EscapeDirections()
    m.header.stamp = time_msg(t_ns)
    m.mode = int(s.mode)
    L = s.latch
    if L is not None:
        m.latched = True
        m.detection_time = time_msg(int(round(L.t_detect * 1e9)))
        m.p_tc = _point(L.p_tc)
        m.q = np.asarray(L.q, float).tolist()
        if L.f_hat_t is not None:
            m.valid = True
            m.f_hat_t = _vec3(L.f_hat_t)
            m.tau_hat_star = np.asarray(L.tau_hat_star, float).tolist() if L.tau_hat_star is not None else []
    return m


def mode_state_from_msgs(esc: EscapeDirections, n_arm: int, reason: str = "", since: float = 0.0) -> ModeState:
    """The mode switcher's /control/escape as the controller's ModeState. ValueError for
    a mode it does not know, a latch field of the wrong length, or a non-finite force
    estimate (``f_hat_t``, ``tau_hat_star``: the switcher latches only a finite one). A
    non-finite ``p_tc`` or ``q`` (the filters' estimates at detection) passes on as it
    does in ``sim``: the controller refuses the setpoint built from it."""
    if int(esc.mode) not in MODE_NAMES:
        raise ValueError(f"EscapeDirections.mode: unknown mode {esc.mode}")
    latch = None
    if esc.latched:
        latch = ReactionLatch(time_ns(esc.detection_time) * 1e-9, vec(esc.p_tc),
                              sized("EscapeDirections.q", np.asarray(esc.q, float), n_arm))
        if esc.valid:
            latch.f_hat_t = sized_finite("EscapeDirections.f_hat_t", vec(esc.f_hat_t), 3)
            latch.tau_hat_star = (sized_finite("EscapeDirections.tau_hat_star", np.asarray(esc.tau_hat_star, float), n_arm)
                                  if len(esc.tau_hat_star) else None)
    return ModeState(int(esc.mode), since, reason, latch)


def wrench_msg(t_ns: int, out: ControlOutput | None, n_arm: int) -> ControlWrench:
    m = ControlWrench()
    m.header.stamp = time_msg(t_ns)
    if out is None:
        m.force_b, m.torque_b = np.zeros(3), np.zeros(3)
        m.joint_torque = [0.0] * n_arm
        m.fault = "controller: none"
        m.attitude_desired.w = 1.0
        return m
    m.force_b, m.torque_b = np.asarray(out.f_b, float), np.asarray(out.m_b, float)
    m.joint_torque = np.asarray(out.tau, float).tolist()
    _quat_msg(m.attitude_desired, out.quat_d)
    m.fault = out.fault
    return m


def wrench_from_msg(m: ControlWrench) -> ControlOutput | None:
    if m.fault == "controller: none":
        return None
    return ControlOutput(np.asarray(m.force_b, float), np.asarray(m.torque_b, float),
                         np.asarray(m.joint_torque, float), quat(m.attitude_desired), None, m.fault)


def stage_msgs(k: int, t_ns: int, out, time_p, joint_names, thresholds, n_arm: int) -> dict:
    """Topic -> message for everything the stage nodes publish at tick k (used by
    ``spacebot sim --record`` so its bag carries the same topics as a launch bag)."""
    msgs = {}
    if out.slow is not None and out.slow.quat_tb is not None:
        msgs["/sensors/star_tracker"] = star_tracker_msg(t_ns, out.slow.quat_tb)
    if out.slow is not None and out.slow.p_bt is not None:
        msgs["/sensors/camera/target_position"] = point_msg(t_ns, out.slow.p_bt, BASE_FRAME)
    msgs["/sensors/vscmg"] = vscmg_msg(out.vscmg)
    msgs["/sensors/joint_states"] = joints_msg(out.joints, joint_names)
    msgs["/sensors/imu"] = imu_msg(out.imu)
    if out.wrist is not None:
        msgs["/sensors/wrist_wrench"] = ee_wrench_msg(t_ns, out.wrist)
    msgs["/estimation/attitude"] = star_tracker_msg(t_ns, out.attitude.quat_tb)
    msgs["/estimation/gyro_bias"] = vector_msg(t_ns, out.attitude.gyro_bias, BASE_FRAME)
    msgs["/estimation/velocity"] = twist_msg(t_ns, out.velocity.v_b, out.omega_b)
    msgs["/estimation/target_position"] = point_msg(t_ns, out.velocity.p_bt, BASE_FRAME)
    msgs["/observer/residual"] = residual_msg(out.residual, thresholds)
    if out.residual.alarm_changed or time_p.every(k, time_p.alarm_rate):
        msgs["/observer/alarm"] = alarm_msg(out.residual)
    msgs["/isolator/contact"] = contact_msg(t_ns, out.contact)
    msgs["/control/escape"] = escape_msg(t_ns, out.mode)
    if out.mode.changed or time_p.every(k, time_p.alarm_rate):
        msgs["/control/mode"] = mode_msg(t_ns, out.mode)
    msgs["/control/wrench"] = wrench_msg(t_ns, out.control, n_arm)
    return msgs
