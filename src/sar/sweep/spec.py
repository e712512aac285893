"""A sweep as data: experiments x methods x seeds x parameter grids, read from YAML or the command line,
checked completely before anything runs, and expanded into one list of phases.

```yaml
name: reorient-paper          # the sweep's state lives in OUT/sweeps/<name>/
out: /shared/sar-results      # a path every node of the cluster sees
preset: paper                 # smoke | quick | paper (per run, or here for all)
seeds: [0, 1, 2]
resources: {cpus: 1, gpus: 0} # what each training run asks the cluster for
retries: 3                    # times a run whose worker died is started again
runs:
  - experiment: reorient
    methods: [sar, e2e, curr]
  - experiment: reorient-phi
    phi: [0.0, 0.33, 1.0]
  - experiment: reorient-first-last
  - experiment: reorient        # planned, listed and costed by the dry run, never started
    preset: fast
    hold: "waits for the time-to-result measurement to pick the fast preset"
```

Runs that plan the same phase (the ``reorient`` play run and synergy fit are planned by every reorient
ablation too) share it: it is run once, before all of them. An entry with a ``hold`` (its reason, in words)
is part of the plan but waits: a sweep starts none of its phases (``--until`` would otherwise fill a free
core with them) unless an entry without a hold plans them too; deleting the line releases them.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sar.errors import SarError
from sar.experiments import RECIPES, get_recipe, parse_methods, plan
from sar.experiments.ablations import ABLATIONS, plan_ablation
from sar.experiments.phases import Phase, TrainPhase

TOP_KEYS = ("name", "out", "preset", "seeds", "resources", "retries", "order", "runs")
ORDERS = ("critical-path", "file")
"""How free slots pick among ready training phases: the longest chain of samples left first, or the entries
in file order (within an entry, runs already started first, then by critical path): a campaign whose items
should land one after another."""
RUN_KEYS = ("experiment", "preset", "seeds", "resources", "hold")
RECIPE_KEYS = ("methods", "transfer")
"""What a recipe (``reorient``, ``locomotion``) takes besides :data:`RUN_KEYS`."""
GRIDS: dict[str, str] = {
    "reorient-phi": "phi",
    "reorient-phi-posthoc": "phi",
    "reorient-first-last": "variant",
}
"""The parameter grid each ablation takes: its values replace the ablation's defaults."""


@dataclass(frozen=True)
class Resources:
    """What one training run asks for: Ray places it where these are free (evaluations take 1 CPU)."""

    cpus: float = 1.0
    gpus: float = 0.0
    prefer: Mapping[str, float] = dataclasses.field(default_factory=dict, hash=False)
    """Custom Ray resources (``ray start --resources``, or a node's own ``node:<ip>``) the run asks for
    while a node that offers them is alive: a soft pin. A retry after its worker or node was lost, or a
    start when no live node offers them, asks without them (:class:`sar.sweep.raybackend.RayBackend`).
    The local backend ignores them."""


@dataclass(frozen=True)
class RunSpec:
    """One entry of ``runs``: an experiment at a preset for some seeds, with its options."""

    experiment: str
    preset: str
    seeds: tuple[int, ...]
    resources: Resources
    methods: tuple[str, ...] = ()
    transfer: bool = True
    grid: tuple[float | str, ...] = ()
    """The ablation's values (empty: its defaults)."""
    hold: str = ""
    """Why the entry's phases wait (empty: they run): planned, listed and costed, never started."""

    def phases(self, out: Path) -> list[Phase]:
        if self.experiment in ABLATIONS:
            ablation = ABLATIONS[self.experiment]
            if self.grid:
                ablation = dataclasses.replace(ablation, values=self.grid)
            return list(plan_ablation(ablation, self.preset, self.seeds, out))  # type: ignore[arg-type]
        recipe = get_recipe(self.experiment)
        return plan(recipe, self.preset, self.methods, self.seeds, out, transfer=self.transfer)

    @property
    def recipe(self) -> str:
        return ABLATIONS[self.experiment].base.name if self.experiment in ABLATIONS else self.experiment


