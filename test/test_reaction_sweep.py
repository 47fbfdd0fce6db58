"""The reaction sweep (runner/reaction_sweep.py): its obstacle contacts are hit where they
were drawn, a reaction on one of them shortens the contact, and its summary is the rows'."""
from __future__ import annotations

import numpy as np
import pytest

from spacebot.config import Config
from spacebot.model.robot import load_robot
from spacebot.observer.isolation import link_geometries
from spacebot.runner import reaction_sweep as rs


def test_obstacle_is_drawn_touching_a_surface_point_that_faces_the_motion():
    """The sphere touches the drawn point (its centre one radius out along the outward
    normal, which lies in the lateral surface's plane for a cylinder link), and in the
    runs the first contact is on that link, within a few ticks of t_hit (the reference
    run and a run with reaction share the noise until the alarm; a draw whose sphere
    another link reaches first is redrawn: next test)."""
    cfg = Config()
    d = rs._draw((None, 0, 3))
    geo = link_geometries(load_robot(cfg))[d["link"]]
    p = np.asarray(d["point"]) - geo.center
    if geo.kind == "cylinder":          # on the lateral surface, caps excluded
        assert np.hypot(p[0], p[1]) == pytest.approx(geo.radius, abs=1e-9) and abs(p[2]) <= geo.length / 2 + 1e-9
    assert d["point_speed_mps"] >= rs.MIN_POINT_SPEED_MPS
    assert rs.HIT_TIME_RANGE_S[0] <= d["t_hit_s"] <= rs.HIT_TIME_RANGE_S[1]
    with_reaction = rs._run((None, d, 0.1))
    without = rs._run((None, d, None))
    for r in (with_reaction, without):
        assert r["touched_link"] == d["link"]
        # the point touches the sphere at t_hit: the contact shows from the next tick
        assert d["t_hit_s"] - 0.02 <= r["contact_start_s"] <= d["t_hit_s"] + 0.006
        assert r["detected"]
    # without reaction the nominal task keeps pushing; the reaction escapes along a
    # force estimate within 90 deg of the true one and ends the contact early
    assert without["escape_angle_deg"] is None and with_reaction["escape_angle_deg"] < 90.0
    # the inward normal at the isolated point: a direction into the robot, as the force
    assert without["normal_angle_deg"] is None and with_reaction["normal_angle_deg"] < 90.0
    assert with_reaction["contact_impulse_Ns"] < 0.5 * without["contact_impulse_Ns"]
    assert not with_reaction["in_contact_at_end"]
    # the latch: escape_settle_time after detection at the earliest (its tick counted
    # from the contact's first), against the true force of that tick, with the
    # isolator's own direction uncertainty there
    det = with_reaction["contact_start_s"] + with_reaction["detection_delay_s"]
    assert with_reaction["latch_s"] >= det + 0.1 - 0.0051
    assert with_reaction["escape_angle_at_latch_deg"] < 90.0 and with_reaction["escape_angle_sigma_deg"] > 0.0


def test_force_angle_sigma_is_the_largest_spread_across_the_force():
    """The escape direction's 1-sigma [rad] from a force and its covariance: the largest
    standard deviation across the force over its norm (along it does not count); inf
    for a zero force, NaN for an unknown covariance."""
    cov = np.diag([9.0, 4.0, 0.25])
    assert rs.force_angle_sigma(np.r_[10.0, 0, 0], cov) == pytest.approx(0.2)
    assert rs.force_angle_sigma(np.r_[0, 0, 5.0], cov) == pytest.approx(0.6)
    R = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]      # frame-free
    assert rs.force_angle_sigma(R @ np.r_[10.0, 0, 0], R @ cov @ R.T) == pytest.approx(0.2)
    assert rs.force_angle_sigma(np.zeros(3), cov) == float("inf")
    assert np.isnan(rs.force_angle_sigma(np.r_[1.0, 0, 0], np.full((3, 3), np.nan)))


def test_policy_summary_is_the_rows_statistics():
    rows = [{"detected": True, "contact_impulse_Ns": x, "peak_contact_force_N": 2 * x, "contact_episodes": e,
             "in_contact_at_end": h, "escape_angle_deg": a, "normal_angle_deg": None if a is None else a / 2,
             "isolated_link": "link5", "touched_link": t, "false_alarms": 0}
            for x, e, h, a, t in [(0.1, 1, False, 10.0, "link5"), (0.3, 2, False, 100.0, "link4"),
                                  (5.0, 1, True, 50.0, "link5"), (0.2, 1, False, None, "link5")]]
    s = rs.policy_summary(rows)
    assert s["runs"] == 4 and s["detected"] == 4 and s["right_link"] == 3
    assert s["contact_impulse_Ns"]["median"] == pytest.approx(0.25)
    assert s["contact_impulse_Ns"]["max"] == 5.0 and s["contact_impulse_Ns"]["mean"] == pytest.approx(5.6 / 4)
    assert s["peak_contact_force_N"]["max"] == 10.0
    assert s["recontacts"] == 1 and s["in_contact_at_end"] == 1
    assert s["escape_over_45_deg"] == 2 and s["escape_over_90_deg"] == 1
    assert s["escape_angle_deg"]["median"] == pytest.approx(50.0)
    assert s["normal_angle_deg"]["median"] == pytest.approx(25.0) and s["normal_angle_deg"]["max"] == 50.0
    text = rs.policy_table([{"escape_settle_time_s": None, **s}, {"escape_settle_time_s": 0.02, **s}])
    assert "no reaction" in text and "20 ms" in text


