"""Bad configuration and scenario input stops with one line naming the file and key."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import yaml

from spacebot.config import Config, ConfigError
from spacebot.model.robot import load_robot
from spacebot.model.urdf_gen import generate_urdf
from spacebot.plant.plant import PlantParams
from spacebot.plant.thrusters import ThrusterParams
from spacebot.scenario import parse_scenario

from conftest import REPO


def _copy_config(tmp_path):
    d = tmp_path / "config"
    shutil.copytree(REPO / "config", d)
    return d


def _edit(path, fn):
    doc = yaml.safe_load(path.read_text())
    fn(doc["/**"]["ros__parameters"])
    path.write_text(yaml.safe_dump(doc))


def _one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_missing_key(tmp_path):
    d = _copy_config(tmp_path)
    _edit(d / "actuators.yaml", lambda p: p["actuators"]["thrusters"].pop("f_max"))
    with pytest.raises(ConfigError) as e:
        ThrusterParams.from_config(Config(d))
    msg = _one_line(e)
    assert "actuators.yaml" in msg and "actuators.thrusters.f_max" in msg and "missing" in msg


def test_wrong_length(tmp_path):
    d = _copy_config(tmp_path)
    _edit(d / "actuators.yaml",
          lambda p: p["actuators"]["thrusters"]["units"]["t01"].update(position_b=[1.0, 2.0]))
    with pytest.raises(ConfigError) as e:
        ThrusterParams.from_config(Config(d))
    assert "actuators.thrusters.units.t01.position_b" in _one_line(e)
    assert "expected 3 numbers, got 2" in str(e.value)


def test_nan(tmp_path):
    d = _copy_config(tmp_path)
    _edit(d / "sim.yaml", lambda p: p["plant"]["initial"].update(joint_positions=[float("nan")] * 7))
    with pytest.raises(ConfigError) as e:
        PlantParams.from_config(Config(d))
    assert "sim.yaml" in _one_line(e) and "plant.initial.joint_positions" in str(e.value)


def test_actuation_delay_out_of_range(tmp_path):
    """time.actuation_delay_ticks: negative, or not under one PWM period (the observer's
    commanded-thrust model keeps three periods), is one line naming sim.yaml and the key."""
    from spacebot.runner.stages import ObserverStage
    from spacebot.timing import TimeParams
    d = _copy_config(tmp_path)
    for bad, needle in ((-1, "must be 0 or more"), (10, "not under one thruster PWM period")):
        _edit(d / "sim.yaml", lambda p: p["time"].update(actuation_delay_ticks=bad))
        with pytest.raises(ConfigError) as e:
            cfg = Config(d)
            ObserverStage(cfg, load_robot(cfg), TimeParams.from_config(cfg))
        assert "sim.yaml" in _one_line(e) and "time.actuation_delay_ticks" in str(e.value) and needle in str(e.value)


def test_with_value_overrides_one_key_in_a_copy():
    """Config.with_value (sweeps over a parameter): the copy has the new value, the
    original keeps its own, and an unknown key is one line naming it."""
    from spacebot.timing import TimeParams
    cfg = Config(REPO / "config")
    d1 = cfg.with_value("time.actuation_delay_ticks", 1)
    assert TimeParams.from_config(d1).actuation_delay_ticks == 1
    assert TimeParams.from_config(cfg).actuation_delay_ticks == 0
    assert d1.section("control").vector("k_q") == pytest.approx(cfg.section("control").vector("k_q"))
    with pytest.raises(ConfigError) as e:
        cfg.with_value("time.actuation_delay", 1)
    assert "time.actuation_delay: no such key" in _one_line(e) and "sim.yaml" in str(e.value)
    with pytest.raises(ConfigError) as e:
        TimeParams.from_config(cfg.with_value("time.actuation_delay_ticks", -2))
    assert "overridden" in _one_line(e) and "must be 0 or more" in str(e.value)


def test_set_overrides_reach_the_files_and_the_metadata(tmp_path):
    """``--set KEY=VALUE``: the value read as YAML; ``materialize`` (what ``launch`` gives
    its nodes) writes each value into the file its key came from and copies the rest
    unchanged; a recorded ``sim`` run lists the overrides in its bag's metadata."""
    import json

    from spacebot.config import parse_override
    from spacebot.runner.sim import run_sim
    from spacebot.timing import TimeParams
    key, value = parse_override("control.nominal_d_q=[1, 2, 3, 4, 5, 6, 7.5]")
    assert key == "control.nominal_d_q" and value == [1, 2, 3, 4, 5, 6, 7.5]
    assert parse_override(" time.actuation_delay_ticks = 1") == ("time.actuation_delay_ticks", 1)
    for bad in ("foo", "=1", "time.actuation_delay_ticks=", "a.b=[1,"):
        with pytest.raises(ConfigError) as e:
            parse_override(bad)
        assert "--set" in _one_line(e)
    cfg = Config(REPO / "config").with_overrides([("time.actuation_delay_ticks", 1), (key, value),
                                                  ("time.alarm_rate", 5), ("control.k_q", np.full(7, 2.0))])
    out = cfg.materialize(tmp_path / "cfg")
    again = Config(out.dir)           # as a node reads it, from the files alone
    assert TimeParams.from_config(again).actuation_delay_ticks == 1
    assert again.section("time").int("alarm_rate") == 5        # (two overrides in one file)
    assert again.section("control").vector("k_q", 7) == pytest.approx(np.full(7, 2.0))   # (a numpy value)
    assert again.section("control").vector("nominal_d_q", 7) == pytest.approx(value)
    assert again.section("control").float("k_c") == Config(REPO / "config").section("control").float("k_c")
    for f in ("observer.yaml", "robot.urdf", "scenarios/collision_handling.yaml"):
        assert (out.dir / f).read_bytes() == (REPO / "config" / f).read_bytes()
    assert out.overrides == cfg.overrides
    # a Config from a node's parameters has no files to write into: refused, one line
    from_params = Config.from_params({"time": {"actuation_delay_ticks": 0}}, REPO / "config")
    with pytest.raises(ConfigError) as e:
        from_params.with_value("time.actuation_delay_ticks", 1).materialize(tmp_path / "p")
    assert "not read from a file" in _one_line(e) and not (tmp_path / "p").exists()
    run_sim(str(REPO / "config/scenarios/free_floating.yaml"), duration=0.05, record=tmp_path / "bag",
            overrides=[("time.actuation_delay_ticks", 1)])
    custom = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["custom_data"]
    assert json.loads(custom["spacebot.config_overrides"]) == [["time.actuation_delay_ticks", 1]]


