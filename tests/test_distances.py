"""Walking distances (sar.evaluate, sar.distances): measured along the way the velocity reward asks the body
to go, which is the way it faces; files measured before that fix are refused where read and fixed once."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import LEGS_ITEM1, copy_legs_item1
from sar.distances import LEGACY_MARKER, VERSION_COLUMN, check_run, check_table, fix, row_is_current
from sar.errors import SarError
from sar.evaluate import EvalResult

COMMITTED = LEGS_ITEM1
ITEM1 = COMMITTED / "seed0"
"""Campaign item 1's runs, the ones measured before the fix: the tests read these alone
(:func:`conftest.copy_legs_item1`), so the later seeds exported beside them (item 5b, made after the fix)
do not change what they count."""


def _item1_rows(summary: Path) -> list[dict[str, str]]:
    return [row for row in _rows(summary) if row["seed"] == ITEM1.name.removeprefix("seed")]


@pytest.mark.core
@pytest.mark.myosuite
def test_myosuites_velocity_is_minus_the_worlds_and_the_model_faces_the_way_its_reward_asks():
    """Pins MyoSuite's convention: if it ever changes, the walking direction must change with it."""
    import mujoco

    from sar.envs import make_env
    from sar.evaluate import _walk_direction

    env = make_env("myoLegWalk-v0")
    env.reset(seed=0)
    base = env.unwrapped
    model, data = base.model, base.data
    along = _walk_direction(env)
    assert along == pytest.approx([0.0, -1.0])
    # the planted left foot's toes lie ahead of its heel, and the pelvis's anterior (local x) axis points,
    # along the direction walked_distance counts as forward
    foot = (data.body("toes_l").xpos - data.body("calcn_l").xpos)[:2]
    assert foot @ along > 0.1
    assert data.body("pelvis").xmat.reshape(3, 3)[:2, 0] @ along > 0.99
    # the root joint moving at +1 m/s along world y reads -1 in the velocity the reward scores
    data.qvel[:] = 0
    data.qvel[1] = 1.0
    mujoco.mj_forward(model, data)
    assert base._get_com_velocity() == pytest.approx([0.0, -1.0], abs=1e-9)
    # so the reward's target (0, 1.2) is met by moving along `along`
    data.qvel[:2] = 1.2 * along
    mujoco.mj_forward(model, data)
    assert base._get_com_velocity() == pytest.approx([base.target_x_vel, base.target_y_vel], abs=1e-9)
    env.close()


def _write_rows(path: Path, rows: list[dict[str, str]], header: list[str] | None = None) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=header or list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _old_copy(tmp: Path) -> Path:
    """The committed legs results as a version before the fix wrote them: every distance negated, no
    ``distance_version`` and no version column; one evals.csv row given an unstable episode."""
    old = copy_legs_item1(tmp / "locomotion-quick")
    _write_rows(old / "summary.csv", _item1_rows(old / "summary.csv"))
    for path in old.rglob("eval/*.json"):
        data = json.loads(path.read_text())
        data.pop("distance_version")
        for episode in data["episodes"]:
            episode["distance"] = -episode["distance"]
        path.write_text(json.dumps(data))
    for path in old.rglob("evals.csv"):
        rows = _rows(path)
        for row in rows:
            del row[VERSION_COLUMN]
            row["eval/distance_m"] = repr(-float(row["eval/distance_m"]))
        if path.parent.name == "e2e":
            rows[-1]["eval/unstable_episodes"] = "1"
        _write_rows(path, rows)
    return old


