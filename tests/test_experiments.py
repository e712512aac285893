"""Recipes, plans and the local runner (fast tier: no MyoSuite, fake phases where the runner is tested)."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sar.experiments import RECIPES, get_recipe, parse_methods, plan, total_samples
from sar.experiments.phases import EvalPhase, FilePhase, SynergyPhase, TrainPhase
from sar.experiments.runner import _core_slots, execute
from sar.experiments.scheduler import Ending, attempts_path, critical_path_order, read_attempts, run_attempt
from sar.report.summary import format_table, summarize
from sar.train import Method


@pytest.mark.parametrize("name", sorted(RECIPES))
@pytest.mark.parametrize("preset", ["smoke", "quick", "paper"])
def test_every_method_gets_the_same_total_samples(name, preset, tmp_path):
    recipe = get_recipe(name)
    phases = plan(recipe, preset, "sar,e2e,curr", [0, 1], tmp_path)
    budget = recipe.budget(preset)
    runs = [p for p in phases if isinstance(p, TrainPhase) and p.config.method is not Method.PLAY]
    transfers = len(recipe.transfer_envs) * len(recipe.transfer_methods) if budget.transfer else 0
    assert len(runs) == 2 * (3 + transfers)
    by_target: dict[tuple[int, str], set[int]] = {}
    for run in runs:
        by_target.setdefault((run.config.seed, run.config.env_id + str(run.run_dir.parent)), set()).add(
            total_samples(phases, run.run_dir)
        )
    assert all(len(totals) == 1 for totals in by_target.values()), by_target
    main = {total_samples(phases, r.run_dir) for r in runs if r.run_dir.parent.name.startswith("seed")}
    assert main == {budget.play + budget.train}
    # identical hyperparameters across the three conditions and the play run
    assert len({p.config.agent for p in phases if isinstance(p, TrainPhase)}) == 1


def test_free_slots_take_the_longest_chain_of_training_first(tmp_path):
    phases = plan(get_recipe("shadowhand-transfer"), "quick", "sar,e2e", [0], tmp_path)
    root = tmp_path / "shadowhand-transfer" / "quick" / "seed0"
    cylinder = root / "transfer" / "sarShadowCylinderRotateDense-v0"
    order = [p.key for p in critical_path_order(phases)]
    train = [k for k in order if any(p.key == k and isinstance(p, TrainPhase) for p in phases)]
    # play 300k + the 300k SAR-RL runs waiting on it, and each 600k RL-E2E run, before SAR-RL's 300k alone
    assert train == [root / "play", root / "e2e", cylinder / "e2e", root / "sar", cylinder / "sar"]
    assert order.index(root / "synergies") < order.index(root / "play")  # bookkeeping first, once ready
    # a resumed run counts what is left of it: the capsule's RL-E2E at 500k of 600k now comes after SAR-RL
    e2e = next(p for p in phases if p.key == root / "e2e")
    e2e.run_dir.mkdir(parents=True)
    _stopped_at(e2e.run_dir, 500_000)
    train = [k for k in (p.key for p in critical_path_order(phases)) if k in train]
    assert train[-1] == root / "e2e" and train[:2] == [root / "play", cylinder / "e2e"]


def _stopped_at(run_dir: Path, step: int) -> None:
    """A run stopped at ``step``: its metrics row there and a checkpoint just before it (without one, the
    run starts over, and counts as not started)."""
    (run_dir / "metrics.csv").write_text(f"step,episodes\n{step},{step // 100}\n")
    (run_dir / "checkpoint").mkdir()
    (run_dir / "checkpoint" / "state.json").write_text(f'{{"num_timesteps": {step - 1000}}}')


def test_with_a_priority_started_training_comes_first_within_its_rank(tmp_path):
    phases = plan(get_recipe("shadowhand-transfer"), "quick", "sar,e2e", [0], tmp_path)
    root = tmp_path / "shadowhand-transfer" / "quick" / "seed0"
    cylinder = root / "transfer" / "sarShadowCylinderRotateDense-v0"
    train = {p.key for p in phases if isinstance(p, TrainPhase)}
    e2e = next(p for p in phases if p.key == cylinder / "e2e")
    e2e.run_dir.mkdir(parents=True)
    (e2e.run_dir / "metrics.csv").write_text("step,episodes\n1000,10\n")

    # by critical path alone the play run (and its SAR-RL runs) goes first; a campaign (order: file)
    # finishes the run it began first, unless it belongs to a later entry; of two begun, the nearer its end
    def training(priority: dict | None = None) -> list:
        return [k for k in (p.key for p in critical_path_order(phases, priority)) if k in train]

    assert training()[0] == root / "play"
    first = {p.key: 0 for p in phases}
    assert training(first)[0] == e2e.key
    assert training({**first, e2e.key: 1})[-1] == e2e.key
    play = next(p for p in phases if p.key == root / "play")
    play.run_dir.mkdir(parents=True)
    _stopped_at(play.run_dir, 250_000)  # 50k left of 300k
    assert training(first)[:2] == [play.key, e2e.key]


def test_plan_shares_play_and_orders_dependencies(tmp_path):
    phases = plan(get_recipe("reorient"), "smoke", ["sar", "curr"], [3], tmp_path)
    root = tmp_path / "reorient" / "smoke" / "seed3"
    keys = [p.key for p in phases]
    assert keys.count(root / "play") == 1
    for i, phase in enumerate(phases):
        for need in phase.needs:
            assert need in keys[:i], f"{phase.key} comes before {need}"
    sar = next(p for p in phases if isinstance(p, TrainPhase) and p.config.method is Method.SAR)
    assert sar.config.synergies == str(root / "synergies" / "synergies.npz")
    # few-shot on the real objects: SAR-RL with the first 8 synergies; RL+Curr is not a transfer method here
    few = [p for p in phases if isinstance(p, TrainPhase) and "transfer" in p.run_dir.parts]
    assert [(p.config.method, p.config.env_id) for p in few] == [(Method.SAR, "sarHandReorientRealObjs-v0")]
    assert few[0].config.synergies == str(root / "synergies-first8" / "synergies.npz")
    assert total_samples(phases, few[0].run_dir) == 600 + 600  # play + transfer, from the start of play
    assert sar.config.phi == 0.66
    curr = next(p for p in phases if isinstance(p, TrainPhase) and p.config.method is Method.CURR)
    assert curr.config.init_from == str(root / "play")
    evals = [p for p in phases if isinstance(p, EvalPhase)]
    assert {p.env_ids for p in evals} == {
        (
            "myoHandReorient100-v0",
            "myoHandReorientID-v0",
            "myoHandReorientOOD-v0",
            "sarHandReorientRealObjs-v0",
        ),
        ("sarHandReorientRealObjs-v0",),  # the few-shot runs, on the set they trained on
    }
    # e2e alone needs no play run and no synergies
    alone = plan(get_recipe("reorient"), "smoke", "e2e", [0], tmp_path)
    assert not any(isinstance(p, SynergyPhase) for p in alone)
    assert [p.config.method for p in alone if isinstance(p, TrainPhase)] == [Method.E2E, Method.E2E]


def test_locomotion_plans_transfer_to_each_terrain(tmp_path):
    recipe = get_recipe("locomotion")
    phases = plan(recipe, "smoke", "sar", [0], tmp_path)
    transfer = [p for p in phases if isinstance(p, TrainPhase) and "transfer" in p.run_dir.parts]
    assert sorted(p.config.env_id for p in transfer) == sorted(recipe.transfer_envs)
    assert all(p.config.phi == 1.0 for p in transfer)


def test_bad_names_are_refused_with_the_valid_ones(tmp_path):
    with pytest.raises(ValueError, match="unknown experiment 'hand'; choose one of reorient, locomotion"):
        get_recipe("hand")
    with pytest.raises(
        ValueError, match="unknown preset 'turbo' for reorient; choose one of smoke, quick, fast, paper"
    ):
        get_recipe("reorient").budget("turbo")
    with pytest.raises(ValueError, match="unknown method 'play'; choose from sar, e2e, curr"):
        parse_methods("sar,play")
    with pytest.raises(ValueError, match="no seeds"):
        plan(get_recipe("reorient"), "smoke", "sar", [], tmp_path)


def test_quick_presets_say_how_they_were_chosen():
    for recipe in RECIPES.values():
        assert recipe.presets["quick"].why and recipe.presets["paper"].agent.n_envs == 1


def test_the_fast_presets_are_quick_with_the_measured_agent_and_results_tell_them_apart(tmp_path):
    """issue 19: a ``fast`` preset for reorient and locomotion, quick's budgets with the agent the time-to-
    result measurement picked; a results folder without experiment.json is matched to its preset by its
    runs' samples and learner, so quick and fast folders are not mistaken for each other."""
    from sar.experiments.recipe import FAST_AGENT, FAST_CANDIDATE, candidate_agent
    from sar.report.collect import RunRecord, _match_preset
    from sar.runconfig import TrainConfig

    assert FAST_AGENT == candidate_agent(FAST_CANDIDATE) and FAST_AGENT.learner_label() != "sac"
    for name in ("reorient", "locomotion"):
        recipe = get_recipe(name)
        fast, quick = recipe.presets["fast"], recipe.presets["quick"]
        assert fast.agent == FAST_AGENT and fast.why and fast.why != quick.why
        assert dataclasses.replace(fast, agent=quick.agent, why=quick.why) == quick  # the same budgets

        def target(budget, agent, env=recipe.train_env):
            config = TrainConfig(env, budget.train, Method.SAR, agent=agent, synergies="s.npz")
            return RunRecord(tmp_path, config, "target", budget.play, [], {}, True)

        for preset, budget in recipe.presets.items():  # every preset is told apart (paper from paper-samples)
            assert _match_preset(name, [target(budget, budget.agent)]) == preset
        assert _match_preset(name, [target(quick, candidate_agent("crossq"))]) is None  # no preset's learner
    plans = plan(get_recipe("reorient"), "fast", "sar", [0], tmp_path)
    described = next(p for p in plans if p.key.name == "sar").describe()
    assert "300,000 samples with crossq [64, 64] / [256, 256]" in described
    assert candidate_agent("crossq").learner_label() == "crossq"
    assert candidate_agent("crossq:0.25:0.25").learner_label() == "crossq [64, 64] / [256, 256]"
    for bad, says in (("ppo", "unknown candidate 'ppo'"), ("sac:x", "with numbers U and W"),
                      ("sac:1:2:3", "at most two numbers")):  # fmt: skip
        with pytest.raises(ValueError, match=says):
            candidate_agent(bad)