@dataclass(frozen=True)
class SweepSpec:
    name: str
    out: Path
    runs: tuple[RunSpec, ...]
    retries: int = 2
    order: str = "critical-path"
    """:data:`ORDERS`: ``file`` prefers the training phases of earlier entries when several are ready."""

    @property
    def state_dir(self) -> Path:
        return self.out / "sweeps" / self.name

    def to_dict(self) -> dict[str, Any]:
        """The spec as run (every default filled in), for ``OUT/sweeps/<name>/spec.yaml``."""
        runs = []
        for run in self.runs:
            entry: dict[str, Any] = {
                "experiment": run.experiment,
                "preset": run.preset,
                "seeds": list(run.seeds),
                "resources": {k: v for k, v in dataclasses.asdict(run.resources).items() if v != {}},
            }
            if run.experiment in RECIPES:
                entry.update(methods=list(run.methods), transfer=run.transfer)
            if run.experiment in GRIDS:
                values = run.grid or ABLATIONS[run.experiment].values
                entry[GRIDS[run.experiment]] = list(values)
            if run.hold:
                entry["hold"] = run.hold
            runs.append(entry)
        return {"name": self.name, "out": str(self.out), "retries": self.retries, "order": self.order,
                "runs": runs}  # fmt: skip


class SpecError(SarError):
    """A sweep specification that cannot run; the message names the field and the fix."""


def _unknown(keys: Sequence[str], valid: Sequence[str], where: str) -> None:
    extra = [k for k in keys if k not in valid]
    if extra:
        raise SpecError(f"{where}: unknown parameter {extra[0]!r}; valid: {', '.join(valid)}")


def _seeds(value: Any, where: str) -> tuple[int, ...]:
    if isinstance(value, str):
        value = [v for v in value.split(",") if v.strip()]
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    try:
        seeds = tuple(int(v) for v in value) if isinstance(value, Sequence) else ()
    except (TypeError, ValueError):
        seeds = ()
    if not seeds or any(isinstance(v, (bool, float)) for v in value) or min(seeds) < 0:
        raise SpecError(f"{where}: seeds must be a list of integers >= 0, e.g. [0, 1, 2]; got {value!r}")
    if len(set(seeds)) != len(seeds):
        raise SpecError(f"{where}: seeds repeat: {list(seeds)}")
    return seeds


def _resources(value: Any, where: str) -> Resources:
    if value is None:
        return Resources()
    if not isinstance(value, Mapping):
        raise SpecError(f"{where}: resources must be a mapping like {{cpus: 1, gpus: 0}}; got {value!r}")
    _unknown(list(value), ("cpus", "gpus", "prefer"), f"{where}.resources")
    out: dict[str, Any] = {}
    if "prefer" in value:
        out["prefer"] = _prefer(value["prefer"], f"{where}.resources.prefer")
    for key in ("cpus", "gpus"):
        if key in value:
            number = value[key]
            if isinstance(number, bool) or not isinstance(number, (int, float)) or not math.isfinite(number):
                raise SpecError(f"{where}.resources.{key} must be a number; got {number!r}")
            if number < 0 or (key == "cpus" and number < 0.01) or 0 < number < 0.01:
                least = "at least 0.01" if key == "cpus" else "0 or at least 0.01"
                raise SpecError(f"{where}.resources.{key} must be {least}; got {number!r}")
            out[key] = float(number)
    return Resources(**out)


def prefer_text(prefer: Mapping[str, float]) -> str:
    """``node2: 1, node:10.0.0.2: 0.01``: preferred resources as the dry run and the place lines say them."""
    return ", ".join(f"{k}: {v:g}" for k, v in prefer.items())


RAY_BUILTIN = ("CPU", "GPU", "memory", "object_store_memory")


