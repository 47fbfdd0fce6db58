"""Shared fixtures: the repository config and models built once per session."""
from __future__ import annotations

from pathlib import Path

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