# ---------------------------------------------------------------- the runner, on fake phases
@dataclasses.dataclass(frozen=True)
class FakePhase(FilePhase):
    """Writes ``key`` after ``seconds``; exits 3 instead if ``fail``. Records its start and end times."""

    seconds: float = 0.0
    fail: bool = False
    steps: int = 10
    meet: Path | None = None
    """If set: mark ``key``.started, then wait (up to a minute) for ``meet``.started; only phases that run
    at the same time can both finish, however slowly a loaded machine starts their processes."""
    die_times: int = 0
    """Kill its own worker process (SIGKILL, as the OOM killer would) on the first this many attempts."""

    @property
    def log_path(self) -> Path:  # one folder each: several fake phases share a parent
        return self.key.parent / f"{self.key.name}.d" / "log.txt"

    def run(self) -> None:
        start = time.time()
        if self.die_times and len(read_attempts(self)) <= 2 * self.die_times - 1:  # only start lines so far
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(self.seconds)
        if self.meet is not None:
            self.key.with_suffix(".started").touch()
            deadline = time.time() + 60
            while not self.meet.with_suffix(".started").exists():
                if time.time() > deadline:
                    raise SystemExit(4)  # the other phase never ran beside this one
                time.sleep(0.05)
        if self.fail:
            raise SystemExit(3)
        self.key.write_text(
            json.dumps({"start": start, "end": time.time(), "cpus": len(os.sched_getaffinity(0))})
        )


