"""The recorder node over DDS (issue 6): after SIGKILL, ``spacebot recover`` rebuilds a
complete bag holding every message published up to chunk_period before the kill."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
import rclpy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from spacebot.bag.reader import read_messages, topic_counts  # noqa: E402
from spacebot.nodes import convert  # noqa: E402
from spacebot.nodes.common import qos_for  # noqa: E402

from dds_util import start_node  # noqa: E402

pytestmark = pytest.mark.dds
PERIOD = 0.5          # recorder chunk_period [s]


def test_recorder_sigkill_loses_at_most_one_chunk_period(tmp_path):
    bag = tmp_path / "bag"
    proc = start_node("recorder", {"bag": str(bag), "chunk_period": PERIOD}, tmp_path / "recorder.log")
    rclpy.init()
    node = rclpy.create_node("recorder_feeder")
    pub = node.create_publisher(JointState, "/plant/joint_states", qos_for("/plant/joint_states"))
    try:
        t0 = time.time()
        while pub.get_subscription_count() < 1 and time.time() - t0 < 60:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert pub.get_subscription_count() >= 1, (tmp_path / "recorder.log").read_text()
        time.sleep(1.0)
        sent = []                                  # (wall time, tick)
        for k in range(600):                       # 3 s at 200 Hz
            m = JointState()
            m.header.stamp = convert.time_msg(k * 5_000_000)
            m.name = [f"joint{i}" for i in range(1, 8)]
            m.position = list(np.sin(0.01 * k + np.arange(7)))
            pub.publish(m)
            sent.append((time.time(), k))
            time.sleep(0.005)
        t_kill = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    assert not (bag / "metadata.yaml").exists()               # killed: never closed
    r = subprocess.run([str(Path(sys.executable).parent / "spacebot"), "recover", str(bag)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rec = tmp_path / "bag_recovered"
    ticks = [int(round(t / 5e6)) for _, t, _ in read_messages(rec, ["/plant/joint_states"])]
    # everything sent more than chunk_period (+ 0.2 s delivery slack) before the kill is there
    must = [k for tw, k in sent if tw < t_kill - PERIOD - 0.2]
    assert set(must) <= set(ticks), f"lost {len(set(must) - set(ticks))} of {len(must)}"
    assert topic_counts(rec)["/plant/joint_states"] == len(ticks) == len(set(ticks))
    assert ticks == sorted(ticks)
