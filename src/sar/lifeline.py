"""Worker processes that end with the process that started them, even when it dies by kill -9.

A sweep's phase workers (:mod:`sar.experiments.runner`) and an evaluation's episode workers
(:mod:`sar.evalpool`) would otherwise outlive a dead parent: a phase worker's parent is the forkserver, and
an idle pool worker blocks forever on its task queue (measured: both stay, asleep, holding an env and a
policy each). Linux's PR_SET_PDEATHSIG covers a direct parent; the standard library has no equivalent.
"""

from __future__ import annotations

import os
import select
import signal
import threading
import time

PR_SET_PDEATHSIG = 1


def die_with(parent: int | None, signum: int = signal.SIGTERM) -> None:
    """Send ``signum`` to this process when ``parent`` (a pid) ends. This process' own parent is covered by
    PR_SET_PDEATHSIG; another process (a forked worker's submitter, whose parent is the forkserver, which
    lives as long as any of its workers) by a thread waiting on its pidfd (Linux 5.3+; elsewhere it looks
    once a second). ``None``: this process' parent only."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signum)
    except (OSError, AttributeError):
        pass
    if parent is None or parent == os.getppid():
        return
    try:
        pidfd: int | None = os.pidfd_open(parent)
    except ProcessLookupError:  # it died before this process got here
        os.kill(os.getpid(), signum)
        return
    except (OSError, AttributeError):
        pidfd = None

    def watch() -> None:
        if pidfd is not None:
            poller = select.poll()
            poller.register(pidfd, select.POLLIN)
            poller.poll()  # readable once the process has ended
        else:
            while alive(parent):
                time.sleep(1.0)
        os.kill(os.getpid(), signum)

    threading.Thread(target=watch, name="sar-watch-parent", daemon=True).start()


def alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
