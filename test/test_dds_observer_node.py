"""The observer and isolator nodes over DDS (issue 4): a non-finite input is rejected
with a /diagnostics report and no output for that tick (the observer's next tick
integrates over the real elapsed time), and the observer's ~/reset (std_srvs/Trigger)
zeroes the residuals."""
from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, QuaternionStamped, TwistStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg  # noqa: E402
from spacebot_msgs.msg import ContactEstimate, Residual, VscmgState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from spacebot.nodes import convert  # noqa: E402
from spacebot.nodes.common import qos_for  # noqa: E402
from spacebot.plant.plant import ActuatorCommand  # noqa: E402
from spacebot.sensors.models import JointSample, VscmgSample  # noqa: E402

from dds_util import start_node  # noqa: E402

pytestmark = pytest.mark.dds
NAMES = [f"joint{i}" for i in range(1, 8)]


class Feeder:
    """A test node that publishes a node's inputs and collects its output (by stamp)
    and its /diagnostics statuses."""

    def __init__(self, name: str, inputs, out_topic: str, out_type):
        rclpy.init()
        self.node = rclpy.create_node(f"{name}_feeder")
        self.pubs = {t: self.node.create_publisher(c, t, qos_for(t)) for t, c in inputs}
        self.out: dict[int, object] = {}
        self.diags = []
        self.node.create_subscription(out_type, out_topic,
                                      lambda m: self.out.__setitem__(convert.time_ns(m.header.stamp), m),
                                      qos_for(out_topic))
        self.node.create_subscription(DiagnosticArray, "/diagnostics",
                                      lambda m: self.diags.extend(s for s in m.status if s.name == name), 50)

    def spin(self, cond, timeout):
        t0 = time.time()
        while not cond() and time.time() - t0 < timeout:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return cond()

    def matched(self, log):
        assert self.spin(lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()), 60), log.read_text()
        time.sleep(1.0)

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown()


def test_observer_node_bad_input_and_reset(tmp_path):
    proc = start_node("observer", {}, tmp_path / "observer.log")
    fd = Feeder("observer", (
        ("/estimation/attitude", QuaternionStamped), ("/estimation/velocity", TwistStamped),
        ("/sensors/joint_states", JointState), ("/sensors/vscmg", VscmgState),
        ("/actuators/applied", ActuatorCommandMsg)), "/observer/residual", Residual)
    node, pubs, res, diags, spin = fd.node, fd.pubs, fd.out, fd.diags, fd.spin
    reset = node.create_client(Trigger, "/observer/reset")

    def send(k, q):
        t = k * 5_000_000
        pubs["/estimation/attitude"].publish(convert.star_tracker_msg(t, np.r_[0, 0, 0, 1.0]))
        pubs["/estimation/velocity"].publish(convert.twist_msg(t, np.zeros(3), np.zeros(3)))
        pubs["/sensors/joint_states"].publish(convert.joints_msg(
            JointSample(t, q, np.full(7, 0.01), np.full(7, 0.5)), NAMES))
        pubs["/sensors/vscmg"].publish(convert.vscmg_msg(VscmgSample(t, np.zeros(4), np.zeros(4), np.full(4, 500.0))))
        pubs["/actuators/applied"].publish(convert.actuator_command_msg(t, ActuatorCommand.zero(7, 4)))

    try:
        fd.matched(tmp_path / "observer.log")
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
        fd.close()
        proc.terminate()
        proc.wait(timeout=15)


def test_isolator_node_refuses_bad_residuals(tmp_path):
    """The isolator node, fed an active alarm: a residual of the wrong length and one
    with a NaN are refused with a bad_input diagnostic and no estimate for their ticks;
    the node lives on and the ticks around them are isolated (valid estimates)."""
    proc = start_node("isolator", {}, tmp_path / "isolator.log")
    fd = Feeder("isolator", (
        ("/observer/residual", Residual), ("/estimation/attitude", QuaternionStamped),
        ("/estimation/target_position", PointStamped), ("/sensors/joint_states", JointState),
        ("/sensors/vscmg", VscmgState)), "/isolator/contact", ContactEstimate)
    pubs, out, diags, spin = fd.pubs, fd.out, fd.diags, fd.spin
    q = np.array([0, 0.6, 0, -1.2, 0, 0.6, 0])
    tau = np.r_[0.0, 0.0, 0.0, 0.4, -0.3, 0.2, 0.0]       # a push on the forearm's joints
    try:
        fd.matched(tmp_path / "isolator.log")
        for k in range(6):
            t = k * 5_000_000
            r = convert.ResidualSample(t, np.r_[0.05, -0.1, 0.02], tau, np.zeros(3), np.zeros(10, bool),
                                       True, k == 0, 0)
            msg = convert.residual_msg(r, np.full(10, 0.1))
            if k == 2:
                msg.tau_ext_star = tau[:6].tolist()          # wrong length
            if k == 3:
                msg.m_ext_c[1] = float("nan")
            pubs["/observer/residual"].publish(msg)
            pubs["/estimation/attitude"].publish(convert.star_tracker_msg(t, np.r_[0, 0, 0, 1.0]))
            pubs["/estimation/target_position"].publish(convert.point_msg(t, np.r_[-2.0, 0.0, 0.0], convert.BASE_FRAME))
            pubs["/sensors/joint_states"].publish(convert.joints_msg(
                JointSample(t, q, np.zeros(7), np.zeros(7)), NAMES))
            pubs["/sensors/vscmg"].publish(convert.vscmg_msg(VscmgSample(t, np.zeros(4), np.zeros(4), np.full(4, 500.0))))
            spin(lambda: t in out, 0.5 if k in (2, 3) else 20)
        assert all(k * 5_000_000 in out and out[k * 5_000_000].valid for k in (0, 1, 4, 5)), sorted(out)
        assert 2 * 5_000_000 not in out and 3 * 5_000_000 not in out
        # (the first fault of a kind goes out at once; the NaN a tick later is counted
        # in rejected.bad_input, its diagnostic rate-limited to one a second)
        assert spin(lambda: any("Residual.tau_ext_star: expected 7 finite values" in d.message for d in diags), 5), \
            [d.message for d in diags]
        assert proc.poll() is None
    finally:
        fd.close()
        proc.terminate()
        proc.wait(timeout=15)
