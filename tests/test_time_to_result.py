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


def _run_folder(run, values, done):
    """A run folder as a measurement leaves it: evals.csv every 25k samples, done.json if it finished."""
    run.mkdir(parents=True)
    rows = _evals(values, 100)
    (run / "evals.csv").write_text(
        "step,time/train_s,eval/success_any\n"
        + "".join(f"{r['step']},{r['time/train_s']},{r[COL]}\n" for r in rows)
    )
    if done:
        (run / "done.json").write_text('{"num_timesteps": 150000}')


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


def _three(values, seconds_per_eval, lengths=(None, None, None)):
    return {s: _evals(values[:n] if n else values, seconds_per_eval) for s, n in enumerate(lengths)}


def test_levels_and_times_are_taken_on_the_steps_every_seed_has():
    # seeds stop after --hours at different sample counts: SAC's level is the mean of its curve's last 3
    # points, on the steps all its seeds have, not of each seed's own (longer) tail
    sac = [0.1, 0.2, 0.3, 0.3, 0.3, 0.9, 0.9]
    runs = {"sac": _three(sac, 100, lengths=(7, 7, 5))}
    out = ttr.compare(runs, COL)
    assert out["candidates"]["sac"]["curve"]["samples"][-1] == 100_000
    assert out["sac_level"]["level"] == pytest.approx(0.3) and out["sac_level"]["reached_by_sac"]
    assert out["sac_level"]["train_s"] == 200.0  # 50k: the first of two in a row at 0.3


def test_sac_that_never_holds_its_level_twice_is_timed_by_its_whole_training():
    noisy = [0.12, 0.12, 0.28, 0.31, 0.36, 0.30]  # level (0.31 + 0.36 + 0.30) / 3: never twice in a row
    runs = {"sac": _three(noisy, 480), "half": _three([0.12, 0.3, 0.36, 0.36, 0.4, 0.4], 240)}
    out = ttr.compare(runs, COL)
    assert not out["sac_level"]["reached_by_sac"] and out["sac_level"]["train_s"] == 5 * 480
    c = out["candidates"]
    assert c["sac"]["fraction_of_sac_time"] == 1.0  # by definition
    assert c["half"]["fraction_of_sac_time"] == pytest.approx(2 * 240 / (5 * 480))


def test_the_untrained_evaluation_reaches_nothing():
    flat = [0.13, 0.12, 0.13, 0.12, 0.13, 0.12]  # SAC stuck at the untrained level
    lucky = [0.15, 0.14, 0.10, 0.11, 0.10, 0.11]  # above it only at step 0 and 25k
    out = ttr.compare({"sac": _three(flat, 100), "lucky": _three(lucky, 100)}, COL)
    assert out["candidates"]["lucky"]["to_sac_level"]["mean_curve"] is None


def test_per_sample_comparison_lines_up_nearby_steps_and_refuses_none():
    sac = _three([0.0, 0.3, 0.35, 0.4, 0.4], 100)
    shifted = {
        s: [{**r, "step": str(int(r["step"]) + 8 * i)} for i, r in enumerate(ev)]
        for s, ev in _three([0.0, 0.05, 0.05, 0.05, 0.05], 100).items()
    }  # 16 samples per rollout: evaluated at 25,008, 50,016, ...
    out = ttr.compare({"sac": sac, "poor": shifted}, COL)
    assert out["candidates"]["poor"]["worse_per_sample_than_sac"] == [50_016, 75_024, 100_032]
    # SAC with an extra evaluation at its end (100,004: --samples not a multiple of --eval-every): one close
    # pair of steps does not shrink the tolerance for all the others
    extra = {s: [*ev, {**ev[-1], "step": "100004", "time/train_s": "401"}] for s, ev in sac.items()}
    out = ttr.compare({"sac": extra, "poor": shifted}, COL)
    assert out["candidates"]["poor"]["worse_per_sample_than_sac"] == [50_016, 75_024, 100_032]
    short = _three([0.0, 0.05], 100)  # nothing from 50k on to compare
    with pytest.raises(ValueError, match="no evaluation from 50,000 samples on lines up with SAC's"):
        ttr.compare({"sac": sac, "short": short}, COL)


