"""Child processes that die with their parent (pool workers, benchmark children)."""
from __future__ import annotations

import ctypes
import os
import signal
import sys

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux ``PR_SET_PDEATHSIG``).

    The request holds across ``exec``, so it also serves as a ``preexec_fn``. A
    parent that died before the call (the child was reparented) ends the child
    at once.

    Parameters
    ----------
    parent_pid : int
        The parent's pid, read in the parent before the fork.
    """
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - libc without prctl
            pass
    if os.getppid() != parent_pid:
        os._exit(1)
