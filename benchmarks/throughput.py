"""Training throughput: the reference pipeline's configuration and ours, side by side in one run.

Every configuration trains SAC on myoHandReorient100-v0 through a 20-synergy basis at phi 0.66 (59 actions),
the paper's networks ([400, 300]) and batch (256). Steps/s are measured after learning starts, from the
runs' own rows (``time/train_s`` of metrics.csv for ours, a callback for the reference). Each configuration
runs in its own fresh process so that thread settings and CPU affinity do not leak between them.

    python benchmarks/throughput.py [--updates 1000] [--out benchmark.json]

Prints one JSON object (the last line). Keys: see ``main``; docs/performance.md explains each.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import resource
import sys
import tempfile
import time
import warnings
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np

from sar.provenance import measured_with

ENV = "myoHandReorient100-v0"
PLAY_ENV = "myoHandReorient8-v0"
PHI = 0.66
N_SYNERGIES = 20
NET = (400, 300)
BATCH = 256
LEARNING_STARTS = 3000
SHIPPED_BASIS = Path(__file__).parent.parent / "docs/results/reorient-quick/seed0/synergies/synergies.npz"


# ---------------------------------------------------------------------------------------------- arithmetic
def layer_shapes(obs_dim: int, act_dim: int) -> dict[str, list[tuple[int, int]]]:
    """(in, out) of each linear layer of SB3's SAC actor (mean and log-std heads) and of one critic."""
    h1, h2 = NET
    actor = [(obs_dim, h1), (h1, h2), (h2, act_dim), (h2, act_dim)]
    critic = [(obs_dim + act_dim, h1), (h1, h2), (h2, 1)]
    return {"actor": actor, "critic": critic}


def update_gflop(obs_dim: int, act_dim: int, batch: int = BATCH) -> float:
    """Matrix-product GFLOP of one SAC update (SB3's order of work), counting 2*in*out per sample per layer
    forward and twice that backward (input and weight gradients):

    - target: actor forward on next obs (A) and both target critics forward (2C);
    - critic loss: both critics forward and backward (2C + 4C);
    - actor loss: actor forward (A), both critics forward (2C), backward through critics and actor (4C + 2A).
    """
    shapes = layer_shapes(obs_dim, act_dim)
    a = sum(2 * i * o for i, o in shapes["actor"])
    c = sum(2 * i * o for i, o in shapes["critic"])
    per_sample = (a + 2 * c) + (6 * c) + (3 * a + 6 * c)
    return per_sample * batch / 1e9


def matmul_gflops(obs_dim: int, act_dim: int, dtype: str, seconds: float = 3.0) -> float:
    """This machine's matrix-multiply rate on the update's shapes (forward and both backward products),
    with torch and all the cores this process may use."""
    import torch

    torch.set_num_threads(len(os.sched_getaffinity(0)))
    dt = {"fp32": torch.float32, "bf16": torch.bfloat16}[dtype]
    device = "cuda" if torch.cuda.is_available() else "cpu"
    shapes = layer_shapes(obs_dim, act_dim)
    products = []
    for i, o in shapes["actor"] + shapes["critic"]:
        x, w, g = (torch.randn(*s, dtype=dt, device=device) for s in ((BATCH, i), (i, o), (BATCH, o)))
        products += [(x, w), (g, w.T), (x.T, g)]  # forward, input gradient, weight gradient
    flop = sum(2 * a.shape[0] * a.shape[1] * b.shape[1] for a, b in products)

    def sweep() -> None:
        for a, b in products:
            a @ b
        if device == "cuda":
            torch.cuda.synchronize()

    for _ in range(5):
        sweep()
    reps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        sweep()
        reps += 1
    return flop * reps / (time.perf_counter() - start) / 1e9


# ---------------------------------------------------------------------------------------------- helpers
def quiet() -> None:
    warnings.filterwarnings("ignore")
    from sar.envs import route_mujoco_warnings

    route_mujoco_warnings()


def get_basis(work: Path) -> tuple[Path, str]:
    """The basis of our measured quick run if it is in the checkout, else one fitted here from random play
    (throughput does not depend on what the synergies are, only on their shapes)."""
    if SHIPPED_BASIS.is_file():
        return SHIPPED_BASIS, str(SHIPPED_BASIS.relative_to(SHIPPED_BASIS.parents[4]))
    from sar import SynergyBasis, record_activations

    activations = record_activations(PLAY_ENV, "random", episodes=60, seed=0, progress=False)
    path = work / "synergies.npz"
    SynergyBasis.fit(activations.frames, N_SYNERGIES, seed=0).save(path)
    return path, "fitted here from 60 random-play episodes"