def test_the_pick_follows_the_written_rule_and_needs_three_seeds():
    sac = [0.1, 0.2, 0.3, 0.4, 0.4, 0.4]
    runs = {
        "sac": _three(sac, 100),
        "quick-but-poor": _three([0.1, 0.4, 0.4, 0.1, 0.1, 0.1], 10),  # reaches it fast, then worse
        "fast": _three([0.1, 0.3, 0.45, 0.45, 0.45, 0.45], 40),
        "slower": _three([0.1, 0.3, 0.45, 0.45, 0.45, 0.45], 90),
    }
    out = ttr.compare(runs, COL)
    assert out["candidates"]["quick-but-poor"]["worse_per_sample_than_sac"]
    assert out["pick"]["candidate"] == "fast" and out["pick"]["meets_target"]
    assert out["pick"]["fraction_of_sac_time"] == pytest.approx(2 * 40 / 300)
    assert set(out["pick"]["eligible"]) == {"sac", "fast", "slower"}
    two = {n: {s: ev for s, ev in seeds.items() if s < 2} for n, seeds in runs.items()}
    assert ttr.compare(two, COL)["pick"]["candidate"] is None
    # wall-clock ratios of runs made on different CPUs compare machines: no verdict; unrecorded runs pass
    xeon, epyc = {"cpu": "Intel Xeon", "isa": ["avx2"]}, {"cpu": "AMD EPYC", "isa": ["avx2"]}
    found = {n: {str(s): [xeon] for s in seeds} for n, seeds in runs.items()}
    assert ttr.compare(runs, COL, found=found)["pick"]["candidate"] == "fast"
    none = {n: {s: [] for s in seeds} for n, seeds in found.items()}  # made before runs recorded it
    assert ttr.compare(runs, COL, found=none)["pick"]["candidate"] == "fast"
    found["fast"]["2"] = []  # beside recorded runs: nothing says it ran on the same machine
    unknown = ttr.compare(runs, COL, found=found)["pick"]
    assert unknown["candidate"] is None
    assert "different machines (Intel Xeon (avx2) | not recorded)" in unknown["why"]
    found["fast"]["2"] = [epyc]
    mixed = ttr.compare(runs, COL, found=found)["pick"]
    assert mixed["candidate"] is None and "(AMD EPYC (avx2) | Intel Xeon (avx2))" in mixed["why"]


def _costs(per_sample_ms, machine=None):
    """A learner_cost.py result as load_costs reads it: each candidate's config and its costs, split into
    half collection and half updates at its updates per sample."""
    candidates = {}
    for name, ms in per_sample_ms.items():
        agent = ttr.agent_for(name)
        candidates[name] = {
            "config": agent.to_dict(), "updates_per_sample": agent.updates_per_step,
            "collect_ms_per_sample": ms / 2, "update_ms": ms / 2 / agent.updates_per_step,
        }  # fmt: skip
    return {"env": "myoHandReorient8-v0", "candidates": candidates, "provenance": {"machine": machine or {}}}


