"""Fast DDS XML profiles of the suite's processes: the launcher's per-node profiles
(runner/launch.py: dds_profile) and a node started by hand under a real-time policy
(nodes/common.py: run_main).

The participant's asynchronous sender thread ("dds.asyn.N.0": Fast DDS's builtin flow
controllers, which send discovery data, reliable repairs and a latched topic's history
to late joiners; rmw_fastrtps publishes the nodes' own samples synchronously, in the
publishing thread) must run in the normal class (policy 0, nice 0), not at its
process's SCHED_FIFO priority. Fast DDS 2.14's sender thread can spin (the busy loop of
eProsima/Fast-DDS#5272 and ros2/rmw_fastrtps#666): in the normal class that costs idle
CPU, at FIFO it starves every thread of its priority on its core. In session 36 a
`bench launch` realtime fifo run hung for 20 minutes so: the launcher's and the
velocity filter's sender threads at FIFO 55 each held a core at 100 %, the launcher's
log readers (55) never ran, and the plant (60) blocked writing its full stderr pipe;
the run went on when the nodes were killed by hand.
"""
from __future__ import annotations

import atexit
import os
import tempfile

PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="spacebot_{name}" is_default_profile="true">
    <rtps>{rtps}</rtps>
  </participant>
</profiles>
"""
SENDER_THREAD_NORMAL = ("\n      <builtin_controllers_sender_thread><scheduling_policy>0</scheduling_policy>"
                        "<priority>0</priority></builtin_controllers_sender_thread>\n    ")
PROFILE_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def profile_xml(name: str, participant_id: int | None = None, sender_thread_normal: bool = False) -> str:
    """A default participant profile: a fixed participant id (None: Fast DDS picks one)
    and, with ``sender_thread_normal``, the sender thread in the normal class."""
    rtps = "" if participant_id is None else f"<participantID>{int(participant_id)}</participantID>"
    return PROFILE.format(name=name, rtps=rtps + (SENDER_THREAD_NORMAL if sender_thread_normal else ""))


def realtime_policy(pid: int = 0) -> bool:
    """Whether the process runs under SCHED_FIFO or SCHED_RR (e.g. started with chrt)."""
    return os.sched_getscheduler(pid) in (os.SCHED_FIFO, os.SCHED_RR)


def sender_thread_profile_for_realtime(name: str, environ=None) -> tuple[str, bool] | None:
    """For a process under a real-time policy (a node started by hand with ``chrt``):
    unless a profile is set already (the launcher's, which has the setting under
    --sched fifo, or the user's own), write one with the sender thread in the normal
    class to a temporary file (removed at exit) and point ``environ`` (default
    os.environ) at it, before rclpy creates the participant. Returns (a line for the
    node's log, whether it is a warning: a given profile without the setting, left as
    it is), or None (the normal policy, or a given profile with the setting: nothing to
    say)."""
    env = os.environ if environ is None else environ
    if not realtime_policy():
        return None
    given = next((env[k] for k in PROFILE_ENV if env.get(k)), None)
    if given is not None:
        try:
            with open(given) as f:
                has = "builtin_controllers_sender_thread" in f.read()
        except OSError:
            has = False
        return None if has else (
            f"real-time policy with the Fast DDS profile {given}, which leaves the DDS sender thread at the "
            "process's priority (it can spin and starve a core: README, Known issues)", True)
    fd, path = tempfile.mkstemp(prefix=f"spacebot_dds_{name}_", suffix=".xml")
    with os.fdopen(fd, "w") as f:
        f.write(profile_xml(name, sender_thread_normal=True))
    atexit.register(_remove, path)
    for k in PROFILE_ENV:
        env[k] = path
    return f"real-time policy: the DDS sender thread runs in the normal class (profile {path})", False


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass
