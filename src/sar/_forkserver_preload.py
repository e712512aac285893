"""The preload of the local backend's forkserver (:mod:`sar.experiments.runner`): imported by that process
only, once, before it forks any phase worker. Importing this module changes the importing process (it
blocks signals), so nothing else imports it.

- SIGINT and SIGTERM are ignored (for every thread: numpy's OpenBLAS thread, started by ``import sar``,
  would otherwise take them) and blocked in the thread that forks, as multiprocessing's resource tracker
  does (bpo-33613). Ctrl-C or a SIGTERM to the whole process group (``timeout``, systemd, Slurm preemption)
  must reach the workers, which checkpoint, and not the forkserver, whose death would read as every running
  worker failing. A worker inherits both; one of these signals sent to it before it is ready stays pending
  (Linux queues a blocked signal even when ignored) until :func:`sar.experiments.runner._worker` restores
  the handlers and unblocks it. The forkserver ends by itself once its submitter and workers are gone.
- ``''`` leaves ``sys.path``: Python 3.11's forkserver imports from the directory it started in, so a
  user's ``inspect.py`` there would shadow the standard library in every worker.
- :data:`sar.experiments.runner.HEAVY` is imported: what every phase imports before its first step, ~7 s
  on the 2-core machines (docs/performance.md). Importing runs no torch operation, so no torch thread pool
  crosses the fork; a module that fails to import here is left for the worker to import, and to report.
"""

from __future__ import annotations

import importlib
import signal
import sys

for _sig in (signal.SIGINT, signal.SIGTERM):
    signal.signal(_sig, signal.SIG_IGN)
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
if sys.path and sys.path[0] == "":
    del sys.path[0]
try:
    from sar.experiments.runner import HEAVY
except Exception:  # the workers import it again and report what is wrong
    HEAVY = ()
for _name in HEAVY:
    try:
        importlib.import_module(_name)
    except Exception:  # the worker imports it again and reports what is wrong
        continue
sys.stdout.flush()  # nothing buffered here is printed again by every worker
sys.stderr.flush()
