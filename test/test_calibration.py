"""Threshold calibration (issue 4): the documented rule, the alarm logic it is checked
with, the detectable-force formula against the residual the observer really produces,
and the command on a recorded contact-free bag."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from spacebot.observer import calibration as cal
from spacebot.observer.isolation import Isolator, IsolatorParams, link_geometries

from conftest import REPO

SPACEBOT = str(Path(sys.executable).parent / "spacebot")


def test_rule_and_alarm_count():
    rng = np.random.default_rng(0)
    a = rng.normal(scale=[0.01, 0.1], size=(5000, 2))
    b = rng.normal(scale=[0.01, 0.1], size=(5000, 2))
    thr, sigma, mx = cal.thresholds_from([a, b], cal.CalibrationRule(margin=1.5, n_sigma=6.0))
    np.testing.assert_allclose(mx, np.abs(np.r_[a, b]).max(axis=0))
    np.testing.assert_allclose(thr, np.maximum(1.5 * mx, 6.0 * sigma))
    # alarm onsets with a clear hold of 3 samples: [on on off off off on] -> 2 onsets,
    # [on off on] -> 1 (no chattering)
    r = np.array([[1.0], [1.0], [0.0], [0.0], [0.0], [1.0]])
    assert cal.alarm_onsets(r, np.array([0.5]), 3) == 2
    assert cal.alarm_onsets(np.array([[1.0], [0.0], [1.0]]), np.array([0.5]), 3) == 1
    # each half calibrated on the other: Gaussian data, 1.5 x max -> no alarm on 5000 samples
    assert cal.leave_one_out([a, b], cal.CalibrationRule(), 100) == [0, 0]


def test_surface_samples_on_the_surface(robot):
    rng = np.random.default_rng(1)
    for link, geo in link_geometries(robot).items():
        for p, n in cal.surface_samples(geo, 50, rng):
            d = p - geo.center
            if geo.kind == "cylinder":
                on_side = abs(np.hypot(d[0], d[1]) - geo.radius) < 1e-12 and abs(d[2]) <= geo.length / 2 + 1e-12
                on_cap = abs(abs(d[2]) - geo.length / 2) < 1e-12 and np.hypot(d[0], d[1]) <= geo.radius + 1e-12
                assert on_side or on_cap, link
            else:
                assert np.isclose(np.abs(d / geo.half).max(), 1.0), link
            assert np.isclose(np.linalg.norm(n), 1.0) and n @ (geo.center - p) > 0      # inward


def test_min_detectable_force_reaches_the_threshold(robot):
    """The force of that magnitude along u makes the steady residual touch a threshold
    exactly; force_map equals the residual map the isolator uses (eq. 24)."""
    iso = Isolator(robot, IsolatorParams.unweighted(robot.n_arm))
    q = robot.configuration(np.zeros(3), np.r_[0, 0, 0, 1.0], np.array([0, 0.6, 0, -1.2, 0, 0.6, 0]),
                            np.zeros(4))
    A = iso.force_map(q, "link5", np.array([0.0, 0.04, 0.095]))
    thr = np.r_[np.full(3, 0.5), np.full(7, 0.3)]
    u = np.array([-4.0, -10.0, -6.0]) / np.linalg.norm([-4.0, -10.0, -6.0])
    f = cal.min_detectable_force(A, u, thr)
    assert np.isclose((np.abs(A @ (f * u)) / thr).max(), 1.0)


def test_calibrate_command_on_a_contact_free_bag(tmp_path):
    bag = tmp_path / "bag"
    r = subprocess.run([SPACEBOT, "sim", "--scenario", str(REPO / "config/scenarios/contact_free_hold.yaml"),
                        "--duration", "3", "--record", str(bag), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "thr.yaml"
    r = subprocess.run([SPACEBOT, "calibrate", str(bag), "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    import json
    rep = json.loads(r.stdout)
    doc = yaml.safe_load(out.read_text())["/**"]["ros__parameters"]
    assert doc["observer"]["thresholds"] == pytest.approx(rep["thresholds"])
    assert len(doc["isolator"]["residual_sigma"]) == 10
    thr, mx = np.array(rep["thresholds"]), np.array(rep["max_abs"])
    assert np.all(thr >= 1.5 * mx - 1e-15) and np.all(thr > 0)
    f = rep["min_detectable_force_link5_N"]
    assert 0 < f["inward_normal_best"] <= f["inward_normal_median"] <= f["inward_normal_worst"]


def test_calibrate_refuses_a_bag_with_contact(tmp_path):
    bag = tmp_path / "bag"
    r = subprocess.run([SPACEBOT, "sim", "--scenario", str(REPO / "config/scenarios/observer_validation.yaml"),
                        "--duration", "2", "--record", str(bag), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([SPACEBOT, "calibrate", str(bag), "--out", str(tmp_path / "x.yaml")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "not contact-free" in r.stderr and len(r.stderr.strip().splitlines()) == 1
