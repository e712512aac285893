"""Experiments as data: a recipe names its envs and its SAR settings; a preset names its budgets.

Paper, Sec. "Acquiring Agility and Dexterity with SAR: Experimental Design" and "Baselines": play, then SAR
from the play policy's activations, then SAR-RL on the target task against RL-E2E (a fresh policy for the
play budget plus the train budget) and RL+Curr (the play policy trained on), "total training samples and
algorithm hyperparameters ... identical across all three conditions". :func:`plan` turns a recipe, a
preset, methods and seeds into phases with their dependencies; :mod:`sar.experiments.runner` executes them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from sar.agents import AgentConfig
from sar.errors import SarError
from sar.experiments.phases import EvalPhase, Phase, SubsetPhase, SynergyPhase, TrainPhase
from sar.runconfig import Method, TrainConfig
from sar.seeding import evaluation_seed
from sar.synergies import as_enum

TARGET_METHODS = (Method.SAR, Method.E2E, Method.CURR)


@dataclass(frozen=True)
class Budget:
    """One preset: samples per phase, the agent settings shared by every method, and evaluation sizes."""

    play: int
    """Samples of the play run."""
    train: int
    """Samples of SAR-RL and RL+Curr on the target task (RL-E2E gets play + train)."""
    agent: AgentConfig
    activation_episodes: int
    """Play-policy episodes recorded for the synergy fit."""
    eval_episodes: int
    """Episodes per evaluation env (the paper tests 1000 objects per zero-shot set)."""
    transfer: int = 0
    """Samples of each few-shot transfer run (RL-E2E again gets play + transfer)."""
    keep_percentile: float | None = 80.0
    """Keep recorded episodes at or above this return percentile (the tutorial's 80)."""
    checkpoint_every: int = 25_000
    curve_every: int = 0
    """Samples between evaluations during training (learning curves in ``evals.csv``); 0: none."""
    curve_episodes: int = 50
    """Episodes per evaluation during training."""
    why: str = ""
    """How the budget was chosen (measurements behind a ``quick`` preset)."""


SMOKE_AGENT = AgentConfig(
    learning_starts=200, buffer_size=5_000, n_envs=2, updates_per_step=0.25, batch_size=64
)
"""The paper's networks (so that exports and reports see their real shapes), but a quarter of the updates
per sample and a quarter of the batch: the gradient updates were 60% of a smoke run's time, and CI runs ~60
of them; smoke runs prove the plumbing, not the learning."""
QUICK_AGENT = AgentConfig(n_envs=4, updates_per_step=0.25, precision="auto")
"""4 envs at 0.25 updates per sample: about 4x the samples per hour of 1 x 1 here (docs/experiments.md);
bfloat16 matrix products where the hardware has them (docs/performance.md: 1.2-1.4x faster here, and
learning per sample no worse in the measured comparison)."""


def smoke_budget(*, transfer: int = 0, activation_episodes: int, eval_episodes: int) -> Budget:
    """CI budgets: a few hundred samples per run through every phase; proves the plumbing, learns nothing."""
    return Budget(
        play=600,
        train=600,
        transfer=transfer,
        agent=SMOKE_AGENT,
        activation_episodes=activation_episodes,
        keep_percentile=None,
        eval_episodes=eval_episodes,
        checkpoint_every=300,
        why="proves the plumbing in CI; learns nothing",
    )


@dataclass(frozen=True)
class Recipe:
    """One paper experiment."""

    name: str
    description: str
    play_env: str
    train_env: str
    n_synergies: int
    phi: float
    zero_shot: tuple[str, ...]
    presets: Mapping[str, Budget]
    transfer_envs: tuple[str, ...] = field(default_factory=tuple)
    transfer_methods: tuple[Method, ...] = TARGET_METHODS
    """Methods of the few-shot transfer runs (those of them that were asked for)."""
    transfer_synergies: int | None = None
    """SAR-RL transfer runs use only the first this many synergies (None: all N)."""

    def budget(self, preset: str) -> Budget:
        if preset not in self.presets:
            valid = ", ".join(self.presets)
            raise SarError(f"unknown preset {preset!r} for {self.name}; choose one of {valid}")
        return self.presets[preset]


def parse_methods(methods: str | Sequence[str]) -> tuple[Method, ...]:
    """'sar,e2e,curr' -> methods, refusing anything but the three target-task methods."""
    names = [m.strip() for m in methods.split(",")] if isinstance(methods, str) else list(methods)
    valid = ", ".join(m.value for m in TARGET_METHODS)
    chosen = []
    for name in names:
        if name not in {m.value for m in TARGET_METHODS}:
            raise SarError(f"unknown method {name!r}; choose from {valid}")
        chosen.append(as_enum(Method, name, "method"))
    if not chosen:
        raise SarError(f"no methods given; choose from {valid}")
    return tuple(dict.fromkeys(chosen))


def _train(
    env_id: str, steps: int, method: Method, seed: int, budget: Budget, **kwargs: object
) -> TrainConfig:
    return TrainConfig(
        env_id=env_id,
        steps=steps,
        method=method,
        seed=seed,
        agent=budget.agent,
        checkpoint_every=budget.checkpoint_every,
        eval_every=budget.curve_every,
        eval_episodes=budget.curve_episodes,
        **kwargs,  # type: ignore[arg-type]
    )


def plan(
    recipe: Recipe,
    preset: str,
    methods: str | Sequence[str],
    seeds: Sequence[int],
    out: str | Path,
    *,
    transfer: bool = True,
) -> list[Phase]:
    """The phases of ``recipe`` at ``preset`` for each seed, in an order that respects dependencies;
    ``transfer=False`` leaves out the few-shot transfer runs.

    Layout: ``out/<recipe>/<preset>/seed<k>/`` holds ``play/``, ``synergies/``, one run per method, and
    ``transfer/<env>/<method>/`` (with ``synergies-first<n>/`` when the transfer uses the first n synergies
    only); each run's evaluations are in its ``eval/`` folder.
    """
    budget = recipe.budget(preset)
    chosen = parse_methods(methods)
    if not seeds:
        raise SarError("no seeds given (e.g. --seeds 0,1,2)")
    phases: list[Phase] = []
    for seed in seeds:
        root = Path(out) / recipe.name / preset / f"seed{seed}"
        play_dir, syn_dir = root / "play", root / "synergies"
        needs_play = Method.SAR in chosen or Method.CURR in chosen
        if needs_play:
            phases.append(
                TrainPhase(_train(recipe.play_env, budget.play, Method.PLAY, seed, budget), play_dir)
            )
        if Method.SAR in chosen:
            phases.append(
                SynergyPhase(
                    play_dir,
                    syn_dir,
                    env_id=recipe.play_env,
                    n_synergies=recipe.n_synergies,
                    episodes=budget.activation_episodes,
                    keep_percentile=budget.keep_percentile,
                    seed=seed,
                )
            )
        basis = syn_dir / "synergies.npz"
        trained = (recipe.train_env, *recipe.zero_shot)
        targets = [(recipe.train_env, budget.train, root, trained, chosen, basis)]
        if budget.transfer and transfer:
            transfer_basis = basis
            methods = tuple(m for m in chosen if m in recipe.transfer_methods)
            if recipe.transfer_synergies and Method.SAR in methods:
                subset = root / f"synergies-first{recipe.transfer_synergies}"
                phases.append(SubsetPhase(syn_dir, subset, recipe.transfer_synergies))
                transfer_basis = subset / "synergies.npz"
            targets += [
                (env, budget.transfer, root / "transfer" / env, (env,), methods, transfer_basis)
                for env in recipe.transfer_envs
            ]
        for env_id, steps, where, eval_envs, methods, sar_basis in targets:
            for method in methods:
                if method is Method.SAR:
                    extra = {"synergies": str(sar_basis), "phi": recipe.phi}
                elif method is Method.CURR:
                    extra = {"init_from": str(play_dir)}
                else:
                    extra = {}
                samples = budget.play + steps if method is Method.E2E else steps
                config = _train(env_id, samples, method, seed, budget, **extra)
                run = TrainPhase(config, where / method.value)
                phases.append(run)
                evals = EvalPhase(run.run_dir, eval_envs, budget.eval_episodes, seed=evaluation_seed(seed))
                phases.append(evals)
    return phases


def total_samples(phases: Sequence[Phase], run_dir: Path) -> int:
    """Samples behind the policy in ``run_dir``, counted from the start of play (the paper's budget rule)."""
    by_dir = {p.run_dir: p for p in phases if isinstance(p, TrainPhase)}
    phase = by_dir[Path(run_dir)]
    config = phase.config
    if config.method is Method.SAR:
        play = Path(config.synergies).parent.parent / "play"  # type: ignore[arg-type]
        return by_dir[play].config.steps + config.steps
    if config.method is Method.CURR:
        return by_dir[Path(config.init_from)].config.steps + config.steps  # type: ignore[arg-type]
    return config.steps
