"""``spacebot sim --record`` writes a rosbag2/MCAP bag that rosbags and the mcap library
read back; the free-floating run's /plant/com drifts less than 1e-9 m (issue 2)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from spacebot.bag.reader import custom_data, read_messages, topic_counts

from conftest import REPO

SPACEBOT = str(Path(sys.executable).parent / "spacebot")


@pytest.fixture(scope="module")
def free_floating_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("ff")
    bag, metrics = out / "bag", out / "metrics.json"
    r = subprocess.run([SPACEBOT, "sim", "--scenario", str(REPO / "config/scenarios/free_floating.yaml"),
                        "--record", str(bag), "--metrics", str(metrics), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return bag, json.loads(metrics.read_text())


def test_com_drift_from_bag(free_floating_bag):
    bag, metrics = free_floating_bag
    com = np.array([[m.point.x, m.point.y, m.point.z]
                    for _, _, m in read_messages(bag, ["/plant/com"])])
    assert com.shape == (4001, 3)                        # 20 s at 200 Hz, t = 0 .. 20 s
    assert np.linalg.norm(com - com[0], axis=1).max() < 1e-9
    np.testing.assert_allclose(metrics["com_displacement_m"], com[-1] - com[0], atol=1e-15)


def test_bag_is_complete_and_self_describing(free_floating_bag):
    bag, _ = free_floating_bag
    counts = topic_counts(bag)
    for topic in ("/clock", "/plant/base_odometry", "/plant/joint_states", "/plant/contact_truth",
                  "/actuators/command"):
        assert counts[topic] == 4001, topic
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    assert qos["/plant/joint_states"][0]["reliability"] == "best_effort"
    assert qos["/actuators/command"][0]["reliability"] == "reliable"
    cd = custom_data(bag)
    assert cd["spacebot.scenario"].endswith("free_floating.yaml") and cd["spacebot.seed"] == "1"


def test_sensor_rates_in_bag(free_floating_bag):
    """200 Hz and 3 Hz sensor streams within 1 % of their nominal counts over 20 s, and
    stamped at their nominal spacing (5 ms; 1/3 s to within one 5 ms tick)."""
    bag, _ = free_floating_bag
    counts = topic_counts(bag)
    for topic in ("/sensors/imu", "/sensors/joint_states", "/sensors/vscmg",
                  "/estimation/attitude", "/estimation/velocity"):
        assert abs(counts[topic] - 20.0 * 200) <= 0.01 * 20.0 * 200, topic
    for topic in ("/sensors/star_tracker", "/sensors/camera/target_position"):
        assert abs(counts[topic] - 20.0 * 3) <= 0.01 * 20.0 * 3 + 1, topic     # t = 0 counts too
        t = np.array([ts for _, ts, _ in read_messages(bag, [topic])]) * 1e-9
        assert np.all(np.abs(np.diff(t) - 1.0 / 3.0) <= 0.005 + 1e-9), topic
    t = np.array([ts for _, ts, _ in read_messages(bag, ["/sensors/imu"])]) * 1e-9
    np.testing.assert_allclose(np.diff(t), 0.005, atol=1e-9)


def test_mcap_library_decodes_custom_types(free_floating_bag):
    """The schemas embedded in the MCAP let an independent reader (mcap-ros2-support,
    as Foxglove does) decode spacebot_msgs without our message package."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag, _ = free_floating_bag
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = 0
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=["/actuators/command"]):
            assert schema.name == "spacebot_msgs/msg/ActuatorCommand"
            assert len(decoded.joint_torque) == 7
            n += 1
        assert n == 4001


