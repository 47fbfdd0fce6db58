"""The plant node over DDS, in lock-step with a test node that plays the allocator:
every tick is answered, and the node's truth equals the in-process plant's bit for bit
(same core, same commands, deterministic lock-step)."""
from __future__ import annotations

import time

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg  # noqa: E402

from spacebot.config import Config  # noqa: E402
from spacebot.model.robot import load_robot  # noqa: E402
from spacebot.nodes import convert  # noqa: E402
from spacebot.nodes.common import qos_for  # noqa: E402
from spacebot.plant.plant import ActuatorCommand, Plant, PlantParams  # noqa: E402
from spacebot.scenario import load_scenario  # noqa: E402

from dds_util import CONFIG, start_node  # noqa: E402

pytestmark = pytest.mark.dds

TICKS = 60


def _command(k: int) -> ActuatorCommand:
    cmd = ActuatorCommand.zero(7, 4)
    cmd.joint_torque = 0.2 * np.sin(0.05 * k + np.arange(7))
    cmd.gimbal_rate = 0.01 * np.cos(0.05 * k + np.arange(4))
    if k % 10 == 0:
        cmd.thruster_on_time = np.r_[0.01, 0.01, np.zeros(10)]
    return cmd


def test_plant_node_lockstep_matches_core(tmp_path):
    scen = tmp_path / "s.yaml"
    scen.write_text(yaml.safe_dump({"name": "dds_plant", "duration": TICKS * 0.005,
                                    "controller": "none", "noise": False,
                                    "initial": {"joint_velocities": [0.1] * 7}}))
    proc = start_node("plant", {"scenario": str(scen), "start_delay": 2.0}, tmp_path / "plant.log")
    rclpy.init()
    node = Node("test_allocator")
    got: dict[int, JointState] = {}
    odo: dict[int, Odometry] = {}
    pub = node.create_publisher(ActuatorCommandMsg, "/actuators/command", qos_for("/actuators/command"))

    def on_js(msg):
        t_ns = convert.time_ns(msg.header.stamp)
        k = int(round(t_ns / 5e6))
        got[k] = msg
        if k < TICKS:
            pub.publish(convert.actuator_command_msg(t_ns, _command(k)))

    node.create_subscription(JointState, "/plant/joint_states", on_js, qos_for("/plant/joint_states"))
    node.create_subscription(Odometry, "/plant/base_odometry",
                             lambda m: odo.__setitem__(int(round(convert.time_ns(m.header.stamp) / 5e6)), m),
                             qos_for("/plant/base_odometry"))
    deadline = time.time() + 60
    try:
        while (TICKS not in got or TICKS not in odo) and time.time() < deadline and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        proc.wait(timeout=10)
    log = (tmp_path / "plant.log").read_text()
    assert len(got) == TICKS + 1, f"got {len(got)} ticks; plant log:\n{log}"
    # the same core in-process with the same commands
    cfg = Config(CONFIG)
    robot = load_robot(cfg)
    plant = Plant(PlantParams.from_config(cfg), robot, load_scenario(scen))
    for k in range(TICKS):
        plant.step_tick(_command(k))
    tr = plant.truth()
    np.testing.assert_array_equal(np.asarray(got[TICKS].position), tr.q)
    np.testing.assert_array_equal(np.asarray(got[TICKS].velocity), tr.qdot)
    p = odo[TICKS].pose.pose.position
    np.testing.assert_array_equal([p.x, p.y, p.z], tr.p_tb)
