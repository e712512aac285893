"""Phases as Ray tasks on a cluster (Ray core, not Ray Tune: see docs/sweeps.md for why).

Each phase is one task in a fresh worker process (``max_calls=1``: a multi-hour training run leaves no
memory or GPU state behind for the next), asking for the CPUs / GPUs of its :class:`Resources`; Ray places
it on a node where they are free (and, softly, on one with its preferred custom resources). Tasks write
straight into the results folder, which must be one path that every node sees (a shared file system);
:func:`check_nodes` refuses to start otherwise. Ray's own task retries are off (``max_retries=0``): the
scheduler retries a phase whose worker died itself, so that it can say so and count the attempts
(:func:`sar.experiments.scheduler.schedule`).
"""

from __future__ import annotations

import hashlib
import os
import socket
import time
import uuid
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from sar.errors import SarError
from sar.experiments.phases import Phase
from sar.experiments.scheduler import Ended, Ending, is_busy, read_attempts, run_attempt
from sar.sweep.spec import Resources, prefer_text

PROBE_TIMEOUT_S = 180.0


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise SarError("--backend ray needs Ray: pip install -e '.[ray]' (on every node)") from None
    return ray


def source_digest() -> str:
    """A hash of the installed ``sar`` package's source: every node must run the same code."""
    import sar

    digest = hashlib.sha256()
    root = Path(sar.__file__).parent
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _task(phase: Phase, attempt: int, threads: int, log_path: str) -> str:
    import ray

    node = ray.util.get_node_ip_address()  # recorded in attempts.jsonl: which node ran each attempt
    return run_attempt(phase, attempt, threads=threads, log_path=log_path, node=node).value


def _probe(marker: str) -> tuple[str, bool, str]:
    return socket.gethostname(), Path(marker).is_file(), source_digest()


def connect(address: str | None) -> Any:
    """``ray.init`` an existing cluster (``ADDR`` as ``ray start`` printed it, or ``auto``), or ``local``: a
    throwaway Ray instance on this machine that ends with the sweep; None: Ray's own choice (``RAY_ADDRESS``
    if set, else a cluster started here, else a throwaway one)."""
    # Ray's memory monitor retries the tasks it kills on its own; the scheduler counts retries instead
    os.environ.setdefault("RAY_task_oom_retries", "0")
    ray = _import_ray()
    if address not in (None, "auto", "local") and not address.startswith("ray://"):
        _check_reachable(address)
    try:
        ray.init(address=address, log_to_driver=False, logging_level="ERROR", configure_logging=True)
    except ray.exceptions.AuthenticationError:  # a ConnectionError too: caught first
        raise SarError(
            f"Ray cluster at {address!r} refused this machine's token: copy `ray get-auth-token` from "
            "the head node to ~/.ray/auth_token (docs/sweeps.md)"
        ) from None
    except ConnectionError as exc:
        raise SarError(f"no Ray cluster at {address!r} ({exc}); start one with `ray start --head`") from None
    return ray