def test_runner_respects_dependencies_and_skips_what_is_done(tmp_path):
    a, b, c = (tmp_path / n for n in "abc")
    phases = [FakePhase(c, needs=(b,)), FakePhase(b, needs=(a,)), FakePhase(a)]
    outcome = execute(phases, jobs=1, poll_s=0.05)
    assert len(outcome.done) == 3
    times = {p.name: json.loads(p.read_text()) for p in (a, b, c)}
    assert times["a"]["end"] <= times["b"]["start"] and times["b"]["end"] <= times["c"]["start"]
    again = execute(phases, jobs=1, poll_s=0.05)
    assert (len(again.done), len(again.skipped)) == (0, 3)


def test_runner_reports_failures_and_blocks_their_dependents(tmp_path):
    bad, after, other = tmp_path / "bad", tmp_path / "after", tmp_path / "other"
    outcome = execute(
        [FakePhase(bad, fail=True), FakePhase(after, needs=(bad,)), FakePhase(other)], jobs=2, poll_s=0.05
    )
    assert [p.key for p in outcome.failed] == [bad]
    assert [p.key for p in outcome.blocked] == [after]
    assert [p.key for p in outcome.done] == [other]
    assert not after.exists()


@dataclasses.dataclass(frozen=True)
class Shout(FilePhase):
    """A phase of one's own on the base: it only writes run()."""

    word: str = "hi"

    def run(self) -> None:
        self.key.write_text(self.word)


