"""The paper's ablations of SAR on the hand as recipes for ``sar run`` (appendix, "Ablations").

Each ablation builds on the ``reorient`` recipe's folder: it reuses that experiment's play run, synergy fit
and SAR-RL run (planning them too, so an ablation can also run alone), and writes its own runs under
``OUT/reorient/<preset>/seed<k>/ablations/<kind>/<variant>/``. Budgets, agent settings and evaluation
episodes are the preset's, as for the main experiment.

- ``reorient-phi``: SAR-RL trained at each blend weight phi (figure "Training performance at different
  values of phi"); the main run is the phi = 0.66 point.
- ``reorient-phi-posthoc``: the phi = 0.66 policy evaluated with phi changed at test time (figure "Post hoc
  modulation of weight assigned to SAR").
- ``reorient-first-last``: SAR from the first N versus the last N synergies of one larger fit (of
  min(2N, muscles) synergies, ordered by the variance each accounts for; on the 39-muscle hand the two
  sets share one synergy).
- ``reorient-random``: SAR versus a random representation of the same shapes
  (:meth:`sar.synergies.SynergyBasis.random`).
- ``reorient-decoding``: the default space-correct decoding against the reference's (decoded activations
  sent to the env as actions, which the hand envs push through their sigmoid again: docs/synergies.md).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from sar.experiments.phases import DerivedBasisPhase, EvalPhase, Phase, TrainPhase
from sar.experiments.recipe import Recipe, _train, plan
from sar.experiments.reorient import REORIENT
from sar.runconfig import Method
from sar.seeding import evaluation_seed

PHI_VALUES = (0.0, 0.2, 0.4, 0.66, 0.8, 1.0)


@dataclass(frozen=True)
class Ablation:
    """One ablation of a base recipe: which kind, over which values."""

    name: str
    kind: str
    description: str
    values: tuple[float | str, ...]
    base: Recipe = REORIENT


ABLATIONS: dict[str, Ablation] = {
    a.name: a
    for a in (
        Ablation("reorient-phi", "phi", "SAR-RL trained at each phi", PHI_VALUES),
        Ablation("reorient-phi-posthoc", "phi-posthoc", "the phi=0.66 policy tested at each phi", PHI_VALUES),
        Ablation("reorient-first-last", "first-last", "first N vs last N synergies of a larger fit",
                 ("first", "last")),
        Ablation("reorient-random", "random", "SAR vs a random representation of its shapes", ("random",)),
        Ablation("reorient-decoding", "decoding", "space-correct decoding vs the reference's", ("direct",)),
    )
}  # fmt: skip


@dataclass(frozen=True)
class BasisPhase(DerivedBasisPhase):
    """Derive an ablation's basis from the activations a synergy phase recorded (no new rollouts):
    ``first`` / ``last`` N of a fit of min(2N, muscles) synergies, or ``random``."""

    variant: str
    n_synergies: int
    seed: int

    def describe(self) -> str:
        return f"derive the {self.variant} basis of {self.n_synergies} synergies from the recorded play"

    def run(self) -> None:
        from sar.activations import RECORDING_FILE, ActivationSet
        from sar.synergies import SynergyBasis

        acts = ActivationSet.load(Path(self.synergy_dir) / RECORDING_FILE)
        frames = acts.frames
        n = self.n_synergies
        if self.variant == "random":
            basis = SynergyBasis.random(frames, n, seed=self.seed)
            detail = {"kind": "random orthonormal PCA and Gaussian unmixing, min-max scaled"}
        else:
            larger = min(2 * n, frames.shape[1])
            for message in acts.check_fit(larger):  # refuses a recording too repetitive for 2N synergies
                print(f"warning: {message}", file=sys.stderr)
            fitted = SynergyBasis.fit(frames, larger, seed=self.seed)
            indices = range(n) if self.variant == "first" else range(larger - n, larger)
            basis = fitted.subset(indices)
            detail = {"kind": f"{self.variant} {n} of {larger} fitted synergies", "indices": list(indices)}
        self.save(basis, {**detail, "variant": self.variant}, frames)


def variant_label(value: float | str) -> str:
    return f"phi-{value:g}" if isinstance(value, float) else str(value)


def plan_ablation(
    ablation: Ablation, preset: str, seeds: Sequence[int], out: str | Path
) -> list[Phase | BasisPhase]:
    """The base recipe's play, synergies and SAR-RL phases, then the ablation's own, per seed."""
    base = ablation.base
    budget = base.budget(preset)
    phases: list[Phase | BasisPhase] = list(plan(base, preset, "sar", seeds, out, transfer=False))
    zero_shot = (base.train_env, *base.zero_shot)
    for seed in seeds:
        root = Path(out) / base.name / preset / f"seed{seed}"
        here = root / "ablations" / ablation.kind
        synergies = root / "synergies"

        def sar_run(
            name: str,
            basis: Path,
            eval_envs: tuple[str, ...],
            seed: int = seed,
            here: Path = here,
            **extra: object,
        ) -> None:
            config = _train(base.train_env, budget.train, Method.SAR, seed, budget,
                            synergies=str(basis), **{"phi": base.phi, **extra})  # fmt: skip
            run = TrainPhase(config, here / name)
            evals = EvalPhase(run.run_dir, eval_envs, budget.eval_episodes, seed=evaluation_seed(seed))
            phases.extend([run, evals])

        for value in ablation.values:
            label = variant_label(value)
            if ablation.kind == "phi" and value != base.phi:
                sar_run(label, synergies / "synergies.npz", (base.train_env,), phi=value)
            elif ablation.kind == "phi-posthoc" and value != base.phi:
                phases.append(
                    EvalPhase(root / "sar", zero_shot, budget.eval_episodes, evaluation_seed(seed), phi=value)
                )
            elif ablation.kind in ("first-last", "random"):
                bases = here / "bases" / label
                phases.append(BasisPhase(synergies, bases, label, base.n_synergies, seed))
                sar_run(label, bases / "synergies.npz", zero_shot)
            elif ablation.kind == "decoding":
                sar_run(label, synergies / "synergies.npz", zero_shot, decoding=str(value))
    return phases
