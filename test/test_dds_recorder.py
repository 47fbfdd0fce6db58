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

from dds_util import start_node, zombie_shm  # noqa: E402
from spacebot.runner.shm import clean_zombies  # noqa: E402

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
        zombies_before = zombie_shm()
        t_kill = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    # the killed recorder left its DDS segment in /dev/shm; Fast DDS's cleaner removes it
    left = zombie_shm() - zombies_before
    assert left, "no segment left by the killed recorder"
    cleaned = clean_zombies()
    assert cleaned["segments"] + cleaned["ports"] >= len(left), cleaned
    assert not left & zombie_shm()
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


def test_replay_into_the_recorder_loses_nothing(tmp_path):
    """``replay`` at rate 1 (every topic of the 4 s observer-validation golden bag, ~4200
    messages/s, best effort for the sensor streams) into a recorder process, as `spacebot
    bench recorder` does: the new bag holds every message the replay sent, with the same
    stamps. (The bench itself, replaying the 12 s bag, lost 0.1-2.4 s of some topics in 7
    of 16 runs before the replay waited ``settle_s`` for the subscribers' side of
    discovery, and none in 8 after; this test did not show that race in 19 runs without
    the settle, so it checks the lossless path, not the race.)"""
    from spacebot.nodes.replay import replay
    src = Path(__file__).parent / "data" / "golden_observer_validation"
    bag = tmp_path / "bag"
    proc = start_node("recorder", {"bag": str(bag)}, tmp_path / "recorder.log")
    try:
        t0 = time.time()
        while "recording" not in (tmp_path / "recorder.log").read_text() and time.time() - t0 < 60:
            time.sleep(0.1)
        sent = replay(src, rate=1.0, wait_s=60.0)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    assert proc.returncode == 0, (tmp_path / "recorder.log").read_text()[-2000:]
    got = topic_counts(bag)
    assert {t: n for t, n in got.items() if n} == {t: n for t, n in sent.items() if n}
    stamps = lambda b: sorted((t, s) for t, s, _ in read_messages(b, ["/plant/com", "/actuators/command"]))  # noqa: E731
    assert stamps(bag) == stamps(src)