def test_sweep_refuses_a_negative_latch():
    with pytest.raises(ValueError, match="escape latches"):
        rs.reaction_sweep(1, latches=[0.02, -0.01])


@pytest.mark.parametrize("kind", ["drifting", "free"])
def test_moving_obstacle_is_drawn_to_touch_the_point_at_t_hit(kind):
    """A drifting or free sphere's path (module docstring): at t_hit its centre is one
    radius out along the drawn point's outward normal (in the initial pose, where the
    robot at rest stays), it approaches within 45 deg of the inward normal at 2-6 cm/s, a
    free one weighs 2-20 kg; in the run without reaction the contact starts on that link
    within 20 ms of t_hit and is detected."""
    from spacebot.runner.sweeps import initial_placements
    draws = rs.random_moving_contacts(3, 0, kind)
    assert [d["i"] for d in draws] == [0, 1, 2]
    robot, X = initial_placements(Config())
    geoms = link_geometries(robot)
    for d in draws:
        ob = d["obstacle"]
        c_hit = np.asarray(ob["center"]) + d["t_hit_s"] * np.asarray(ob["velocity"])
        geo = geoms[d["link"]]
        p_l = np.asarray(d["point"])
        # the outward normal at the point (lateral surface of a cylinder, a face of a box)
        rel = p_l - geo.center
        n_l = (np.r_[rel[0], rel[1], 0.0] / np.hypot(rel[0], rel[1]) if geo.kind == "cylinder"
               else np.sign(rel) * (np.abs(np.abs(rel) - geo.half) < 1e-9))
        n_out = X[d["link"]].rotation @ n_l
        assert np.linalg.norm(n_out) == pytest.approx(1.0)
        np.testing.assert_allclose(c_hit, X[d["link"]].act(p_l) + rs.OBSTACLE["radius"] * n_out, atol=1e-12)
        v = np.asarray(ob["velocity"])
        assert rs.MOVING_SPEED_RANGE_MPS[0] <= np.linalg.norm(v) <= rs.MOVING_SPEED_RANGE_MPS[1]
        assert -v @ n_out >= np.cos(np.radians(rs.MAX_TILT_DEG)) * np.linalg.norm(v) - 1e-12
        assert ("mass" in ob) == (kind == "free")
        if kind == "free":
            assert rs.FREE_MASS_RANGE_KG[0] <= ob["mass"] <= rs.FREE_MASS_RANGE_KG[1]
    d = draws[0]
    r = rs._run((None, d, None))
    assert r["touched_link"] == d["link"] and r["detected"]
    # (the robot "at rest" moves under the sensor noise and the attitude control by a
    # fraction of a millimetre: 20 ms at the slowest 2 cm/s is 0.4 mm)
    assert d["t_hit_s"] - 0.02 <= r["contact_start_s"] <= d["t_hit_s"] + 0.02


def test_a_path_that_reaches_another_link_first_is_redrawn():
    """``reached_first`` on paths of known outcome, at the initial pose (coal distances):
    a sphere that comes along link1's outward normal at mid-height, from 0.1 m out,
    touches link1 first and nothing else within 1 mm; the same sphere coming to the
    same point from inside the base (the path the moving-obstacle draws could take to
    link1 before session 32) is reached first. And the fixed sweep's contact 24 of seed
    0, which link4 reached from the first tick while it was drawn on link3 (session 30),
    is now redrawn, and its run touches the drawn link at t_hit."""
    from spacebot.runner.sweeps import initial_configuration
    cfg = Config()
    robot, q0 = initial_configuration(cfg)
    X = robot.link_placements(q0)
    geo = link_geometries(robot)["link1"]
    p_l, n_l = geo.center + np.array([geo.radius, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    p, n_out = X["link1"].act(p_l), X["link1"].rotation @ n_l
    c_hit, k_hit, tick = p + rs.OBSTACLE["radius"] * n_out, 100, 0.005
    from_out = {**rs.OBSTACLE, "center": (c_hit + 0.1 * n_out).tolist(),
                "velocity": (-0.1 * n_out / (k_hit * tick)).tolist()}
    assert not rs.reached_first(cfg, robot, from_out, "link1", k_hit, lambda k: q0)
    # (named for 2 ticks later, the sphere is 1 mm into link1 a tick before: a contact
    # before t_hit)
    assert rs.reached_first(cfg, robot, from_out, "link1", k_hit + 2, lambda k: q0)
    base = X["base_link"].translation
    from_base = {**rs.OBSTACLE, "center": base.tolist(), "velocity": ((c_hit - base) / (k_hit * tick)).tolist()}
    assert rs.reached_first(cfg, robot, from_base, "link1", k_hit, lambda k: q0)
    d = rs._draw((None, 24, 0))
    assert d["rejected"] >= 1
    r = rs._run((None, d, None))
    assert r["touched_link"] == d["link"]
    assert d["t_hit_s"] - 0.02 <= r["contact_start_s"] <= d["t_hit_s"] + 0.006
