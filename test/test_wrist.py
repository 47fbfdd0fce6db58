"""Optional wrist force/torque sensor (issue 4, paper section VII): a planned contact at
the end effector, measured by the wrist F/T sensor and subtracted inside the observer's
integrals, leaves the residuals quiet, while an unexpected contact on link5 during it is
still detected and isolated. Without the subtraction the planned contact raises the alarm."""
from __future__ import annotations

import shutil

import numpy as np
import yaml

from spacebot.config import Config
from spacebot.runner.sim import Simulation
from spacebot.scenario import parse_scenario

from conftest import REPO

PLANNED = {"type": "applied_force", "link": "link7", "point": [0.0, 0.0, 0.02], "force": [3.0, -4.0, 2.0],
           "frame": "world", "start": 1.0, "duration": 2.5}
UNEXPECTED = {"type": "applied_force", "link": "link5", "point": [0.022239840, 0.033247404, 0.095],
              "force": [-4.0, -10.0, -6.0], "frame": "world", "start": 2.0, "duration": 1.0}


def _config(tmp_path, use: bool) -> Config:
    d = tmp_path / ("use" if use else "ignore")
    shutil.copytree(REPO / "config", d)
    for f, sec, key in (("sensors.yaml", "sensors", "wrist_ft"), ("observer.yaml", "observer", None)):
        doc = yaml.safe_load((d / f).read_text())
        p = doc["/**"]["ros__parameters"][sec]
        if key:
            p[key]["enabled"] = True
        else:
            p["use_wrist_wrench"] = use
        (d / f).write_text(yaml.safe_dump(doc))
    return Config(d)


def _run(cfg, contacts):
    links = ("base_link",) + tuple(f"link{i}" for i in range(1, 8))
    sc = parse_scenario({"name": "wrist", "duration": 3.2, "seed": 4, "noise": True, "controller": "hold",
                         "contacts": contacts}, "wrist", link_names=links)
    sim = Simulation(cfg, sc)
    sim.keep_outputs = True
    sim.run()
    thr = sim.pipeline.observer.core.p.thresholds
    t = np.array([tr.t_ns * 1e-9 for tr, _ in sim.outputs])
    ratio = np.array([np.max(np.abs(np.r_[o.residual.m_ext_c, o.residual.tau_ext_star]) / thr)
                      for _, o in sim.outputs])
    return sim, t, ratio


def test_planned_wrist_contact_is_subtracted(tmp_path):
    sim, t, ratio = _run(_config(tmp_path, use=True), [PLANNED, UNEXPECTED])
    planned_only = (t >= 1.0) & (t < 2.0)
    assert ratio[planned_only].max() < 0.5                 # quiet while only the planned push acts
    outs = [o for (tr, o), tt in zip(sim.outputs, t) if 2.25 <= tt < 3.0]
    assert all(o.residual.alarm_active for o in outs)       # the unexpected one is seen
    assert all(o.contact.valid and o.contact.link == "link5" for o in outs)
    # isolated point against the true one, on the robot (true kinematics)
    errs = []
    for (tr, o), tt in zip(sim.outputs, t):
        if 2.25 <= tt < 3.0:
            X = sim.robot.link_placements(sim.robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))["link5"]
            errs.append(np.linalg.norm(X.act(o.contact.point_link) - X.act(np.array(UNEXPECTED["point"]))))
    assert max(errs) < 0.01


def test_without_subtraction_the_planned_contact_alarms(tmp_path):
    _, t, ratio = _run(_config(tmp_path, use=False), [PLANNED])
    assert ratio[(t >= 1.1) & (t < 2.0)].max() > 1.0
