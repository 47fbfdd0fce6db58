"""Node names of the suite -> their main() (``spacebot node NAME``), and several nodes in
one process (``spacebot node NAME NAME ..``, ``spacebot launch --compose``)."""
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


# the nodes that may share a process (``launch --compose``): all but the recorder (it
# sleeps between polls, poll_period, and must not lose data). A plant sharing its
# process runs its --realtime wall-clock timer between its neighbours' ticks.
COMPOSABLE = tuple(n for n in NODES if n != "recorder")


def node_class(name: str):
    """The SpacebotNode subclass of node ``name`` (the one its module's main() runs)."""
    from .common import SpacebotNode
    mod = importlib.import_module(NODES[name])
    found = [c for c in vars(mod).values() if isinstance(c, type) and issubclass(c, SpacebotNode)
             and c is not SpacebotNode and c.__module__ == mod.__name__]
    if len(found) != 1:
        raise LookupError(f"{NODES[name]} defines {len(found)} node classes, expected one")
    return found[0]


def check_group(names: list[str]) -> str | None:
    """Why ``names`` cannot run in one process (None: they can)."""
    unknown = [n for n in names if n not in NODES]
    if unknown:
        return f"unknown node {unknown[0]!r} (nodes: {', '.join(NODES)})"
    if len(set(names)) != len(names):
        return f"a node named twice: {' '.join(names)}"
    alone = [n for n in names if n not in COMPOSABLE]
    if len(names) > 1 and alone:
        return f"{alone[0]} runs in a process of its own (composable: {', '.join(COMPOSABLE)})"
    return None


def run_node(names, ros_args: list[str]) -> int:
    """Run node ``names`` (a name, or a list of names for one process) with ``ros_args``."""
    names = [names] if isinstance(names, str) else list(names)
    why = check_group(names)
    if why:
        print(f"spacebot node: error: {why}", file=sys.stderr)
        return 2
    argv = [f"spacebot-{'+'.join(names)}"] + list(ros_args)
    try:
        if len(names) == 1:
            importlib.import_module(NODES[names[0]]).main(argv)
        else:
            from .common import run
            return run([node_class(n) for n in names], argv, names=names)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0
