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


def _spin_then_stop(node, proc, done, log_path, timeout_sec=0.1) -> str:
    """Spin the test node until ``done()`` (60 s at most, or the plant exits), then stop
    both; the plant's log."""
    deadline = time.time() + 60
    try:
        while not done() and time.time() < deadline and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=timeout_sec)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        proc.wait(timeout=10)
    return log_path.read_text()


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
    log = _spin_then_stop(node, proc, lambda: TICKS in got and TICKS in odo, tmp_path / "plant.log")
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


def test_realtime_plant_reports_what_it_applied(tmp_path):
    """--realtime (paced at 0.1: 50 ms of wall time per tick): the test allocator answers
    every tick at once but withholds the commands of ticks 10 and 30, PWM starts whose
    commands fire thrusters 0 and 1. The plant misses those deadlines and holds the last
    command's joint torques with no new thruster pulse, and /actuators/applied says so:
    stamped t_10 and t_30, the held torques, no on-times; and the bank fired nothing
    after t_10 or t_30 (/plant/thruster_state: no pulse 2-4 ticks after them, when a
    fired one peaks), while the pulse of t_20 did fire. Every other tick's echo is its
    command (a tick the test node answered too late itself, or tick 0 if it missed its
    truth, is held in the same way, at most a few)."""
    from spacebot_msgs.msg import ThrusterState
    scen = tmp_path / "s.yaml"
    n = 40
    scen.write_text(yaml.safe_dump({"name": "dds_plant_rt", "duration": n * 0.005,
                                    "controller": "none", "noise": False}))
    # (tick 0's truth is best effort: a test node not yet matched misses it, and the plant
    # starts its clock 5 s later without the command, holding the initial zero one)
    proc = start_node("plant", {"scenario": str(scen), "start_delay": 3.0, "realtime": True, "pace": 0.1},
                      tmp_path / "plant.log")
    rclpy.init()
    node = Node("test_allocator_rt")
    withheld = {10, 30}
    echo: dict[int, ActuatorCommandMsg] = {}
    thrust: dict[int, np.ndarray] = {}
    pub = node.create_publisher(ActuatorCommandMsg, "/actuators/command", qos_for("/actuators/command"))

    def on_js(msg):
        k = int(round(convert.time_ns(msg.header.stamp) / 5e6))
        if k < n and k not in withheld:
            pub.publish(convert.actuator_command_msg(convert.time_ns(msg.header.stamp), _command(k)))

    tick = lambda m: int(round(convert.time_ns(m.header.stamp) / 5e6))   # noqa: E731
    node.create_subscription(JointState, "/plant/joint_states", on_js, qos_for("/plant/joint_states"))
    node.create_subscription(ActuatorCommandMsg, "/actuators/applied", lambda m: echo.__setitem__(tick(m), m),
                             qos_for("/actuators/applied"))
    node.create_subscription(ThrusterState, "/plant/thruster_state",
                             lambda m: thrust.__setitem__(tick(m), np.asarray(m.force)),
                             qos_for("/plant/thruster_state"))
    log = _spin_then_stop(node, proc, lambda: len(echo) >= n, tmp_path / "plant.log", timeout_sec=0.01)
    assert sorted(echo) == list(range(n)), f"echoes {sorted(echo)}; plant log:\n{log}"
    held = []
    for k in range(n):
        e, c = echo[k], _command(k)
        if k in withheld or not np.array_equal(e.joint_torque, c.joint_torque):
            held.append(k)
            assert len(e.thruster_on_time) == 0, k                  # no new pulse from a held command
            np.testing.assert_array_equal(e.joint_torque, echo[k - 1].joint_torque if k else np.zeros(7))
        else:
            assert (len(e.thruster_on_time) > 0) == (k % 10 == 0), k
    assert withheld <= set(held) and len(held) <= len(withheld) + 3, held
    assert 20 not in held, "tick 20's pulse (the check below) was missed by the test node itself"
    # a fired pulse peaks 2-4 ticks after its PWM start (valve delay 8 ms): 3-4 N at t_22-23;
    # after a withheld one only the 2 ms-lag tail of the one before, under 1e-4 N
    pulse = lambda k0: max(float(thrust[k][:2].min()) for k in range(k0 + 2, k0 + 5))   # noqa: E731
    assert pulse(10) < 1e-4 and pulse(30) < 1e-4 and pulse(20) > 2.0, (pulse(10), pulse(20), pulse(30))
