"""The small files of finished phases, kept in a second place (sar.mirror): fast, on files made here."""

from __future__ import annotations

import os
import shutil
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
        (root / "eval" / "phi-0.33").mkdir(parents=True)
        (root / "eval" / "env.json").write_text("{}")
        (root / "eval" / "phi-0.33" / "env.json").write_text("{}")  # a post-hoc phi evaluation
    return root


def test_only_finished_runs_small_files_are_copied_and_only_once(tmp_path):
    out, kept = tmp_path / "out", tmp_path / "kept"
    done = _run(out / "exp" / "seed0" / "play", done=True)
    _run(out / "exp" / "seed0" / "sar", done=False)  # still training: not yet
    (kept / "exp" / "seed0" / "play").mkdir(parents=True)
    (kept / "exp" / "seed0" / "play" / f".done.json.{2**22 + 1}.part").write_text("cut short")  # no such pid
    live = kept / "exp" / "seed0" / "play" / f".summary.csv.{os.getpid()}.part"  # another live sweep's
    live.write_text("being written")
    mirror = Mirror.parse([str(kept)], out)
    said: list[str] = []
    assert mirror.update(said.append) == 5
    copied = sorted(str(p.relative_to(kept)) for p in kept.rglob("*") if p.is_file() and p != live)
    names = ("config.yaml", "done.json", "eval/env.json", "eval/phi-0.33/env.json", "metrics.csv")
    assert copied == [f"exp/seed0/play/{n}" for n in names] and live.is_file()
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


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("exp=", "give a folder after '='"),
        ("reorient/../../up=/tmp/x", "SUBFOLDER is a folder under the results"),
    ],
)
def test_a_bad_mirror_is_refused_with_the_fix(tmp_path, value, message):
    with pytest.raises(SarError, match=message):
        Mirror.parse([value], tmp_path / "out")


def test_a_path_with_an_equals_sign_is_a_folder_and_a_subfolder_maps_under_the_results(tmp_path):
    out = tmp_path / "out"
    values = [str(tmp_path / "run=2" / "kept"), f"reorient/quick={tmp_path / 'q'}"]
    whole, part = Mirror.parse(values, out).pairs
    assert whole == (out.resolve(), (tmp_path / "run=2" / "kept").resolve())
    assert part == ((out / "reorient" / "quick").resolve(), (tmp_path / "q").resolve())


def test_a_new_results_folder_gets_the_finished_phases_back_and_a_used_one_is_left_alone(tmp_path):
    """A new machine: the results folder is absent or empty while the copy holds finished phases. They
    are put back, as seeding by hand did; a folder with anything in it is left as it is, so that a phase
    deleted there to be trained again (its done.json, or a whole synergy folder) stays deleted."""
    out, kept = tmp_path / "out", tmp_path / "kept"
    _run(out / "exp" / "seed0" / "play", done=True)
    _run(out / "exp" / "seed0" / "e2e", done=True)
    (out / "exp" / "seed0" / "synergies").mkdir()
    (out / "exp" / "seed0" / "synergies" / "fit.json").write_text("{}")
    mirror = Mirror.parse([f"exp={kept}"], out)
    mirror.update(lambda line: None)
    assert Mirror.parse([f"exp={kept}"], out).restorable() == []  # nothing lost: nothing to put back

    new = tmp_path / "new"
    again = Mirror.parse([f"exp={kept}"], new)
    (src, dest, files), *rest = again.restorable()
    assert not rest and not new.exists() and dest == kept.resolve()
    assert len(files) == 11 and Path("seed0/synergies/fit.json") in files
    assert again.restore() == [(src, dest, 11)] and again.restorable() == []
    assert sorted(p.relative_to(src) for p in src.rglob("*") if p.is_file()) == sorted(files)
    assert not list(src.rglob("*.zip")) and not list(src.rglob("checkpoint"))  # small files only
    (tmp_path / "empty" / "exp").mkdir(parents=True)  # made, with nothing in it yet: new too
    assert [n for *_, n in Mirror.parse([f"exp={kept}"], tmp_path / "empty").restore()] == [11]

    unfinished = tmp_path / "unfinished"  # a copy with no finished phase (only a table) restores nothing
    unfinished.mkdir()
    (unfinished / "summary.csv").write_text("method\n")
    assert Mirror([(tmp_path / "none", unfinished)]).restore() == []

    # the campaign's case: play's weights are gone, so its done.json and the synergy folder fitted from it
    # are deleted to train both again; what is left (a run in training) keeps them from coming back
    (out / "exp" / "seed0" / "play" / "done.json").unlink()
    shutil.rmtree(out / "exp" / "seed0" / "synergies")
    shutil.rmtree(out / "exp" / "seed0" / "e2e" / "eval")
    (out / "exp" / "seed0" / "e2e" / "done.json").unlink()
    used = Mirror.parse([f"exp={kept}"], out)
    assert used.restorable() == [] and used.restore() == []
    assert not (out / "exp" / "seed0" / "synergies").exists()
    assert not (out / "exp" / "seed0" / "play" / "done.json").exists()
    (src, dest, lacking), *rest = used.not_put_back()  # said by the sweep: they train again
    assert not rest and lacking == [Path("seed0/e2e"), Path("seed0/play"), Path("seed0/synergies")]


def test_a_restore_cut_short_is_finished_by_the_next_and_links_or_state_are_not_new(tmp_path):
    out, kept = tmp_path / "out", tmp_path / "kept"
    _run(out / "exp" / "seed0" / "play", done=True)
    Mirror.parse([f"exp={kept}"], out).update(lambda line: None)
    os.utime(kept / "seed0" / "play" / "metrics.csv", ns=(10**18, 10**18))

    new = tmp_path / "new" / "exp"
    (new / "seed0" / "play").mkdir(parents=True)  # stopped after two files: the marker is still there
    (new / ".sar-restoring").touch()
    (new / "seed0" / "play" / "config.yaml").write_text("restored before the stop\n")
    mirror = Mirror.parse([f"exp={kept}"], tmp_path / "new")
    (_, _, files), *_ = mirror.restorable()
    assert files[-1].name == "done.json" and Path("seed0/play/config.yaml") not in files  # the mark last
    assert [n for *_, n in mirror.restore()] == [4] and not (new / ".sar-restoring").exists()
    assert (new / "seed0" / "play" / "config.yaml").read_text() == "restored before the stop\n"
    assert (new / "seed0" / "play" / "metrics.csv").stat().st_mtime_ns == 10**18  # so update() copies none
    assert mirror.update(lambda line: None) == 1  # only the config.yaml that differs
    assert mirror.restorable() == [] and mirror.restore() == []

    linked = tmp_path / "linked"  # a results folder whose content is a link to another disk: in use
    linked.mkdir()
    (linked / "exp").symlink_to(out / "exp")
    assert Mirror.parse([str(kept)], linked).restorable() == []
    state = tmp_path / "state"  # a start that trained nothing left its sweep state: still new
    (state / "sweeps" / "evidence").mkdir(parents=True)
    (state / "sweeps" / "evidence" / "spec.yaml").write_text("name: evidence\n")
    assert [n for *_, n in Mirror.parse([str(kept)], state).restore()] == [5]
    assert (state / "seed0" / "play" / "done.json").is_file()