def test_costs_side_by_side_take_a_drifting_host_out_of_the_times_and_the_pick(tmp_path):
    """On a shared host one run after another, the same learner's wall-clock drifts (docs/performance.md,
    2026-12-24): "sac:0.25:1" learns as SAC does per sample but ran on a slowed host, and SAC at half its
    widths learns as well per sample at half the cost. With the costs per sample measured side by side,
    the times are samples x cost, and the pick follows them, not the drift."""
    import json

    sac = [0.1, 0.2, 0.3, 0.4, 0.4, 0.4]  # level 0.4, held from 75k
    ref = [0.0, 0.1, 0.2, 0.3, 0.3, 0.3, 0.3]  # level 0.3, held from 75k
    runs = {
        "sac": _three(sac, 100),
        "sac:0.25:1": _three(sac, 200),  # the same learning, its wall-clock twice: a host that slowed
        "sac:0.25:0.5": _three([0.1, 0.2, 0.35, 0.4, 0.4, 0.4], 150),  # holds 0.4 from 75k too
        "reference": {0: _evals(ref, 1000)},
    }
    path = tmp_path / "costs.json"
    path.write_text(
        json.dumps(_costs({"sac": 4.0, "sac:0.25:1": 4.0, "sac:0.25:0.5": 2.0, "reference": 30.0}))
    )
    costs = ttr.load_costs([path], list(runs), "myoHandReorient8-v0")
    assert costs["per_sample_s"]["sac:0.25:0.5"] == pytest.approx(0.002)
    out = ttr.compare(runs, COL, costs=costs)
    c = out["candidates"]
    # as measured, the drifted one takes twice SAC's time and the cheap one 1.5x: the drift decides
    assert c["sac:0.25:1"]["fraction_of_sac_time"] == pytest.approx(2.0)
    assert c["sac:0.25:0.5"]["fraction_of_sac_time"] == pytest.approx(1.5)
    # side by side: samples x cost
    assert out["sac_level"]["cost_s"] == pytest.approx(75_000 * 0.004)
    assert c["sac:0.25:1"]["fraction_of_sac_cost"] == pytest.approx(1.0)
    assert c["sac:0.25:0.5"]["fraction_of_sac_cost"] == pytest.approx(0.5)
    assert c["sac:0.25:0.5"]["to_sac_level"]["mean_curve"]["cost_s"] == pytest.approx(150.0)
    pick = out["pick"]
    assert pick["measure"] == "fraction_of_sac_cost" and pick["candidate"] == "sac:0.25:0.5"
    assert ttr.compare(runs, COL)["pick"]["measure"] == "fraction_of_sac_time"  # without costs: as before
    # the reference's level (0.3) at its 75k samples x its cost, against the candidates' samples x theirs
    assert out["reference_level"]["samples"] == 75_000
    assert out["reference_level"]["cost_s"] == pytest.approx(75_000 * 0.030)
    assert c["sac:0.25:0.5"]["fraction_of_reference_cost"] == pytest.approx(50_000 * 0.002 / (75_000 * 0.030))
    # at equal cost: where the curve that costs least in all ends (the half-width one's 125k x 2 ms = 250 s);
    # SAC is then at 62.5k samples, so at its 50k evaluation, and the reference at 8k: its step 0
    eq = {n: c[n]["at_equal_cost"] for n in c}
    assert all(e["cost_s"] == pytest.approx(250.0) for e in eq.values())
    assert eq["sac:0.25:0.5"]["samples"] == 125_000 and eq["sac"]["samples"] == 50_000
    assert eq["sac"]["mean"] == pytest.approx(0.3)
    assert eq["reference"]["samples"] == 0 and eq["reference"]["mean"] == pytest.approx(0.0)
    assert out["costs"]["how"].startswith("samples to the level x")


def test_costs_of_another_task_candidate_config_or_machine_are_refused(tmp_path):
    import json

    path = tmp_path / "costs.json"
    names = ["sac", "sac:0.25:0.5"]

    def load(data):
        path.write_text(data if isinstance(data, str) else json.dumps(data))
        return ttr.load_costs([path], names, "myoHandReorient8-v0")

    with pytest.raises(
        ValueError, match=r"costs.json: no such file; measure them: python benchmarks/learner_cost"
    ):
        ttr.load_costs([path], names, "myoHandReorient8-v0")
    good = _costs({"sac": 4.0, "sac:0.25:0.5": 2.0})
    assert set(load(good)["per_sample_s"]) == set(names)
    trained = tmp_path / "trained.json"  # a trained agent's costs beside a fresh one's: their mean
    trained.write_text(json.dumps(_costs({"sac": 6.0, "sac:0.25:0.5": 2.5})))
    both = ttr.load_costs([path, trained], names, "myoHandReorient8-v0")
    assert both["per_sample_s"] == {"sac": pytest.approx(0.005), "sac:0.25:0.5": pytest.approx(0.00225)}
    assert both["per_file_s"]["sac"] == [pytest.approx(0.004), pytest.approx(0.006)]
    with pytest.raises(
        ValueError, match=r"cannot read it as JSON.*measure them: python benchmarks/learner_cost"
    ):
        load("{")
    with pytest.raises(ValueError, match=r"not a benchmarks/learner_cost.py result"):
        load({"sac": 1})
    with pytest.raises(ValueError, match="measured on myoLegWalk-v0, the runs on myoHandReorient8-v0"):
        load({**good, "env": "myoLegWalk-v0"})
    with pytest.raises(ValueError, match=r"no cost of sac:0.25:0.5"):
        load({**good, "candidates": {"sac": good["candidates"]["sac"]}})
    narrow = {**good["candidates"]["sac:0.25:0.5"], "config": ttr.agent_for("sac:0.25:0.25").to_dict()}
    with pytest.raises(ValueError, match=r"sac:0.25:0.5 was measured with another config"):
        load({**good, "candidates": {**good["candidates"], "sac:0.25:0.5": narrow}})
    old = {n: {k: v for k, v in c.items() if k != "config"} for n, c in good["candidates"].items()}
    with pytest.raises(ValueError, match=r"or before learner_cost.py recorded its config"):
        load({**good, "candidates": old})
    # costs measured on another machine than the runs': the pick gives no verdict
    sac = [0.1, 0.2, 0.3, 0.4, 0.4, 0.4]
    runs = {"sac": _three(sac, 100), "sac:0.25:0.5": _three(sac, 50)}
    xeon, epyc = {"cpu": "Intel Xeon", "isa": ["avx2"]}, {"cpu": "AMD EPYC", "isa": ["avx2"]}
    found = {n: {str(s): [xeon] for s in range(3)} for n in runs}
    path.write_text(json.dumps(_costs({"sac": 4.0, "sac:0.25:0.5": 2.0}, machine=xeon)))
    here = ttr.load_costs([path], names, "myoHandReorient8-v0")
    assert ttr.compare(runs, COL, found=found, costs=here)["pick"]["candidate"] == "sac:0.25:0.5"
    path.write_text(json.dumps(_costs({"sac": 4.0, "sac:0.25:0.5": 2.0}, machine=epyc)))
    there = ttr.compare(runs, COL, found=found, costs=ttr.load_costs([path], names, "myoHandReorient8-v0"))
    assert there["pick"]["candidate"] is None and "different machines" in there["pick"]["why"]