def test_cli_errors_are_one_line(tmp_path):
    """Bad input to a command: a non-zero exit and one line naming what is wrong, before
    anything runs (a 0 s --duration once launched the whole scenario; 0 contacts or 0
    seeds gave a traceback)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 1.0\ncolour: red\n")
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "unfinished_0.mcap").write_bytes(b"")
    scen = str(REPO / "config/scenarios/observer_validation.yaml")
    import shutil
    cfg = tmp_path / "config"
    shutil.copytree(REPO / "config", cfg)
    obs = cfg / "observer.yaml"
    obs.write_text("".join(ln for ln in obs.read_text().splitlines(True) if "gain_m:" not in ln))
    for args, needle in ((["sim", "--scenario", str(bad)], "colour: unknown key"),
                         (["sim", "--scenario", str(tmp_path / "missing.yaml")], "not found"),
                         (["sim", "--scenario", scen, "--duration", "nan"], "--duration: expected a positive"),
                         (["launch", "--scenario", scen, "--duration", "0"], "--duration: expected a positive"),
                         (["sweep", "isolation", "--contacts", "0"], "--contacts: expected a positive"),
                         (["sweep", "false-alarms", "--seeds", "0"], "--seeds: expected"),
                         (["sweep", "delay", "--delays", "1,a"], "--delays: expected a comma list"),
                         (["sweep", "delay", "--delays", "-1"], "--delays: expected ticks >= 0"),
                         (["sim", "--scenario", scen, "--set", "time.actuation_delay_ticks"], "expected KEY=VALUE"),
                         (["launch", "--scenario", scen, "--set", "time.nope=1"], "time.nope: no such key"),
                         (["sweep", "false-alarms", "--set", "time.nope=1"], "time.nope: no such key"),
                         (["filters", "--seeds", "3-1"], "--seeds: expected"),
                         (["analyze", str(tmp_path / "nobag")], "no such bag"),
                         (["analyze", str(unfinished)], "spacebot recover"),
                         (["calibrate", str(bad), "--out", str(tmp_path / "o.yaml")], "not a bag"),
                         (["sim", "--scenario", scen, "--config", str(cfg)], "observer.gain_m: missing key")):
        r = subprocess.run([SPACEBOT, *args, "--quiet"] if args[0] in ("sim", "launch") else [SPACEBOT, *args],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode != 0
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], (args, r.stderr)


def test_closed_stdout_is_not_an_error():
    """A reader that stops early (``spacebot analyze BAG | head``): exit 141 (SIGPIPE's
    status) and on stderr only the summary analyze prints there, not a BrokenPipeError
    traceback."""
    p = subprocess.Popen([SPACEBOT, "analyze", str(REPO / "test/data/golden_contact_free")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141, err
    lines = err.splitlines()
    assert len(lines) == 4 and lines[0].startswith("detected: False") and lines[-1].startswith("CoM moved"), err


def test_analyze_writes_figures(free_floating_bag, tmp_path):
    """``spacebot analyze BAG --out DIR`` writes the metrics and the PNG figures."""
    bag, metrics = free_floating_bag
    r = subprocess.run([SPACEBOT, "analyze", str(bag), "--out", str(tmp_path)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("fig4_contact_force.png", "fig7_residuals.png", "fig9_com.png",
                 "fig10_attitude_error.png", "fig11_joints.png"):
        p = tmp_path / name
        assert p.stat().st_size > 10_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = json.loads((tmp_path / "metrics.json").read_text())
    np.testing.assert_allclose(m["com_displacement_m"], metrics["com_displacement_m"], atol=1e-15)
    assert json.loads(r.stdout) == m                    # stdout: the metrics JSON alone
    text = (tmp_path / "summary.txt").read_text()
    assert text in r.stderr and text.startswith("detected: False; isolated link: None (true: None)")
    assert f"CoM moved {np.linalg.norm(metrics['com_displacement_m']):.3g} m;" in text


def test_summary_states_the_metrics():
    """analyze's text summary says what the metrics say, with the comparison run's
    episodes when given (the golden collision bag against itself: the same numbers twice)."""
    from spacebot.bag.analyze import metrics_from_bag, summary
    m = metrics_from_bag(REPO / "test/data/golden_collision_handling")
    lines = summary(m, m)
    assert lines[0] == (f"detected: True after {m['detection_delay_s'] * 1e3:.0f} ms; isolated link: "
                        f"{m['isolated_link']} (true: {m['true_link']}); mode REACTION at {m['mode_switch_time_s']:.3f} s")
    ep = (f"{m['contact_episodes']} episode(s), peak {m['peak_contact_force_N']:.1f} N, "
          f"impulse {m['contact_impulse_Ns']:.3f} N s")
    assert lines[1] == "contact with reaction: " + ep and lines[2] == "contact without reaction: " + ep
    assert lines[-1].endswith(f"false alarms {m['false_alarms']}") and len(summary(m)) == len(lines) - 1


def test_figure_events_and_zoom_window():
    """The figures' event times and zoom window, on series whose answers are known: an
    onset at every off->on step (and at t[0] if on from the start), a dropped tick's
    flag held from the tick before, and the zoom from ZOOM_BEFORE_S before the earliest
    contact of all the runs given to ZOOM_AFTER_S after it (none without contact)."""
    from spacebot.bag import figures
    t = np.arange(6) * 0.5
    np.testing.assert_array_equal(figures.onsets(t, [1, 0, 1, 1, 0, 1]), [0.0, 1.0, 2.5])
    np.testing.assert_array_equal(figures._held([None, True, None, False, None, True], False),
                                  [False, True, True, False, False, True])
    a = {"t": t, "contact": np.array([0, 0, 0, 1, 1, 0], bool)}
    b = {"t": t, "contact": np.array([0, 0, 1, 1, 1, 1], bool)}
    none = {"t": t, "contact": np.zeros(6, bool)}
    assert figures.zoom_window(a) == pytest.approx((1.5 - figures.ZOOM_BEFORE_S, 1.5 + figures.ZOOM_AFTER_S))
    assert figures.zoom_window(a, b, none) == pytest.approx((1.0 - figures.ZOOM_BEFORE_S, 1.0 + figures.ZOOM_AFTER_S))
    assert figures.zoom_window(none) is None


def test_summary_reports_the_nodes_health(tmp_path):
    """The summary's health lines from a launch bag's /diagnostics (each node's last
    message): a realtime run's deadline misses, dropped and late ticks and faults; in
    lock-step the late ticks are not reported (nothing has a deadline there); a sim bag
    (no /diagnostics) has none."""
    from rosbags.typesys import Stores, get_typestore

    from spacebot.bag.analyze import health_from_bag, health_lines
    from spacebot.bag.writer import BagWriter
    ts = get_typestore(Stores.ROS2_JAZZY)
    Arr, St, KV = (ts.types[f"diagnostic_msgs/msg/{n}"] for n in ("DiagnosticArray", "DiagnosticStatus", "KeyValue"))
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]

    def diag(sec, name, **values):
        st = St(level=0, name=name, message="ok", hardware_id="spacebot",
                values=[KV(key=k.replace("__", "."), value=str(v)) for k, v in values.items()])
        return bytes(ts.serialize_cdr(Arr(header=Header(stamp=Time(sec=sec, nanosec=0), frame_id=""), status=[st]),
                                      "diagnostic_msgs/msg/DiagnosticArray"))
    w = BagWriter(tmp_path / "bag")
    w.write_raw("/diagnostics", 1, diag(1, "plant", tick=200, deadline_misses=3, safe_ticks=0))
    w.write_raw("/diagnostics", 2, diag(12, "plant", tick=2400, deadline_misses=150, safe_ticks=2))
    w.write_raw("/diagnostics", 3, diag(12, "mode_switcher", ticks_done=2395, late_ticks=16, dropped_ticks=6,
                                        rejected__dropped_tick=6))
    w.write_raw("/diagnostics", 4, diag(12, "controller", late_ticks=0, dropped_ticks=0, rejected__late_input=27))
    w.close()
    health = health_from_bag(tmp_path / "bag")
    assert health["plant"] == {"tick": "2400", "deadline_misses": "150", "safe_ticks": "2"}     # (the last one)
    assert health_lines(health) == [
        "deadline misses: 150 of 2400 ticks, 2 of them on the safe command (the loop was open on those ticks: "
        "the metrics are not the controller's alone)",
        "dropped ticks: mode_switcher 6", "late ticks: mode_switcher 16",
        "faults (rejected inputs, late inputs; /diagnostics rejected.*): controller late_input 27"]
    lockstep = {"plant": {"tick": "2400", "deadline_misses": "0"}, "velocity_filter": {"late_ticks": "820"}}
    assert health_lines(lockstep) == ["node health (2 nodes' /diagnostics): no deadline misses, dropped or late "
                                      "ticks, or faults"]
    golden = REPO / "test/data/golden_collision_handling"
    assert list(read_messages(golden, ["/diagnostics"])) == []      # (an absent topic: nothing, not every topic)
    assert health_from_bag(golden) is None and health_lines(None) == []


def _png_size(path) -> tuple[int, int]:
    """(width, height) [px] from a PNG's IHDR chunk."""
    import struct
    head = Path(path).read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_collision_figures_zoom_on_the_contact(tmp_path):
    """On the golden collision-handling bag (reaction: a contact of ~70 ms in 12 s) Figs.
    4, 6 and 7 get the zoom column (11 in wide at 110 dpi), the run's events are the ones
    its metrics give (alarm and REACTION at 2.995 s, the first contact at 2.980 s), and
    the isolator's first estimates on a wrong link are the ones marked; a contact-free
    bag's figures keep one column."""
    from spacebot.bag import figures
    bag = REPO / "test/data/golden_collision_handling"
    d = figures._series(bag)
    np.testing.assert_allclose(figures.onsets(d["t"], d["alarm"]), [2.995], atol=1e-9)
    np.testing.assert_allclose(figures.onsets(d["t"], d["reaction"]), [2.995], atol=1e-9)
    assert figures.zoom_window(d) == pytest.approx((2.98 - figures.ZOOM_BEFORE_S, 2.98 + figures.ZOOM_AFTER_S))
    wrong = (d["link_est"] != "") & (d["link_true"] != "") & (d["link_est"] != d["link_true"])
    assert 0 < wrong.sum() <= 5 and d["t"][wrong].max() < 3.02     # only the first estimates
    files = {p.name: p for p in figures.write_figures(bag, tmp_path / "c", compare_bag=bag)}
    for name in ("fig4_contact_force.png", "fig6_reaction_comparison.png", "fig7_residuals.png"):
        assert _png_size(files[name])[0] == 11 * 110, name
    free = {p.name: p for p in figures.write_figures(REPO / "test/data/golden_contact_free", tmp_path / "f")}
    assert _png_size(free["fig4_contact_force.png"])[0] < 11 * 110 * 0.7


