"""Scenario files (``config/scenarios/*.yaml``, interfaces.md section 4), validated.

Unknown keys are errors; every error is one line naming the file and the key.
Keys beyond the contract (documented in the README):

``excitation``: extra sinusoidal commands added after the controller, to exercise the
plant and the observer with arm and VSCMG motion::

    excitation:
      frequency: 0.4                  # [Hz]
      joint_torque: [0.5, ...]        # amplitude per arm joint [N m]
      gimbal_rate: [0.05, ...]        # amplitude per VSCMG [rad/s]
      wheel_accel: [2.0, ...]         # amplitude per VSCMG [rad/s^2]

``sensor_dropouts``: a slow sensor (camera or star_tracker) delivers nothing for a while
(its noise process keeps evolving); the filters must coast and recover::

    sensor_dropouts:
      - {sensor: camera, start: 6.0, duration: 4.0}   # [s]

``velocity`` and ``mass`` of an obstacle: a moving one, and a free-flying sphere::

    contacts:
      - type: obstacle
        shape: sphere
        center: [0.9, 0.35, 0.8]      # in T at t = 0 [m]
        velocity: [0.0, -0.05, 0.0]   # in T [m/s]; default 0 (fixed)
        mass: 2.0                     # [kg]; absent or null: keeps its velocity
        radius: 0.05
        stiffness: 2000.0
        damping: 20.0
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .config import ConfigError, Section

CONTROLLERS = ("none", "hold", "nominal", "nominal_with_reaction")
_TOP_KEYS = ["name", "duration", "seed", "noise", "actuator_nonidealities", "controller",
             "initial", "nominal_task", "contacts", "excitation", "sensor_dropouts"]
DROPOUT_SENSORS = ("camera", "star_tracker")
_INITIAL_KEYS = ["joint_positions", "attitude", "joint_velocities", "base_angular_velocity",
                 "base_linear_velocity", "base_position", "gimbal_angles"]


@dataclass(frozen=True)
class SensorDropout:
    """A slow sensor delivers nothing in [start, start + duration) (its noise still evolves)."""

    sensor: str             # camera | star_tracker
    start: float            # [s]
    duration: float         # [s]

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class AppliedForce:
    """A force at a point fixed in a link, for a time (frame 'world' = T, or 'link')."""

    link: str
    point: np.ndarray       # in the link frame [m]
    force: np.ndarray       # [N], in T (frame world) or in the link frame
    frame: str
    start: float            # [s]
    duration: float         # [s]

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class Obstacle:
    """A body in T; frictionless spring-damper normal force on penetration.

    ``velocity`` (beyond the contract's fixed obstacle) moves it: without ``mass`` it
    translates at that velocity whatever touches it (a body far heavier than the robot,
    e.g. a client spacecraft's appendage), its centre at ``center + velocity t``; with
    ``mass`` it is a free-flying sphere (debris, a released tool) that the contact force
    pushes back, so the robot and it exchange momentum (plant/contacts.py)."""

    shape: str              # sphere | box
    center: np.ndarray      # in T at t = 0 [m]
    radius: float           # sphere [m]
    size: np.ndarray        # box edge lengths [m]
    stiffness: float        # [N/m]
    damping: float          # [N s/m]
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))   # in T at t = 0 [m/s]
    mass: float | None = None   # [kg]; None: it keeps its velocity (infinitely heavy)

    @property
    def moves(self) -> bool:
        return self.mass is not None or bool(np.any(self.velocity != 0.0))


@dataclass(frozen=True)
class NominalTask:
    type: str
    axis: np.ndarray
    distance: float
    max_speed: float
    start: float
    accel_time: float


@dataclass(frozen=True)
class Excitation:
    frequency: float
    joint_torque: np.ndarray
    gimbal_rate: np.ndarray
    wheel_accel: np.ndarray


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    seed: int
    noise: bool
    actuator_nonidealities: bool
    controller: str
    initial: dict = field(default_factory=dict)
    nominal_task: NominalTask | None = None
    applied_forces: tuple[AppliedForce, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    excitation: Excitation | None = None
    sensor_dropouts: tuple[SensorDropout, ...] = ()
    source: str = ""

    def run_duration(self, duration: float | None = None) -> float:
        """Simulated seconds of a run: ``duration`` (a --duration option) or the file's;
        a one-line ConfigError unless positive and finite."""
        d = self.duration if duration is None else float(duration)
        if not (math.isfinite(d) and d > 0):
            raise ConfigError(f"--duration: expected a positive number, got {d}")
        return d

    @property
    def contact_start(self) -> float | None:
        starts = [c.start for c in self.applied_forces]
        return min(starts) if starts else None


def load_scenario(path: str | Path, n_arm: int = 7, n_vscmg: int = 4,
                  link_names: tuple[str, ...] | None = None) -> Scenario:
    """Read and validate a scenario file."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: scenario file not found")
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {str(exc).splitlines()[0]}") from None
    return parse_scenario(doc, str(p), n_arm, n_vscmg, link_names)


def parse_scenario(doc, source: str, n_arm: int = 7, n_vscmg: int = 4,
                   link_names: tuple[str, ...] | None = None) -> Scenario:
    s = Section(doc if doc is not None else {}, source)
    s.check_keys(_TOP_KEYS)
    initial = {}
    if s.has("initial"):
        ini = s.section("initial")
        ini.check_keys(_INITIAL_KEYS)
        lengths = {"joint_positions": n_arm, "attitude": 4, "joint_velocities": n_arm,
                   "base_angular_velocity": 3, "base_linear_velocity": 3, "base_position": 3,
                   "gimbal_angles": n_vscmg}
        for k in ini.keys():
            initial[k] = ini.vector(k, lengths[k])
        if "attitude" in initial and np.linalg.norm(initial["attitude"]) < 1e-9:
            raise ini.error("attitude", "quaternion of zero norm")
    task = None
    if s.has("nominal_task"):
        t = s.section("nominal_task")
        t.check_keys(["type", "axis", "distance", "max_speed", "start", "accel_time"])
        axis = t.vector("axis", 3)
        if np.linalg.norm(axis) < 1e-9:
            raise t.error("axis", "zero vector")
        task = NominalTask(type=t.str("type", choices=["ee_trapezoid"]),
                           axis=axis / np.linalg.norm(axis), distance=t.float("distance"),
                           max_speed=t.float("max_speed", positive=True),
                           start=t.float("start", nonneg=True),
                           accel_time=t.float("accel_time", 1.0, positive=True))
    forces, obstacles = [], []
    contacts = s.raw("contacts", [])
    if contacts is None:
        contacts = []
    if not isinstance(contacts, list):
        raise s.error("contacts", "expected a list")
    for i, raw in enumerate(contacts):
        c = Section(raw, source, f"contacts[{i}]")
        kind = c.str("type", choices=["applied_force", "obstacle"])
        if kind == "applied_force":
            c.check_keys(["type", "link", "point", "force", "frame", "start", "duration"])
            link = c.str("link")
            if link_names is not None and link not in link_names:
                raise c.error("link", f"unknown link {link!r} (links: {', '.join(link_names)})")
            forces.append(AppliedForce(link=link, point=c.vector("point", 3),
                                       force=c.vector("force", 3),
                                       frame=c.str("frame", "world", choices=["world", "link"]),
                                       start=c.float("start", nonneg=True),
                                       duration=c.float("duration", positive=True)))
        else:
            c.check_keys(["type", "shape", "center", "radius", "size", "stiffness", "damping", "velocity",
                          "mass"])
            shape = c.str("shape", choices=["sphere", "box"])
            mass = c.float("mass", positive=True) if c.raw("mass", None) is not None else None   # (null: none)
            if mass is not None and shape != "sphere":
                # (a frictionless normal force passes through a sphere's centre, never a
                # box's in general: a free box would need its rotation too)
                raise c.error("mass", "a free-flying obstacle must be a sphere")
            obstacles.append(Obstacle(
                shape=shape, center=c.vector("center", 3),
                radius=c.float("radius", positive=True) if shape == "sphere" else 0.0,
                size=c.vector("size", 3, positive=True) if shape == "box" else np.zeros(3),
                stiffness=c.float("stiffness", positive=True),
                damping=c.float("damping", nonneg=True),
                velocity=c.vector("velocity", 3, np.zeros(3)), mass=mass))
    exc = None
    if s.has("excitation"):
        e = s.section("excitation")
        e.check_keys(["frequency", "joint_torque", "gimbal_rate", "wheel_accel"])
        exc = Excitation(frequency=e.float("frequency", positive=True),
                         joint_torque=e.vector("joint_torque", n_arm, np.zeros(n_arm)),
                         gimbal_rate=e.vector("gimbal_rate", n_vscmg, np.zeros(n_vscmg)),
                         wheel_accel=e.vector("wheel_accel", n_vscmg, np.zeros(n_vscmg)))
    dropouts = []
    raw_dropouts = s.raw("sensor_dropouts", []) or []
    if not isinstance(raw_dropouts, list):
        raise s.error("sensor_dropouts", "expected a list")
    for i, d in enumerate(raw_dropouts):
        c = Section(d, source, f"sensor_dropouts[{i}]")
        c.check_keys(["sensor", "start", "duration"])
        dropouts.append(SensorDropout(c.str("sensor", choices=list(DROPOUT_SENSORS)),
                                      c.float("start", nonneg=True), c.float("duration", positive=True)))
    return Scenario(name=s.str("name", Path(source).stem), duration=s.float("duration", positive=True),
                    seed=s.int("seed", 0), noise=s.bool("noise", True),
                    actuator_nonidealities=s.bool("actuator_nonidealities", True),
                    controller=s.str("controller", "hold", choices=list(CONTROLLERS)),
                    initial=initial, nominal_task=task, applied_forces=tuple(forces),
                    obstacles=tuple(obstacles), excitation=exc,
                    sensor_dropouts=tuple(dropouts), source=source)