def _prefer(value: Any, where: str) -> dict[str, float]:
    example = "{node2: 1} or {'node:10.0.0.2': 0.01}"
    if not isinstance(value, Mapping) or not value:
        raise SpecError(f"{where}: a mapping of custom Ray resources to amounts, e.g. {example}; got {value}")
    out = {}
    for name, amount in value.items():
        if not isinstance(name, str) or not name.strip() or name in RAY_BUILTIN:
            raise SpecError(
                f"{where}: {name!r} is not a custom Ray resource (cpus and gpus have their own keys); "
                f"e.g. {example}"
            )
        ok = isinstance(amount, (int, float)) and not isinstance(amount, bool) and math.isfinite(amount)
        if not ok or amount <= 0:
            raise SpecError(f"{where}.{name} must be a number > 0; got {amount!r}")
        out[name] = float(amount)
    return out


def _grid(experiment: str, values: Any, where: str) -> tuple[float | str, ...]:
    name = GRIDS[experiment]
    if not isinstance(values, list) or not values:
        raise SpecError(f"{where}.{name} must be a non-empty list; got {values!r}")
    if name == "phi":
        phis = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise SpecError(f"{where}.phi: each value must be a number in [0, 1]; got {v!r}")
            phis.append(float(v))
        return tuple(dict.fromkeys(phis))
    valid = ABLATIONS[experiment].values
    for v in values:
        if v not in valid:
            raise SpecError(f"{where}.{name}: unknown value {v!r}; choose from {', '.join(map(str, valid))}")
    return tuple(dict.fromkeys(values))


def _run(entry: Any, defaults: Mapping[str, Any], where: str) -> RunSpec:
    if not isinstance(entry, Mapping) or "experiment" not in entry:
        raise SpecError(
            f"{where}: each run needs an experiment, e.g. {{experiment: reorient}}; got {entry!r}"
        )
    experiment = entry["experiment"]
    known = [*RECIPES, *ABLATIONS]
    if experiment not in known:
        raise SpecError(f"{where}: unknown experiment {experiment!r}; choose one of {', '.join(known)}")
    where = f"{where} ({experiment})"
    own = RECIPE_KEYS if experiment in RECIPES else ((GRIDS[experiment],) if experiment in GRIDS else ())
    _unknown(list(entry), (*RUN_KEYS, *own), where)
    preset = entry.get("preset", defaults.get("preset"))
    recipe = RECIPES.get(experiment) or ABLATIONS[experiment].base
    if preset not in recipe.presets:
        raise SpecError(f"{where}: unknown preset {preset!r}; choose one of {', '.join(recipe.presets)}")
    if "seeds" not in entry and "seeds" not in defaults:
        raise SpecError(f"{where}: no seeds; add seeds: [0, 1, 2] to the run or the sweep")
    seeds = _seeds(entry.get("seeds", defaults.get("seeds")), where)
    resources = _resources(entry.get("resources", defaults.get("resources")), where)
    hold = entry.get("hold", "")
    if "hold" in entry and (not isinstance(hold, str) or not hold.strip()):
        raise SpecError(
            f'{where}.hold must be the reason in words, e.g. hold: "waits for the benchmark"; got {hold!r}'
        )
    hold = hold.strip()
    if experiment not in RECIPES:
        grid = _grid(experiment, entry[GRIDS[experiment]], where) if GRIDS.get(experiment) in entry else ()
        return RunSpec(experiment, preset, seeds, resources, grid=grid, hold=hold)
    methods_value = entry.get("methods", "sar,e2e,curr")
    if not isinstance(methods_value, (str, list)):
        raise SpecError(f"{where}.methods must be a list like [sar, e2e]; got {methods_value!r}")
    try:
        methods = parse_methods(methods_value)
    except ValueError as exc:
        raise SpecError(f"{where}: {exc}") from None
    transfer = entry.get("transfer", True)
    if not isinstance(transfer, bool):
        raise SpecError(f"{where}.transfer must be true or false; got {transfer!r}")
    return RunSpec(
        experiment, preset, seeds, resources, methods=tuple(m.value for m in methods), transfer=transfer,
        hold=hold,
    )  # fmt: skip