def test_launcher_recovers_the_bag_of_a_dead_recorder(tmp_path):
    """When the recorder dies (a crash at stop once left a bag without metadata), the
    launcher rebuilds the bag in place from its closed chunks: every message written
    before the last chunk close is there, and the unfinished file is kept beside it."""
    import shutil

    from rosbags.typesys import Stores, get_typestore

    from spacebot.bag.writer import BagWriter
    from spacebot.runner.launch import _recover_bag
    ts = get_typestore(Stores.ROS2_JAZZY)
    Clock, Time = ts.types["rosgraph_msgs/msg/Clock"], ts.types["builtin_interfaces/msg/Time"]
    w = BagWriter(tmp_path / "live")
    for k in range(50):
        raw = ts.serialize_cdr(Clock(clock=Time(sec=0, nanosec=k * 5_000_000)), "rosgraph_msgs/msg/Clock")
        w.write_raw("/clock", k * 5_000_000, bytes(raw))
    w.close_chunk()
    w.write_raw("/clock", 50 * 5_000_000, bytes(raw))     # in the open chunk: lost
    (tmp_path / "bag").mkdir()
    for f in (tmp_path / "live").glob("*.mcap"):          # the file as a crash leaves it
        shutil.copy(f, tmp_path / "bag" / f.name)
    assert not (tmp_path / "bag" / "metadata.yaml").exists()
    _recover_bag(tmp_path / "bag")
    assert (tmp_path / "bag" / "metadata.yaml").exists() and (tmp_path / "bag_unfinished").is_dir()
    ticks = [round(t / 5e6) for _, t, _ in read_messages(tmp_path / "bag", ["/clock"])]
    assert ticks == list(range(50))
    w.close()


