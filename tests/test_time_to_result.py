"""benchmarks/time_to_result.py's analysis on constructed evaluation tables (no training)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).parent.parent / "benchmarks" / "time_to_result.py"
_spec = importlib.util.spec_from_file_location("time_to_result", _PATH)
ttr = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ttr)

COL = "eval/success_any"


def _evals(values, seconds_per_eval, every=25_000):
    return [
        {"step": str(i * every), "time/train_s": str(i * seconds_per_eval), COL: str(v)}
        for i, v in enumerate(values)
    ]


def test_times_to_the_sac_level_the_reference_level_and_per_sample_worse_steps():
    sac = [0.0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.4]  # level 0.4, first held from 100k (index 4) at 400 s
    fast = [0.0, 0.2, 0.4, 0.45, 0.5, 0.5, 0.5]  # holds 0.4 from 50k at 2 x 50 s
    poor = [0.0, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1]
    runs = {
        "sac": {s: _evals([v + 0.01 * s for v in sac], 100) for s in range(3)},
        "fast": {s: _evals([v + 0.01 * s for v in fast], 50) for s in range(3)},
        "poor": {s: _evals(poor, 100) for s in range(3)},
    }
    reference = _evals([0.0, 0.2, 0.3, 0.35, 0.3], 1000)  # level: its last 3
    out = ttr.compare(runs, COL, reference, "constructed")
    c = out["candidates"]
    assert out["sac_level"]["level"] == pytest.approx(0.41)  # mean over seeds of each one's last 3
    assert c["sac"]["to_sac_level"]["mean_curve"] == {"samples": 100_000, "train_s": 400.0}
    assert c["fast"]["to_sac_level"]["mean_curve"] == {"samples": 50_000, "train_s": 100.0}
    assert c["fast"]["fraction_of_sac_time"] == pytest.approx(0.25)
    assert c["poor"]["to_sac_level"]["mean_curve"] is None and c["poor"]["fraction_of_sac_time"] is None
    assert c["fast"]["to_sac_level"]["per_seed"]["2"] == {"samples": 50_000, "train_s": 100.0}
    assert c["poor"]["worse_per_sample_than_sac"] == [50_000, 75_000, 100_000, 125_000, 150_000]
    assert c["fast"]["worse_per_sample_than_sac"] == []
    # equal wall-clock: every run's shortest total (fast: 300 s); sac holds 0.3 + seed offsets there
    assert c["sac"]["at_equal_wall_clock"]["train_s"] == 300.0
    assert c["sac"]["at_equal_wall_clock"]["mean"] == pytest.approx(0.31)
    ref = out["reference_level"]
    assert ref["level"] == pytest.approx((0.3 + 0.35 + 0.3) / 3) and ref["source"] == "constructed"
    assert ref["train_s"] == 4000.0  # never held its own level two in a row: its whole training
    assert c["fast"]["fraction_of_reference_time"] == pytest.approx(100 / 4000)  # from 50k: 0.41, 0.46


def test_candidate_names_give_the_quick_run_settings_with_each_learners_defaults():
    sac, crossq = ttr.agent_for("sac"), ttr.agent_for("crossq:1")
    assert (sac.n_envs, sac.updates_per_step, sac.net_arch) == (4, 0.25, (400, 300))
    assert (crossq.n_envs, crossq.updates_per_step, crossq.critic_arch) == (4, 1.0, (1024, 1024))
    half = ttr.agent_for("simba:0.5:0.5")
    assert (half.net_arch, half.critic_arch, half.updates_per_step) == ((64,), (256, 256), 0.5)
    ref = ttr.agent_for("reference")
    assert (ref.n_envs, ref.updates_per_step, ref.precision.value) == (1, 1.0, "fp32")
    with pytest.raises(ValueError, match="unknown candidate 'ppo'"):
        ttr.agent_for("ppo")