def test_costs_where_sac_never_holds_its_level_and_a_reference_without_a_cost(tmp_path):
    """SAC's cost is then its curve's last step x its cost (as its time is its last point); a --reference
    whose cost no file has gets no fraction of its cost, said so; a file and runs that record no machine
    leave the pick as it is; a curve with no evaluation within the equal cost has no level there."""
    import json

    noisy = [0.12, 0.12, 0.28, 0.31, 0.36, 0.30]  # never twice in a row at its level
    late = [{**r, "step": str(int(r["step"]) + 50_000)} for r in _evals([0.1, 0.3, 0.36, 0.36, 0.4], 240)]
    runs = {"sac": _three(noisy, 480), "half": _three([0.12, 0.3, 0.36, 0.36, 0.4, 0.4], 240)}
    path = tmp_path / "costs.json"
    path.write_text(json.dumps(_costs({"sac": 4.0, "sac:0.25:0.5": 2.0})))
    costs = ttr.load_costs([path], ["sac", "sac:0.25:0.5"], "myoHandReorient8-v0", optional=("reference",))
    assert "reference" not in costs["per_sample_s"]
    runs = {"sac": runs["sac"], "sac:0.25:0.5": runs["half"]}
    reference = _evals([0.0, 0.2, 0.3, 0.35, 0.3], 1000)
    none = {n: {str(k): [] for k in range(3)} for n in runs}  # nothing recorded, in the runs or the file
    out = ttr.compare(runs, COL, reference, "constructed", found=none, costs=costs)
    assert out["sac_level"]["cost_s"] == pytest.approx(125_000 * 0.004)  # its curve's last step
    assert out["candidates"]["sac:0.25:0.5"]["fraction_of_sac_cost"] == pytest.approx(
        50_000 * 2 / (125_000 * 4)
    )
    assert "fraction_of_reference_cost" not in out["candidates"]["sac"]
    assert "no --costs file has the reference's" in out["reference_level"]["cost_note"]
    assert out["pick"]["candidate"] == "sac:0.25:0.5" and out["costs"]["machines"] == [ttr.NOT_RECORDED]
    late_runs = {"sac": runs["sac"], "sac:0.25:0.5": {k: late for k in range(3)}}  # evaluated from 50k on
    tiny = {**costs, "per_sample_s": {"sac": 0.0001, "sac:0.25:0.5": 0.004}}
    eq = ttr.compare(late_runs, COL, costs=tiny)["candidates"]["sac:0.25:0.5"]["at_equal_cost"]
    assert eq["cost_s"] == pytest.approx(12.5) and eq["samples"] is None and eq["mean"] is None