def _check_reachable(address: str, timeout_s: float = 10.0) -> None:
    """Fail fast on a HOST:PORT nobody listens on (``ray.init`` would keep retrying for minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise SarError(f"--address {address!r}: write HOST:PORT as `ray start --head` printed it, or auto")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise SarError(
            f"no Ray cluster answers at {address} ({exc.strerror or exc}); start one with `ray start --head` "
            "or check the address"
        ) from None


def check_nodes(ray: Any, out: Path) -> list[str]:
    """Run a tiny task on every node that has CPUs or GPUs: each must see ``out`` (a marker written here)
    and run the same ``sar`` source as this machine. Returns the nodes' host names."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    out.mkdir(parents=True, exist_ok=True)
    marker = out / f".sweep-probe-{uuid.uuid4().hex}"
    marker.write_text("written by sar sweep on the driver; removed after the check\n")
    probe = ray.remote(num_cpus=0, max_retries=1)(_probe)
    try:
        nodes = [
            n
            for n in ray.nodes()
            if n.get("Alive") and (n["Resources"].get("CPU") or n["Resources"].get("GPU"))
        ]
        refs = [
            probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)).remote(
                str(marker)
            )
            for n in nodes
        ]
        try:
            answers = ray.get(refs, timeout=PROBE_TIMEOUT_S)
        except ray.exceptions.GetTimeoutError:
            raise SarError(
                f"the cluster's nodes did not answer within {PROBE_TIMEOUT_S:.0f} s; check `ray status`"
            ) from None
        except ray.exceptions.RayError as exc:  # e.g. a node without sar installed, or one that died
            cause = getattr(exc, "cause", None) or exc
            first = str(cause).strip().splitlines()
            raise SarError(
                f"a node could not run sar's check ({type(cause).__name__}: {first[-1] if first else ''}); "
                "is the same sar commit installed on every node, and is every node up (`ray status`)?"
            ) from None
    finally:
        marker.unlink(missing_ok=True)
    mine = source_digest()
    for node, (host, sees, digest) in zip(nodes, answers, strict=True):
        where = f"node {host} ({node['NodeManagerAddress']})"
        if not sees:
            raise SarError(
                f"{where} does not see {out}: put --out on a file system every node mounts, at the same path"
            )
        if digest != mine:
            raise SarError(
                f"{where} runs another version of sar (source {digest}, here {mine}); install the same "
                "commit on every node"
            )
    return [host for host, _, _ in answers]


STRANDED_CHECK_S = 5.0
"""How often queued phases with preferred resources are checked for a node that still offers them."""


def _first_sentence(exc: BaseException) -> str:
    """``Type: first sentence`` of a Ray error, whose first line can be a paragraph of advice (NodeDiedError
    names the node's IP and id there, so the sentence that names them is kept)."""
    lines = str(exc).strip().splitlines()
    first = lines[0] if lines else ""
    if len(first) > 160:
        sentences = first.split(". ")
        keep = [s for s in sentences[1:] if "Node IP" in s or "node ID" in s]
        first = ". ".join([sentences[0], *keep]).rstrip(".") + "."
    return f"{type(exc).__name__}: {first}"


