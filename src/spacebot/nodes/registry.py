"""Node names of the suite -> their main() (``spacebot node NAME``)."""
from __future__ import annotations

import importlib
import sys

NODES = {
    "plant": "spacebot.nodes.plant_node",
    "sensors": "spacebot.nodes.sensors_node",
    "attitude_filter": "spacebot.nodes.attitude_filter_node",
    "velocity_filter": "spacebot.nodes.velocity_filter_node",
    "observer": "spacebot.nodes.observer_node",
    "isolator": "spacebot.nodes.isolator_node",
    "mode_switcher": "spacebot.nodes.mode_switcher_node",
    "controller": "spacebot.nodes.controller_node",
    "allocator": "spacebot.nodes.allocator_node",
    "recorder": "spacebot.nodes.recorder_node",
}

# launch order: consumers first, the plant (which starts time) last
GRAPH = ["recorder", "allocator", "controller", "mode_switcher", "isolator", "observer",
         "velocity_filter", "attitude_filter", "sensors", "plant"]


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