def test_runs_and_a_reference_of_one_cpu_model_name_but_other_features_are_other_machines(tmp_path):
    """Two VMs of this project both said "AMD EPYC" (AVX2; AVX512-BF16 at about twice the speed): runs of
    both are two machines to the pick, and a reference of the other one is no side-by-side ratio. A run
    recorded before runs recorded the CPU's family is one of its model and features."""
    import json

    from sar.provenance import SESSIONS_FILE

    def run(name, isa, cpu_id=None):
        folder = tmp_path / name
        folder.mkdir()
        record = {"cpu": "AMD EPYC", "isa": isa, **({"cpu_id": cpu_id} if cpu_id else {})}
        line = {"from_step": 0, "machine": record, "software": {}}
        (folder / SESSIONS_FILE).write_text(json.dumps(line) + "\n")
        return folder

    avx2, bf16, zen5 = ["avx2"], ["avx512_bf16", "avx512f", "avx2"], "AuthenticAMD family 26"
    found = ttr.machine_records({("sac", 0): run("a", avx2), ("sac", 1): run("b", bf16, zen5)})
    assert ttr.mixed_machines(found) == [
        "AMD EPYC (avx2)", "AMD EPYC (avx512_bf16, avx512f, avx2; AuthenticAMD family 26)",
    ]  # fmt: skip
    assert ttr.machines(found)["sac"] == dict(zip("01", ttr.mixed_machines(found), strict=True))
    same = ttr.machine_records({("sac", 0): run("c", bf16), ("fast", 0): run("d", bf16, zen5)})
    assert ttr.mixed_machines(same) == []  # "c" was recorded before cpu_id was
    zen4 = ttr.machine_records(
        {("sac", 0): run("e", bf16, "AuthenticAMD family 25"), ("fast", 0): run("f", bf16, zen5)}
    )
    assert len(ttr.mixed_machines(zen4)) == 2
    either = ttr.mixed_machines({**zen4, "old": {"0": same["sac"]["0"]}})  # unrecorded id: could be either
    assert len(either) == 3 and ttr.kind_label(same["sac"]["0"]) in either
    kind = same["fast"]["0"]
    assert ttr.reference_machine(kind, same) == {"machine": ttr.kind_label(kind), "side_by_side": True}
    other = ttr.reference_machine(found["sac"]["0"], same)
    assert other["machine"] == "AMD EPYC (avx2)"
    assert not other["side_by_side"] and "two machines" in other["note"]
    assert not ttr.reference_machine([], same)["side_by_side"]  # nothing says it ran here
    assert ttr.reference_machine([], same)["machine"] == ttr.NOT_RECORDED
    alone = {"reference": {"0": kind}}  # the reference candidate measured alone: its own machine
    assert ttr.reference_machine(kind, alone)["side_by_side"]


def test_evaluation_tables_with_missing_or_nan_values_are_refused():
    rows = _evals([0.1, 0.2], 100)
    assert ttr.checked(rows, COL, "evals.csv") == rows
    for bad in ("nan", "", "x"):
        broken = [rows[0], {**rows[1], COL: bad}]
        with pytest.raises(ValueError, match=r"evals.csv line 3: no finite eval/success_any"):
            ttr.checked(broken, COL, "evals.csv")