def test_a_phase_of_ones_own_needs_only_run(tmp_path):
    made, bare = tmp_path / "made", tmp_path / "bare" / "out"
    outcome = execute([Shout(made, word="hello"), FilePhase(bare)], jobs=2, poll_s=0.05, retries=0)
    assert [p.key for p in outcome.done] == [made] and made.read_text() == "hello"
    assert [p.key for p in outcome.failed] == [bare]
    # with 2 jobs each worker writes to its phase's log.txt (a forkserver started earlier keeps its stderr)
    assert "FilePhase must say what it does: write run()" in (tmp_path / "bare" / "log.txt").read_text()
    assert [p.key for p in execute([Shout(made)], jobs=1, poll_s=0.05).skipped] == [made]


@dataclasses.dataclass(frozen=True)
class Refuses(FilePhase):
    """A phase whose input is bad: it raises SarError, as sar's checks do."""

    def run(self) -> None:
        from sar.errors import SarError

        raise SarError("basis.npz has 12 muscles, the env 39: fit it on this env")


def test_a_phase_stopped_by_bad_input_fails_once_with_its_one_line_reason(tmp_path):
    key = tmp_path / "bad" / "out"
    outcome = execute([Refuses(key)], jobs=2, poll_s=0.05, retries=2)
    assert [p.key for p in outcome.failed] == [key] and outcome.tries == {key: 1}  # would fail again
    log = key.parent / "log.txt"
    said = "basis.npz has 12 muscles, the env 39: fit it on this env"
    assert outcome.details[key] == f"SarError: {said}; see {log}"
    text = log.read_text()
    assert f"sar: {said}" in text and "Traceback" not in text


def test_phases_that_need_the_weights_of_an_exported_run_fail_before_a_worker_starts(tmp_path):
    """A results folder rebuilt from exported files has finished runs without weights (done.json, no
    final/): RL+Curr, the synergy fit and a new evaluation of such a run are refused up front, naming the fix,
    and what depends on them is blocked."""
    phases = plan(get_recipe("reorient"), "smoke", "curr", [0], tmp_path)
    play = next(p for p in phases if isinstance(p, TrainPhase) and p.config.method is Method.PLAY)
    curr = next(p for p in phases if isinstance(p, TrainPhase) and p.config.method is Method.CURR)
    play.run_dir.mkdir(parents=True)
    (play.run_dir / "done.json").write_text(json.dumps({"num_timesteps": play.config.steps}))
    outcome = execute(phases, jobs=1, poll_s=0.05)
    assert [p.key for p in outcome.skipped] == [play.key] and [p.key for p in outcome.failed] == [curr.key]
    assert [type(p) for p in outcome.blocked] == [EvalPhase]
    reason = outcome.details[curr.key]
    assert str(play.run_dir) in reason and "RL+Curr continues it" in reason
    assert f"delete {play.run_dir / 'done.json'}" in reason
    assert not read_attempts(curr)  # no worker was started for it
    fit = SynergyPhase(play.run_dir, tmp_path / "syn", "myoHandReorient8-v0", 5, 10, None, 0)
    assert "recorded from it" in (fit.cannot_start() or "")
    assert "a new env" in (EvalPhase(play.run_dir, ("myoHandReorientID-v0",), 5, 0).cannot_start() or "")
    (play.run_dir / "final").mkdir()  # its weights are back (a run trained here): nothing to refuse
    assert curr.cannot_start() is None and fit.cannot_start() is None

    def dry_run() -> subprocess.CompletedProcess:  # the plan `sar run` prints before anything runs
        return subprocess.run(
            [sys.executable, "-m", "sar.cli", "run", "reorient", "--preset", "smoke", "--methods", "curr",
             "--out", str(tmp_path), "--dry-run"], capture_output=True, text=True, timeout=300,
        )  # fmt: skip

    done = dry_run()
    assert done.returncode == 0 and "cannot start" not in done.stdout, done.stderr[-2000:]
    (play.run_dir / "final").rmdir()
    done = dry_run()
    assert done.stdout.count("cannot start: ") == 1 and "RL+Curr continues it" in done.stdout, done.stdout


