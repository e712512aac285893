"""The `sar` command as a user runs it: a real subprocess, real files, exit codes and messages."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import mixed_sources
from sar import ActivationSet, Probe, SynergyBasis


def sar(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sar.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def assert_user_error(result: subprocess.CompletedProcess, *fragments: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture
def synthetic_acts(tmp_path):
    data, _, _ = mixed_sources()
    data = data + np.random.default_rng(0).normal(scale=1e-3, size=data.shape)
    acts = ActivationSet(
        data.astype(np.float32), np.zeros(40), np.full(40, 100), "synthetic-v0", Probe.MUSCLE
    )
    return acts.save(tmp_path / "acts.npz")


@pytest.mark.core
def test_the_cli_and_loading_a_basis_do_not_import_scikit_learn():
    """scikit-learn (~2 s to import here) is loaded only by a fit: every `sar` command, and every phase
    process of `sar run`, starts without it (sar.synergies imports it inside fit)."""
    code = (
        "import sys, sar, sar.cli, sar.wrappers, sar.export; from sar import SynergyBasis; "
        "print(sorted(m for m in ('sklearn', 'scipy', 'torch') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["[]"]


@pytest.mark.core
def test_fit_picks_n_from_vaf_prints_table_and_saves(synthetic_acts, tmp_path):
    out = tmp_path / "syn.npz"
    result = sar("fit", str(synthetic_acts), "--vaf", "0.99", "-o", str(out))
    assert result.returncode == 0, result.stderr
    basis = SynergyBasis.load(out)
    assert basis.n_synergies == 6
    assert "6  " in result.stdout and "<- n" in result.stdout and f"saved {out}" in result.stdout
    assert f"{basis.vaf[5]:.4f}" in result.stdout
    shown = sar("inspect", str(out))
    assert shown.returncode == 0 and "n_synergies: 6" in shown.stdout and "decoding: inverse" in shown.stdout
    assert "a subset" not in shown.stdout
    basis.subset(range(3)).save(tmp_path / "first3.npz")  # its header's vaf is the fit's: inspect says so
    shown = sar("inspect", str(tmp_path / "first3.npz"))
    assert (
        shown.returncode == 0
        and "a subset of a fit of 6: its vaf and the table below are the fit's" in shown.stdout
    )
    frames = ActivationSet.load(synthetic_acts).frames  # its own VAF on the fit's recording
    shown = sar("inspect", str(tmp_path / "first3.npz"), "--activations", str(synthetic_acts))
    own = basis.subset(range(3)).reconstruction_vaf(frames)
    assert shown.returncode == 0 and f"VAF of these 3 synergies on {synthetic_acts}" in shown.stdout
    assert f"{own:.4f}" in shown.stdout and own < basis.explained_vaf - 0.1
    (tmp_path / "syn").mkdir()  # a recipe's synergies folder: its activations.npz
    (tmp_path / "syn" / "activations.npz").write_bytes(synthetic_acts.read_bytes())
    shown = sar("inspect", str(tmp_path / "first3.npz"), "--activations", str(tmp_path / "syn"))
    assert shown.returncode == 0 and f"{own:.4f}" in shown.stdout
    assert_user_error(sar("inspect", str(out), "--activations", str(tmp_path)), "no activations.npz in")
    narrow = ActivationSet(frames[:, :10], np.zeros(40), np.full(40, 100), "synthetic-v0", Probe.MUSCLE)
    wrong = sar("inspect", str(out), "--activations", str(narrow.save(tmp_path / "narrow.npz")))
    assert_user_error(wrong, "has 10 muscles and the basis 39")
    assert "synergy basis" not in wrong.stdout  # refused before anything is printed


@pytest.mark.core
def test_fit_flags_reach_the_basis(synthetic_acts, tmp_path):
    out = tmp_path / "syn.npz"
    result = sar(
        "fit",
        str(synthetic_acts),
        "--n",
        "4",
        "--seed",
        "5",
        "--decoding",
        "direct",
        "--whiten",
        "arbitrary-variance",
        "-o",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    header = SynergyBasis.load(out).header()
    assert (header["n_synergies"], header["fit_seed"], header["decoding"], header["whiten"]) == (
        4,
        5,
        "direct",
        "arbitrary-variance",
    )


def test_user_errors_are_one_line_exit_2(synthetic_acts, tmp_path):
    assert_user_error(sar("fit", str(tmp_path / "nope.npz"), "-o", str(tmp_path / "s.npz")), "no such file")
    (tmp_path / "junk.npz").write_bytes(b"\x00" * 100)
    assert_user_error(sar("fit", str(tmp_path / "junk.npz"), "-o", str(tmp_path / "s.npz")), "corrupt")
    assert_user_error(sar("inspect", str(tmp_path / "junk.npz")), "junk.npz")
    assert_user_error(
        sar("fit", str(synthetic_acts), "--n", "50", "-o", str(tmp_path / "s.npz")),
        "larger than the number of muscles (39)",
    )
    assert_user_error(sar("collect", "myoNoSuchEnv-v0", "-o", str(tmp_path / "a.npz")), "myoNoSuchEnv-v0")
    assert_user_error(
        sar(
            "collect",
            "myoHandReorient8-v0",
            "--policy",
            str(tmp_path / "x.zip"),
            "-o",
            str(tmp_path / "a.npz"),
        ),
        "no such policy file",
    )
    assert not (tmp_path / "s.npz").exists()
    assert_user_error(sar("gait", str(tmp_path), "-o", str(tmp_path / "g.png")), "not a run directory")
    assert_user_error(sar("gait", str(tmp_path), "-o", str(tmp_path / "g.gif")), "name the figure .png")


@pytest.mark.core
def test_bad_option_values_exit_2(synthetic_acts, tmp_path):
    result = sar("fit", str(synthetic_acts), "--decoding", "reverse", "-o", str(tmp_path / "s.npz"))
    assert result.returncode == 2 and "Traceback" not in result.stderr and "reverse" in result.stderr


@pytest.mark.core
def test_newer_format_file_is_refused_by_inspect(synthetic_acts, tmp_path):
    with np.load(synthetic_acts) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays["header_json"]))
    header["format_version"] = 7
    arrays["header_json"] = np.array(json.dumps(header))
    np.savez(tmp_path / "new.npz", **arrays)
    assert_user_error(sar("inspect", str(tmp_path / "new.npz")), "newer than this sar reads")


@pytest.mark.myosuite
@pytest.mark.core
def test_quickstart_collect_fit_rollout(tmp_path):
    acts, syn = tmp_path / "acts.npz", tmp_path / "syn.npz"
    result = sar("collect", "myoHandReorient8-v0", "--episodes", "30", "--seed", "1", "-o", str(acts))
    assert result.returncode == 0, result.stderr
    assert "x 39 muscle-activation" in result.stdout
    result = sar("fit", str(acts), "--n", "20", "-o", str(syn))
    assert result.returncode == 0, result.stderr
    result = sar("rollout", "myoHandReorient8-v0", "-s", str(syn), "--phi", "0.66", "--episodes", "2")
    assert result.returncode == 0, result.stderr
    assert "59 dims (20 synergies + 39 task-specific)" in result.stdout
    assert result.stdout.count("episode ") == 2
    wrong = sar("rollout", "myoLegWalk-v0", "-s", str(syn))
    assert_user_error(wrong, "39 muscles", "80 dimensions")


@pytest.mark.myosuite
@pytest.mark.core
def test_readme_quickstart_script_runs(tmp_path):
    """The one-command quickstart of README.md, exactly as shipped."""
    import os
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "quickstart.sh"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    result = subprocess.run(
        ["bash", str(script), str(tmp_path / "qs")], capture_output=True, text=True, env=env, timeout=600
    )
    assert result.returncode == 0, result.stderr
    assert "saved" in result.stdout and "<- n" in result.stdout
    assert result.stdout.count("solved at any step") == 3
    assert SynergyBasis.load(tmp_path / "qs" / "synergies.npz").n_synergies == 20


@pytest.mark.myosuite
def test_train_refuses_bad_input_before_training(tmp_path):
    basis = SynergyBasis.fit(mixed_sources()[0], 6).save(tmp_path / "hand39.npz")
    wrong = sar(
        "train", "myoLegWalk-v0", "--method", "sar", "--synergies", str(basis), "--out", str(tmp_path / "r")
    )
    assert_user_error(wrong, "39 muscles", "80 dimensions")
    assert not (tmp_path / "r" / "checkpoint").exists()
    assert_user_error(
        sar("train", "myoLegWalk-v0", "--method", "dqn", "--out", str(tmp_path / "r2")),
        "method must be one of play, e2e, sar, curr",
        "got 'dqn'",
    )
    assert_user_error(
        sar("train", "myoLegWalk-v0", "--method", "sar", "--out", str(tmp_path / "r3")),
        "needs a synergy basis",
    )
    assert_user_error(
        sar("train", "myoHandReorient9-v0", "--out", str(tmp_path / "r4")),
        "unknown env id 'myoHandReorient9-v0'",
        "myoHandReorient8-v0",
    )


def test_run_and_eval_refuse_bad_names_before_anything_runs(tmp_path):
    out = str(tmp_path / "runs")
    assert_user_error(sar("run", "hand", "--out", out), "unknown experiment 'hand'", "reorient, locomotion")
    assert_user_error(
        sar("run", "reorient", "--preset", "turbo", "--out", out),
        "unknown preset 'turbo'",
        "smoke, quick, fast, paper-samples, paper",
    )
    assert_user_error(
        sar("run", "reorient", "--methods", "sar,ppo", "--out", out), "unknown method 'ppo'", "sar, e2e, curr"
    )
    assert_user_error(sar("run", "reorient", "--seeds", "0,x", "--out", out), "--seeds must be")
    assert_user_error(sar("eval", str(tmp_path)), "not a run directory")
    assert_user_error(
        sar("train", "reorient8", "--algo", "ddpg", "--out", str(tmp_path / "a")),
        "algo must be one of sac, tqc, crossq, simba",
    )
    assert not (tmp_path / "runs").exists()


def test_run_dry_run_prints_the_plan(tmp_path):
    result = sar(
        "run", "locomotion", "--preset", "quick", "--seeds", "0,1", "--out", str(tmp_path), "--dry-run"
    )
    assert result.returncode == 0, result.stderr
    # per seed: play, synergies, 3 runs and their evals, 4 transfer envs x 3 methods and their evals
    assert result.stdout.count("[todo  ]") == 2 * (2 + 3 * 2 + 12 * 2)
    assert "seed1/transfer/myoLegStairTerrainWalk-v0/sar" in result.stdout
    assert "seed1/transfer/sarLegWalkDiagonal-v0/e2e" in result.stdout
    assert not any(tmp_path.iterdir())


def test_train_with_config_refuses_options_it_would_ignore(tmp_path):
    config = tmp_path / "config.yaml"
    config.write_text("env_id: myoHandReorient8-v0\nsteps: 100\nmethod: play\nseed: 0\n")
    assert_user_error(
        sar("train", "--config", str(config), "--precision", "bf16"), "--precision cannot change a run"
    )
    assert_user_error(sar("train", "myoHandReorient8-v0", "--config", str(config)), "ENV_ID cannot change")
    assert not (tmp_path / "metrics.csv").exists()
