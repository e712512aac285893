"""Runs whose numbers can be trusted (issue "sound runs"): independent random streams, the precision and
basis a run records and keeps, RL+Curr under its own settings, evaluations tied to what they scored,
unstable episodes counted as failures."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import mixed_sources
from sar.agents import AgentConfig, Precision
from sar.evaluate import EpisodeRecord, EvalResult
from sar.files import read_table
from sar.runconfig import Method, TrainConfig
from sar.rundir import policy_fingerprint
from sar.seeding import Stream, agent_seed, env_seeds, evaluation_seed, recording_seed, stream_seed

TINY = AgentConfig(learning_starts=100, net_arch=(32, 32), batch_size=64, buffer_size=5000)
HAND = "myoHandReorient8-v0"
EXPORT = Path(__file__).parents[1] / "examples" / "export_results.py"


# ------------------------------------------------------------------------------------------- the streams
def test_streams_of_neighbouring_seeds_ranks_and_resumes_are_all_distinct():
    env = {s for seed in range(5) for start in (0, 10_000, 20_000) for s in env_seeds(seed, 4, start)}
    assert len(env) == 5 * 3 * 4  # seed + rank would give seed 0 rank 1 == seed 1 rank 0
    others = {f(seed) for seed in range(5) for f in (evaluation_seed, agent_seed, recording_seed)}
    assert len(others) == 15 and not others & env
    # the children are numpy's spawned children of SeedSequence(seed)
    child = np.random.SeedSequence(3).spawn(2)[1]
    assert stream_seed(3, Stream.EVALUATION) == int(child.generate_state(1, np.uint32)[0])
    with pytest.raises(ValueError, match="non-negative"):
        stream_seed(-1, Stream.AGENT)


@pytest.mark.myosuite
def test_seeds_0_to_4_with_4_envs_start_20_distinct_episodes(tmp_path):
    from sar.train import start_agent

    first = []
    for seed in range(5):
        config = TrainConfig(HAND, 1000, seed=seed, agent=replace(TINY, n_envs=4))
        agent, _ = start_agent(config, tmp_path / f"s{seed}", None, resuming=False)
        venv = agent.model.get_env()
        venv.reset()  # what learn() does first
        first += [tuple(np.round(o, 10)) for o in venv.get_original_obs()]
        venv.close()
    assert len(set(first)) == 20


# ------------------------------------------------------------------------------ precision, basis, curr
@pytest.mark.myosuite
@pytest.mark.slow
def test_precision_is_resolved_once_recorded_and_kept_on_resume(tmp_path, monkeypatch, capsys):
    from sar import agents
    from sar.train import train

    monkeypatch.setattr(agents, "_cpu_bf16_flags", lambda: ["avx512_bf16"])
    config = TrainConfig(HAND, 300, agent=replace(TINY, precision="auto"), checkpoint_every=100)
    run = train(config, tmp_path / "run")
    saved = TrainConfig.load(run / "config.yaml")
    done = json.loads((run / "done.json").read_text())
    assert saved.agent.precision is Precision.BF16 and done["precision"] == "bf16"
    assert saved.precision_source == done["precision_source"] == "auto: cpu has avx512_bf16"
    assert saved.same_learning(config)  # 'auto' stands for what was recorded
    assert not saved.same_learning(replace(config, agent=replace(TINY, precision="fp32")))

    # the same run resumed on a machine that would choose fp32: it goes on in the recorded bf16
    monkeypatch.setattr(agents, "_cpu_bf16_flags", lambda: [])
    longer = replace(saved, steps=500)
    longer.save(run / "config.yaml")
    (run / "done.json").unlink()
    train(config := replace(config, steps=500), run, resume=True)
    assert "continues in bf16, emulated on this CPU" in capsys.readouterr().err
    assert TrainConfig.load(run / "config.yaml").agent.precision is Precision.BF16
    assert json.loads((run / "done.json").read_text())["precision"] == "bf16"
    with pytest.raises(ValueError, match="differs from the given config"):
        train(replace(config, agent=replace(TINY, precision="fp32")), run, resume=True)

    # each start and resume recorded its stack and machine (a run may span machines); done.json the last
    from importlib.metadata import version

    from sar.provenance import read_sessions

    sessions = read_sessions(run)
    assert [s["from_step"] for s in sessions] == [0, 300]
    for s in sessions:
        assert s["software"]["mujoco"] == version("mujoco") and s["software"]["torch"] == version("torch")
        assert s["machine"]["cores"] >= 1 and s["machine"]["cpu"]
    done = json.loads((run / "done.json").read_text())
    assert done["software"] == sessions[-1]["software"]
    assert done["machine"]["cpu"] == sessions[-1]["machine"]["cpu"]
    # a start from scratch in the same folder (its first attempt died before a checkpoint) starts them anew
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "sessions.jsonl").write_text('{"from_step": 0, "software": {}, "machine": {}}\n')
    train(replace(config, steps=100), fresh)
    assert [s["from_step"] for s in read_sessions(fresh)] == [0] and read_sessions(fresh)[0]["software"]


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_sar_run_trains_and_is_scored_on_its_own_copy_of_the_basis(tmp_path, capsys):
    from sar.runs import Run, evaluate_run
    from sar.synergies import SynergyBasis
    from sar.train import train

    data = np.clip(mixed_sources(k=6, muscles=39, frames=2000)[0] * 0.1 + 0.3, 0, 1)
    source = SynergyBasis.fit(data, 5).save(tmp_path / "synergies.npz")
    config = TrainConfig(
        HAND, 300, Method.SAR, agent=TINY, synergies=str(source), checkpoint_every=100, eval_every=200
    )
    run = train(config, tmp_path / "run")
    kept = SynergyBasis.load(run / "synergies.npz")
    # the source is refitted with another N: using it would change the policy's action space
    SynergyBasis.fit(data, 3).save(source)
    longer = replace(config, steps=500)
    longer.save(run / "config.yaml")
    (run / "done.json").unlink()
    train(longer, run, resume=True)
    err = capsys.readouterr().err
    assert f"{source} differs from the basis this run started with" in err
    assert Run.open(run).basis().equals(kept)
    result = evaluate_run(run, HAND, episodes=2)
    assert result.scored["basis_sha256"] == policy_fingerprint(run)["basis_sha256"]
    assert [int(r["step"]) for r in read_table(run / "evals.csv")] == [0, 200, 300, 400, 500]


@pytest.mark.myosuite
@pytest.mark.slow
def test_rl_curr_trains_with_its_own_settings_not_the_play_models(tmp_path):
    from stable_baselines3 import SAC

    from sar.train import train

    play = train(TrainConfig(HAND, 300, agent=TINY, checkpoint_every=300), tmp_path / "play")
    mine = replace(TINY, batch_size=32, tau=0.05, gamma=0.9, learning_rate=5e-4, updates_per_step=0.5)
    config = TrainConfig(HAND, 300, Method.CURR, seed=5, agent=mine, init_from=str(play))
    run = train(config, tmp_path / "curr")
    model = SAC.load(run / "final" / "model.zip", device="cpu")
    assert (model.batch_size, model.tau, model.gamma) == (32, 0.05, 0.9)
    assert (model.train_freq.frequency, model.gradient_steps) == (2, 1)
    assert model.learning_rate(1.0) == pytest.approx(5e-4)
    assert model.seed == agent_seed(5) and model.num_timesteps == 300
    from sar.checkpoints import buffer_size

    assert buffer_size(run / "final") == 600  # play's 300 and its own
    with pytest.raises(ValueError, match="RL\\+Curr continues those networks"):
        train(replace(config, agent=replace(mine, net_arch=(64, 64))), tmp_path / "curr-wide")


# ------------------------------------------------------------------------------ results tied to a policy
@pytest.mark.myosuite
@pytest.mark.slow
def test_an_evaluation_is_done_only_for_the_policy_it_scored(tmp_path):
    from sar.experiments.phases import EvalPhase
    from sar.train import train

    config = TrainConfig(HAND, 200, agent=TINY, checkpoint_every=200)
    run = train(config, tmp_path / "run")
    phase = EvalPhase(run, (HAND,), episodes=2, seed=evaluation_seed(0))
    assert not phase.done()
    phase.run()
    scored = EvalResult.load(phase.output(HAND)).scored
    assert scored["step"] == 200 and scored["policy_sha256"] == policy_fingerprint(run)["policy_sha256"]
    assert phase.done()
    shutil.rmtree(run)  # retrained (another seed, so other weights): the old score is stale
    train(replace(config, seed=1), run)
    assert not phase.done()
    phase.run()
    assert phase.done()
    # a result written before results named their policy is not trusted either
    data = json.loads(phase.output(HAND).read_text())
    del data["scored"]
    phase.output(HAND).write_text(json.dumps(data))
    assert not phase.done()
    # an exported run (small files only, as docs/results holds it or a new machine's results folder is
    # seeded from it): its result stands for the step it scored, since there are no weights to score again
    phase.run()
    exported = tmp_path / "exported"
    subprocess.run([sys.executable, str(EXPORT), str(run), str(exported)], check=True, capture_output=True)
    again = EvalPhase(exported, (HAND,), episodes=2, seed=evaluation_seed(0))
    assert again.done()
    done = json.loads((exported / "done.json").read_text())
    (exported / "done.json").write_text(json.dumps({**done, "num_timesteps": 400}))
    assert not again.done()  # not the step it scored


def test_an_export_with_finished_leaves_out_the_runs_still_training(tmp_path):
    src, dest = tmp_path / "quick", tmp_path / "export"
    for run, finished in (("seed0/e2e", True), ("seed1/e2e", False)):
        (src / run / "eval").mkdir(parents=True)
        for name in (
            "config.yaml",
            "metrics.csv",
            "eval/myoHandReorient100-v0.json",
            *(["done.json"] * finished),
        ):
            (src / run / name).write_text("{}")
    (src / "seed1" / "synergies").mkdir()
    (src / "seed1" / "synergies" / "fit.json").write_text("{}")  # not a training run: kept
    subprocess.run([sys.executable, str(EXPORT), str(src), str(dest), "--finished"], check=True)
    kept = sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file())
    run = "seed0/e2e/"
    assert kept == [f"{run}config.yaml", f"{run}done.json", f"{run}eval/myoHandReorient100-v0.json",
                    f"{run}metrics.csv", "seed1/synergies/fit.json"]  # fmt: skip
    subprocess.run([sys.executable, str(EXPORT), str(src), str(tmp_path / "all")], check=True)
    assert (tmp_path / "all" / "seed1" / "e2e" / "metrics.csv").is_file()  # without it, everything


def _record(solved: bool, distance: float = 0.0, unstable: bool = False, ret: float = 1.0) -> EpisodeRecord:
    return EpisodeRecord(ret, 50, solved, solved, distance, unstable)


def test_unstable_episodes_count_as_failures_and_the_stable_rule_is_kept_beside():
    episodes = (_record(True, 2.0), _record(True, 4.0), _record(True, 3.0, unstable=True), _record(False))
    result = EvalResult("myoLegWalk-v0", "distance", 0, True, episodes)
    assert result.success_any == 0.5 and result.success_any_stable == pytest.approx(2 / 3)
    assert result.mean_distance == 1.5 and result.mean_distance_stable == 2.0
    summary = result.summary()
    assert summary["eval/success_final"] == 0.5
    assert summary["eval/success_final_stable"] == pytest.approx(2 / 3)
    assert summary["eval/unstable_episodes"] == 1 and summary["eval/distinct_episodes"] == 4


def test_distinct_episodes_see_one_episode_repeated():
    same = tuple(_record(False, -1.12, ret=738.68) for _ in range(5))
    assert EvalResult("myoLegWalk-v0", "distance", 0, True, same).distinct_episodes == 1


def test_summary_rows_show_the_recording_episodes_of_sar_runs(tmp_path):
    from sar.report.summary import eval_row

    fit = tmp_path / "synergies"
    fit.mkdir()
    (fit / "fit.json").write_text(json.dumps({"episodes_requested": 1000, "wall_clock_s": 5.0}))
    result = EvalResult(HAND, "success", 0, True, (_record(True), _record(False, unstable=True)))
    sar_cfg = TrainConfig(HAND, 100, Method.SAR, synergies=str(fit / "synergies.npz"))
    row = eval_row(sar_cfg, tmp_path / "sar", result, fit_dir=fit)
    assert row["recording_episodes"] == 1000
    assert row["success_any"] == 0.5 and row["success_any_stable"] == 1.0
    assert eval_row(TrainConfig(HAND, 100, Method.E2E), tmp_path / "e2e", result)["recording_episodes"] == 0
