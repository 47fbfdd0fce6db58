"""Golden-bag regression (issue 6): the recorded sensor and estimate streams of
test/data/golden_* replayed into the observer and isolator -- in-process through the
cores, and over DDS through ``spacebot replay`` and the real nodes -- reproduce the
recorded outputs. Regenerate the bags with scripts/make_golden.sh after an intended
change of those outputs.

Tolerances: residuals 1e-9 N m / N (in-process the arithmetic is the same, so they agree
to the last bit in practice; over DDS the values cross CDR as float64, exactly), contact
point 1e-9 m, point_sigma 1e-9 (absolute and relative); alarm state, isolated link and validity exactly.
"""
from __future__ import annotations

import copy

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from spacebot.bag.reader import custom_data, read_messages
from spacebot.config import Config
from spacebot.model.robot import load_robot
from spacebot.nodes import convert
from spacebot.runner.stages import IsolatorStage, ObserverStage
from spacebot.timing import TimeParams

from conftest import REPO

DATA = REPO / "test" / "data"
GOLDEN = ["golden_contact_free", "golden_observer_validation", "golden_collision_handling"]
INPUTS = ["/estimation/attitude", "/estimation/velocity", "/estimation/target_position",
          "/sensors/joint_states", "/sensors/vscmg", "/actuators/applied"]
OUTPUTS = ["/observer/residual", "/isolator/contact"]


def _by_tick(bag, topics):
    out: dict[int, dict] = {}
    for topic, t_ns, m in read_messages(bag, topics):
        out.setdefault(convert.time_ns(m.header.stamp), {})[topic] = m
    return dict(sorted(out.items()))


def _compare(rec: dict, got_res: dict, got_con: dict):
    """Recorded vs reproduced outputs per tick (see the module docstring)."""
    n_alarm = n_valid = 0
    for t, m in rec.items():
        r, g = m["/observer/residual"], got_res[t]
        np.testing.assert_allclose(np.asarray(g.m_ext_c), np.asarray(r.m_ext_c), atol=1e-9, rtol=0)
        np.testing.assert_allclose(np.asarray(g.tau_ext_star), np.asarray(r.tau_ext_star), atol=1e-9, rtol=0)
        np.testing.assert_allclose(np.asarray(g.f_ext_t), np.asarray(r.f_ext_t), atol=1e-9, rtol=0)
        assert bool(g.alarm_active) == bool(r.alarm_active), t
        n_alarm += bool(r.alarm_active)
        c, gc = m["/isolator/contact"], got_con[t]
        assert bool(gc.valid) == bool(c.valid) and gc.link == c.link, t
        if c.valid:
            n_valid += 1
            np.testing.assert_allclose([gc.point_world.x, gc.point_world.y, gc.point_world.z],
                                       [c.point_world.x, c.point_world.y, c.point_world.z], atol=1e-9, rtol=0)
            np.testing.assert_allclose(gc.point_sigma, c.point_sigma, atol=1e-9, rtol=1e-9)   # (inf = inf)
    return n_alarm, n_valid


@pytest.mark.parametrize("name", GOLDEN)
def test_golden_replay_in_process(name):
    bag = DATA / name
    assert bag.exists(), f"{bag}: missing; run scripts/make_golden.sh"
    cfg = Config(REPO / "config")
    robot = load_robot(cfg)
    tp = TimeParams.from_config(cfg)
    obs, iso = ObserverStage(cfg, robot, tp), IsolatorStage(cfg, robot)
    n, k, n_thr = robot.n_arm, robot.vscmg.count, obs.thrust.tp.count
    ins = _by_tick(bag, INPUTS)
    rec = _by_tick(bag, OUTPUTS)
    got_res, got_con = {}, {}
    for t, m in ins.items():           # the nodes' order: observer at t, then the command of t
        js = convert.joints_from_msg(m["/sensors/joint_states"], n)
        vs = convert.vscmg_from_msg(m["/sensors/vscmg"], k)
        v = m["/estimation/velocity"].twist
        q = convert.quat(m["/estimation/attitude"].quaternion)
        res = obs.step(t, convert.vec(v.angular), q, convert.vec(v.linear), js, vs)
        est = iso.step(res, q, convert.vec(m["/estimation/target_position"].point), js.q, vs.gamma)
        got_res[t] = convert.residual_msg(res, obs.core.p.thresholds)
        got_con[t] = convert.contact_msg(t, est)
        cmd = m.get("/actuators/applied")       # (none for the last tick: the plant stops there)
        if cmd is None:
            continue
        obs.on_command(convert.time_ns(cmd.header.stamp), convert.actuator_command_from_msg(cmd, n, k, n_thr))
    assert set(rec) == set(got_res)
    n_alarm, n_valid = _compare(rec, got_res, got_con)
    meta = custom_data(bag)
    assert meta["spacebot.commit"] and "observer.yaml" in "".join(meta)     # parameters recorded
    if name == "golden_contact_free":
        assert n_alarm == 0
    else:
        assert n_alarm > 0 and n_valid > 0


