"""What one update and one sample cost per learner, side by side in one process (issue: "say which part of
the cost stops it").

    python benchmarks/learner_cost.py [--algos sac,tqc,crossq,simba] [--rounds 3] [--updates 50]

Each candidate (names as in benchmarks/time_to_result.py: a learner with the quick presets' run settings,
``NAME:U[:W]`` for U updates per sample and widths scaled by W) gets its agent on myoHandReorient8-v0
(``--env``: another, e.g. myoLegWalk-v0) with 4 envs, precision auto, one torch thread; 2,000 samples of
random actions fill its buffer (with ``--trained RUNS``, a ``benchmarks/time_to_result.py`` folder: each
candidate's trained agent of seed ``--seed`` instead, with its weights, normaliser and whole replay buffer,
so that the cost is that of the end of its training). Then, in ``--rounds`` rounds that visit the
candidates in turn (so a busy neighbour on the machine slows all alike), it times ``--updates`` gradient
updates (batch 256) and 250 vector steps of collection without updates (the policy acting, the envs
stepping, the buffer storing). Medians over rounds. Derived: samples per second at the candidate's
updates per sample = 1 / (collect s per sample + updates per sample x s per update), and each one's ratio
to ``sac``. Prints one JSON object (the last line), with each candidate's whole agent config (``config``):
``benchmarks/time_to_result.py --costs`` takes these costs per sample, measured side by side, in place of
wall-clock measured one run after another.

``--critic-grads`` measures, instead, what :mod:`sar.frozen_critic` saves: on each candidate's own agent,
``--rounds`` pairs of ``--updates`` updates with the freeze and without it (the critic weights' gradients
computed in the actor's loss, as stable-baselines3 does on its own), the order alternating pair by pair, so
both halves of a pair see the same machine; the median and quartiles of the pairs' time ratios, and the
floating-point operations of one update each way as torch's profiler counts them (matrix products), which
do not depend on how busy the machine is.

    python benchmarks/learner_cost.py --algos sac --critic-grads --rounds 40 --updates 10
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from dataclasses import replace
from importlib.metadata import version
from pathlib import Path
from typing import Any

from sar.provenance import measured_with

ENV = "myoHandReorient8-v0"


def _agent(name: str) -> Any:
    """The AgentConfig a candidate name stands for (benchmarks/time_to_result.py's names)."""
    from sar.experiments.recipe import candidate_agent

    return candidate_agent(name)


def build(name: str, env_id: str = ENV, trained: Path | None = None) -> Any:
    """The candidate's agent with 2,000 samples of random actions in its buffer; with ``trained`` (a
    trained run's saved agent, :func:`trained_run`), that run's weights, normaliser and replay buffer
    instead."""
    from sar.agents import Agent, make_vec_env
    from sar.envs import make_env
    from sar.errors import SarError

    cfg = replace(_agent(name), learning_starts=2000)
    venv = make_vec_env([lambda: make_env(env_id)] * cfg.n_envs, cfg)
    if trained is not None:
        agent = Agent.load(trained, cfg, venv, replay_buffer=True)
        if agent.model.replay_buffer.size() == 0:
            raise SarError(f"{trained}: no replay buffer saved with it; give a run saved with its buffer")
        agent.model._setup_learn(0, reset_num_timesteps=False)  # resets the envs (loading cleared them)
    else:
        agent = Agent.create(cfg, venv, seed=0)
        agent.model.learn(2000)  # random actions into the buffer (learning starts at 2000), no update yet
    # the timed collections advance the step count past learn()'s total, where a linear learning-rate
    # schedule (SAC's) would turn negative and the updates climb the loss: its progress stays at the start
    agent.model._total_timesteps = 10**15
    return agent


def trained_run(runs: Path, name: str, seed: int) -> Path:
    """A candidate's trained agent in a ``benchmarks/time_to_result.py`` folder: ``RUNS/NAME/seedS/final``,
    or the checkpoint of a run that ended at its ``--hours`` (stopped, so without ``final/``); refused
    when the run's config.yaml holds another agent than the candidate's name gives now."""
    from sar.errors import SarError
    from sar.runconfig import TrainConfig

    run = runs / name.replace(":", "_") / f"seed{seed}"
    if (run / "config.yaml").is_file() and not TrainConfig.load(run / "config.yaml").agent.same_as(
        _agent(name)
    ):
        raise SarError(f"--trained: {run} trained another agent than {name} gives now (its config.yaml)")
    for saved in (run / "final", run / "checkpoint"):
        if (saved / "model.zip").is_file():
            return saved
    raise SarError(
        f"--trained {runs}: no trained agent of {name} seed {seed} in {run}; finish that run first"
    )


def time_updates(agent: Any, n: int) -> float:
    model = agent.model
    model.policy.set_training_mode(True)
    start = time.perf_counter()
    model.train(gradient_steps=n, batch_size=model.batch_size)
    return (time.perf_counter() - start) / n


def time_collection(agent: Any, steps: int = 250) -> float:
    """Seconds per sample of acting + env stepping + storing, no updates."""
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

    model = agent.model
    model.policy.set_training_mode(False)
    callback = CallbackList([])
    callback.init_callback(model)
    start = time.perf_counter()
    model.collect_rollouts(
        model.env, callback, TrainFreq(steps, TrainFrequencyUnit.STEP), model.replay_buffer,
        learning_starts=0,
    )  # fmt: skip
    return (time.perf_counter() - start) / (steps * model.n_envs)


def update_flops(agent: Any, updates: int = 6) -> float:
    """Floating-point operations per update, as torch's profiler counts them (matrix products), over 6
    updates: CrossQ updates its actor every third (policy_delay 3)."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
        time_updates(agent, updates)
    return float(sum(e.flops for e in prof.key_averages())) / updates


def critic_grads_cost(agent: Any, pairs: int, updates: int) -> dict[str, Any]:
    """Update time with :mod:`sar.frozen_critic` over without, paired on one agent (module docstring)."""
    from sar.agents import resolve_precision
    from sar.frozen_critic import freeze_critic_in_actor_loss, unfreeze

    def timed(frozen: bool) -> float:
        (freeze_critic_in_actor_loss if frozen else unfreeze)(agent.model)
        return time_updates(agent, updates)

    flops = {}
    for frozen in (True, False):
        timed(frozen)  # warm-up; leaves the agent frozen or not for the count
        flops[frozen] = update_flops(agent)
    ratios, times = [], {True: [], False: []}
    for i in range(pairs):
        order = (True, False) if i % 2 == 0 else (False, True)
        t = {frozen: timed(frozen) for frozen in order}
        ratios.append(t[True] / t[False])
        for frozen in t:
            times[frozen].append(t[frozen])
    freeze_critic_in_actor_loss(agent.model)
    q1, median, q3 = statistics.quantiles(ratios, n=4)
    return {
        "pairs": pairs, "updates_per_half": updates,
        "precision": resolve_precision(agent.config.precision).value,
        "update_ms_frozen": round(statistics.median(times[True]) * 1e3, 2),
        "update_ms_with_critic_grads": round(statistics.median(times[False]) * 1e3, 2),
        "time_ratio_median": round(median, 3), "time_ratio_quartiles": [round(q1, 3), round(q3, 3)],
        "gflop_frozen": round(flops[True] / 1e9, 4), "gflop_with_critic_grads": round(flops[False] / 1e9, 4),
        "flop_ratio": round(flops[True] / flops[False], 4),
    }  # fmt: skip


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def main() -> None:
    import torch

    from sar.agents import resolve_precision
    from sar.errors import SarError

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--algos", default="sac,tqc,crossq,simba")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--critic-grads", action="store_true", help="what sar.frozen_critic saves, instead")
    parser.add_argument("--env", default=ENV, help="e.g. myoLegWalk-v0 (80 muscles) for the legs' costs")
    parser.add_argument(
        "--trained",
        type=Path,
        help="a time_to_result.py --out folder: time its finished runs' agents instead",
    )
    parser.add_argument("--seed", type=int, default=0, help="with --trained: whose run")
    args = parser.parse_args()
    if args.seed and not args.trained:
        parser.error("--seed picks a run of --trained; give --trained RUNS too")
    torch.set_num_threads(1)
    names = [n.strip() for n in args.algos.split(",") if n.strip()]
    if args.critic_grads:
        result = {n: critic_grads_cost(build(n, args.env), args.rounds, args.updates) for n in names}
        if args.out:
            args.out.write_text(json.dumps(result, indent=1))
        print(json.dumps(result))
        return
    try:
        finals = {
            n: trained_run(args.trained.expanduser(), n, args.seed) if args.trained else None for n in names
        }
        agents = {n: build(n, args.env, finals[n]) for n in names}
    except SarError as exc:
        parser.error(str(exc))
    for agent in agents.values():  # warm-up: first calls allocate
        time_updates(agent, 3)
    update: dict[str, list[float]] = {n: [] for n in names}
    collect: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(args.rounds):
        for n, agent in agents.items():
            update[n].append(time_updates(agent, args.updates))
            collect[n].append(time_collection(agent))
    result: dict[str, Any] = {
        "env": args.env,
        "machine": {"cpu": _cpu_model(), "cores": len(os.sched_getaffinity(0)),
                    "torch": version("torch"), "stable_baselines3": version("stable-baselines3"),
                    "sb3_contrib": version("sb3-contrib"), "torch_threads": torch.get_num_threads()},
        "rounds": args.rounds, "updates_per_round": args.updates, "candidates": {},
        "agents": {n: str(f) for n, f in finals.items()} if args.trained else "fresh, 2,000 random samples",
        "provenance": measured_with(Path(__file__).parent),
    }  # fmt: skip
    for n, agent in agents.items():
        cfg = agent.config
        u, c = statistics.median(update[n]), statistics.median(collect[n])
        params = sum(p.numel() for p in agent.model.policy.parameters())  # target critics included
        result["candidates"][n] = {
            # the candidate's config, which time_to_result.py --costs matches with its runs (learning_starts
            # is set here only to fill the buffer with random actions first)
            "config": _agent(n).to_dict(),
            "random_samples_first": None if args.trained else cfg.learning_starts,
            "algo": cfg.algo.value, "net_arch": list(cfg.net_arch), "critic_arch": list(cfg.critic_arch),
            "precision": resolve_precision(cfg.precision).value, "updates_per_sample": cfg.updates_per_step,
            "parameters": params, "update_ms": round(u * 1e3, 2), "collect_ms_per_sample": round(c * 1e3, 3),
            "samples_per_s": round(1 / (c + cfg.updates_per_step * u), 1),
            "update_share_of_time": round(cfg.updates_per_step * u / (c + cfg.updates_per_step * u), 3),
        }  # fmt: skip
    if "sac" in result["candidates"]:
        base = result["candidates"]["sac"]
        for r in result["candidates"].values():
            r["update_cost_vs_sac"] = round(r["update_ms"] / base["update_ms"], 2)
            r["samples_per_s_vs_sac"] = round(r["samples_per_s"] / base["samples_per_s"], 3)
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