def test_a_killed_worker_is_retried_up_to_the_limit(tmp_path):
    once, always, after = tmp_path / "once", tmp_path / "always", tmp_path / "after"
    phases = [FakePhase(once, die_times=1), FakePhase(always, die_times=9), FakePhase(after, needs=(once,))]
    outcome = execute(phases, jobs=2, poll_s=0.05, retries=2)
    assert sorted(p.key.name for p in outcome.done) == ["after", "once"]
    assert [p.key for p in outcome.failed] == [always]
    assert outcome.tries == {once: 2, always: 3, after: 1}
    assert "killed by SIGKILL" in outcome.details[always]
    # each attempt has its start line; only the ones that lived have an end line
    events = [(a["attempt"], a["event"]) for a in read_attempts(FakePhase(once))]
    assert events == [(1, "start"), (2, "start"), (2, "end")]
    assert read_attempts(FakePhase(once))[-1]["ending"] == "done"
    no_retries = execute([FakePhase(tmp_path / "x", die_times=1)], jobs=1, poll_s=0.05, retries=0)
    assert len(no_retries.failed) == 1 and no_retries.tries[tmp_path / "x"] == 1


def test_attempt_records_survive_a_cut_line_and_one_process_runs_a_phase(tmp_path):
    import fcntl

    phase = FakePhase(tmp_path / "p")
    path = attempts_path(phase)
    path.parent.mkdir(parents=True)
    path.write_text('{"attempt": 1, "event": "start"}\n{"attempt": 1, "ev')  # killed mid-line
    assert read_attempts(phase) == [{"attempt": 1, "event": "start"}]
    with open(path.with_name(".attempt.lock"), "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another process is running it
        assert run_attempt(phase, 2, threads=1) is Ending.BUSY  # not a failure: nothing ran
    assert not phase.key.exists()
    end = read_attempts(phase)[-1]
    assert (end["ending"], end["attempt"]) == ("busy", 2)
    assert "is being run by another process" in end["detail"]
    assert run_attempt(phase, 3, threads=1) is Ending.DONE and phase.key.is_file()


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs 2 CPUs")
def test_two_jobs_run_at_once_on_their_own_cores(tmp_path):
    x, y = tmp_path / "x", tmp_path / "y"
    outcome = execute([FakePhase(x, meet=y), FakePhase(y, meet=x)], jobs=2, poll_s=0.05)
    assert len(outcome.done) == 2  # each waited for the other to start: they ran at the same time
    tx, ty = json.loads(x.read_text()), json.loads(y.read_text())
    assert tx["start"] < ty["end"] and ty["start"] < tx["end"]
    assert tx["cpus"] == ty["cpus"] == len(os.sched_getaffinity(0)) // 2
    slots = _core_slots(2)
    assert slots is not None and not set(slots[0]) & set(slots[1])


def test_summary_of_nothing_yet(tmp_path):
    phases = plan(get_recipe("reorient"), "smoke", "sar,e2e,curr", [0], tmp_path)
    assert summarize(phases) == []
    assert format_table([]) == "(no evaluations yet)"


def test_the_presets_table_in_the_docs_matches_the_code():
    text = (Path(__file__).parents[1] / "docs" / "experiments.md").read_text()
    for recipe in RECIPES.values():
        for name, b in recipe.presets.items():
            a = b.agent
            cells = [
                recipe.name,
                name,
                f"{b.play:,}",
                f"{b.train:,}",
                f"{b.transfer:,}" if b.transfer else "-",
            ]
            cells += [f"{b.play + b.train:,}"]
            cells += [
                f"{a.n_envs} x {a.updates_per_step:g}",
                a.learner_label(),
                str(b.activation_episodes),
                str(b.eval_episodes),
                f"{b.curve_episodes} every {b.curve_every:,}" if b.curve_every else "-",
            ]
            assert "| " + " | ".join(cells) + " |" in text, cells


def test_a_subset_phase_records_its_own_vaf_and_the_fits(tmp_path):
    from conftest import mixed_sources
    from sar.activations import ActivationSet, Probe
    from sar.experiments.phases import SubsetPhase
    from sar.synergies import SynergyBasis

    fit = tmp_path / "synergies"
    fit.mkdir()
    frames = mixed_sources(k=6, frames=3000)[0].astype(np.float32)
    full = SynergyBasis.fit(frames, 6, seed=0)
    full.save(fit / "synergies.npz")
    SubsetPhase(fit, tmp_path / "no-frames", 3).run()  # a fit whose frames are gone: only the fit's VAF
    assert json.loads((tmp_path / "no-frames" / "basis.json").read_text())["vaf_of_fit"] == full.explained_vaf
    assert not {"vaf", "vaf_how"} & json.loads((tmp_path / "no-frames" / "basis.json").read_text()).keys()
    ActivationSet(frames, np.zeros(30), np.full(30, 100), "synthetic", Probe.MUSCLE).save(
        fit / "activations.npz"
    )
    SubsetPhase(fit, tmp_path / "first3", 3).run()
    info = json.loads((tmp_path / "first3" / "basis.json").read_text())
    first3 = SynergyBasis.load(tmp_path / "first3" / "synergies.npz")
    assert info["n_synergies"] == 3 and info["vaf_of_fit"] == pytest.approx(full.explained_vaf)
    # three of six mixed sources: their own VAF, well under the six's (~1), is what basis.json calls vaf
    assert (
        info["vaf"] == pytest.approx(first3.reconstruction_vaf(frames))
        and info["vaf"] < 0.9 * full.explained_vaf
    )
    assert "fit's frames" in info["vaf_how"]


def test_a_subset_basis_counts_the_wall_clock_of_the_fit_it_came_from(tmp_path):
    from sar.report.summary import _fit_clock_s

    fit, subset = tmp_path / "synergies", tmp_path / "synergies-first8"
    fit.mkdir()
    subset.mkdir()
    (fit / "fit.json").write_text(json.dumps({"wall_clock_s": 57.0}))
    (subset / "basis.json").write_text(json.dumps({"kind": "first 8 synergies", "of": str(fit)}))
    assert _fit_clock_s(fit) == _fit_clock_s(subset) == 57.0
    assert _fit_clock_s(tmp_path / "nothing") == 0.0


def test_a_train_phase_reads_its_progress_by_column_name(tmp_path):
    phases = plan(get_recipe("reorient"), "smoke", "e2e", [0], tmp_path)
    phase = next(p for p in phases if isinstance(p, TrainPhase))
    assert phase.steps_done() == 0 and phase.latest() == ""
    phase.run_dir.mkdir(parents=True)
    metrics = phase.run_dir / "metrics.csv"
    metrics.write_text("episodes,train/success_any,step,train/return\n20,0.25,488,12.5\n40,0.5,930")  # cut
    (phase.run_dir / "checkpoint").mkdir()  # past smoke's first checkpoint: a run that has one
    (phase.run_dir / "checkpoint" / "state.json").write_text('{"num_timesteps": 400}')
    assert phase.steps_done() == 488 and phase.latest() == "success 0.25"
