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
    Topic("/actuators/command", "spacebot_msgs/msg/ActuatorCommand", "reliable", "allocator",
          "joint torques, thruster on-times, VSCMG commands for the tick (releases the plant)"),
)

BY_NAME = {t.name: t for t in TOPICS}

PLANT_TRUTH_TOPICS = tuple(t.name for t in TOPICS if t.publisher == "plant")
