"""Conversions between pure-core dataclasses and ROS messages (no computation here).

Used by the nodes and by the recorder of the in-process runner, so a ``sim`` bag and a
``launch`` bag carry the same messages.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped, Vector3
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


def plant_truth_msgs(tr: PlantTruth, joint_names, vscmg_count: int) -> dict:
    """Truth topic name -> message, for one tick."""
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
    vs = VscmgState()
    vs.header.stamp = stamp
    vs.gimbal_angle, vs.gimbal_rate, vs.wheel_speed = (tr.gamma.tolist(), tr.gamma_dot.tolist(),
                                                       tr.omega_w.tolist())
    th = ThrusterState()
    th.header.stamp = stamp
    th.force = tr.thruster_force.tolist()
    return {"/clock": clock_msg(tr.t_ns), "/plant/base_odometry": odo, "/plant/joint_states": js,
            "/plant/com": com, "/plant/contact_truth": ct, "/plant/vscmg_state": vs,
            "/plant/thruster_state": th}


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
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"ActuatorCommand.{name}: non-finite value")
    return ActuatorCommand(jt, gr, wa, on if on.size else None,
                           np.asarray(m.base_force_b, float), np.asarray(m.base_torque_b, float))
