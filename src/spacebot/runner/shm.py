"""Fast DDS shared-memory files that killed processes leave in ``/dev/shm``.

Every DDS participant of a node maps a segment (``/dev/shm/fastrtps_<16 hex>``, 0.55 MB
with the default profile) and listens on ports (``fastrtps_port<N>``, 52 kB, plus a
semaphore), and holds a lock on each one's lock file (``_el``, a port's ``_sl`` too)
while it lives. A process that exits cleanly removes them; one killed with SIGKILL (the
launcher's last resort, a test's dead node, a user's ``kill -9``) or crashed leaves its
ports behind, and its segment too unless a peer that was reading it closes it (in a
launch, a killed node's peers removed its segment; a killed node with no reader left it,
as a lone recorder does). Nothing else removes them: 42 segments and 28 ports (24 MB)
had piled up on this machine in a day of test runs. In a Docker container, whose
``/dev/shm`` is 64 MB by default, that ends with Fast DDS unable to create a segment (it
then falls back to UDP, and says so on every start).

Fast DDS ships the cleaner (``fastdds shm clean``: a segment or port whose lock file is
not locked by a live process is a zombie and is removed); :func:`clean_zombies` runs it
with this interpreter. Its one limit: a participant of another program that is being
created in the same microseconds (its lock file made but not yet locked) would lose its
segment, so the launcher runs it only after one of its own processes was killed or
crashed, when none of its own is starting. Port files without a lock file (456 here,
24 MB, over the many domains of the test runs) are not zombies to the tool and stay:
the next participant to listen on that port reuses the file (a node that exits cleanly
removes the port files it created and the lock files of those it reused; measured).
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

# (the tool's place in the wheels' prefix: <venv>/tools/fastdds/fastdds.py)
TOOL = Path(sys.prefix) / "tools" / "fastdds" / "fastdds.py"


def clean_zombies(timeout_s: float = 30.0) -> dict:
    """Remove the zombie Fast DDS segments and ports (``fastdds shm clean``).

    Returns ``{"segments": n, "ports": n}`` (zombies removed), or ``{"error": "..."}``
    (one line) when the tool is missing or fails: a cleaner that cannot run must not
    fail the run that called it.
    """
    if not TOOL.exists():
        return {"error": f"the Fast DDS tool is not installed ({TOOL})"}
    try:
        out = subprocess.run([sys.executable, str(TOOL), "shm", "clean"], capture_output=True,
                             text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return {"error": f"fastdds shm clean: {exc}"}
    found = {k: re.search(rf"(\d+) zombie {k} cleaned", out.stdout) for k in ("segments", "ports")}
    if out.returncode != 0 or not all(found.values()):
        last = (out.stderr.strip() or out.stdout.strip() or "no output").splitlines()[-1]
        return {"error": f"fastdds shm clean: exit {out.returncode}: {last}"}
    return {k: int(m.group(1)) for k, m in found.items()}
