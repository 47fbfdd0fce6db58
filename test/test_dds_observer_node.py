"""The observer node over DDS (issue 4): a non-finite input is rejected with a
/diagnostics report and no output for that tick (the next tick integrates over the real
elapsed time), and ~/reset (std_srvs/Trigger) zeroes the residuals."""
from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import QuaternionStamped, TwistStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg  # noqa: E402
from spacebot_msgs.msg import Residual, VscmgState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from spacebot.nodes import convert  # noqa: E402
from spacebot.nodes.common import qos_for  # noqa: E402
from spacebot.plant.plant import ActuatorCommand  # noqa: E402
from spacebot.sensors.models import JointSample, VscmgSample  # noqa: E402

from dds_util import start_node  # noqa: E402

pytestmark = pytest.mark.dds
NAMES = [f"joint{i}" for i in range(1, 8)]


def test_observer_node_bad_input_and_reset(tmp_path):
    proc = start_node("observer", {}, tmp_path / "observer.log")
    rclpy.init()
    node = rclpy.create_node("observer_feeder")
    pubs = {t: node.create_publisher(c, t, qos_for(t)) for t, c in (
        ("/estimation/attitude", QuaternionStamped), ("/estimation/velocity", TwistStamped),
        ("/sensors/joint_states", JointState), ("/sensors/vscmg", VscmgState),
        ("/actuators/command", ActuatorCommandMsg))}
    res: dict[int, Residual] = {}
    diags = []
    node.create_subscription(Residual, "/observer/residual",
                             lambda m: res.__setitem__(convert.time_ns(m.header.stamp), m),
                             qos_for("/observer/residual"))
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: diags.extend(s for s in m.status if s.name == "observer"), 50)
    reset = node.create_client(Trigger, "/observer/reset")

    def spin(cond, timeout):
        t0 = time.time()
        while not cond() and time.time() - t0 < timeout:
            rclpy.spin_once(node, timeout_sec=0.05)
        return cond()

    def send(k, q):
        t = k * 5_000_000
        pubs["/estimation/attitude"].publish(convert.star_tracker_msg(t, np.r_[0, 0, 0, 1.0]))
        pubs["/estimation/velocity"].publish(convert.twist_msg(t, np.zeros(3), np.zeros(3)))
        pubs["/sensors/joint_states"].publish(convert.joints_msg(
            JointSample(t, q, np.full(7, 0.01), np.full(7, 0.5)), NAMES))
        pubs["/sensors/vscmg"].publish(convert.vscmg_msg(VscmgSample(t, np.zeros(4), np.zeros(4), np.full(4, 500.0))))
        pubs["/actuators/command"].publish(convert.actuator_command_msg(t, ActuatorCommand.zero(7, 4)))

    try:
        assert spin(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 60), \
            (tmp_path / "observer.log").read_text()
        time.sleep(1.0)
        q = np.array([0, 0.6, 0, -1.2, 0, 0.6, 0])
        for k in range(8):
            bad = k == 3
            send(k, np.r_[np.nan, q[1:]] if bad else q + 0.01 * k * 0.005)
            spin(lambda: k * 5_000_000 in res, 0.5 if bad else 10)
        assert 3 * 5_000_000 not in res                        # rejected: nothing for tick 3
        assert all(k * 5_000_000 in res for k in (0, 1, 2, 4, 5, 6, 7))
        assert spin(lambda: any("non-finite" in d.message for d in diags), 5), [d.message for d in diags]
        r7 = np.r_[res[7 * 5_000_000].m_ext_c, res[7 * 5_000_000].tau_ext_star]
        assert np.all(np.isfinite(r7)) and np.abs(r7).max() > 0        # sensed torque 0.5 N m
        assert reset.wait_for_service(timeout_sec=10)
        fut = reset.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
        assert fut.result().success
        send(8, q)                          # first sample after reset: residuals start from zero
        assert spin(lambda: 8 * 5_000_000 in res, 10)
        r8 = res[8 * 5_000_000]
        assert np.all(np.asarray(r8.m_ext_c) == 0) and np.all(np.asarray(r8.tau_ext_star) == 0)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        proc.wait(timeout=15)
