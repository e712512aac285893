"""Experiments as data: a recipe names its envs and its SAR settings; a preset names its budgets.

Paper, Sec. "Acquiring Agility and Dexterity with SAR: Experimental Design" and "Baselines": play, then SAR
from the play policy's activations, then SAR-RL on the target task against RL-E2E (a fresh policy for the
play budget plus the train budget) and RL+Curr (the play policy trained on), "total training samples and
algorithm hyperparameters ... identical across all three conditions". :func:`plan` turns a recipe, a
preset, methods and seeds into phases with their dependencies; :mod:`sar.experiments.runner` executes them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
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


def candidate_agent(name: str) -> AgentConfig:
    """The agent a learner candidate of ``benchmarks/time_to_result.py`` names: ``reference`` (the MyoSuite
    SAR tutorial's SAC settings: 1 env, 1 update per sample, fp32), or a learner (``sar.learners.Algo``)
    with :data:`QUICK_AGENT`'s run settings and its own defaults; ``NAME:U`` sets U updates per sample,
    ``NAME:U:W`` also scales every hidden width by W (``simba:0.25:0.25``). A ``fast`` preset's agent is
    the measured candidate's, through this one function."""
    from sar.learners import Algo

    base, *rest = name.split(":")
    if base == "reference":
        agent = AgentConfig(n_envs=1, updates_per_step=1.0, precision="fp32")
    elif base in set(Algo):
        agent = QUICK_AGENT.with_learner(base)
    else:
        raise SarError(f"unknown candidate {base!r}; give reference or one of {', '.join(Algo)}")
    try:
        numbers = [float(v) for v in rest]
    except ValueError:
        raise SarError(f"candidate {name!r}: give NAME, NAME:U or NAME:U:W with numbers U and W") from None
    if len(numbers) > 2:
        raise SarError(f"candidate {name!r}: give NAME, NAME:U or NAME:U:W (at most two numbers)")
    if numbers:
        agent = replace(agent, updates_per_step=numbers[0])
    if len(numbers) > 1:
        scale = numbers[1]
        agent = replace(
            agent,
            net_arch=tuple(max(1, round(w * scale)) for w in agent.net_arch),
            critic_arch=tuple(max(1, round(w * scale)) for w in agent.critic_arch),
        )
    return agent


FAST_CANDIDATE = "crossq:0.25:0.25"
"""The agent of the ``fast`` presets: the pick of the rule written before the curves (docs/performance.md,
"Time to a result per learner"), from the 3-seed measurement of 2026-12-24 on one machine: of the
candidates no worse per sample than SAC after 50k samples, the one that reached the SAC quick default's
final Reorient8 success in the least time, measured as samples x cost per sample side by side (0.38 of
SAC's; the target of 1/3 is not met). It is CrossQ (Bhatt et al. 2024; sb3-contrib) at a quarter of its
paper's widths ([64, 64] actor, [256, 256] critics) with the quick run settings (4 envs, 0.25 updates per
sample): 1.25x SAC's cost per sample on the hand and 1.18x on the legs (bf16, ``learner_cost.py``)."""
FAST_AGENT = candidate_agent(FAST_CANDIDATE)


def fast_budget(quick: Budget, why: str) -> Budget:
    """A ``fast`` preset: ``quick``'s samples, evaluations and run settings with :data:`FAST_AGENT`, so that
    the two compare at equal samples and the fast one ends sooner."""
    return replace(quick, agent=FAST_AGENT, why=why)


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
