"""Every topic of the suite: name, ROS type, QoS class, publisher (interfaces.md s. 2).

Pure data (no rclpy): nodes, the recorder, replay and the in-process runner all read
this table, so a topic cannot be named twice. QoS classes: ``sensor`` = best effort,
keep last 10 (qos_profile_sensor_data); ``latched`` = reliable + transient local,
depth 1; ``reliable`` = reliable, volatile, keep last 100 (lock-step commands).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Topic:
    name: str
    type: str          # e.g. "sensor_msgs/msg/Imu"
    qos: str           # sensor | latched | reliable
    publisher: str
    doc: str


TOPICS: tuple[Topic, ...] = (
    Topic("/clock", "rosgraph_msgs/msg/Clock", "reliable", "plant", "simulated time"),
    Topic("/plant/base_odometry", "nav_msgs/msg/Odometry", "sensor", "plant",
          "truth: base pose in T, twist in B (v_b, omega_b)"),
    Topic("/plant/joint_states", "sensor_msgs/msg/JointState", "sensor", "plant",
          "truth: arm q, qdot, applied torque"),
    Topic("/plant/com", "geometry_msgs/msg/PointStamped", "sensor", "plant",
          "truth: system CoM p_tc in T"),
    Topic("/plant/contact_truth", "spacebot_msgs/msg/ContactTruth", "sensor", "plant",
          "truth of the external contact"),
    Topic("/plant/vscmg_state", "spacebot_msgs/msg/VscmgState", "sensor", "plant",
          "truth: gimbal angles and rates, wheel speeds"),
    Topic("/plant/thruster_state", "spacebot_msgs/msg/ThrusterState", "sensor", "plant",
          "truth: force of each thruster [N]"),
    Topic("/plant/accel", "geometry_msgs/msg/AccelStamped", "sensor", "plant",
          "truth: base classical acceleration and angular acceleration in B, mean over the last tick"),
    Topic("/plant/wrist_wrench", "geometry_msgs/msg/WrenchStamped", "sensor", "plant",
          "truth: contact wrench on the EE link about its origin, EE link frame"),
    Topic("/sensors/imu", "sensor_msgs/msg/Imu", "sensor", "sensors", "200 Hz gyro + accelerometer, B"),
    Topic("/sensors/wrist_wrench", "geometry_msgs/msg/WrenchStamped", "sensor", "sensors",
          "200 Hz wrist force/torque sensor (when sensors.wrist_ft.enabled), EE link frame"),
    Topic("/sensors/star_tracker", "geometry_msgs/msg/QuaternionStamped", "sensor", "sensors",
          "3 Hz attitude R_tb"),
    Topic("/sensors/camera/target_position", "geometry_msgs/msg/PointStamped", "sensor", "sensors",
          "3 Hz p_bt in B"),
    Topic("/sensors/joint_states", "sensor_msgs/msg/JointState", "sensor", "sensors",
          "200 Hz encoders (position, velocity) and torque sensors (effort)"),
    Topic("/sensors/vscmg", "spacebot_msgs/msg/VscmgState", "sensor", "sensors",
          "200 Hz gimbal angles and rates, wheel speeds (measured)"),
    Topic("/estimation/attitude", "geometry_msgs/msg/QuaternionStamped", "sensor", "attitude_filter",
          "200 Hz attitude estimate"),
    Topic("/estimation/gyro_bias", "geometry_msgs/msg/Vector3Stamped", "sensor", "attitude_filter",
          "200 Hz gyro bias estimate [rad/s], B"),
    Topic("/estimation/velocity", "geometry_msgs/msg/TwistStamped", "sensor", "velocity_filter",
          "200 Hz v_b and bias-corrected omega_b, B"),
    Topic("/estimation/target_position", "geometry_msgs/msg/PointStamped", "sensor", "velocity_filter",
          "200 Hz filtered p_bt in B (base position p_tb = -R_tb p_bt)"),
    Topic("/observer/residual", "spacebot_msgs/msg/Residual", "sensor", "observer", "200 Hz residuals"),
    Topic("/observer/alarm", "spacebot_msgs/msg/CollisionAlarm", "latched", "observer",
          "on change and at 10 Hz"),
    Topic("/isolator/contact", "spacebot_msgs/msg/ContactEstimate", "sensor", "isolator",
          "200 Hz (valid=false while no alarm is active)"),
    Topic("/control/mode", "spacebot_msgs/msg/ControlMode", "latched", "mode_switcher",
          "on change and at 10 Hz"),
    Topic("/control/escape", "spacebot_msgs/msg/EscapeDirections", "sensor", "mode_switcher",
          "200 Hz: the reaction latch (detection time, CoM, joints, escape directions)"),
    Topic("/control/wrench", "spacebot_msgs/msg/ControlWrench", "sensor", "controller",
          "200 Hz base force/torque and joint torques"),
    Topic("/actuators/command", "spacebot_msgs/msg/ActuatorCommand", "reliable", "allocator",
          "joint torques, thruster on-times, VSCMG commands for the tick (releases the plant)"),
    Topic("/actuators/applied", "spacebot_msgs/msg/ActuatorCommand", "reliable", "plant",
          "what the actuators applied over [t_k, t_k+1], stamped as the command due then (t_k - D): "
          "the allocator's, or under --realtime on a deadline miss the held one (no new thruster "
          "pulse) or the safe one; the observer's thrust input"),
    Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "reliable", "every node",
          "1 Hz and on fault"),
)

BY_NAME = {t.name: t for t in TOPICS}

# Which nodes subscribe to each topic (besides the recorder, which takes them all): the
# launcher waits for these matches before time starts, and each node, when launched,
# waits until its own publishers have matched them (SpacebotNode.unmatched_outputs).
CONSUMERS = {
    "/plant/base_odometry": ["sensors"], "/plant/joint_states": ["sensors"],
    "/plant/vscmg_state": ["sensors"], "/plant/accel": ["sensors"],
    "/sensors/imu": ["attitude_filter", "velocity_filter"], "/sensors/star_tracker": ["attitude_filter"],
    "/sensors/camera/target_position": ["velocity_filter"],
    "/sensors/joint_states": ["observer", "isolator", "mode_switcher", "controller"],
    "/sensors/vscmg": ["observer", "isolator", "mode_switcher", "controller", "allocator"],
    "/estimation/attitude": ["observer", "isolator", "mode_switcher", "controller"],
    "/estimation/gyro_bias": ["velocity_filter"],
    "/estimation/velocity": ["observer", "controller", "allocator"],
    "/estimation/target_position": ["isolator", "mode_switcher", "controller"],
    "/observer/residual": ["isolator", "mode_switcher"], "/isolator/contact": ["mode_switcher"],
    "/control/escape": ["controller"], "/control/wrench": ["allocator"],
    "/actuators/command": ["plant"], "/actuators/applied": ["observer"],
}


def dds_consumers(topic: str, hosted=frozenset()) -> list[str]:
    """The CONSUMERS of ``topic`` that take it through DDS: all but those in ``hosted``,
    the nodes of its publisher's process (they take it from their LocalBus,
    nodes/common.py)."""
    return [c for c in CONSUMERS.get(topic, ()) if c not in hosted]