@pytest.mark.core
def test_old_distances_are_refused_where_read_and_fixed_once(tmp_path):
    from typer.testing import CliRunner

    from sar.cli import app

    old = _old_copy(tmp_path)
    walk = old / "seed0" / "sar" / "eval" / "myoLegWalk-v0.json"
    with pytest.raises(SarError, match="sar fix-distances"):
        EvalResult.load(walk)
    with pytest.raises(SarError, match=r"evals\.csv: its walking distances were measured before"):
        check_run(old / "seed0" / "play", "myoLegWalk-v0")
    claims = subprocess.run(
        [sys.executable, "-m", "sar.cli", "claims", str(tmp_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert claims.returncode == 2 and claims.stderr.startswith("sar: error: ")  # one line, no traceback
    assert "sar fix-distances RESULTS" in claims.stderr and len(claims.stderr.splitlines()) == 1
    check = CliRunner().invoke(app, ["fix-distances", str(tmp_path), "--check"])
    assert check.exit_code == 1 and check.output.count("needs fixing") == 6 + 4 + 1  # nothing written
    assert not row_is_current(_rows(old / "seed0" / "play" / "evals.csv")[0])

    done = fix(tmp_path)
    assert (len(done.evals), len(done.tables), len(done.summaries), done.emptied) == (6, 4, 0, 1)
    assert done.skipped == []
    for path in ITEM1.rglob("eval/*.json"):  # the committed files again, exactly
        fixed = EvalResult.load(old / path.relative_to(COMMITTED))
        assert fixed.to_json() == EvalResult.load(path).to_json()
    for path in ITEM1.rglob("evals.csv"):
        ours, theirs = _rows(old / path.relative_to(COMMITTED)), _rows(path)
        if path.parent.name == "e2e":  # a mean that counted an unstable episode as min(0, d): emptied
            assert ours[-1]["eval/distance_m"] == "" and ours[:-1] == theirs[:-1]
        else:
            assert ours == theirs
    again = CliRunner().invoke(app, ["fix-distances", str(tmp_path), "--check"])  # once, and --check says so
    assert again.exit_code == 0 and "nothing to fix" in again.output and fix(tmp_path).changed is False
    assert CliRunner().invoke(app, ["claims", str(tmp_path)]).exit_code == 0


@pytest.mark.core
def test_rows_an_old_version_appends_to_a_fixed_table_are_found_and_fixed_row_by_row(tmp_path):
    if not COMMITTED.is_dir():
        pytest.skip("docs/results/ not in this checkout")
    run = tmp_path / "locomotion-quick" / "seed0" / "sar"
    shutil.copytree(ITEM1 / "sar", run)
    table = run / "evals.csv"
    rows = _rows(table)
    header = list(rows[0])
    check_table(table)  # fixed: every row carries its version
    late = {**rows[-1], "step": "999999", "eval/distance_m": "-3.5", VERSION_COLUMN: ""}  # pre-fix code's row
    _write_rows(table, [*rows, late], header)
    with pytest.raises(SarError, match=f"line {len(rows) + 2}"):
        check_run(run, "myoLegWalk-v0")
    assert fix(tmp_path).tables == [table]
    assert _rows(table)[:-1] == rows and _rows(table)[-1]["eval/distance_m"] == "3.5"
    check_table(table)
    # a folder fixed by the first version of the fix (its rows right but unlabelled, and distance.json)
    _write_rows(table, [{k: v for k, v in r.items() if k != VERSION_COLUMN} for r in rows])
    (run / LEGACY_MARKER).write_text('{"distance_version": 2}')
    fix(tmp_path)
    assert _rows(table) == rows and not (run / LEGACY_MARKER).exists()


@pytest.mark.core
def test_a_summary_of_old_distances_is_rewritten_from_the_fixed_evaluations(tmp_path):
    old = _old_copy(tmp_path)
    summary = old / "summary.csv"
    rows = _rows(summary)
    for row in rows:  # as the sweep wrote it before the fix
        row["distance_m"] = row["distance_m_stable"] = repr(-float(row["distance_m"]))
    _write_rows(summary, rows)
    done = fix(tmp_path)
    assert done.summaries == [summary]
    fixed, committed = _rows(summary), _item1_rows(COMMITTED / "summary.csv")
    assert [float(r["distance_m"]) for r in fixed] == [float(r["distance_m"]) for r in committed]
    assert np.all([float(r["distance_m"]) > 0 for r in fixed])  # item 1's policies all moved forward
    assert fix(tmp_path, dry_run=True).changed is False


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_walking_runs_evaluations_carry_their_version_and_an_old_table_stops_its_resume(tmp_path):
    from sar.callbacks import Evaluator
    from sar.experiments.recipe import SMOKE_AGENT
    from sar.runconfig import Method, TrainConfig
    from sar.train import train

    config = TrainConfig(
        "myoLegWalk-v0", 400, Method.E2E, agent=SMOKE_AGENT, eval_every=200, eval_episodes=1,
        checkpoint_every=200,
    )  # fmt: skip
    run = train(config, tmp_path / "run")
    rows = _rows(run / "evals.csv")
    assert [r["step"] for r in rows] == ["0", "200", "400"] and all(r[VERSION_COLUMN] == "2" for r in rows)
    check_run(run, "myoLegWalk-v0")
    _write_rows(run / "evals.csv", [{**r, VERSION_COLUMN: ""} for r in rows])  # as if made before the fix
    with pytest.raises(SarError, match="sar fix-distances"):  # where a resume starts its evaluations
        Evaluator(run, config, None, None, lambda: None)  # type: ignore[arg-type]
    # not a walking env: no distances, so nothing to refuse
    (tmp_path / "evals.csv").write_text("step,eval/success_any\r\n0,0.1\r\n")
    check_run(tmp_path, "myoHandReorient8-v0")
