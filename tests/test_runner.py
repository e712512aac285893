"""The local backend's workers: forked from a forkserver that has imported torch and MyoSuite once, yet each
worker runs with the environment, working directory, core and torch threads its submitter gave it."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from pathlib import Path

from sar.experiments.runner import PRELOAD, LocalBackend
from sar.experiments.scheduler import schedule


@dataclasses.dataclass(frozen=True)
class ProbePhase:
    """Writes what its worker process looks like when its phase starts."""

    key: Path
    needs: tuple[Path, ...] = ()
    steps: int = 0

    @property
    def log_path(self) -> Path:
        return self.key.parent / "log.txt"

    def done(self) -> bool:
        return self.key.is_file()

    def steps_done(self) -> int:
        return 0

    def describe(self) -> str:
        return "probe"

    def run(self) -> None:
        import torch

        seen = {
            "preloaded": [m for m in PRELOAD if m in sys.modules],
            "threads": len(os.listdir("/proc/self/task")),  # OS threads, before this phase computes anything
            "torch_threads": torch.get_num_threads(),
            "mark": os.environ.get("SAR_PROBE_MARK"),
            "cwd": os.getcwd(),
            "cores": sorted(os.sched_getaffinity(0)),
            "pid": os.getpid(),
        }
        self.key.parent.mkdir(parents=True, exist_ok=True)
        self.key.write_text(json.dumps(seen))


def test_workers_start_preloaded_with_the_submitters_environment(tmp_path, monkeypatch):
    seen = []
    for i in (1, 2):  # the forkserver started for the first; the second sees the changes made since
        monkeypatch.setenv("SAR_PROBE_MARK", f"mark-{i}")
        (tmp_path / f"cwd{i}").mkdir()
        monkeypatch.chdir(tmp_path / f"cwd{i}")
        phase = ProbePhase(tmp_path / f"probe{i}" / "seen.json")
        outcome = schedule([phase], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False)
        assert [p.key for p in outcome.done] == [phase.key], (tmp_path / f"probe{i}" / "log.txt").read_text()
        seen.append(json.loads(phase.key.read_text()))
    for i, probe in enumerate(seen, 1):
        assert probe["preloaded"] == list(PRELOAD)  # imported by the forkserver, not by the phase
        assert probe["mark"] == f"mark-{i}" and probe["cwd"] == str(tmp_path / f"cwd{i}")
        assert probe["cores"] == sorted(os.sched_getaffinity(0))[: len(probe["cores"])]  # the slot's cores
        assert probe["torch_threads"] == len(probe["cores"])
        # no torch thread pool came over from the forkserver: only the main thread and OpenBLAS' one
        # (OpenBLAS re-creates its pool after a fork; numpy starts it at import)
        assert probe["threads"] <= 2, probe
    assert seen[0]["pid"] != seen[1]["pid"] != os.getpid()
