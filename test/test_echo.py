"""``spacebot echo``: the suite's ``ros2 topic echo`` (nodes/echo.py)."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from dds_util import dds_env
from spacebot.bag.reader import read_messages
from spacebot.nodes import convert
from spacebot.nodes.echo import flatten, format_line, select

BAG = REPO / "test/data/golden_collision_handling"
SPACEBOT = str(Path(sys.executable).parent / "spacebot")


def _first(topic: str, t_min_ns: int = 0):
    return next(m for _, t, m in read_messages(BAG, [topic]) if t >= t_min_ns)


def test_flatten_keeps_every_value():
    """A ContactEstimate from the golden bag flattened: nested messages as dotted names
    with the message's own values, the stamp as seconds, sequences as lists; a field
    chosen by prefix takes all its members, an unknown one names the fields there are."""
    m = _first("/isolator/contact", 2_995_000_000)
    flat = flatten(m)
    assert flat["header.stamp"] == pytest.approx(convert.time_ns(m.header.stamp) * 1e-9, abs=1e-12)
    assert flat["link"] == m.link and flat["valid"] is True
    assert [flat[f"force_world.{a}"] for a in "xyz"] == [m.force_world.x, m.force_world.y, m.force_world.z]
    assert flat["candidate_residuals"] == list(np.asarray(m.candidate_residuals))
    mode = flatten(_first("/control/mode"))
    assert list(mode) == ["header.stamp", "header.frame_id", "mode", "since", "reason"]    # (no constants)
    assert list(select(flat, ["point_world"])) == ["point_world.x", "point_world.y", "point_world.z"]
    with pytest.raises(ValueError, match="no field 'force'.*force_world.x"):
        select(flat, ["force"])


def test_format_line_round_trips_the_values():
    """The JSON line carries each float exactly (repr), and the text line starts with the
    stamp and does not repeat it among the fields."""
    m = _first("/observer/residual", 2_995_000_000)
    j = json.loads(format_line(m, ["m_ext_c", "alarm_active"], as_json=True))
    assert j == {"stamp": 2.995, "m_ext_c": list(np.asarray(m.m_ext_c)), "alarm_active": bool(m.alarm_active)}
    line = format_line(m)
    assert line.startswith("2.995000000  header.frame_id=") and "header.stamp" not in line
    assert f"m_ext_c=[{float(m.m_ext_c[0])!r}," in line


def test_echo_prints_what_a_replay_publishes(tmp_path):
    """Over DDS: ``spacebot echo`` on /observer/residual while the golden bag is replayed
    prints lines whose every value is the bag's message of that stamp; a wrong topic and
    a timeout with no publisher are one-line errors (exit 2)."""
    env = dds_env()
    rec = {convert.time_ns(m.header.stamp): m for _, _, m in read_messages(BAG, ["/observer/residual"])}
    echo = subprocess.Popen([SPACEBOT, "echo", "/observer/residual", "--count", "20", "--json", "--timeout", "90",
                             "--fields", "m_ext_c", "tau_ext_star", "alarm_active"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        time.sleep(1.0)
        rp = subprocess.run([SPACEBOT, "replay", str(BAG), "--topics", "/observer/residual", "--rate", "4",
                             "--wait", "60"], capture_output=True, text=True, timeout=120, env=env)
        assert rp.returncode == 0, rp.stderr
        out, err = echo.communicate(timeout=60)
    finally:
        echo.kill()
    assert echo.returncode == 0, err
    lines = [json.loads(x) for x in out.splitlines()]
    assert len(lines) == 20
    for j in lines:
        m = rec[round(j["stamp"] * 1e9)]
        assert j["m_ext_c"] == list(np.asarray(m.m_ext_c)) and j["tau_ext_star"] == list(np.asarray(m.tau_ext_star))
        assert j["alarm_active"] == bool(m.alarm_active)
    r = subprocess.run([SPACEBOT, "echo", "/observer/residuals"], capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not a topic of the suite" in r.stderr
    r = subprocess.run([SPACEBOT, "echo", "/control/mode", "--timeout", "1"], capture_output=True, text=True,
                       timeout=60, env=env)
    assert r.returncode == 2 and r.stderr.strip() == \
        "spacebot echo: error: /control/mode: no message in 1 s (0 publishers)", r.stderr


def test_readme_subscriber_example_prints_the_alarm(tmp_path):
    """The README's subscriber script, as written there, run on a replay of the golden
    bag: it prints the alarm (latched topic) and the residual at the detection (sensor
    topic), the values the bag holds."""
    import re
    blocks = re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    script = tmp_path / "monitor.py"
    script.write_text(next(b for b in blocks if "my_monitor" in b))
    env = dict(dds_env(), PYTHONUNBUFFERED="1")       # (its lines out as printed)
    det = next(m for _, _, m in read_messages(BAG, ["/observer/residual"]) if m.alarm_active)
    mon = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, env=env)
    try:
        time.sleep(1.0)
        rp = subprocess.run([SPACEBOT, "replay", str(BAG), "--topics", "/observer/alarm", "/observer/residual",
                             "--rate", "4", "--wait", "60"], capture_output=True, text=True, timeout=120, env=env)
        assert rp.returncode == 0, rp.stderr
        time.sleep(1.0)
    finally:
        mon.send_signal(signal.SIGINT)   # (Ctrl-C: the script spins until stopped)
        try:
            out, err = mon.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            mon.kill()
            out, err = mon.communicate()
    assert mon.returncode == 0, err[-2000:]        # (stopped cleanly, no traceback)
    assert "ALARM ['m_ext_c.x']" in out.splitlines(), (out[:500], err[-2000:])
    assert f"2.995 {np.asarray(det.m_ext_c).tolist()}" in out.splitlines(), out[:500]


def test_graph_survey_names_what_is_missing():
    """graph's survey on a made-up graph: the plant's topics without their publisher, an
    expected subscriber missing from DDS named MISSING when its node is not seen and
    local? when it is (composed with the publisher)."""
    from spacebot.nodes.graph import survey, text
    s = survey({"/sensors/imu": (["sensors"], ["attitude_filter"]),
                "/sensors/joint_states": (["sensors"], ["observer", "isolator", "mode_switcher"])},
               ["sensors", "attitude_filter", "observer", "isolator", "mode_switcher", "controller"])
    assert s["missing_nodes"] == ["plant", "velocity_filter", "allocator"]
    imu, js = s["topics"]["/sensors/imu"], s["topics"]["/sensors/joint_states"]
    assert not imu["missing_publisher"] and imu["missing_subscribers"] == ["velocity_filter"]
    assert js["missing_subscribers"] == ["controller"] and s["topics"]["/plant/accel"]["missing_publisher"]
    lines = text(s).splitlines()
    assert any(x.startswith("/sensors/imu ") and x.endswith("sub: attitude_filter, velocity_filter (MISSING)")
               for x in lines)
    assert any(x.startswith("/sensors/joint_states ") and x.endswith("controller (local?)") for x in lines)


def test_graph_sees_nodes_started_by_hand(tmp_path):
    """Over DDS, two nodes started by hand (observer, isolator): graph sees both, the
    observer publishing /observer/residual with the isolator among its subscribers, the
    plant's topics without publisher; --check exits 1 naming the nodes not seen."""
    from dds_util import start_node
    env = dds_env()
    procs = [start_node(nm, {}, tmp_path / f"{nm}.log") for nm in ("observer", "isolator")]
    try:
        for _ in range(30):          # (until both are up with their endpoints: a start takes seconds)
            r = subprocess.run([SPACEBOT, "graph", "--wait", "1", "--json"], capture_output=True, text=True,
                               timeout=60, env=env)
            assert r.returncode == 0, r.stderr
            s = json.loads(r.stdout)
            if {"observer", "isolator"} <= set(s["nodes"]) and s["topics"]["/isolator/contact"]["publishers"] \
                    and "isolator" in s["topics"]["/observer/residual"]["subscribers"]:
                break
        res = s["topics"]["/observer/residual"]
        assert res["publishers"] == ["observer"] and "isolator" in res["subscribers"], res
        assert s["topics"]["/isolator/contact"]["publishers"] == ["isolator"]
        assert s["topics"]["/plant/joint_states"]["missing_publisher"]
        r = subprocess.run([SPACEBOT, "graph", "--wait", "1", "--check"], capture_output=True, text=True,
                           timeout=60, env=env)
        assert r.returncode == 1 and r.stderr.startswith("spacebot graph: nodes of the suite not seen: plant,")
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait(timeout=20)
