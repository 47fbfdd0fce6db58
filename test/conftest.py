"""Shared fixtures: the repository config and models built once per session."""
from __future__ import annotations

import os
from pathlib import Path

# DDS isolation for every test process and the nodes it starts: a unique domain per run
# (scripts/test.sh picks one; plain `pytest` gets one from the pid) and localhost only.
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
import pytest

from spacebot.config import Config
from spacebot.model.robot import load_robot

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def cfg() -> Config:
    return Config(REPO / "config")


@pytest.fixture(scope="session")
def robot(cfg):
    """Full model: base + arm + VSCMG gimbal and wheel bodies."""
    return load_robot(cfg)


@pytest.fixture(scope="session")
def robot_locked(cfg):
    """Rigid base + arm with the VSCMG rotors welded to the base."""
    return load_robot(cfg, lock_vscmg=True)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
