"""`sar run` end to end on real MyoSuite envs at the smoke preset, then `sar eval` on one of its runs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.myosuite, pytest.mark.slow]


def _sar(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sar.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def _tags(run_dir: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags: set[str] = set()
    for events in (run_dir / "tb").glob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    return tags


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    done = _sar("run", "reorient", "--preset", "smoke", "--out", str(out), "--jobs", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    return out / "reorient" / "smoke", done


def test_smoke_run_writes_every_phase(smoke_run):
    root, done = smoke_run
    seed = root / "seed0"
    steps = {
        m: json.loads((seed / m / "done.json").read_text())["num_timesteps"]
        for m in ("play", "sar", "curr", "e2e")
    }
    # identical total samples from the start of play: what the runs actually did, not what was planned
    assert steps["play"] + steps["sar"] == steps["play"] + steps["curr"] == steps["e2e"] == 1200
    for method in ("sar", "curr", "e2e"):
        for env in ("myoHandReorient100-v0", "myoHandReorientID-v0", "myoHandReorientOOD-v0",
                    "sarHandReorientRealObjs-v0"):  # fmt: skip
            result = json.loads((seed / method / "eval" / f"{env}.json").read_text())
            assert len(result["episodes"]) == 3 and result["env_id"] == env
        assert (seed / method / "metrics.csv").is_file() and (seed / method / "log.txt").is_file()
        tags = _tags(seed / method)
        assert {"train/return", "train/success_any", "eval/myoHandReorientID-v0/success_any"} <= tags
    # RL+Curr continues the play policy without a random warm-up; SAR-RL keeps the basis it trained with
    from stable_baselines3 import SAC

    assert SAC.load(seed / "curr" / "final" / "model.zip", device="cpu").learning_starts == 0
    assert (seed / "sar" / "synergies.npz").is_file()
    fit = json.loads((seed / "synergies" / "fit.json").read_text())
    assert fit["n_synergies"] == 20 and fit["frames"] > 0
    # few-shot on the real objects: SAR-RL with the first 8 synergies of the same fit, RL-E2E, no RL+Curr
    from sar.synergies import SynergyBasis

    transfer = seed / "transfer" / "sarHandReorientRealObjs-v0"
    assert sorted(p.name for p in transfer.iterdir()) == ["e2e", "sar"]
    kept = SynergyBasis.load(transfer / "sar" / "synergies.npz")
    full = SynergyBasis.load(seed / "synergies" / "synergies.npz")
    assert kept.n_synergies == 8 and kept.equals(full.subset(range(8)))
    for method in ("sar", "e2e"):
        result = json.loads((transfer / method / "eval" / "sarHandReorientRealObjs-v0.json").read_text())
        assert len(result["episodes"]) == 3
    with (root / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 4 + 2 and {r["samples_total"] for r in rows} == {"1200"}
    assert "reorient-ood" in done.stdout and "reorient-real" in done.stdout
    assert "13 phases done now, 0 already done, 0 failed, 0 blocked" in done.stdout


def test_rerun_skips_everything(smoke_run):
    root, _ = smoke_run
    again = _sar("run", "reorient", "--preset", "smoke", "--out", str(root.parent.parent), timeout=120)
    assert again.returncode == 0, again.stderr
    assert "0 phases done now, 13 already done" in again.stdout


def test_video_poses_and_report_of_the_smoke_run(smoke_run, tmp_path):
    import imageio.v3 as iio

    from conftest import open_in_browser

    root, _ = smoke_run
    seed = root / "seed0"
    video = seed / "sar" / "videos" / "reorient100.mp4"
    done = _sar("video", str(seed / "sar"), "-o", str(video), "--episodes", "1", "--width", "128",
                "--height", "96", timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    frames = iio.imread(video, plugin="FFMPEG", index=None)
    assert frames.shape[1:] == (96, 128, 3) and len(frames) >= 10 and frames.std() > 5  # drawn, not black
    assert "1 episodes" in done.stdout and "solved at the end" in done.stdout and "MUJOCO_GL=" in done.stdout
    poses = seed / "synergies" / "poses.png"
    done = _sar("poses", str(seed / "synergies" / "synergies.npz"), "--task", "reorient8", "-o", str(poses),
                "--synergies", "2", "--hold-steps", "3", timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert iio.imread(poses).std() > 5
    bad = _sar("video", str(seed / "sar"), "-o", str(tmp_path / "x.gif"), timeout=120)
    assert bad.returncode == 2 and "name it .mp4 or .webm" in bad.stderr

    recorded = json.loads((root / "experiment.json").read_text())
    assert recorded["command"].startswith("sar run reorient --preset smoke")
    done = _sar("report", str(root.parent.parent), "-o", str(tmp_path / "report"), timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    html = (tmp_path / "report" / "index.html").read_text()
    assert "reorient / smoke" in html and recorded["command"] in html
    for name in ("zero-shot", "vaf", "aggregate", "poses-0"):
        assert (tmp_path / "report" / "e0" / f"{name}.png").is_file()
    # too few episodes for a metrics row: the curves are listed as missing, with the reason
    has_curves = (tmp_path / "report" / "e0" / "curves-myoHandReorient100-v0.png").is_file()
    assert has_curves or "no run logged 2+ rows of metrics yet" in html
    seen = open_in_browser(tmp_path / "report" / "index.html")
    assert seen["errors"] == [] and seen["images"] and all(i["w"] > 0 for i in seen["images"])
    assert len(seen["videos"]) == 1 and seen["videos"][0]["ready"] >= 1 and not seen["videos"][0]["error"]


ABLATIONS_SWEEP = """\
name: ablations
preset: smoke
seeds: [0]
runs:
  - experiment: reorient-phi-posthoc
    phi: [0.2, 1.0]
  - experiment: reorient-first-last
  - experiment: reorient-random
  - experiment: reorient-phi
    phi: [0.2, 1.0]