def test_metrics_hold_the_alarm_over_dropped_samples(tmp_path):
    """A bag whose residual, contact and escape streams miss samples (a --realtime node
    that fell behind) gives the metrics of the complete bag: a missing sample holds the
    last one. Counting it as "alarm off" turned one alarm into many false ones (11
    instead of 1 in a realtime run)."""
    from rosbags.highlevel import AnyReader

    from spacebot.bag.analyze import metrics_from_bag
    from spacebot.bag.typestore import typestore
    from spacebot.bag.writer import BagWriter
    golden = REPO / "test/data/golden_observer_validation"
    full = metrics_from_bag(golden)
    assert full["detected"] and full["false_alarms"] == 0
    dropped = {"/observer/residual", "/isolator/contact", "/control/escape"}
    n_dropped = 0
    with AnyReader([golden], default_typestore=typestore()) as reader, \
            BagWriter(tmp_path / "gappy", {"spacebot.scenario": "observer_validation.yaml",
                                           "spacebot.seed": "1"}) as w:
        for conn, t_ns, raw in reader.messages():
            tick = round(t_ns / 5e6)
            if conn.topic in dropped and t_ns > 1.5e9 and tick % 3 == 0:
                n_dropped += 1
                continue
            w.add_topic(conn.topic, conn.msgtype)
            w.write_raw(conn.topic, t_ns, raw)
    assert n_dropped > 300
    gappy = metrics_from_bag(tmp_path / "gappy")
    for key in ("detected", "detection_delay_s", "false_alarms", "isolated_link", "contact_episodes"):
        assert gappy[key] == full[key], key
    assert gappy["isolation_error_max_m"] == pytest.approx(full["isolation_error_max_m"], rel=0.05)