def test_a_report_beside_a_running_measurement_uses_only_finished_runs(tmp_path):
    import json
    import subprocess
    import sys

    def write(name, seed, values, done):
        _run_folder(tmp_path / name / f"seed{seed}", values, done)

    for seed in range(3):
        write("sac", seed, [0.1, 0.2, 0.3, 0.4, 0.4, 0.4], done=True)
    write("sac_0.25_0.5", 0, [0.1, 0.3, 0.4, 0.4, 0.4, 0.4], done=True)
    write("sac_0.25_0.5", 1, [0.1], done=False)  # just started: would cut the curve to step 0
    done = subprocess.run(
        [sys.executable, str(_PATH), "--out", str(tmp_path), "--algos", "sac,sac:0.25:0.5",
         "--seeds", "0,1,2", "--report-only"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["not_finished"] == ["sac:0.25:0.5 seed 1", "sac:0.25:0.5 seed 2"]
    assert result["candidates"]["sac:0.25:0.5"]["seeds"] == [0]
    assert result["candidates"]["sac:0.25:0.5"]["curve"]["samples"][-1] == 125_000
    assert result["pick"]["candidate"] is None and "fewer than 3 seeds" in result["pick"]["why"]
    assert result["machines"]["sac"] == {"0": "not recorded", "1": "not recorded", "2": "not recorded"}
    assert "--report-only" in result["analysed_with"]["command"] and result["analysed_with"]["machine"]["cpu"]


def test_runs_of_an_older_config_of_a_candidate_are_named_and_not_resumed(tmp_path):
    """simba's runs from before its one-critic default measure another learner: a report says so, and a
    measurement into the same folder is refused rather than mixing the two."""
    import subprocess
    import sys

    from sar.runconfig import TrainConfig

    config = ttr.run_config("simba:0.25:0.25", ttr.TASKS["reorient8"], 0, 300_000, 25_000)
    old = TrainConfig.from_dict({**config.to_dict(), "agent": {**config.agent.to_dict(), "n_critics": 2}})
    (tmp_path / "simba_0.25_0.25" / "seed0").mkdir(parents=True)
    old.save(tmp_path / "simba_0.25_0.25" / "seed0" / "config.yaml")
    runs = {("simba:0.25:0.25", 0): tmp_path / "simba_0.25_0.25" / "seed0"}
    assert ttr.other_configs({("simba:0.25:0.25", 0): config}, runs) == ["simba:0.25:0.25 seed 0"]
    assert ttr.other_configs({("simba:0.25:0.25", 0): old}, runs) == []
    refused = subprocess.run(
        [sys.executable, str(_PATH), "--out", str(tmp_path), "--algos", "simba:0.25:0.25", "--seeds", "0"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert refused.returncode == 2 and "simba:0.25:0.25 seed 0 in" in refused.stderr
    assert "measure into a new --out" in refused.stderr


def test_the_plot_title_says_what_its_bands_are_for_the_seeds_there_are():
    def result(**seeds):
        return {"candidates": {name: {"seeds": list(range(n))} for name, n in seeds.items()}}

    assert ttr.band_text(result(sac=1, crossq=1, reference=1)) == "one seed each, so no band"
    assert ttr.band_text(result(reference=1)) == "one seed each, so no band"  # the reference's own run
    assert ttr.band_text(result(sac=3, crossq=1)) == "bootstrap band over seeds (3 seeds: about their range)"
    assert ttr.band_text(result(sac=10)) == "bootstrap band over seeds"


def test_a_mirror_holds_the_finished_runs_small_files_and_an_analysis_it_can_remake(tmp_path):
    """``--mirror``: a measurement that spans machines is committed run by run from a copy that holds no
    checkpoint and no unfinished run, and from which ``--report-only`` remakes the same analysis."""
    import json
    import subprocess
    import sys

    out, copy = tmp_path / "out", tmp_path / "copy"

    def write(run, values, done):
        _run_folder(run, values, done)
        (run / "checkpoint").mkdir()
        (run / "checkpoint" / "model.zip").write_bytes(b"weights")
        (run / "checkpoint" / "evals.csv").write_text("a file of the kept names, in a checkpoint\n")

    for seed in range(3):
        write(out / "sac" / f"seed{seed}", [0.1, 0.2, 0.3, 0.4, 0.4, 0.4], done=seed < 2)
    # seed 2 finished by --hours: stopped with no done.json, its metrics say 0.75 h of training
    (out / "sac" / "seed2" / "metrics.csv").write_text("step,time/train_s\n150000,2700.5\n")
    write(out / "sac_0.25_0.5" / "seed0", [0.1], done=False)  # still training
    write(out / "reference" / "seed0", [0.1, 0.2, 0.3, 0.5, 0.5, 0.5], done=True)

    def report(where, *extra):
        return subprocess.run(
            [sys.executable, str(_PATH), "--out", str(where), "--algos", "sac,sac:0.25:0.5", "--seeds",
             "0,1,2", "--hours", "0.75", "--report-only", "--reference", str(where / "reference" / "seed0"),
             *extra],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip

    first = report(out, "--mirror", str(copy))
    assert first.returncode == 0, first.stderr[-2000:]
    for seed in range(2):
        assert sorted(p.name for p in (copy / "sac" / f"seed{seed}").iterdir()) == ["done.json", "evals.csv"]
    assert sorted(p.name for p in (copy / "sac" / "seed2").iterdir()) == ["evals.csv", "metrics.csv"]
    assert (copy / "reference" / "seed0" / "evals.csv").is_file()
    assert not (copy / "sac_0.25_0.5").exists()  # unfinished: not copied
    assert all((copy / f"time_to_result.{ext}").stat().st_size > 0 for ext in ("json", "png", "svg"))
    again = report(copy)
    assert again.returncode == 0, again.stderr[-2000:]
    before, after = (json.loads(r.stdout.splitlines()[-1]) for r in (first, again))
    assert after["candidates"] == before["candidates"] and after["not_finished"] == before["not_finished"]
    assert after["reference_level"]["level"] == before["reference_level"]["level"] == pytest.approx(0.5)
    inside = report(out, "--mirror", str(out / "docs"))
    assert inside.returncode == 2 and "contain one another" in inside.stderr


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_measurement_mirrors_each_run_as_it_finishes_and_a_stop_loses_none(tmp_path):
    """Real runs (sar train on myoHandReorient8-v0, a few hundred samples): once seed 0 has finished and seed
    1 has started, the copy holds seed 0's files; a SIGINT then stops the measurement (no final report),
    and seed 1, unfinished, is not in the copy. (Runs this short have no evaluation from 50k samples on, so
    there is no analysis to copy: the test above copies one.)"""
    import signal
    import subprocess
    import sys

    out, copy = tmp_path / "out", tmp_path / "copy"
    proc = subprocess.Popen(
        [sys.executable, str(_PATH), "--out", str(out), "--algos", "sac", "--seeds", "0,1", "--samples",
         "400", "--eval-every", "200", "--eval-episodes", "2", "--jobs", "1", "--mirror", str(copy)],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    seen = []
    for line in proc.stderr:  # the event: the second run has started, so the first has been mirrored
        seen.append(line)
        if "start sac seed 1" in line:
            proc.send_signal(signal.SIGINT)
            break
    rest = proc.communicate(timeout=600)[1]
    assert proc.returncode != 0 and "stopped; run the same command again" in rest, "".join(seen) + rest
    assert {"config.yaml", "done.json", "evals.csv", "metrics.csv"} <= {
        p.name for p in (copy / "sac" / "seed0").iterdir()
    }
    assert not (copy / "sac" / "seed1").exists()
    assert not any(p.name.startswith("checkpoint") for p in (copy / "sac" / "seed0").iterdir())


@pytest.mark.myosuite
@pytest.mark.slow
def test_learner_costs_measured_for_real_are_what_the_analysis_takes(tmp_path):
    """benchmarks/learner_cost.py on myoHandReorient8-v0 (one short round), of fresh agents and of a trained
    run of this benchmark (--trained), writes what --costs reads: each candidate's config as its runs have
    it, and a cost per sample from its update and collection times; a run of another config is refused."""
    import subprocess
    import sys

    from sar.runconfig import TrainConfig

    runs = tmp_path / "runs"
    trained = subprocess.run(
        [sys.executable, str(_PATH), "--out", str(runs), "--algos", "sac:0.25:0.5", "--seeds", "0",
         "--samples", "600", "--eval-every", "600", "--eval-episodes", "1", "--jobs", "1"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert (runs / "sac_0.25_0.5" / "seed0" / "final" / "model.zip").is_file(), trained.stderr[-2000:]

    def cost(*extra):
        return subprocess.run(
            [sys.executable, str(_PATH.parent / "learner_cost.py"), "--algos", "sac:0.25:0.5",
             "--rounds", "1", "--updates", "2", *extra],
            capture_output=True, text=True, timeout=600,
        )  # fmt: skip

    fresh, end = tmp_path / "fresh.json", tmp_path / "trained.json"
    for done in (cost("--out", str(fresh)), cost("--trained", str(runs), "--out", str(end))):
        assert done.returncode == 0, done.stderr[-2000:]
    costs = ttr.load_costs([fresh, end], ["sac:0.25:0.5"], "myoHandReorient8-v0")
    assert all(0 < s < 1 for s in costs["per_file_s"]["sac:0.25:0.5"])
    assert costs["machines"][0]["cpu"] and all(costs["measured_at"])
    config = runs / "sac_0.25_0.5" / "seed0" / "config.yaml"
    old = TrainConfig.load(config)
    TrainConfig.from_dict({**old.to_dict(), "agent": {**old.agent.to_dict(), "batch_size": 64}}).save(config)
    refused = cost("--trained", str(runs))
    assert refused.returncode == 2 and "trained another agent than sac:0.25:0.5 gives now" in refused.stderr