def test_replay_takes_an_older_bags_command_for_the_applied_one():
    """The observer's thrust input is /actuators/applied (what the plant's actuators
    applied). In a lock-step recording it equals /actuators/command stamp for stamp (every
    tick but the last, whose command the plant no longer steps on), so for a bag recorded
    before it existed replay publishes /actuators/command as /actuators/applied too when
    asked for that or for every topic (without it an observer node would wait for ever),
    and says so; as itself too when asked for; never when the bag has both."""
    from rosbags.highlevel import AnyReader

    from spacebot.bag.typestore import typestore
    from spacebot.nodes.replay import select_connections
    bag = DATA / "golden_collision_handling"
    by_topic = {"/actuators/command": {}, "/actuators/applied": {}}
    for topic, _, m in read_messages(bag, list(by_topic)):
        by_topic[topic][convert.time_ns(m.header.stamp)] = m
    cmd, applied = by_topic["/actuators/command"], by_topic["/actuators/applied"]
    assert len(applied) == len(cmd) - 1 > 2000 and set(applied) < set(cmd)
    for t, a in applied.items():
        c = cmd[t]
        for f in ("joint_torque", "thruster_on_time", "gimbal_rate", "wheel_accel"):
            np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(c, f)), err_msg=f"{f} at {t}")
    with AnyReader([bag], default_typestore=typestore()) as reader:
        conns = list(reader.connections)
    ask = INPUTS
    out_of = lambda sel, out: sorted(t for c in sel for t in out[c.id])      # noqa: E731
    sel, out, notice = select_connections(conns, ask)
    assert notice is None and out_of(sel, out) == sorted(ask)
    sel, out, notice = select_connections(conns, None)
    assert notice is None and out_of(sel, out) == sorted(c.topic for c in conns)
    older = [c for c in conns if c.topic != "/actuators/applied"]        # a bag from before
    sel, out, notice = select_connections(older, ask)
    assert "publishing its /actuators/command as /actuators/applied" in notice
    assert out_of(sel, out) == sorted(ask)
    assert [(c.topic, out[c.id]) for c in sel if "/actuators/applied" in out[c.id]] == \
        [("/actuators/command", ("/actuators/applied",))]
    for asked in (ask + ["/actuators/command"], None):
        sel, out, notice = select_connections(older, asked)
        assert notice and [out[c.id] for c in sel if c.topic == "/actuators/command"] == \
            [("/actuators/command", "/actuators/applied")]
    sel, out, notice = select_connections(older, ["/sensors/vscmg"])
    assert notice is None and out_of(sel, out) == ["/sensors/vscmg"]


@pytest.mark.dds
def test_golden_replay_over_dds(tmp_path):
    """spacebot replay (lock-step on /isolator/contact: lossless) -> observer and
    isolator nodes -> the recorded outputs, every tick."""
    pytest.importorskip("rclpy")
    import rclpy
    from spacebot_msgs.msg import ContactEstimate, Residual

    from dds_util import start_node
    from spacebot.nodes.common import qos_for
    bag = DATA / "golden_observer_validation"
    rec = _by_tick(bag, OUTPUTS)
    rclpy.init()
    node = rclpy.create_node("golden_check")
    got_res, got_con = {}, {}
    # the checker's own queues must not overflow while it is busy (the suite's sensor
    # QoS keeps only 5): same reliability, 1000 deep
    deep = copy.copy(qos_for("/observer/residual"))
    deep.depth = 1000
    node.create_subscription(Residual, "/observer/residual",
                             lambda m: got_res.__setitem__(convert.time_ns(m.header.stamp), m), deep)
    node.create_subscription(ContactEstimate, "/isolator/contact",
                             lambda m: got_con.__setitem__(convert.time_ns(m.header.stamp), m), deep)
    procs = [start_node(nm, {}, tmp_path / f"{nm}.log") for nm in ("observer", "isolator")]
    try:
        t0 = time.time()          # both nodes up and matched with this checker before the replay
        while time.time() - t0 < 60 and (node.count_publishers("/observer/residual") < 1
                                         or node.count_publishers("/isolator/contact") < 1):
            rclpy.spin_once(node, timeout_sec=0.1)
        rp = subprocess.Popen([str(Path(sys.executable).parent / "spacebot"), "replay", str(bag),
                               "--topics", *INPUTS, "--rate", "0", "--wait", "60",
                               "--sync", "/isolator/contact"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline, t_end = time.time() + 120, None
        while time.time() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if rp.poll() is not None:
                t_end = t_end or time.time()
                if len(got_con) >= len(rec) or time.time() - t_end > 10:
                    break
        out, err = rp.communicate(timeout=30)
        assert rp.returncode == 0, err
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=15)
    logs = "\n".join((tmp_path / f"{nm}.log").read_text()[-2000:] for nm in ("observer", "isolator"))
    assert set(rec) <= set(got_res) and set(rec) <= set(got_con), \
        f"missing ticks: residual {len(set(rec) - set(got_res))} (first {min(set(rec) - set(got_res), default=None)}, " \
        f"last {max(set(rec) - set(got_res), default=None)}), contact {len(set(rec) - set(got_con))}\n{logs}"
    n_alarm, n_valid = _compare(rec, got_res, got_con)
    assert n_alarm > 0 and n_valid > 0