"""
"""The other four ablations as one sweep, two phi values each: the same code paths as ``sar run`` of each
at its six default values, in half the time (one plan, both cores busy to the end)."""


def test_ablations_reuse_the_smoke_run_and_appear_in_the_report(smoke_run, tmp_path):
    root, _ = smoke_run
    out = root.parent.parent
    done = _sar("run", "reorient-decoding", "--preset", "smoke", "--out", str(out), "--jobs", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    assert " 0 failed, 0 blocked" in done.stdout and "already done" in done.stdout  # play etc. reused
    spec = tmp_path / "ablations.yaml"
    spec.write_text(ABLATIONS_SWEEP)
    done = _sar("sweep", str(spec), "--out", str(out), "--jobs", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    assert " 0 failed, 0 blocked" in done.stdout
    status = json.loads((out / "sweeps" / "ablations" / "status.json").read_text())["phases"]
    reused = {p["phase"] for p in status if p["status"] == "already done"}
    assert {"reorient/smoke/seed0/play", "reorient/smoke/seed0/sar"} <= reused  # the smoke run's
    seed = root / "seed0"
    posthoc = json.loads((seed / "sar" / "eval" / "phi-0.2" / "myoHandReorientOOD-v0.json").read_text())
    assert posthoc["env_id"] == "myoHandReorientOOD-v0" and len(posthoc["episodes"]) == 3
    last = json.loads((seed / "ablations" / "first-last" / "bases" / "last" / "basis.json").read_text())
    assert last["indices"] == list(range(19, 39))  # the last 20 of min(2 x 20, 39 muscles) = 39 synergies
    assert (seed / "ablations" / "decoding" / "direct" / "done.json").is_file()
    recorded = json.loads((root / "experiment.json").read_text())
    assert set(recorded["ablations"]) == {"reorient-phi-posthoc", "reorient-first-last", "reorient-random",
                                          "reorient-decoding", "reorient-phi"}  # fmt: skip
    assert recorded["command"].startswith("sar run reorient --preset smoke")  # the recipe's own, kept
    with (root / "summary-reorient-phi.csv").open() as f:  # written by the sweep as by sar run
        variants = {r["variant"] for r in csv.DictReader(f)}
    assert variants == {"", "phi/phi-0.2", "phi/phi-1"}
    with (root / "summary.csv").open() as f:  # the experiment's own table is left as it was
        assert {r["method"] for r in csv.DictReader(f)} == {"sar", "e2e", "curr"}
    done = _sar("report", str(out), "-o", str(tmp_path / "report"), timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    for kind in ("phi", "phi-posthoc", "first-last", "random", "decoding"):
        assert (tmp_path / "report" / "e0" / f"ablation-{kind}.png").is_file(), kind
    assert "Ablation:" not in (tmp_path / "report" / "index.html").read_text()  # none listed as missing


def test_eval_command_on_a_sar_run(smoke_run):
    root, _ = smoke_run
    run = root / "seed0" / "sar"
    done = _sar("eval", str(run), "--env", "reorient8", "--episodes", "2", "--seed", "5", timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads((run / "eval" / "myoHandReorient8-v0.json").read_text())
    assert result["seed"] == 5 and len(result["episodes"]) == 2
    assert "myoHandReorient8-v0: success_any" in done.stdout
    bad = _sar("eval", str(root), timeout=60)
    assert bad.returncode == 2 and "not a run directory" in bad.stderr


def test_play_command_trains_and_fits(tmp_path):
    out = tmp_path / "play"
    args = ["play", "reorient8", "--out", str(out), "--steps", "400", "--learning-starts", "100"]
    done = _sar(*args, "--episodes", "4", "--n", "5", "--keep-percentile", "0", "--threads", "1", timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "synergies" / "synergies.npz").is_file() and (out / "final" / "model.zip").is_file()
    assert "-> 5 synergies, VAF" in done.stdout
    assert json.loads((out / "done.json").read_text())["torch_threads"] == 1


def test_locomotion_smoke_trains_sar_and_transfers_to_each_terrain(tmp_path):
    done = _sar(
        "run", "locomotion", "--preset", "smoke", "--methods", "sar", "--out", str(tmp_path), "--jobs", "2"
    )
    assert done.returncode == 0, done.stderr[-3000:]
    seed = tmp_path / "locomotion" / "smoke" / "seed0"
    for env in ("myoLegHillyTerrainWalk-v0", "myoLegStairTerrainWalk-v0", "myoLegRoughTerrainWalk-v0"):
        result = json.loads((seed / "transfer" / env / "sar" / "eval" / f"{env}.json").read_text())
        assert result["metric"] == "distance" and len(result["episodes"]) == 1
    zero_shot = json.loads((seed / "sar" / "eval" / "myoLegRoughTerrainWalk-v0.json").read_text())
    assert zero_shot["env_id"] == "myoLegRoughTerrainWalk-v0"
    assert "walk-rough" in done.stdout
    report = _sar("report", str(tmp_path), "-o", str(tmp_path / "report"), timeout=300)
    assert report.returncode == 0, report.stderr[-3000:]
    html = (tmp_path / "report" / "index.html").read_text()
    assert "locomotion / smoke" in html and "distance walked" in html
    for name in ("zero-shot", "transfer", "vaf"):  # distance per terrain: zero-shot and few-shot
        assert (tmp_path / "report" / "e0" / f"{name}.png").is_file(), name
