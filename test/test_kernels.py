"""The numba kernels of the cores: one compiled type per kernel, the one the warm-up
compiles at construction, whatever the nodes feed them (a decoded message's arrays are
read-only, another type for numba: without the wrappers' copies the first tick of a
node would compile the kernel again, a stall of seconds in a --realtime run)."""
from __future__ import annotations

import json
import subprocess
import sys

from conftest import REPO

_PROBE = r'''
import json
import numpy as np
from pathlib import Path
from spacebot.config import Config
from spacebot.model.robot import load_robot
from spacebot.actuation.allocation import AllocationParams, ThrusterAllocator, VscmgSteering
from spacebot.actuation import bvls_kernel as bk
from spacebot.plant.thrusters import ThrusterParams
from spacebot.estimation.attitude import AttitudeFilter, AttitudeFilterParams
from spacebot.estimation.velocity import VelocityFilter, VelocityFilterParams
from spacebot.plant.plant import ActuatorCommand, make_plant
from spacebot.scenario import parse_scenario
from spacebot.sensors.models import SensorParams
from spacebot.timing import TimeParams
from spacebot.model.vscmg import VscmgParams
from spacebot.actuation import steering_kernel as sk
from spacebot.estimation import filter_kernel as fk
from spacebot.model import centroidal_kernel as ck
from spacebot.model import jit_util as ju
from spacebot.runner.stages import base_position
from spacebot.plant import thruster_kernel as tk
from spacebot.control import law_kernel as lk
from spacebot.control.controller import Controller
from spacebot.control.law import ControlParams, RobotState
from spacebot.control.mode import HOLD, NOMINAL, REACTION, ModeState, ReactionLatch
from spacebot.observer import momentum_kernel as mk
from spacebot.observer.residuals import MomentumObserver, ObserverInput, ObserverParams
from spacebot.observer import episode_kernel as ek
from spacebot.observer.isolation import Isolator, IsolatorParams

def ro(a):                      # a decoded message's array: read-only
    b = np.array(a, dtype=float)
    b.setflags(write=False)
    return b

cfg = Config(Path(%r))
robot = load_robot(cfg)
st = VscmgSteering(VscmgParams.from_config(cfg), AllocationParams.from_config(cfg))
ta = ThrusterAllocator(ThrusterParams.from_config(cfg), AllocationParams.from_config(cfg))
sp, tp = SensorParams.from_config(cfg), TimeParams.from_config(cfg)
vf = VelocityFilter(VelocityFilterParams.from_sensors(sp, tp))
af = AttitudeFilter(AttitudeFilterParams.from_sensors(sp, tp))
plant = make_plant(cfg, parse_scenario({"duration": 1.0, "controller": "none", "noise": False}, "probe"))
sc = parse_scenario({"duration": 1.0, "controller": "hold", "noise": False}, "probe")
ctl = Controller(ControlParams.from_config(cfg, robot.n_arm), robot, sc, 0.005)
sc_nominal = parse_scenario({"duration": 1.0, "controller": "nominal", "noise": False, "nominal_task": {
    "type": "ee_trapezoid", "axis": [0, 1, 0], "distance": 0.3, "max_speed": 0.05, "start": 0.0}}, "probe")
ctl_nominal = Controller(ControlParams.from_config(cfg, robot.n_arm), robot, sc_nominal, 0.005)
latch = ReactionLatch(0.0, ro([0.1, 0.0, 0.0]), ro([0.1] * robot.n_arm), ro([1.0, 0.0, 0.0]), ro([0.1] * robot.n_arm))
obs = MomentumObserver(ObserverParams.from_config(cfg, robot.n_arm), robot)
iso = Isolator(robot, IsolatorParams.from_config(cfg, robot.n_arm))
episode = {n: f for n, f in vars(ek).items() if hasattr(f, "signatures")}
built = {n: len(f.signatures) for n, f in episode.items()}
for k in range(3):
    q_iso = robot.configuration(np.zeros(3), ro([0.0, 0.0, 0.0, 1.0]), ro([0.1] * robot.n_arm))
    iso.isolate(q_iso, ro([0.5, -0.2, 0.1]), ro(np.linspace(-1.0, 1.0, robot.n_arm)), (k + 1) * 5_000_000,
                ro([1.0, 0.5, 0.0]))
    obs.step(ObserverInput((k + 1) * 5_000_000, ro([0.0, 0.01, 0.0]), ro([0.0, 0.0, 0.0, 1.0]), ro([0.01, 0.0, 0.0]),
                           ro([0.1] * robot.n_arm), ro([0.0] * robot.n_arm), ro([0.2] * robot.n_arm), ro([0.0] * 4),
                           ro([0.0] * 4), ro([500.0] * 4), ro([0.0] * 3), ro([0.0] * 3)))
    s = RobotState(ro([0.1, 0.0, 0.0]), ro([0.0, 0.0, 0.0, 1.0]), ro([0.01, 0.0, 0.0]), ro([0.0, 0.01, 0.0]),
                   ro([0.1] * robot.n_arm), ro([0.0] * robot.n_arm), ro([0.0] * 4), ro([0.0] * 4), ro([500.0] * 4))
    ctl.step(k * 0.005, s, ModeState(HOLD if k == 0 else REACTION, 0.0, "probe", latch))
    ctl_nominal.step(k * 0.005, s, ModeState(NOMINAL, 0.0, "probe", None))
    st.command(ro([0.1, 0.2, 0.3]), ro([0.01, 0.0, 0.02]), ro([0.1, -0.2, 0.3, 0.0]), ro([500.0] * 4))
    ta.allocate(ro([1.0 + k, 0.5, -30.0 * k]))          # feasible, then beyond capacity
    t = (k + 1) * 5_000_000
    vf.update(t, ro([1.0, 0.5, 0.2]))
    vf.predict(t + 1, ro([0.01, 0.02, 0.0]), ro([0.0, 0.1, 0.0]))
    af.update(t, ro([0.0, 0.0, 0.0, 1.0]))
    af.predict(t + 1, ro([0.01, 0.02, 0.0]))
    q = robot.configuration(ro([0.1, 0.0, 0.0]), ro([0.0, 0.0, 0.0, 1.0]), ro([0.1] * robot.n_arm))
    robot.centroidal(ro(q))
    robot.com_terms(ro(q), robot.mass_matrix(q))
    base_position(ro([0.0, 0.0, 0.0, 1.0]), ro([1.0, 0.0, 0.0]))
    cmd = ActuatorCommand.zero(robot.n_arm, plant.k)
    cmd.thruster_on_time = ro(np.full(plant.thrusters.p.count, 0.02))
    plant.step_tick(cmd)
kernels = {"steering_command": sk.steering_command, "velocity_predict": fk.velocity_predict,
           "attitude_covariance_predict": fk.attitude_covariance_predict,
           "centroidal_terms": ck.centroidal_terms, "lag_advance": tk.lag_advance,
           "centroidal_from_crba": ck.centroidal_from_crba, "symmetric_from_upper": ck.symmetric_from_upper,
           "base_wrenches": tk.base_wrenches, "bank_active": tk.bank_active, "reaction_terms": lk.reaction_terms,
           "actuator_map": lk.actuator_map, "rate_limited": lk.rate_limited,
           "reaction_command": lk.reaction_command, "nominal_rates": lk.nominal_rates,
           "on_times_for_impulses": tk.on_times_for_impulses,
           "pulse_impulses": tk.pulse_impulses,
           "com_velocity": mk.com_velocity, "momentum_terms": mk.momentum_terms,
           "residual_update": mk.residual_update, "quat_normalized": ju.quat_normalized,
           "quat_product": ju.quat_product, "quat_to_rotation": ju.quat_to_rotation, "quat_error": ju.quat_error,
           "bvls": bk.bvls}
print(json.dumps({"new": {n: len(f.signatures) for n, f in kernels.items()},
                  "episode_built": built, "episode_fed": {n: len(f.signatures) for n, f in episode.items()}}))
'''


def test_kernels_compile_one_type_with_node_inputs():
    """In a fresh interpreter: the cores built (their warm-ups run), then fed read-only
    arrays as a node's decoded messages are (steering, filters, centroidal terms, plant
    with a thruster pulse, controller in hold, reaction and nominal, observer, isolator); every
    kernel still has the one compiled type of its warm-up (the isolator's episode
    kernels: no type beyond their warm-up's)."""
    out = subprocess.run([sys.executable, "-c", _PROBE % str(REPO / "config")], capture_output=True,
                         text=True, timeout=600, check=True).stdout
    out = json.loads(out.strip().splitlines()[-1])
    counts = out["new"]
    assert counts == {n: 1 for n in counts}, json.dumps(counts)
    # the isolator's episode kernels: no type beyond those their warm-up compiled
    assert out["episode_fed"] == out["episode_built"] and out["episode_built"], json.dumps(out)