def test_settled_window_metrics_on_a_synthetic_trace():
    """Analytic values: a 1 s contact from t = 1 s whose force fades linearly from 10 N to
    0, an estimate 0.5 N off along x and 2 mm off the point, the alarm 10 ms after the
    contact starts. The settled window runs from detection + 0.25 s to the contact's end;
    the absolute force error is 0.5 N there, while the contract's relative error grows
    without bound as the force fades; a contact shorter than 0.25 s after detection
    leaves the window empty (length 0, window metrics null)."""
    from spacebot.bag.metrics import Trace, compute_metrics

    def trace(contact_s):
        tr = Trace()
        dt = 0.005
        for k in range(int(3.0 / dt)):
            t = (k + 1) * dt
            on = 1.0 < t <= 1.0 + contact_s + 1e-9
            f = np.array([10.0 * (1.0 + contact_s - t) / contact_s + 1e-3, 0.0, 0.0])
            p = np.array([0.1, 0.2, 0.3])
            alarm = on and t >= 1.0 + 0.01 - 1e-9
            est = ("link5", p + [0.002, 0.0, 0.0], f + [0.5, 0.0, 0.0]) if alarm else None
            tr.add(t, np.zeros(3), [0, 0, 0, 1], [0, 0, 0, 1], ("link5", p, f) if on else None, alarm, est,
                   est_point_true_kin=p + [0.002, 0.0, 0.0] if alarm else None)
        return compute_metrics(tr, "synthetic", 0, 3.0)

    m = trace(1.0)
    assert m["detection_delay_s"] == pytest.approx(0.01, abs=1e-9)
    assert m["settled_window_s"] == pytest.approx(1.0 - 0.01 - 0.25, abs=0.006)
    assert m["isolation_error_max_m"] == pytest.approx(0.002, rel=1e-9)
    assert m["force_error_rms_N"] == pytest.approx(0.5, rel=1e-9)
    assert m["force_error_rel_rms"] > 10.0          # 0.5 N over a force that reaches ~0
    short = trace(0.2)
    assert short["detected"] and short["settled_window_s"] == 0.0
    assert short["force_error_rms_N"] is None and short["isolation_error_max_m"] is None