def wrapped_env(basis_path: Path) -> Any:
    from sar import SynergyActionWrapper, SynergyBasis
    from sar.envs import make_env

    return SynergyActionWrapper(make_env(ENV), SynergyBasis.load(basis_path), PHI)


def in_process(target: Any, *args: Any) -> Any:
    """Run ``target(*args)`` in a fresh spawned process and return its result."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(target, args)


def sps_after_start(rows: list[dict[str, str]], start: int) -> float:
    """Samples per training second between the first and the last metrics row at or after ``start``."""
    rows = [r for r in rows if float(r["step"]) >= start]
    if len(rows) < 2:
        raise RuntimeError(f"fewer than two metrics rows after step {start}; raise --updates")
    steps = float(rows[-1]["step"]) - float(rows[0]["step"])
    seconds = float(rows[-1]["time/train_s"]) - float(rows[0]["time/train_s"])
    return steps / seconds


def read_rows(run_dir: Path) -> list[dict[str, str]]:
    from sar.files import read_table

    return read_table(run_dir / "metrics.csv")


# ---------------------------------------------------------------------------------------------- measurements
def space_dims(basis_path: str) -> tuple[int, int]:
    """Observation and action sizes of the wrapped env (the networks' input and output widths)."""
    quiet()
    env = wrapped_env(Path(basis_path))
    return int(env.observation_space.shape[0]), int(env.action_space.shape[0])


def env_sps(basis_path: str, steps: int = 3000) -> float:
    """The wrapped env alone under random synergy actions."""
    quiet()
    env = wrapped_env(Path(basis_path))
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def reference_run(basis_path: str, updates: int) -> dict[str, float]:
    """The MyoSuite SAR tutorial's configuration: SB3 SAC, one DummyVecEnv with VecNormalize (obs, clip 10),
    train_freq one episode with gradient_steps -1 (one update per env step), torch's default threads."""
    quiet()
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(
        DummyVecEnv([lambda: wrapped_env(Path(basis_path))]), norm_reward=False, clip_obs=10.0
    )
    model = SAC(
        "MlpPolicy",
        venv,
        learning_rate=lambda p: p * 1e-3,
        buffer_size=300_000,
        learning_starts=LEARNING_STARTS,
        batch_size=BATCH,
        tau=0.02,
        gamma=0.98,
        train_freq=(1, "episode"),
        gradient_steps=-1,
        policy_kwargs={"net_arch": list(NET)},
        device="auto",
        seed=0,
        verbose=0,
    )

    marks: list[tuple[int, float]] = []

    class Clock(BaseCallback):
        def _on_rollout_start(self) -> None:  # after the previous episode's updates
            if self.num_timesteps >= LEARNING_STARTS:
                marks.append((self.num_timesteps, time.perf_counter()))

        def _on_step(self) -> bool:
            return True

    clock = Clock()
    from sar.agents import silent_logger

    model.set_logger(silent_logger())  # a bare SAC: SB3's default logger makes an empty /tmp/SB3-* folder
    model.learn(LEARNING_STARTS + updates, callback=clock)
    if len(marks) < 2:
        raise RuntimeError("fewer than two episodes after learning starts; raise --updates")
    (n0, t0), (n1, t1) = marks[0], marks[-1]
    start = time.perf_counter()
    model.train(gradient_steps=100, batch_size=BATCH)
    update_ms = (time.perf_counter() - start) / 100 * 1e3
    return {"sps": (n1 - n0) / (t1 - t0), "update_ms": update_ms, "threads": torch.get_num_threads()}


def run_config(basis_path: str, updates: int, agent: dict[str, Any], seed: int) -> Any:
    """A SAR-RL run of our loop that does ``updates`` gradient updates after learning starts, logging a
    metrics row every 5 episodes (the sps window) and checkpointing only at its end."""
    from sar.agents import AgentConfig
    from sar.train import TrainConfig

    cfg = AgentConfig(**agent)
    samples = LEARNING_STARTS + math.ceil(updates / cfg.updates_per_step)
    return TrainConfig(
        env_id=ENV,
        steps=samples,
        method="sar",
        seed=seed,
        agent=cfg,
        synergies=basis_path,
        phi=PHI,
        checkpoint_every=10 * samples,
        log_every_episodes=5,
    )


def ours_run(basis_path: str, updates: int, agent: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """Our training loop (:func:`sar.train.train`) on the same task, in a fresh run directory."""
    quiet()
    import torch

    from sar.train import train

    with tempfile.TemporaryDirectory() as tmp:
        run_dir = train(run_config(basis_path, updates, agent, seed), Path(tmp) / "run")
        sps = sps_after_start(read_rows(run_dir), LEARNING_STARTS)
    return {
        "sps": sps,
        "threads": torch.get_num_threads(),
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def update_ms_ours(basis_path: str, agent: dict[str, Any], reps: int = 100) -> float:
    """Milliseconds per gradient update of our agent (after filling the buffer with random transitions)."""
    quiet()
    from sar.agents import Agent, AgentConfig, make_vec_env

    cfg = AgentConfig(**{**agent, "n_envs": 1, "updates_per_step": 1.0, "learning_starts": 1000})
    venv = make_vec_env([lambda: wrapped_env(Path(basis_path))], cfg)
    agent_ = Agent.create(cfg, venv, seed=0)
    agent_.model.learn(1100)  # 100 updates after learning starts: optimiser state and kernels are warm
    start = time.perf_counter()
    agent_.model.train(gradient_steps=reps, batch_size=BATCH)
    return (time.perf_counter() - start) / reps * 1e3


def parallel_runs(basis_path: str, updates: int, agent: dict[str, Any]) -> dict[str, Any]:
    """Two independent runs at once through `sar run`'s executor (one worker per core, pinned)."""
    quiet()
    from sar.experiments.phases import TrainPhase
    from sar.experiments.runner import execute

    with tempfile.TemporaryDirectory() as tmp:
        phases = [
            TrainPhase(run_config(basis_path, updates, agent, seed), Path(tmp) / f"seed{seed}")
            for seed in (0, 1)
        ]
        outcome = execute(phases, jobs=2, root=Path(tmp), poll_s=0.5)
        if outcome.failed:
            raise RuntimeError("a parallel run failed; see its log.txt")
        each = [sps_after_start(read_rows(p.run_dir), LEARNING_STARTS) for p in phases]
    return {"sps": sum(each), "each": each}


def buffer_rss(basis_path: str, agent: dict[str, Any], size: int = 1_000_000) -> dict[str, float]:
    """Peak RSS of a training process whose replay buffer holds ``size`` transitions: the buffer is
    allocated at that capacity and every byte of it written (measured, not estimated), then updates run."""
    quiet()
    from sar.agents import Agent, AgentConfig, make_vec_env

    cfg = AgentConfig(**{**agent, "buffer_size": size, "n_envs": 1, "updates_per_step": 1.0})
    venv = make_vec_env([lambda: wrapped_env(Path(basis_path))], cfg)
    agent_ = Agent.create(cfg, venv, seed=0)
    buf = agent_.model.replay_buffer
    arrays = {k: v for k, v in vars(buf).items() if isinstance(v, np.ndarray) and v.size > 1000}
    for array in arrays.values():
        array.fill(0.5)
    buf.full = True
    agent_.model.train(gradient_steps=20, batch_size=BATCH)  # the logger train() needs: Agent.create's
    return {
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "buffer_mb": sum(a.nbytes for a in arrays.values()) / 2**20,
        "buffer_dtypes": {k: str(a.dtype) for k, a in arrays.items()},
    }


def emit(report: dict[str, Any], out: Path | None) -> None:
    """Print a benchmark's JSON and, with ``out``, write it there too."""
    text = json.dumps(report, indent=1)
    print(text)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")


def machine() -> dict[str, Any]:
    import torch

    cpu = next(
        (line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
        platform.processor(),
    )
    return {
        "cpu": cpu,
        "cores": len(os.sched_getaffinity(0)),
        "device": torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cpu",
        "python": platform.python_version(),
        **{lib: version(lib) for lib in ("torch", "stable-baselines3", "myosuite", "mujoco", "sar-rl")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--updates", type=int, default=1000, help="gradient updates measured per config")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    if args.updates < 500:
        parser.error("--updates must be at least 500 (steps/s are measured between metrics rows)")
    quiet()
    from sar.agents import resolve_precision
    from sar.experiments.reorient import REORIENT

    default_agent = REORIENT.budget("quick").agent.to_dict()
    utd1_agent = {**default_agent, "n_envs": 1, "updates_per_step": 1.0}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        basis, basis_source = get_basis(Path(tmp))
        b = str(basis)
        steps = [
            ("env", env_sps, b),
            ("reference", reference_run, b, args.updates),
            ("ours_utd1", ours_run, b, args.updates, utd1_agent),
            ("ours_default", ours_run, b, args.updates, default_agent),
            ("ours_utd1_fp32", ours_run, b, args.updates, {**utd1_agent, "precision": "fp32"}),
            ("ours_default_fp32", ours_run, b, args.updates, {**default_agent, "precision": "fp32"}),
            ("parallel", parallel_runs, b, args.updates, utd1_agent),
            ("update_ms", update_ms_ours, b, utd1_agent),
            ("rss", buffer_rss, b, utd1_agent),
        ]
        got: dict[str, Any] = {}
        for name, fn, *fn_args in steps:
            print(f"measuring {name} ...", file=sys.stderr, flush=True)
            got[name] = fn(*fn_args) if name == "parallel" else in_process(fn, *fn_args)
        obs_dim, act_dim = in_process(space_dims, b)
        print("measuring peak matrix-multiply rate ...", file=sys.stderr, flush=True)
        peak = in_process(matmul_gflops, obs_dim, act_dim, "fp32")
        peak_bf16 = in_process(matmul_gflops, obs_dim, act_dim, "bf16")
    gflop = update_gflop(obs_dim, act_dim)
    result = {
        "task": f"{ENV}, {N_SYNERGIES} synergies at phi {PHI} ({act_dim} actions), basis {basis_source}",
        "reference_sps": got["reference"]["sps"],
        "ours_utd1_sps": got["ours_utd1"]["sps"],
        "ours_default_sps": got["ours_default"]["sps"],
        "parallel_runs_sps": got["parallel"]["sps"],
        "precision": {
            "default": default_agent["precision"],
            "resolved_here": resolve_precision(default_agent["precision"]).value,
            "note": "ours_* use the presets' precision as resolved on this machine; fp32.* force float32",
        },
        "fp32": {
            "ours_utd1_sps": got["ours_utd1_fp32"]["sps"],
            "ours_default_sps": got["ours_default_fp32"]["sps"],
        },
        "parallel_runs_each_sps": got["parallel"]["each"],
        "env_sps": got["env"],
        "update_ms": got["update_ms"],
        "reference_update_ms": got["reference"]["update_ms"],
        "update_gflop": gflop,
        "peak_gflops": peak,
        "peak_gflops_bf16": peak_bf16,
        "limit_utd1_sps": peak / gflop,
        "ratios": {
            "ours_utd1/reference": got["ours_utd1"]["sps"] / got["reference"]["sps"],
            "ours_default/reference": got["ours_default"]["sps"] / got["reference"]["sps"],
            "parallel_runs/limit_utd1": got["parallel"]["sps"] / (peak / gflop),
            "parallel_runs/ours_utd1": got["parallel"]["sps"] / got["ours_utd1"]["sps"],
            "parallel_runs/limit_utd1_bf16": got["parallel"]["sps"] / (peak_bf16 / gflop),
            "fp32 ours_utd1/reference": got["ours_utd1_fp32"]["sps"] / got["reference"]["sps"],
            "fp32 ours_default/reference": got["ours_default_fp32"]["sps"] / got["reference"]["sps"],
        },
        "peak_rss_mb": got["rss"]["rss_mb"],
        "peak_rss_how": "measured: a training process with a 1M-transition buffer, every byte written",
        "replay_buffer_mb": got["rss"]["buffer_mb"],
        "replay_buffer_dtypes": got["rss"]["buffer_dtypes"],
        "configs": {
            "reference": "SB3 SAC, 1 env, DummyVecEnv + VecNormalize, train_freq 1 episode, "
            f"gradient_steps -1, torch threads {got['reference']['threads']}",
            "ours_utd1": {**utd1_agent, "torch_threads": got["ours_utd1"]["threads"]},
            "ours_default": {**default_agent, "torch_threads": got["ours_default"]["threads"]},
            "parallel": "two ours_utd1 runs through sar run's executor (--jobs 2), one pinned core each",
        },
        "updates_measured": args.updates,
        "machine": machine(),
        "provenance": measured_with(Path(__file__).parent),
        "wall_s": time.perf_counter() - started,
    }
    line = json.dumps(result)
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    print(line)


if __name__ == "__main__":
    main()