def parse_spec(data: Any, *, source: str = "spec", out: Path | None = None) -> SweepSpec:
    """Check a whole specification (as loaded from YAML) and fill in its defaults; raises SpecError."""
    if not isinstance(data, Mapping):
        raise SpecError(f"{source}: a sweep is a mapping with runs: [...]; got {type(data).__name__}")
    _unknown(list(data), TOP_KEYS, source)
    name = str(data.get("name", Path(source).stem if source.endswith((".yaml", ".yml")) else "sweep"))
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise SpecError(f"{source}: name {name!r} must be letters, digits, '.', '_' or '-'")
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise SpecError(f"{source}: runs must be a non-empty list of {{experiment: ...}} entries")
    defaults = {k: data[k] for k in ("preset", "seeds", "resources") if k in data}
    defaults.setdefault("preset", "smoke")
    parsed = tuple(_run(entry, defaults, f"{source}: runs[{i}]") for i, entry in enumerate(runs))
    retries = data.get("retries", 2)
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise SpecError(f"{source}: retries must be an integer >= 0; got {retries!r}")
    order = data.get("order", "critical-path")
    if order not in ORDERS:
        raise SpecError(f"{source}: order must be one of {', '.join(ORDERS)}; got {order!r}")
    if out is None:
        given = data.get("out", "runs")
        if not isinstance(given, str) or not given.strip():
            raise SpecError(f"{source}: out must be a folder path; got {given!r}")
        out = Path(given)
    root = out.expanduser()
    return SweepSpec(name=name, out=root, runs=parsed, retries=retries, order=order)


def load_spec(
    path: Path, *, out: Path | None = None, overrides: Mapping[str, Any] | None = None
) -> SweepSpec:
    """Read and check a YAML spec; ``overrides`` replace its top-level keys (command-line options)."""
    if not path.is_file():
        raise SpecError(f"{path}: no such sweep file (a YAML file, or an experiment name: sar sweep --help)")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise SpecError(f"{path}: not valid YAML{at}: {getattr(exc, 'problem', exc)}") from None
    if overrides and isinstance(data, dict):
        data = {**data, **overrides}
    return parse_spec(data, source=str(path), out=out)


def parse_grid(options: Sequence[str]) -> dict[str, Any]:
    """``--grid phi=0,0.33,1`` -> {"phi": [0.0, 0.33, 1.0]} (numbers where they parse)."""
    grid: dict[str, Any] = {}
    for option in options:
        key, sep, values = option.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise SpecError(f"--grid {option!r}: write NAME=V1,V2, e.g. --grid phi=0,0.33,0.66,1")
        parsed: list[Any] = []
        for v in values.split(","):
            try:
                parsed.append(float(v))
            except ValueError:
                parsed.append(v.strip())
        grid[key.strip()] = parsed
    return grid


def expand(
    spec: SweepSpec,
) -> tuple[list[Phase], dict[Any, Resources], dict[Any, RunSpec], dict[Any, str]]:
    """Every phase of the sweep once, in an order that respects dependencies; the resources of each, the
    (first) run entry that planned it, and the held ones with their reason: phases that only entries with a
    ``hold`` plan. Two entries that plan different work into one folder are refused.
    """
    phases: dict[Any, Phase] = {}
    resources: dict[Any, Resources] = {}
    owner: dict[Any, RunSpec] = {}
    reasons: dict[Any, str] = {}
    free: set[Any] = set()
    for run in spec.runs:
        for phase in run.phases(spec.out):
            if run.hold:
                reasons.setdefault(phase.key, run.hold)
            else:
                free.add(phase.key)
            if phase.key in phases:
                if phases[phase.key] != phase:
                    raise SpecError(
                        f"{run.experiment} and {owner[phase.key].experiment} plan different work into "
                        f"{phase.key}; give one of them another preset or out"
                    )
                continue
            phases[phase.key] = phase
            owner[phase.key] = run
            resources[phase.key] = run.resources if isinstance(phase, TrainPhase) else Resources(1.0, 0.0)
    held = {key: why for key, why in reasons.items() if key not in free}
    return list(phases.values()), resources, owner, held
