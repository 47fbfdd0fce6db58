"""Node names of the suite -> their main() (``spacebot node NAME``)."""
from __future__ import annotations

import importlib
import sys

NODES = {
    "plant": "spacebot.nodes.plant_node",
}


def run_node(name: str, ros_args: list[str]) -> int:
    if name not in NODES:
        print(f"spacebot node: error: unknown node {name!r} (nodes: {', '.join(NODES)})",
              file=sys.stderr)
        return 2
    mod = importlib.import_module(NODES[name])
    argv = [f"spacebot-{name}"] + list(ros_args)
    try:
        mod.main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0
