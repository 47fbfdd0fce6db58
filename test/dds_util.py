"""Helpers for tests that use a real ROS 2 graph (scripts/test.sh sets a unique
ROS_DOMAIN_ID per run and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"


def dds_env() -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
    return env


def node_cmd(name: str, params: dict) -> list[str]:
    """The node's command line as the launcher builds it (its params files, config_dir),
    plus ``params``."""
    from spacebot.config import Config
    from spacebot.runner.launch import param_args
    cmd = [str(Path(sys.executable).parent / "spacebot"), "node", name, "--ros-args",
           *param_args(Config(CONFIG))]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={v}"]
    return cmd


def start_node(name: str, params: dict, log_path: Path) -> subprocess.Popen:
    log = open(log_path, "w")
    return subprocess.Popen(node_cmd(name, params), stdout=log, stderr=subprocess.STDOUT,
                            env=dds_env())


def zombie_shm() -> set[str]:
    """The Fast DDS shared memory in /dev/shm whose owner is gone: participant segments
    (``fastrtps_<16 hex>``) and ports (``fastrtps_port<N>``) whose lock file (``_el``, a
    port's ``_sl`` too) can be locked, which a live owner's would not be. Written apart
    from ``spacebot.runner.shm`` (which runs Fast DDS's own cleaner) as the tests' oracle."""
    import fcntl
    import re
    out = set()
    for f in Path("/dev/shm").glob("fastrtps_*"):
        if not re.fullmatch(r"fastrtps_([0-9a-f]{16}|port\d+)_(el|sl)", f.name):
            continue
        try:
            with open(f, "ab") as fd:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue                     # locked: in use (or gone meanwhile)
        out.add(f.name[:-3])
    return out