def test_non_positive_mass():
    desc = yaml.safe_load((REPO / "config" / "robot_description.yaml").read_text())
    desc["links"][4]["mass"] = 0.0
    with pytest.raises(ConfigError) as e:
        generate_urdf(desc, "robot_description.yaml")
    assert "links[4].mass" in _one_line(e) and "positive" in str(e.value)


def test_unphysical_inertia_rejected():
    """Table 1's link 2 (0.026, 0.026, 0.053) breaks the triangle inequality."""
    desc = yaml.safe_load((REPO / "config" / "robot_description.yaml").read_text())
    desc["links"][1]["inertia"] = [0.026, 0.026, 0.053]
    with pytest.raises(ConfigError) as e:
        generate_urdf(desc, "robot_description.yaml")
    assert "triangle inequality" in _one_line(e)


def test_missing_urdf(tmp_path):
    d = _copy_config(tmp_path)
    (d / "robot.urdf").unlink()
    with pytest.raises(ConfigError) as e:
        load_robot(Config(d))
    assert "robot.urdf" in _one_line(e)


@pytest.mark.parametrize("doc, key", [
    ({"duration": 1.0, "bogus": 1}, "bogus"),
    ({"duration": -1.0}, "duration"),
    ({"duration": 1.0, "initial": {"joint_positions": [0.0] * 6}}, "initial.joint_positions"),
    ({"duration": 1.0, "contacts": [{"type": "applied_force", "link": "link9", "point": [0, 0, 0],
                                     "force": [1, 0, 0], "start": 0, "duration": 1}]}, "contacts[0].link"),
    ({"duration": 1.0, "contacts": [{"type": "obstacle", "shape": "sphere", "center": [0, 0, 0],
                                     "radius": 0.1, "stiffness": 1e3, "damping": 1.0, "color": 1}]},
     "contacts[0].color"),
    ({"duration": 1.0, "contacts": [{"type": "obstacle", "shape": "box", "center": [0, 0, 0], "size": [0.1] * 3,
                                     "stiffness": 1e3, "damping": 1.0, "mass": 2.0}]}, "contacts[0].mass"),
    ({"duration": 1.0, "contacts": [{"type": "obstacle", "shape": "sphere", "center": [0, 0, 0], "radius": 0.1,
                                     "stiffness": 1e3, "damping": 1.0, "mass": -2.0}]}, "contacts[0].mass"),
    ({"duration": 1.0, "contacts": [{"type": "obstacle", "shape": "sphere", "center": [0, 0, 0], "radius": 0.1,
                                     "stiffness": 1e3, "damping": 1.0, "velocity": [0.1, float("nan"), 0]}]},
     "contacts[0].velocity"),
    ({"duration": 1.0, "controller": "magic"}, "controller"),
])
def test_scenario_errors(doc, key):
    links = ("base_link",) + tuple(f"link{i}" for i in range(1, 8))
    with pytest.raises(ConfigError) as e:
        parse_scenario(doc, "s.yaml", link_names=links)
    assert _one_line(e).startswith(f"s.yaml: {key}:")


def test_period_mean_f_rows_need_a_short_episode_period(tmp_path):
    """f_ext_t_rows: period_mean keeps one PWM-period mean per kept episode sample, so a
    kept sample spanning more than a PWM period would lose some: refused, naming the key."""
    from spacebot.observer.isolation import IsolatorParams
    d = _copy_config(tmp_path)
    _edit(d / "observer.yaml", lambda p: p["isolator"].update(f_ext_t_rows="period_mean", episode_period=0.06))
    with pytest.raises(ConfigError) as e:
        IsolatorParams.from_config(Config(d), 7)
    assert "isolator.episode_period" in _one_line(e) and "pwm_period" in str(e.value)
    _edit(d / "observer.yaml", lambda p: p["isolator"].update(f_ext_t_rows="mean", episode_period=0.025))
    with pytest.raises(ConfigError) as e:
        IsolatorParams.from_config(Config(d), 7)
    assert "isolator.f_ext_t_rows" in _one_line(e) and "period_mean" in str(e.value)
    _edit(d / "observer.yaml", lambda p: p["isolator"].update(f_ext_t_rows="period_mean", f_ext_t_bias_window=[0.1, 0.6]))
    with pytest.raises(ConfigError) as e:
        IsolatorParams.from_config(Config(d), 7)
    assert "isolator.f_ext_t_bias_window" in _one_line(e) and "start > end" in str(e.value)