class RayBackend:
    """Submits every ready phase as a Ray task; Ray queues them until their resources are free.

    A phase's preferred resources (``resources.prefer``: custom ones a node was started with) pin it
    softly. Ray would queue a task that asks for a resource no live node has for ever, so a phase asks
    without them once its worker or node has been lost (a retry runs wherever CPUs are free, from its
    checkpoint) or when no live node offers them; a queued phase whose preferred node dies is taken back
    and submitted again without them (the same attempt: it had not started). Each says so in one line.
    """

    capacity = None

    def __init__(
        self,
        ray: Any,
        resources: Callable[[Phase], Resources],
        label: Callable[[Phase], str],
        echo: Callable[[str], None] = lambda line: None,
    ):
        self.ray = ray
        self.resources = resources
        self.label = label
        self.echo = echo
        self.remote = ray.remote(max_calls=1, max_retries=0)(_task)
        self.refs: dict[Any, tuple[Phase, int]] = {}
        self.cancelled: set[Any] = set()
        self.lost: set[Any] = set()
        """Phases whose worker or node died in this invocation: their preferences no longer apply."""
        self.pinned: dict[Any, Mapping[str, float]] = {}
        """Submitted tasks that ask for preferred resources, and what they ask for."""
        self.next_check = 0.0

    def submit(self, phase: Phase, attempt: int) -> None:
        self._submit(phase, attempt, self._preferred(phase, self.resources(phase)))

    def _submit(self, phase: Phase, attempt: int, prefer: Mapping[str, float]) -> None:
        res = self.resources(phase)
        threads = max(1, int(res.cpus))
        ref = self.remote.options(
            num_cpus=res.cpus,
            num_gpus=res.gpus,
            resources=dict(prefer),
            name=f"sar:{self.label(phase)}",
        ).remote(phase, attempt, threads, str(phase.log_path))
        self.refs[ref] = (phase, attempt)
        if prefer:
            self.pinned[ref] = prefer

    def _live_nodes(self) -> list[Mapping[str, float]]:
        return [n["Resources"] for n in self.ray.nodes() if n.get("Alive")]

    @staticmethod
    def _offered(res: Resources, prefer: Mapping[str, float], nodes: list[Mapping[str, float]]) -> bool:
        """Whether one live node has all of ``prefer`` and the run's CPUs and GPUs (a node that has the
        preferred resource but too few CPUs would keep the run queued for ever)."""
        ask = {"CPU": res.cpus, "GPU": res.gpus, **prefer}
        return any(all(n.get(k, 0) >= v for k, v in ask.items() if v) for n in nodes)

    def _preferred(self, phase: Phase, res: Resources) -> Mapping[str, float]:
        if not res.prefer:
            return {}
        if phase.key in self.lost:
            wanted = prefer_text(res.prefer)
            self.echo(f"place  {self.label(phase)}: its worker or node was lost; asking without {wanted}")
            return {}
        if not self._offered(res, res.prefer, self._live_nodes()):
            self.echo(
                f"place  {self.label(phase)}: no live node offers {prefer_text(res.prefer)}; asking without"
            )
            return {}
        return res.prefer

    def _release_stranded(self) -> None:
        """Take back queued tasks whose preferred resources no live node offers now, and submit them again
        without (a started one is left alone: if its node died, it ends as crashed and is retried)."""
        if not self.pinned or time.monotonic() < self.next_check:
            return
        self.next_check = time.monotonic() + STRANDED_CHECK_S
        started = {p.key for p in self.running()}
        nodes = self._live_nodes()
        for ref, prefer in list(self.pinned.items()):
            phase, attempt = self.refs[ref]
            if (
                ref in self.cancelled
                or phase.key in started
                or self._offered(self.resources(phase), prefer, nodes)
            ):
                continue
            self.ray.cancel(ref, force=False)
            del self.refs[ref], self.pinned[ref]
            self.echo(
                f"place  {self.label(phase)}: no live node offers {prefer_text(prefer)} any more; "
                "asking without"
            )
            self._submit(phase, attempt, {})

    def wait(self, timeout: float) -> list[Ended]:
        self._release_stranded()
        if not self.refs:
            return []
        ready, _ = self.ray.wait(list(self.refs), num_returns=1, timeout=timeout)
        if ready:  # and whatever else has finished meanwhile
            ready, _ = self.ray.wait(list(self.refs), num_returns=len(self.refs), timeout=0)
        return [self._ended(ref) for ref in ready]

    def _ended(self, ref: Any) -> Ended:
        phase, _ = self.refs.pop(ref)
        self.pinned.pop(ref, None)
        errors = self.ray.exceptions
        try:
            value = self.ray.get(ref)
        except errors.TaskCancelledError:
            return Ended(phase, Ending.INTERRUPTED, "cancelled")
        except errors.RayTaskError as exc:  # the phase itself raised
            cause = exc.cause if getattr(exc, "cause", None) is not None else exc
            text = str(cause).strip().splitlines()
            if is_busy(exc) or is_busy(str(exc)):  # held by another process (the type or its traceback)
                return Ended(phase, Ending.BUSY, text[-1] if text else "held by another process")
            return Ended(phase, Ending.FAILED, f"{type(cause).__name__}: {text[-1] if text else ''}; see "
                         f"{phase.log_path}")  # fmt: skip
        except (errors.RuntimeEnvSetupError, errors.TaskUnschedulableError) as exc:  # would fail again
            return Ended(phase, Ending.FAILED, _first_sentence(exc))
        except errors.RayError as exc:  # the worker or its node died, it ran out of memory, ...
            self.lost.add(phase.key)
            return Ended(phase, Ending.CRASHED, _first_sentence(exc))
        return Ended(phase, Ending(value))

    def running(self) -> list[Phase]:
        """Submitted phases whose current attempt has written its start line (the rest are queued)."""
        started = []
        for phase, attempt in self.refs.values():
            records = read_attempts(phase)
            if any(r.get("event") == "start" and r.get("attempt") == attempt for r in records):
                started.append(phase)
        return started

    def interrupt(self) -> None:
        """Cancel each submitted task once: a running one gets SIGINT (it checkpoints), a queued one ends."""
        for ref in list(self.refs):
            if ref not in self.cancelled:
                self.ray.cancel(ref, force=False)
                self.cancelled.add(ref)