def test_isolated_link_is_the_most_frequent_and_ties_go_to_the_latest():
    """isolated_link (interfaces.md section 5): the link estimated most often over the
    contact; a tie goes to the link estimated last, whatever the process's string-hash
    salt (a set's order decided it before: one sweep contact flipped between runs)."""
    import os
    import subprocess
    import sys

    from spacebot.bag.metrics import most_frequent

    assert most_frequent(["link3", "link4", "link4", "link2"]) == "link4"
    assert most_frequent(["link3", "link2", "link4", "link2", "link4"]) == "link4"
    assert most_frequent(["link4", "link2", "link4", "link2"]) == "link2"
    # counts like the sweep contact's (link2 96, link4 96, link3 6), link4 estimated last here
    code = ("from spacebot.bag.metrics import most_frequent; "
            "print(most_frequent(['link3'] * 6 + ['link2'] * 96 + ['link4'] * 96))")
    seen = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": str(seed)}).stdout.strip()
            for seed in range(6)}
    assert seen == {"link4"}


def test_sim_metrics_equal_the_metrics_analyze_reads_from_its_bag(tmp_path):
    """``sim --metrics`` (from the in-process trace) and ``analyze`` of the bag the same run
    recorded give the same section-5 metrics (wall-clock figures aside): one definition,
    e.g. the attitude error against the controller's desired attitude (its initial
    attitude estimate), not the true initial attitude."""
    from spacebot.bag.analyze import metrics_from_bag
    from spacebot.config import Config
    from spacebot.runner.sim import Simulation, load_run_scenario
    cfg = Config(REPO / "config")
    sc = load_run_scenario(cfg, REPO / "config/scenarios/contact_free_hold.yaml")
    m_sim = Simulation(cfg, sc, duration=1.0, record=tmp_path / "bag").run().metrics
    m_bag = metrics_from_bag(tmp_path / "bag", cfg)
    skip = {"wall_time_s", "real_time_factor"}
    assert m_sim["max_attitude_error_rad"] > 0.0
    assert {k: v for k, v in m_sim.items() if k not in skip} == {k: v for k, v in m_bag.items() if k not in skip}


def _same(a, b) -> bool:
    """a and b equal bit for bit, field by field (dataclasses, arrays, containers)."""
    import dataclasses
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return np.array_equal(a, b, equal_nan=a.dtype.kind == "f" and b.dtype.kind == "f")   # (no estimate: NaN)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b or (a != a and b != b)          # (NaN == NaN)


