"""The small files of finished phases, kept in a second place (sar.mirror): fast, on files made here."""

from __future__ import annotations

from pathlib import Path

import pytest

from sar.errors import SarError
from sar.mirror import Mirror


def _run(root: Path, *, done: bool) -> Path:
    root.mkdir(parents=True)
    (root / "config.yaml").write_text("env_id: x\n")
    (root / "metrics.csv").write_text("step\n1\n")
    (root / "model.zip").write_bytes(b"weights")
    (root / "checkpoint").mkdir()
    (root / "checkpoint" / "state.json").write_text("{}")
    if done:
        (root / "done.json").write_text("{}")
        (root / "eval").mkdir()
        (root / "eval" / "env.json").write_text("{}")
    return root


def test_only_finished_runs_small_files_are_copied_and_only_once(tmp_path):
    out, kept = tmp_path / "out", tmp_path / "kept"
    done = _run(out / "exp" / "seed0" / "play", done=True)
    _run(out / "exp" / "seed0" / "sar", done=False)  # still training: not yet
    (kept / "exp" / "seed0" / "play").mkdir(parents=True)
    (kept / "exp" / "seed0" / "play" / ".done.json.99.part").write_text("cut short")
    mirror = Mirror.parse([str(kept)], out)
    said: list[str] = []
    assert mirror.update(said.append) == 4
    copied = sorted(str(p.relative_to(kept)) for p in kept.rglob("*") if p.is_file())
    names = ("config.yaml", "done.json", "eval/env.json", "metrics.csv")
    assert copied == [f"exp/seed0/play/{n}" for n in names]
    assert mirror.update(said.append) == 0  # nothing new
    (done / "metrics.csv").write_text("step\n1\n2\n")
    assert mirror.update(said.append) == 1
    assert (kept / "exp/seed0/play/metrics.csv").read_text() == "step\n1\n2\n" and not said


def test_a_failed_copy_is_said_once_and_the_sweep_goes_on(tmp_path):
    out = tmp_path / "out"
    _run(out / "exp" / "play", done=True)
    (tmp_path / "kept").write_text("")  # a file where the copy's folder would go, as a broken mount
    mirror = Mirror([(out, tmp_path / "kept")])
    said: list[str] = []
    assert mirror.update(said.append) == 0 and mirror.update(said.append) == 0
    assert len(said) == 1 and said[0].startswith(f"mirror: could not copy {out} to {tmp_path / 'kept'}")


@pytest.mark.parametrize("value", ["=", "exp="])
def test_an_empty_folder_is_refused(tmp_path, value):
    with pytest.raises(SarError, match="give a folder after '='"):
        Mirror.parse([value], tmp_path)
