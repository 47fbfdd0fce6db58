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
    run and a run with reaction share the noise until the alarm; the sweep does not rule
    out another point reaching the sphere first, this draw has none)."""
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
    assert with_reaction["contact_impulse_Ns"] < 0.5 * without["contact_impulse_Ns"]
    assert not with_reaction["in_contact_at_end"]


def test_policy_summary_is_the_rows_statistics():
    rows = [{"detected": True, "contact_impulse_Ns": x, "peak_contact_force_N": 2 * x, "contact_episodes": e,
             "in_contact_at_end": h, "escape_angle_deg": a, "isolated_link": "link5", "touched_link": t,
             "false_alarms": 0}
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
    text = rs.policy_table([{"escape_settle_time_s": None, **s}, {"escape_settle_time_s": 0.02, **s}])
    assert "no reaction" in text and "20 ms" in text


def test_sweep_refuses_a_negative_latch():
    with pytest.raises(ValueError, match="escape latches"):
        rs.reaction_sweep(1, latches=[0.02, -0.01])