@pytest.mark.parametrize("delay", [0, 1])
def test_sim_tick_side_by_side_equals_stages_one_after_the_other(delay):
    """`spacebot sim`'s tick (Pipeline.begin, then the plant stepping on its own thread
    while Pipeline.finish runs the detection branch and the next tick's sensor noise is
    drawn; with an actuation delay D = 1 the plant steps on t_{k-1}'s command while every
    stage runs) against the stages called one after the other in the graph's order
    (observer, isolator, mode switcher, controller, allocator, then the plant), the noise
    drawn at sampling: every stage output and the plant's truth bit for bit at every tick
    of 3.6 s of collision handling, with the contact, the alarm and the switch to the
    reaction in them."""
    from spacebot.config import Config
    from spacebot.runner.pipeline import TickOutputs
    from spacebot.runner.sim import Simulation
    from spacebot.scenario import load_scenario
    cfg = Config(REPO / "config").with_overrides([("time.actuation_delay_ticks", delay)])
    sc = load_scenario(REPO / "config/scenarios/collision_handling.yaml")
    serial, side_by_side = Simulation(cfg, sc, duration=3.6), Simulation(cfg, sc, duration=3.6)
    serial.plant_in_background = False
    pipe = serial.pipeline

    def one_after_the_other(k, tr):      # (Pipeline.finish then adds the observer's view of the command)
        t_ns = pipe.time.tick_time_ns(k)
        imu, js, vs, slow, ae, ve, omega = pipe.estimate(k, tr)
        wrist = pipe.sensors.wrist(tr)
        res = pipe.observer.step(t_ns, omega, ae.quat_tb, ve.v_b, js, vs, wrist)
        est = pipe.isolator.step(res, ae.quat_tb, ve.p_bt, js.q, vs.gamma)
        mode = pipe.modes.step(t_ns, res.alarm_active, res.detection_time_ns, est, res.tau_ext_star,
                               ae.quat_tb, ve.p_bt, js.q, vs.gamma).snapshot()
        pipe._escapes.append(mode)
        ctl = pipe.controller.step(t_ns, ae.quat_tb, omega, ve.v_b, ve.p_bt, js, vs, pipe._escapes.popleft())
        cmd = pipe.allocator.step(k, ctl, omega, vs)
        return TickOutputs(t_ns, imu, js, vs, slow, ae, ve, omega, wrist, res, est, mode, ctl, cmd)
    pipe.begin = one_after_the_other
    ticks = ([], [])
    for sim, rows in zip((serial, side_by_side), ticks):
        sim.on_tick = lambda tr, out, rows=rows: rows.append((tr, out))
    m0 = serial.run().metrics
    result = side_by_side.run()
    m1 = result.metrics
    assert m1["detected"] and m1["mode_switch_time_s"] is not None     # (the contact and the reaction)
    assert len(ticks[0]) == len(ticks[1]) == 721
    r = side_by_side.robot
    estimates = 0
    for k, (a, b) in enumerate(zip(*ticks)):
        assert _same(a[0], b[0]), f"tick {k}: the plant's truth differs"
        assert _same(a[1], b[1]), f"tick {k}: a stage's output differs"
        tr, est = b
        if est.contact.valid:    # the estimate placed with the true kinematics of t_k, not the plant's next
            q = r.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma)
            p = r.link_placements(q)[est.contact.link].act(est.contact.point_link)
            # (q rebuilt from the truth's parts: equal to the plant's to rounding; a tick
            # later the point is ~1e-5-1e-4 m away)
            assert np.allclose(result.trace.est_point_true_kin[k], p, rtol=0.0, atol=1e-12)
            estimates += 1
    assert estimates > 50
    wall = ("wall_time_s", "real_time_factor")
    assert {k: v for k, v in m0.items() if k not in wall} == {k: v for k, v in m1.items() if k not in wall}


def test_sim_stopped_by_an_error_leaves_no_steps_running():
    """A run stopped by an error while the plant steps on its own thread (here the
    on_tick callback's, at tick 10) ends that tick first: no steps left running, the
    plant at t_11, its tick's bookkeeping done, and the error raised as it was."""
    from spacebot.config import Config
    from spacebot.runner.sim import Simulation
    from spacebot.scenario import load_scenario
    sim = Simulation(Config(REPO / "config"), load_scenario(REPO / "config/scenarios/free_floating.yaml"),
                     duration=0.5)

    def stop(tr, out):
        if tr.t_ns == 10 * sim.time.tick_ns:
            assert sim.plant._native.running          # (the step to t_11 is under way)
            raise KeyboardInterrupt
    sim.on_tick = stop
    with pytest.raises(KeyboardInterrupt):
        sim.run()
    assert not sim.plant._native.running and sim.plant._running is None
    assert sim.plant.t_ns == 11 * sim.time.tick_ns
