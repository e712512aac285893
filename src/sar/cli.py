"""The ``sar`` command: collect activations, fit a basis, inspect files, roll out a wrapped env, train,
play (train + fit), evaluate, run whole paper experiments, and sweep many of them (here or on Ray).

Every user error (bad path, corrupt file, bad numbers) ends with one line on stderr and exit code 2; any
other exception is a bug and keeps its traceback (:func:`user_error`).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer

from sar.errors import SarError

if TYPE_CHECKING:
    from sar.mirror import Mirror

app = typer.Typer(
    help="SAR: learn muscle synergies from play and use them as an RL action space.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


class SpaceOpt(StrEnum):
    activation = "activation"
    action = "action"


class DecodingOpt(StrEnum):
    inverse = "inverse"
    direct = "direct"


class WhitenOpt(StrEnum):
    unit_variance = "unit-variance"
    arbitrary_variance = "arbitrary-variance"


def _echo(line: str = "") -> None:
    typer.echo(line)


_THREADS_HELP = "torch CPU threads (default: torch's, one per core); 1 for each of several runs side by side"
_ALGO_HELP = "learner: sac (the paper's), tqc, crossq or simba (sar.learners)"

# Options that `sar train` and `sar play` share (each command keeps its own default).
_NEnvs = Annotated[int, typer.Option(min=1)]
_UpdatesPerStep = Annotated[float, typer.Option(help="gradient updates per sample")]
_LearningStarts = Annotated[int, typer.Option(min=0)]
_CheckpointEvery = Annotated[int, typer.Option(min=1, help="samples between checkpoints")]
_AlgoOpt = Annotated[str, typer.Option(help=_ALGO_HELP)]
_PRECISION_HELP = "matrix products: fp32, bf16 (faster on AMX CPUs, GPUs), or auto (bf16 where native)"
_PrecisionOpt = Annotated[str, typer.Option(help=_PRECISION_HELP)]
_EvalEvery = Annotated[int, typer.Option(min=0, help="samples between evaluations (0: none)")]
_EvalEpisodes = Annotated[int, typer.Option(min=1, help="episodes per evaluation")]
_ThreadsOpt = Annotated[int | None, typer.Option(min=1, help=_THREADS_HELP)]


@app.command()
def collect(
    env_id: Annotated[str, typer.Argument(help="Gymnasium id, e.g. myoHandReorient8-v0")],
    output: Annotated[Path, typer.Option("-o", "--output", help="where to write the activations .npz")],
    policy: Annotated[str, typer.Option(help="'random' or a saved SB3 model .zip")] = "random",
    episodes: Annotated[int, typer.Option(min=1, help="episodes to roll out")] = 10,
    seed: Annotated[int, typer.Option(help="seed of the first reset and of the random policy")] = 0,
    keep_percentile: Annotated[
        float | None, typer.Option(min=0, max=100, help="keep episodes with return >= this percentile")
    ] = None,
    deterministic: Annotated[
        bool,
        typer.Option(
            "--deterministic/--stochastic",
            help="a model's mean actions instead of its sampled ones (default: sampled, as it acts)",
        ),
    ] = False,
    algo: Annotated[str, typer.Option(help="model's algo: sac, simba, tqc, crossq, td3, ppo")] = "sac",
) -> None:
    """Roll out a policy and record one activation frame per env step."""
    from sar.activations import record_activations

    acts = record_activations(
        env_id,
        policy,
        episodes,
        seed,
        keep_percentile=keep_percentile,
        deterministic=deterministic,
        algo=algo,
        progress=sys.stderr.isatty(),
    )
    path = acts.save(output)
    info = acts.info
    _echo(
        f"recorded {acts.frames.shape[0]} frames x {acts.n_muscles} {acts.probe.value} from "
        f"{len(acts.episode_lengths)} episodes of {acts.env_id} "
        f"(dropped: {info['unstable_episodes']} unstable, {info['filtered_episodes']} filtered)"
    )
    _echo(
        f"{acts.recording} recording: {acts.distinct_episodes} distinct episodes, "
        f"{acts.distinct_frames} distinct frames"
    )
    _echo(
        f"mean return {acts.episode_returns.mean():.3f}; "
        f"range [{acts.frames.min():.4f}, {acts.frames.max():.4f}]"
    )
    _echo(f"saved {path}")


def _vaf_table(vaf: np.ndarray, n: int, threshold: float, rows: int) -> None:
    """Print VAF for k = 1..rows, plus the chosen n and the first k that reaches the threshold."""
    reached = np.nonzero(vaf >= threshold)[0]
    first = int(reached[0]) + 1 if reached.size else None
    shown = set(range(1, min(rows, vaf.size) + 1)) | {n} | ({first} if first else set())
    _echo(
        f"  k    VAF   (threshold {threshold:g}: {f'first reached at k={first}' if first else 'not reached'})"
    )
    for k in sorted(shown):
        marks = (" <- n" if k == n else "") + (" <- threshold" if k == first else "")
        _echo(f"{k:3d}  {vaf[k - 1]:.4f}{marks}")


@app.command()
def fit(
    activations: Annotated[Path, typer.Argument(help="activations .npz from `sar collect`")],
    output: Annotated[Path, typer.Option("-o", "--output", help="where to write the synergies .npz")],
    n: Annotated[
        int | None, typer.Option("--n", min=1, help="number of synergies (default: from --vaf)")
    ] = None,
    vaf: Annotated[
        float, typer.Option(min=0, max=1, help="VAF threshold that picks n when --n is not given")
    ] = 0.8,
    seed: Annotated[int, typer.Option(help="FastICA seed")] = 0,
    space: Annotated[
        SpaceOpt | None, typer.Option(help="what the data are (default: from the file's probe)")
    ] = None,
    decoding: Annotated[
        DecodingOpt | None,
        typer.Option(
            help="inverse: reproduce decoded activations (the default for activations); direct: the "
            "reference's behaviour (the default for action-space data, robots)"
        ),
    ] = None,
    whiten: Annotated[WhitenOpt, typer.Option(help="FastICA whitening")] = WhitenOpt.unit_variance,
    rows: Annotated[int, typer.Option(help="rows of the VAF table")] = 25,
) -> None:
    """Fit SAR := PCA(n) -> FastICA -> min-max scaling, print the VAF table, and save the basis."""
    from sar.activations import ActivationSet, Probe
    from sar.synergies import fit_reporting_warnings, n_for_vaf, vaf_curve

    acts = ActivationSet.load(activations)
    curve = vaf_curve(acts.frames)
    chosen = n if n is not None else n_for_vaf(curve, vaf)
    repeats = acts.check_fit(chosen)  # refuses too few distinct frames for `chosen` synergies
    data_space = space.value if space else ("activation" if acts.probe is Probe.MUSCLE else "action")
    basis, messages = fit_reporting_warnings(
        acts.frames,
        chosen,
        seed=seed,
        space=data_space,
        decoding=decoding.value if decoding else None,
        whiten=whiten.value,
        source={
            "file": activations.name,
            "env_id": acts.env_id,
            "episodes": len(acts.episode_lengths),
            "policy": acts.info.get("policy"),
            "recording": acts.recording,
            "distinct_episodes": acts.distinct_episodes,
            "distinct_frames": acts.distinct_frames,
        },
    )
    for message in repeats + messages:
        typer.echo(f"warning: {message}", err=True)
    _echo(
        f"{acts.frames.shape[0]} frames ({acts.distinct_frames} distinct) x {acts.n_muscles} muscles from "
        f"{len(acts.episode_lengths)} episodes ({acts.distinct_episodes} distinct, {acts.recording}) "
        f"of {acts.env_id}"
    )
    _vaf_table(curve, chosen, vaf, rows)
    path = basis.save(output)
    _echo(
        f"saved {path}: {basis.n_synergies} synergies, VAF {basis.explained_vaf:.4f}, "
        f"space {basis.space.value}, "
        f"decoding {basis.decoding.value}, seed {seed}, {basis.info['ica_iterations']} ICA iterations"
    )


@app.command()
def inspect(
    path: Annotated[Path, typer.Argument(help="a synergies or activations .npz")],
    rows: Annotated[int, typer.Option(help="rows of the VAF table")] = 25,
    vaf: Annotated[float, typer.Option(min=0, max=1, help="VAF threshold to mark in the table")] = 0.8,
    activations: Annotated[
        Path | None,
        typer.Option(help="an activations .npz (or a folder with one): the VAF of these synergies on it"),
    ] = None,
) -> None:
    """Print a file's header and, for a basis, its VAF curve (and with --activations, its VAF on them)."""
    import json
    import zipfile

    from sar._npz import HEADER_KEY, ArtefactError
    from sar.activations import RECORDING_FILE, ActivationSet, Probe
    from sar.synergies import Space, SynergyBasis, check_activations

    try:  # only the user's file is read here: whatever goes wrong is about it
        with np.load(path, allow_pickle=False) as data:
            kind = json.loads(str(data[HEADER_KEY])).get("kind") if HEADER_KEY in data.files else None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ArtefactError(f"{path}: not a readable sar file ({exc})") from exc
    if kind == "activations":
        acts = ActivationSet.load(path)
        _echo(
            f"activations: {acts.frames.shape[0]} frames x {acts.n_muscles} ({acts.probe.value}), "
            f"{acts.env_id}"
        )
        for key, value in sorted(acts.info.items()):
            _echo(f"  {key}: {value}")
        _echo(f"  episodes kept: {len(acts.episode_lengths)}, mean return {acts.episode_returns.mean():.3f}")
        return
    basis = SynergyBasis.load(path)
    frames = None
    if activations is not None:  # read and checked before anything is printed
        if activations.is_dir():  # a recipe's synergies folder
            if not (activations / RECORDING_FILE).is_file():
                raise SarError(
                    f"no {RECORDING_FILE} in {activations}: give the recording the basis was fitted on (a "
                    "recipe's synergies/ folder holds it)"
                )
            activations = activations / RECORDING_FILE
        acts = ActivationSet.load(activations)
        frames = check_activations(acts.frames, name=str(activations))
        if frames.shape[1] != basis.n_muscles:
            raise SarError(
                f"{activations} has {frames.shape[1]} muscles and the basis {basis.n_muscles}: give the "
                "recording of the env the basis was fitted on"
            )
        if (acts.probe is Probe.ACTION) != (basis.space is Space.ACTION):
            raise SarError(
                f"{activations} records {acts.probe.value} and the basis is in {basis.space.value} space: "
                "give a recording of the same kind"
            )
    _echo(f"synergy basis: {basis.n_synergies} synergies x {basis.n_muscles} muscles")
    for key, value in sorted(basis.header().items()):
        _echo(f"  {key}: {value}")
    if basis.is_subset:
        _echo(
            f"  a subset of a fit of {basis.n_components_fitted}: its vaf and the table below are the fit's; "
            f"these {basis.n_synergies} span less (their own VAF: --activations with the fit's recording, "
            "or basis.json beside a recipe's subset)"
        )
    _vaf_table(basis.vaf, basis.n_components_fitted, vaf, rows)
    if frames is not None:
        _echo(
            f"VAF of these {basis.n_synergies} synergies on {activations} ({frames.shape[0]} frames): "
            f"{basis.reconstruction_vaf(frames):.4f} (decode(encode(x)))"
        )


def _compare_table(title: str, rows: list[list[float]]) -> None:
    """One of `sar compare`'s VAF tables: rows are recordings, columns fits, labelled [k] as listed."""
    _echo(title)
    _echo("       " + "".join(f"{f'[{k + 1}]':>8}" for k in range(len(rows[0]))))
    for i, row in enumerate(rows):
        _echo(f"  [{i + 1}]  " + "".join(f"{v:8.3f}" for v in row))


@app.command()
def compare(
    bases: Annotated[
        list[Path],
        typer.Argument(help="synergies .npz files, or a recipe's synergies/ folders (with their recordings)"),
    ],
    pairs: Annotated[bool, typer.Option(help="also list each pairing, synergy by synergy")] = False,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="write every comparison to this file")
    ] = None,
    draws: Annotated[int, typer.Option(min=10, help="random draws behind each chance level")] = 200,
) -> None:
    """Do fits find the same synergies? Pair two or more fits' synergies one to one by muscle pattern (|cos|)
    and compare their spans, beside chance; with recordings (synergies/ folders), how much of each
    recording each fit's span explains, beside a span of the most varying muscles, and each recording's
    halves fitted apart (one folder alone: its halves). sar.synergy_match, docs/synergies.md."""
    import itertools
    import json

    from sar.activations import RECORDING_FILE, ActivationSet
    from sar.synergies import Space, SynergyBasis
    from sar.synergy_match import match, split_half, vaf_tables

    files = [b / "synergies.npz" if b.is_dir() else b for b in bases]
    for given, file in zip(bases, files, strict=True):
        if given.is_dir() and not file.is_file():
            raise SarError(
                f"no synergies.npz in {given}: give a synergies .npz or a recipe's synergies/ folder"
            )
    recordings = [
        b / RECORDING_FILE if b.is_dir() and (b / RECORDING_FILE).is_file() else None for b in bases
    ]
    if len(bases) < 2 and not any(recordings):
        raise SarError(
            f"compare needs two or more bases, or one synergies/ folder with its {RECORDING_FILE} "
            "(its halves)"
        )
    loaded = [SynergyBasis.load(f) for f in files]
    for path, basis in zip(bases[1:], loaded[1:], strict=True):  # refused before anything is printed
        if (basis.n_muscles, basis.space) != (loaded[0].n_muscles, loaded[0].space):
            raise SarError(
                f"{path} has {basis.n_muscles} muscles ({basis.space.value} space) and {bases[0]} "
                f"{loaded[0].n_muscles} ({loaded[0].space.value}): compare fits of the same body and kind"
            )
    dims = "muscles" if loaded[0].space is Space.ACTIVATION else "action dimensions"
    for k, path in enumerate(bases):
        _echo(f"[{k + 1}] {path}: {loaded[k].n_synergies} synergies x {loaded[k].n_muscles} {dims}")
    record: dict[str, Any] = {"bases": [str(f) for f in files], "draws": draws, "pairs": []}
    if len(loaded) > 1:
        _echo(
            "patterns paired one to one (|cos|, best pairing) and spans (mean cos^2 of their angles), each "
            "beside isotropic random ones (median, 95th percentile):"
        )
    for (i, a), (j, b) in itertools.combinations(enumerate(loaded), 2):
        m = match(a, b, draws=draws)
        _echo(
            f"  [{i + 1}] vs [{j + 1}]: paired |cos| {m.mean:.3f} (chance {m.chance:.3f}, "
            f"{m.chance_high:.3f}), {m.count_above(0.9)} of {len(m.pairs)} pairs at 0.9 or more; "
            f"spans {m.span:.3f} (chance {m.span_chance:.3f}, {m.span_chance_high:.3f})"
        )
        if pairs:
            for (x, y), sim in zip(m.pairs, m.similarity, strict=True):
                _echo(f"    synergy {x:2d} ~ {y:2d}: {sim:.3f}")
        record["pairs"].append(
            {"a": i, "b": j, "pairs": m.pairs, "similarity": m.similarity, "mean": m.mean, "chance": m.chance,
             "chance_high": m.chance_high, "span": m.span, "span_chance": m.span_chance,
             "span_chance_high": m.span_chance_high}
        )  # fmt: skip
    sets = {r: ActivationSet.load(r) for r in recordings if r is not None}  # each read once
    if len(loaded) > 1 and all(r is not None for r in recordings):
        spans, most = (t.tolist() for t in vaf_tables(loaded, [sets[r].frames for r in recordings]))
        _compare_table("VAF of each recording (rows) by each fit's span (columns), centred:", spans)
        _compare_table(
            f"...and by the N {dims} that vary most in each fit's recording (N its synergies; no synergy in "
            f"it, which {dims} move and not how together: the null for the table above):",
            most,
        )
        record["span_vaf"], record["muscles_vaf"] = spans, most
    elif len(loaded) > 1:
        _echo("(no recording beside every basis: give synergies/ folders for the VAF of each by the others)")
    if any(recordings):
        _echo("within each recording, its even and odd episodes fitted apart (the fit's own noise):")
        record["split_half"] = {}
    for k, path in enumerate(recordings):
        if path is None or str(path) in record["split_half"]:
            continue
        basis = loaded[k]
        half = split_half(sets[path].episodes(), basis.n_synergies, basis.space, draws=draws)
        m = half.match
        _echo(
            f"  [{k + 1}]: paired |cos| {m.mean:.3f} (chance {m.chance:.3f}, {m.chance_high:.3f}), "
            f"{m.count_above(0.9)} of {len(m.pairs)} pairs at 0.9 or more; spans {m.span:.3f} (chance "
            f"{m.span_chance:.3f}, {m.span_chance_high:.3f}); VAF of the odd episodes by the even's span "
            f"{half.vaf_across:.3f} (by their own {half.vaf_own:.3f})"
            + "".join(f"; a half's fit warned: {w.split(';')[0]}" for w in half.warnings)
        )
        record["split_half"][str(path)] = {
            "mean": m.mean, "chance": m.chance, "above_0.9": m.count_above(0.9), "span": m.span,
            "span_chance": m.span_chance, "vaf_across": half.vaf_across, "vaf_own": half.vaf_own,
            "warnings": list(half.warnings),
        }  # fmt: skip
    if json_out is not None:
        json_out.write_text(json.dumps(record, indent=1) + "\n")
        _echo(f"wrote {json_out}")


@app.command()
def rollout(
    env_id: Annotated[str, typer.Argument(help="Gymnasium id of the target env")],
    synergies: Annotated[Path, typer.Option("--synergies", "-s", help="synergies .npz from `sar fit`")],
    phi: Annotated[float, typer.Option(help="weight of SAR in the blend; 1 = synergies only")] = 1.0,
    episodes: Annotated[int, typer.Option(min=1)] = 3,
    seed: Annotated[int, typer.Option()] = 0,
    decoding: Annotated[DecodingOpt | None, typer.Option(help="override the basis' decoding")] = None,
) -> None:
    """Step the env wrapped with SynergyActionWrapper under random synergy actions; print what happened."""
    from sar.envs import make_env
    from sar.synergies import SynergyBasis
    from sar.wrappers import SynergyActionWrapper

    basis = SynergyBasis.load(synergies)
    env = SynergyActionWrapper(make_env(env_id), basis, phi, decoding=decoding.value if decoding else None)
    env.action_space.seed(seed)
    _echo(
        f"{env_id}: policy acts in {env.action_space.shape[0]} dims ({basis.n_synergies} synergies"
        f"{f' + {env.env.action_space.shape[0]} task-specific' if env.task_specific else ''}), "
        f"phi {env.phi}, "
        f"decoding {env.decoding.value}"
    )
    try:
        for episode in range(episodes):
            env.reset(seed=seed if episode == 0 else None)
            total, steps, solved, done = 0.0, 0, False, False
            while not done:
                _, reward, terminated, truncated, info = env.step(env.action_space.sample())
                total += float(reward)
                steps += 1
                solved |= bool(info.get("solved", False))
                done = terminated or truncated
            _echo(f"episode {episode}: {steps} steps, return {total:.3f}, solved at any step: {solved}")
    finally:
        env.close()


@app.command()
def train(
    ctx: typer.Context,
    env_id: Annotated[str | None, typer.Argument(help="Gymnasium id (omit with --config)")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="run directory")] = None,
    config: Annotated[
        Path | None, typer.Option(help="a run's config.yaml: repeat or resume that run")
    ] = None,
    method: Annotated[str, typer.Option(help="play, e2e, sar or curr")] = "play",
    steps: Annotated[int, typer.Option(min=1, help="samples of this run")] = 100_000,
    seed: Annotated[int, typer.Option()] = 0,
    synergies: Annotated[Path | None, typer.Option(help="basis .npz for --method sar")] = None,
    phi: Annotated[float, typer.Option(help="weight of SAR for --method sar")] = 0.66,
    init_from: Annotated[Path | None, typer.Option(help="finished play run for --method curr")] = None,
    n_envs: _NEnvs = 1,
    updates_per_step: _UpdatesPerStep = 1.0,
    learning_starts: _LearningStarts = 3000,
    checkpoint_every: _CheckpointEvery = 10_000,
    resume: Annotated[bool, typer.Option(help="continue the run in --out from its last checkpoint")] = False,
    algo: _AlgoOpt = "sac",
    precision: _PrecisionOpt = "fp32",
    eval_every: _EvalEvery = 0,
    eval_episodes: _EvalEpisodes = 20,
    threads: _ThreadsOpt = None,
) -> None:
    """Train one run (SAC with the paper's settings); Ctrl-C checkpoints first, --resume continues."""
    from sar.train import TrainConfig
    from sar.train import train as run_training

    if config is not None:
        given = [  # by name: typer may bring its own copy of click's ParameterSource enum
            name
            for name in ctx.params
            if name not in ("config", "out", "resume", "threads")
            and getattr(ctx.get_parameter_source(name), "name", "") == "COMMANDLINE"
        ]
        if given:
            flag = "ENV_ID" if given[0] == "env_id" else "--" + given[0].replace("_", "-")
            raise SarError(
                f"{flag} cannot change a run given by --config: its config.yaml decides; edit a copy of it "
                "or start a new run with ENV_ID and --out"
            )
        cfg = TrainConfig.load(config)
        out = out or config.parent
    else:
        if env_id is None or out is None:
            raise SarError("give ENV_ID and --out, or --config path/to/config.yaml")
        cfg = TrainConfig(
            env_id=_env_id(env_id),
            steps=steps,
            method=method,
            seed=seed,
            agent=_agent_options(n_envs, updates_per_step, learning_starts, algo, precision),
            synergies=str(synergies) if synergies else None,
            phi=phi,
            init_from=str(init_from) if init_from else None,
            checkpoint_every=checkpoint_every,
            eval_every=eval_every,
            eval_episodes=eval_episodes,
        )
    _set_threads(threads)
    run_dir = run_training(cfg, out, resume=resume)
    _echo(f"finished {cfg.method.value} on {cfg.env_id}: {cfg.steps} samples in {run_dir}")


def _set_threads(threads: int | None) -> None:
    """Limit torch's CPU threads (None: torch's default, one per core). ``sar run`` / ``sar sweep`` give each
    job one thread per core it is pinned to; several ``sar train`` side by side should each get --threads 1,
    or their default threads compete for the same cores."""
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


def _env_id(name: str) -> str:
    """A task short name (``reorient100``) or an env id; an unknown one is refused with the valid names."""
    from sar.envs import check_env_id
    from sar.tasks import TASKS

    return TASKS[name].env_id if name in TASKS else check_env_id(name)


def _agent_options(
    n_envs: int, updates_per_step: float, learning_starts: int, algo: str, precision: str
) -> Any:
    from sar.agents import AgentConfig

    return AgentConfig(
        algo=algo,
        n_envs=n_envs,
        updates_per_step=updates_per_step,
        learning_starts=learning_starts,
        precision=precision,
    )


@app.command()
def play(
    env_id: Annotated[str, typer.Argument(help="play task: env id or short name, e.g. reorient8")],
    out: Annotated[Path, typer.Option("--out", help="run directory (synergies go to OUT/synergies/)")],
    steps: Annotated[int, typer.Option(min=1, help="samples of the play run")] = 100_000,
    n: Annotated[int, typer.Option("--n", min=1, help="number of synergies to fit")] = 20,
    episodes: Annotated[int, typer.Option(min=1, help="play-policy episodes to record")] = 1000,
    keep_percentile: Annotated[
        float | None, typer.Option(min=0, max=100, help="keep episodes with return >= this percentile")
    ] = 80.0,
    deterministic: Annotated[
        bool,
        typer.Option(
            "--deterministic/--stochastic",
            help="record the play policy's mean actions instead of its sampled ones (default: sampled)",
        ),
    ] = False,
    seed: Annotated[int, typer.Option()] = 0,
    n_envs: _NEnvs = 1,
    updates_per_step: _UpdatesPerStep = 1.0,
    learning_starts: _LearningStarts = 3000,
    checkpoint_every: _CheckpointEvery = 10_000,
    algo: _AlgoOpt = "sac",
    precision: _PrecisionOpt = "fp32",
    eval_every: _EvalEvery = 0,
    eval_episodes: _EvalEpisodes = 20,
    threads: _ThreadsOpt = None,
) -> None:
    """Train a play policy, record its activations and fit SAR from them (resumes an unfinished run)."""
    from sar.experiments.phases import fit_synergies_from_play
    from sar.train import TrainConfig
    from sar.train import train as run_training

    cfg = TrainConfig(
        env_id=_env_id(env_id),
        steps=steps,
        seed=seed,
        agent=_agent_options(n_envs, updates_per_step, learning_starts, algo, precision),
        checkpoint_every=checkpoint_every,
        eval_every=eval_every,
        eval_episodes=eval_episodes,
    )
    _set_threads(threads)
    run_training(cfg, out, resume=(out / "config.yaml").exists())
    path = fit_synergies_from_play(
        out,
        out / "synergies",
        env_id=cfg.env_id,
        n_synergies=n,
        episodes=episodes,
        keep_percentile=keep_percentile,
        seed=seed,
        deterministic=deterministic,
        progress=sys.stderr.isatty(),
    )
    import json

    fit_info = json.loads((path.parent / "fit.json").read_text())
    _echo(
        f"play run {out}: {steps} samples on {cfg.env_id}; {fit_info['frames']} frames "
        f"({fit_info['distinct_frames']} distinct) from {fit_info['episodes_kept']} "
        f"{fit_info['recording']} episodes ({fit_info['distinct_episodes']} distinct) -> {n} synergies, "
        f"VAF {fit_info['vaf']:.3f}"
    )
    _echo(f"saved {path}")


@app.command("eval")
def eval_(
    run: Annotated[Path, typer.Argument(help="a run directory (from sar train / play / run)")],
    env: Annotated[
        list[str] | None, typer.Option("--env", help="env id or short name (repeatable; default: the run's)")
    ] = None,
    episodes: Annotated[int, typer.Option(min=1)] = 100,
    seed: Annotated[int, typer.Option(help="fixes the episode set (episode k: reset seed from child k)")] = 0,
    checkpoint: Annotated[bool, typer.Option(help="evaluate the latest checkpoint, not final/")] = False,
    stochastic: Annotated[bool, typer.Option(help="sample actions instead of the policy's mean")] = False,
    workers: Annotated[
        int | None,
        typer.Option(min=1, help="processes, one core each (default: every core this process may use)"),
    ] = None,
) -> None:
    """Evaluate a run's policy (with its saved normaliser and action wrapper); JSON to RUN/eval/<env>.json.
    A deterministic policy's episodes are split across --workers processes with the records of one. RUN may
    also be a policy file from `sar export` (JSON beside it: <file>.<env>.json)."""
    from sar.evalpool import available_cores
    from sar.runs import Run, evaluate_run

    if run.suffix == ".safetensors":
        given = [name for name, on in (("--checkpoint", checkpoint), ("--stochastic", stochastic),
                                       ("--workers", workers is not None)) if on]  # fmt: skip
        if given:
            raise SarError(
                f"{' and '.join(given)} {'applies' if len(given) == 1 else 'apply'} to a run directory, "
                "not to a policy file from `sar export` (its deterministic policy, evaluated in this "
                "process); leave them out, or give the run"
            )
        _eval_exported(run, env, episodes, seed)
        return
    opened_run = Run.open(run)
    for name in env or [opened_run.config.env_id]:
        result = evaluate_run(
            opened_run,
            _env_id(name),
            episodes,
            seed,
            which="checkpoint" if checkpoint else "final",
            deterministic=not stochastic,
            progress=sys.stderr.isatty(),
            workers=workers or len(available_cores()),
        )
        summary = ", ".join(f"{k.removeprefix('eval/')} {v:.4g}" for k, v in result.summary().items())
        _echo(f"{result.env_id}: {summary}")
        _echo(f"saved {opened_run.eval_path(result.env_id, 'checkpoint' if checkpoint else 'final')}")


@app.command()
def run(
    experiment: Annotated[
        str,
        typer.Argument(
            help="reorient, locomotion, shadowhand-transfer, shadowhand-reorient, humanoid, or an ablation: "
            "reorient-phi, "
            "reorient-phi-posthoc, reorient-first-last, reorient-random, reorient-decoding"
        ),
    ],
    preset: Annotated[
        str,
        typer.Option(
            help="budget: smoke (CI), quick (~1.3 h per method's samples on one core), paper; also "
            "fast (quick's samples, a faster learner; reorient, locomotion), paper-samples (reorient) and "
            "medium (locomotion): docs/experiments.md"
        ),
    ] = "smoke",
    methods: Annotated[str, typer.Option(help="comma-separated: sar, e2e, curr")] = "sar,e2e,curr",
    seeds: Annotated[str, typer.Option(help="comma-separated seeds, e.g. 0,1,2")] = "0",
    out: Annotated[Path, typer.Option("--out", help="results root")] = Path("runs"),
    jobs: Annotated[int, typer.Option(min=1, help="phases run at once, one core group each")] = 1,
    dry_run: Annotated[bool, typer.Option(help="print the plan and what is done, run nothing")] = False,
) -> None:
    """Run a paper experiment: play, synergies, SAR-RL / RL-E2E / RL+Curr, evaluations; skips what is done,
    resumes what was interrupted, shares the play run between SAR-RL and RL+Curr."""
    from sar.experiments import get_recipe, plan
    from sar.experiments.ablations import ABLATIONS, plan_ablation
    from sar.experiments.phases import TrainPhase
    from sar.experiments.runner import execute
    from sar.experiments.scheduler import cannot_start_line
    from sar.report.summary import (
        format_table,
        headline_metric,
        record_experiment,
        summarize,
        summary_path,
        write_csv,
    )

    ablation = ABLATIONS.get(experiment)
    recipe = ablation.base if ablation else get_recipe(experiment)
    recipe.budget(preset)
    try:
        seed_list = [int(s) for s in seeds.split(",") if s.strip()]
    except ValueError:
        raise SarError(f"--seeds must be comma-separated integers, e.g. 0,1,2; got {seeds!r}") from None
    if ablation:
        if methods not in ("sar", "sar,e2e,curr"):
            raise SarError(f"{experiment} is an ablation of SAR-RL; it takes no --methods")
        phases = plan_ablation(ablation, preset, seed_list, out)
    else:
        phases = plan(recipe, preset, methods, seed_list, out)
    for phase in phases:
        if isinstance(phase, TrainPhase) and phase.config.method.value == "sar" and not dry_run:
            _check_sar_env(recipe, phase)
    root = out / recipe.name / preset
    what = f"{ablation.description} ({experiment})" if ablation else recipe.description
    _echo(f"{recipe.name} / {preset}: {what}; {len(phases)} phases under {root}")
    for phase in phases:
        started = isinstance(phase, TrainPhase) and (phase.key / "config.yaml").exists()
        state = "done" if phase.done() else ("resume" if started else "todo")
        _echo(f"  [{state:6s}] {phase.key.relative_to(root)}: {phase.describe()}")
        if note := cannot_start_line(phase):
            _echo(note)
    if dry_run:
        return
    record_experiment(root, experiment, recipe.name, preset, methods, seed_list, _command())
    outcome = execute(phases, jobs, root=root)
    rows = summarize(phases)
    path = write_csv(rows, summary_path(root, experiment, recipe.name))
    _echo(f"{headline_metric(recipe.name).replace('_', ' ')} per run and eval env:")
    _echo(format_table(rows, headline_metric(recipe.name)))
    _echo(
        f"{len(outcome.done)} phases done now, {len(outcome.skipped)} already done, "
        f"{len(outcome.failed)} failed, {len(outcome.blocked)} blocked; table in {path}"
    )
    if outcome.failed or outcome.blocked:
        raise SystemExit(1)


@app.command()
def sweep(
    spec: Annotated[
        str,
        typer.Argument(
            help="a sweep file (YAML: experiments, methods, seeds, grids; docs/sweeps.md) or an experiment"
        ),
    ],
    backend: Annotated[
        str, typer.Option(help="local (worker processes here) or ray (a Ray cluster)")
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="ray: the cluster's address (as `ray start --head` printed it), auto, or local"),
    ] = None,
    jobs: Annotated[
        int | None, typer.Option(min=1, help="local: phases at once (default: CPUs / CPUs per run)")
    ] = None,
    dry_run: Annotated[bool, typer.Option(help="print the plan and what is done, run nothing")] = False,
    preset: Annotated[
        str | None,
        typer.Option(
            help="smoke, quick, paper, or a recipe's own (fast, paper-samples, medium); replaces the "
            "file's top-level preset"
        ),
    ] = None,
    seeds: Annotated[
        str | None, typer.Option(help="comma-separated seeds (replaces the file's top-level seeds)")
    ] = None,
    methods: Annotated[str | None, typer.Option(help="with an experiment name: sar,e2e,curr")] = None,
    grid: Annotated[
        list[str] | None, typer.Option(help="with an ablation name: NAME=V1,V2, e.g. phi=0,0.33,1")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help="results root (overrides the file's out)")] = None,
    name: Annotated[str | None, typer.Option(help="the sweep's name (state in OUT/sweeps/NAME/)")] = None,
    until: Annotated[
        str | None,
        typer.Option(
            help="stop then, as on Ctrl-C (exit 124; the same command resumes): a time from now (2h30m, "
            "90m), a clock time (01:55) or an ISO time; until then free cores take first what will finish"
        ),
    ] = None,
    mirror: Annotated[
        list[str] | None,
        typer.Option(
            help="keep copies of the finished phases' small files (configs, metrics, evaluations, bases; "
            "never weights) in DIR, or of OUT/SUBFOLDER only with SUBFOLDER=DIR (repeatable), updated as "
            "each phase finishes: results that outlive the results disk"
        ),
    ] = None,
) -> None:
    """Run a grid of experiments x methods x seeds x ablation values, here or on a Ray cluster: shared play
    runs once, finished runs skipped, dead workers retried from their checkpoint, one progress line."""
    from sar.deadline import parse_until
    from sar.sweep import Sweep, load, run_sweep

    stop_at = parse_until(until) if until is not None else None  # checked before anything is planned

    if backend not in ("local", "ray"):
        raise SarError(f"--backend {backend!r}: choose local or ray")
    if backend == "local" and address is not None:
        raise SarError("--address goes with --backend ray")
    if backend == "ray" and jobs is not None:
        raise SarError(
            "--jobs is for --backend local; on Ray, resources in the spec decide what runs at once"
        )
    spec_ = load(spec, preset=preset, seeds=seeds, methods=methods, grid=grid or [], out=out, name=name)
    if backend == "ray":
        spec_ = dataclasses.replace(spec_, out=spec_.out.resolve())  # workers have other working directories
    from sar.mirror import Mirror

    keep = Mirror.parse(mirror, spec_.out) if mirror else None
    if keep is not None:
        _restore_from_mirror(keep, dry_run)
    planned = Sweep.of(spec_)
    local = backend == "local"  # a forecast of what finishes by --until replays the local scheduler
    for line in planned.describe(jobs if local else None, stop_at if local else None):
        _echo(line)
    if dry_run:
        return
    outcome = run_sweep(
        planned,
        backend=backend,
        address=address,
        jobs=jobs,
        command=_command(),
        echo=_echo,
        until=stop_at,
        mirror=keep,
    )
    if outcome is not None and (outcome.failed or outcome.blocked):
        raise SystemExit(1)


def _restore_from_mirror(keep: Mirror, dry_run: bool) -> None:
    """A new results folder (absent or empty) whose ``--mirror`` copy has finished phases (a new machine):
    put the copy's small files back first (:meth:`sar.mirror.Mirror.restore`), so that the sweep skips
    them; a dry run only says so. Finished phases of a copy that a folder in use lacks are named."""
    try:
        for src, dest, phases in keep.not_put_back():
            _echo(
                f"sweep: {src} lacks {len(phases)} finished phase(s) of its mirror {dest} ({phases[0]}"
                f"{', ...' if len(phases) > 1 else ''}); the folder is in use, so they are not put back and "
                "train again (copy them from the mirror by hand to keep them)"
            )
        if dry_run:
            for src, dest, files in keep.restorable():
                _echo(
                    f"sweep: {src} is new (no file in it); the sweep (without --dry-run) first puts back the "
                    f"{len(files)} small files of the finished phases in {dest} (--mirror) and skips those "
                    "phases; this plan counts them as not done"
                )
            return
        restored = keep.restore()
    except OSError as exc:
        raise SarError(f"--mirror: could not compare or put back the finished phases ({exc})") from exc
    for src, dest, count in restored:
        _echo(
            f"sweep: {src} was new (no file in it): put back {count} small files of finished phases "
            f"from {dest}"
        )


@app.command()
def report(
    results: Annotated[Path, typer.Argument(help="results folder: the --out of `sar run`, or one below it")],
    out: Annotated[Path, typer.Option("-o", "--out", help="folder for index.html and its figures")] = Path(
        "report"
    ),
) -> None:
    """Write a static HTML report (index.html, opens from disk) of every experiment under RESULTS: tables,
    figures (PNG and SVG), rliable statistics, each run's config, the commands, and what is missing."""
    from sar.report.page import build_report

    page = build_report(results, out, command=_command())
    _echo(f"saved {page}")


@app.command()
def claims(
    results: Annotated[Path, typer.Argument(help="results folder: the --out of `sar run`, or docs/results")],
    into: Annotated[
        Path | None,
        typer.Option(
            help="write the table into this Markdown file, between its lines <!-- sar claims: begin --> "
            "and <!-- sar claims: end -->, instead of printing it"
        ),
    ] = None,
    check: Annotated[
        bool, typer.Option(help="with --into: write nothing; exit 1 if the file's table is not today's")
    ] = False,
) -> None:
    """Print the paper's headline claims, then the ablation claims, against what RESULTS measured, as
    Markdown tables: each with the paper's numbers, ours with 95% intervals, seeds and budget, and a verdict
    by the rule printed under it (docs/results.md); then each method under two learners at equal budgets
    (presets such as quick and fast), where RESULTS has both."""
    from sar.files import write_text_atomically
    from sar.report.claims import document, into_document
    from sar.report.collect import find_experiments

    if check and into is None:
        raise SarError("--check goes with --into FILE: the document whose table to check")
    if into is not None and not into.is_file():
        raise SarError(f"--into {into}: no such file; give the Markdown file that holds the claims block")
    experiments = find_experiments(results)
    table = document(experiments)
    if into is None:
        _echo(table)
        return
    text = into.read_text(encoding="utf-8")
    updated = into_document(text, table, str(into))
    changed = updated != text
    if check:
        if changed:
            typer.echo(
                f"{into}: its claims table is not what {results} gives now; run `sar claims {results} "
                f"--into {into}`",
                err=True,
            )
            raise SystemExit(1)
        _echo(f"{into}: its claims table is what {results} gives now")
        return
    if changed:
        write_text_atomically(into, updated)
    _echo(f"{into}: claims table {'updated' if changed else 'already current'}")


@app.command("fix-distances")
def fix_distances(
    results: Annotated[Path, typer.Argument(help="results folder (the --out of `sar run`, or docs/results)")],
    check: Annotated[
        bool, typer.Option(help="write nothing; list what needs fixing and exit 1 if anything does")
    ] = False,
) -> None:
    """Fix walking distances measured before 2026-12-24, once: they counted walking forward as negative
    (MyoSuite's velocity is minus the world's, sar.distances). Negates them exactly in eval JSONs, walking
    runs' evals.csv rows and the experiments' summary tables, and labels what it fixed; a second run
    changes nothing. Exits 1 when something could not be checked (listed on stderr), or with --check when
    something needs fixing."""
    from sar.distances import fix

    found = fix(results, dry_run=check)
    for label, paths in (("eval JSON", found.evals), ("table", found.tables), ("summary", found.summaries)):
        for path in paths:
            _echo(f"{'needs fixing' if check else 'fixed'}: {label} {path}")
    if found.emptied:
        _echo(f"{found.emptied} evals.csv means counted an unstable episode and cannot be undone: emptied")
    for why in found.skipped:
        typer.echo(f"not checked: {why}", err=True)
    if not found.changed and not found.skipped:
        _echo(f"{results}: every walking distance is measured as today; nothing to fix")
    if (check and found.changed) or found.skipped:
        raise SystemExit(1)


def _eval_exported(path: Path, envs: list[str] | None, episodes: int, seed: int) -> None:
    from sar.evaluate import evaluate
    from sar.export import load_policy

    policy = load_policy(path)
    for name in envs or [policy.env_id]:
        env_id = _env_id(name)
        env = policy.make_env(env_id)
        try:
            result = evaluate(policy, env, episodes, seed, progress=sys.stderr.isatty())
        finally:
            env.close()
        out = result.save(path.with_name(f"{path.name}.{env_id}.json"))
        summary = ", ".join(f"{k.removeprefix('eval/')} {v:.4g}" for k, v in result.summary().items())
        _echo(f"{env_id}: {summary}")
        _echo(f"saved {out}")


@app.command()
def export(
    run: Annotated[
        Path, typer.Argument(help="a run directory (from sar train / play / run), or a .safetensors policy")
    ],
    output: Annotated[
        Path, typer.Option("-o", "--output", help="the policy file: .safetensors, or .onnx (the onnx extra)")
    ],
    checkpoint: Annotated[bool, typer.Option(help="the latest checkpoint instead of final/")] = False,
) -> None:
    """Write a run's deterministic policy as one pickle-free file to share: actor weights, normaliser,
    synergy basis and phi, env id (safetensors; `sar eval`, `sar video` and sar.load_policy read it), or
    an ONNX graph of the same policy for use outside Python (observation -> action, and SAR's decoding)."""
    from sar.export import export_run

    path = export_run(run, output, which="checkpoint" if checkpoint else "final")
    how = (
        f"onnxruntime.InferenceSession({str(path)!r})"
        if path.suffix == ".onnx"
        else f"sar.load_policy({str(path)!r})"
    )
    _echo(f"saved {path} ({path.stat().st_size / 1e6:.1f} MB): load it with {how}")


@app.command()
def trust(
    runs: Annotated[list[Path], typer.Argument(help="run directories you have checked (sar train / run)")],
) -> None:
    """Record that runs are yours, so that loading them does not warn about their pickles (a run made here
    is recorded when it starts; this adopts runs made before sar kept origins, or ones you checked)."""
    from sar.origin import stamp

    for run in runs:
        if not (run / "config.yaml").is_file():
            raise SarError(f"{run}: not a run directory (no config.yaml); give the folder sar train wrote")
    for run in runs:
        _echo(f"trusted {run}: {stamp(run)} written")


@app.command()
def video(
    run_dir: Annotated[
        Path, typer.Argument(help="a run directory (the --out of `sar train`) or a `sar export` file")
    ],
    out: Annotated[Path, typer.Option("-o", "--out", help="video file, .mp4 (H.264) or .webm (VP9)")],
    task: Annotated[str | None, typer.Option(help="env id or task name (default: the run's own)")] = None,
    episodes: Annotated[int, typer.Option(min=1)] = 3,
    seed: Annotated[int, typer.Option(help="seed of the first episode (then +1 each)")] = 0,
    checkpoint: Annotated[
        bool, typer.Option(help="the latest checkpoint instead of the final policy")
    ] = False,
    width: Annotated[int, typer.Option(min=16, help="pixels; multiples of 16 encode as given")] = 512,
    height: Annotated[int, typer.Option(min=16)] = 384,
) -> None:
    """Render a run's deterministic policy offscreen (MUJOCO_GL=egl on a GPU, osmesa otherwise)."""
    from sar.video import choose_gl

    backend = choose_gl()  # before MuJoCo is imported
    from sar.video import record_video

    env_id = _env_id(task) if task else None
    done = record_video(
        run_dir, out, env_id, episodes=episodes, seed=seed, which="checkpoint" if checkpoint else "final",
        width=width, height=height, progress=sys.stderr.isatty(),
    )  # fmt: skip
    from sar.tasks import Metric, task_for_env

    metric = task_for_env(done["env_id"]).metric
    if metric in (Metric.SUCCESS, Metric.SUCCESS_FINAL):
        scored = f"{sum(e['solved_final'] for e in done['episodes'])} solved at the end"
    else:
        scored = "returns " + ", ".join(f"{e['return']:.0f} in {e['length']} steps" for e in done["episodes"])
    _echo(
        f"saved {out}: {done['frames']} frames at {done['fps']:.1f} fps, {episodes} episodes "
        f"({scored}), rendered with MUJOCO_GL={backend}"
    )


@app.command()
def gait(
    runs: Annotated[list[Path], typer.Argument(help="run directories of walking policies (Humanoid-v*)")],
    out: Annotated[Path, typer.Option("-o", "--out", help="footfall figure (.png, .pdf or .svg)")],
    episodes: Annotated[int, typer.Option(min=1, help="deterministic episodes per run")] = 5,
    seed: Annotated[int, typer.Option(help="seed of the first episode (the same set for every run)")] = 0,
    json_out: Annotated[Path | None, typer.Option("--json", help="also write each episode's numbers")] = None,
    checkpoint: Annotated[
        bool, typer.Option(help="each run's latest checkpoint instead of its final policy")
    ] = False,
) -> None:
    """Cadence, step length, alternation, stance and posture of each run's final policy, and a footfall
    diagram per run (the paper's "more natural gait" of SAR-RL on the Humanoid, as numbers)."""
    import json

    from sar.gait import analyse_gait, gait_table, plot_gait
    from sar.report.figures import LABELS
    from sar.runs import Run

    if out.suffix not in (".png", ".pdf", ".svg"):
        raise SarError(f"{out}: name the figure .png, .pdf or .svg")
    results, dt = {}, 0.0
    for path in runs:
        run = Run.open(path)
        where = "/".join(path.resolve().parts[-2:])
        label = f"{LABELS.get(run.config.method.value, run.config.method.value)} ({where})"
        if label in results:
            raise SarError(f"{path}: given twice (or two runs named {where}); give each run once")
        policy = run.policy("checkpoint" if checkpoint else "final")
        env = run.make_env()
        try:
            dt = float(env.unwrapped.dt)
            results[label] = analyse_gait(policy, env, episodes, seed)
        finally:
            env.close()
    plot_gait(results, out, dt=dt)
    table = gait_table(results)
    header = ("run", "fell", "steps/min", "step m", "CV", "m/s", "alt", "tilt")
    _echo("{:<34} {:>5} {:>9} {:>7} {:>5} {:>5} {:>5} {:>5}".format(*header))
    for row in table:
        _echo(
            f"{row['run']:<34} {row['fell']:>2}/{row['episodes']:<2} {row['cadence_spm']:>9.0f} "
            f"{row['step_length_m']:>7.2f} {row['step_length_cv']:>5.2f} {row['speed_mps']:>5.2f} "
            f"{row['alternation']:>5.2f} {row['tilt_deg']:>5.0f}"
        )
    if json_out is not None:
        detail = {label: [e.summary() for e in eps] for label, eps in results.items()}
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps({"command": _command(), "mean": table, "episodes": detail}, indent=1))
    _echo(f"saved {out}" + (f" and {json_out}" if json_out else ""))


@app.command()
def poses(
    basis: Annotated[Path, typer.Argument(help="a synergy basis (.npz)")],
    task: Annotated[str, typer.Option(help="env id or task name the basis drives")],
    out: Annotated[Path, typer.Option("-o", "--out", help="image file (.png)")],
    synergies: Annotated[int, typer.Option(min=1, help="how many synergies, from the first")] = 5,
    hold_steps: Annotated[int, typer.Option(min=1, help="env steps each value is held")] = 30,
) -> None:
    """What each synergy does: the body held at decode(z), one synergy swept over [-1, 1]."""
    from sar.video import choose_gl

    backend = choose_gl()
    from sar.video import synergy_poses

    path = synergy_poses(basis, _env_id(task), out, synergies=synergies, hold_steps=hold_steps)
    _echo(f"saved {path} (rendered with MUJOCO_GL={backend})")


@app.command()
def objects(
    picture: Annotated[
        Path | None, typer.Option("--picture", help="also render the 8 objects in the hand into this .png")
    ] = None,
) -> None:
    """The RealWorldObjs substitute set: each object's env id, size and source (meshes from pybullet)."""
    from sar.realobjs import REAL_OBJECTS, SET_ENV_ID
    from sar.realobjs.meshes import mesh_path

    if picture is not None and picture.suffix != ".png":
        raise SarError(f"{picture}: name the picture .png")
    _echo(f"{SET_ENV_ID}: one of these per episode (paper: 8 ContactDB objects; docs/realobjs.md)")
    _echo(f"{'object':<11}{'env id':<30}{'extent':>8}  mesh")
    for obj in REAL_OBJECTS:
        _echo(f"{obj.name:<11}{obj.env_id:<30}{obj.extent * 100:>6.1f}cm  {mesh_path(obj)}")
    if picture is not None:
        from sar.video import choose_gl

        backend = choose_gl()
        from sar.video import object_gallery

        _echo(f"saved {object_gallery(picture)} (rendered with MUJOCO_GL={backend})")


def _check_sar_env(recipe: Any, phase: Any) -> None:
    """Before any training: the recipe's SAR size must fit the train env's muscles (the basis comes later)."""
    from sar.envs import make_env

    env = make_env(phase.config.env_id)
    try:
        muscles = env.action_space.shape[0]
    finally:
        env.close()
    if recipe.n_synergies > muscles:
        raise SarError(f"{recipe.name}: {recipe.n_synergies} synergies for {muscles} muscles")


def _command() -> str:
    import shlex

    return shlex.join(["sar", *sys.argv[1:]])


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


_SAR_SOURCE = os.path.realpath(os.path.dirname(__file__))


def _raised_by_sar(exc: BaseException) -> bool:
    """True when ``exc`` was raised by a ``raise`` statement in sar's own source: its innermost frame is in
    the ``sar`` package and points at a ``raise``. An exception from a library (numpy, torch, ...), from a
    builtin that sar code called (``int("x")``, a call with the wrong arguments), or from a message that
    failed to format is not: it is a bug to report, whatever its type."""
    import linecache
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return False
    last = frames[-1]
    path = os.path.realpath(last.filename)
    if os.path.commonpath([path, _SAR_SOURCE]) != _SAR_SOURCE:
        return False
    source = linecache.getline(last.filename, last.lineno or 0)
    if not source.strip():
        return True  # no source to read (a build without .py files): the frame alone decides
    colno = getattr(last, "colno", None)  # where the raising instruction starts (Python >= 3.11)
    start = source.encode()[colno:] if colno is not None else source.encode().lstrip()
    return start.startswith(b"raise")


def user_error(exc: BaseException) -> str | None:
    """The one line ``sar`` prints for a user error, or None for a bug (which keeps its traceback).

    A user error is a :class:`sar.errors.SarError` (raised anywhere, also through a library's callback);
    an ``OSError`` on a path (``exc.filename`` set: a missing file, a folder without write permission), told
    as the path and the OS's reason; or a ``ValueError`` / ``TypeError`` raised by sar's own code
    (:func:`_raised_by_sar`), for the modules that have not moved to SarError yet. Anything else, and any
    of these raised inside a third-party library, is a bug.
    """
    if isinstance(exc, SarError):
        return _one_line(exc)
    if isinstance(exc, OSError) and exc.filename is not None:
        paths = f"{exc.filename} -> {exc.filename2}" if exc.filename2 is not None else f"{exc.filename}"
        return f"{paths}: {exc.strerror or _one_line(exc)}"
    if isinstance(exc, ValueError | TypeError) and _raised_by_sar(exc):
        return _one_line(exc)
    if isinstance(exc, ModuleNotFoundError) and (exc.name or "").split(".")[0] in EXTRAS:
        extra = EXTRAS[(exc.name or "").split(".")[0]]
        return (
            f"this needs the '{extra}' extra ({exc.name} is not installed): "
            f"pip install -e '.[{extra}]' in your clone of sar"
        )
    return None


EXTRAS = {
    "torch": "rl",
    "stable_baselines3": "rl",
    "sb3_contrib": "rl",
    "tensorboard": "rl",
    "matplotlib": "report",
    "rliable": "report",
    "jinja2": "report",
    "imageio": "report",
    "ray": "ray",
    "gymnasium_robotics": "robots",
    "pybullet_data": "realobjs",
    "trimesh": "realobjs",
    "fast_simplification": "realobjs",
}
"""The optional packages and the extra of pyproject.toml that installs each: a command that needs one on
a core install says which extra to install, in one line (the core is numpy, scikit-learn, gymnasium,
mujoco, MyoSuite, typer, tqdm and pyyaml)."""


def _from_ctrl_c(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among the causes and contexts of ``exc``."""
    seen: set[int] = set()
    chain: list[BaseException | None] = [exc]
    while chain:
        link = chain.pop()
        if link is None or id(link) in seen:
            continue
        if isinstance(link, KeyboardInterrupt):
            return True
        seen.add(id(link))
        chain += [link.__cause__, link.__context__]
    return False


def main() -> None:
    """Console entry point: a user error becomes one line on stderr and exit code 2 (:func:`user_error`
    says which are: a SarError, an OSError on a path, or a ValueError / TypeError that sar's own code
    raised); any other exception, including a ValueError from inside numpy or torch, keeps its traceback,
    being a bug to report. Ctrl-C and a stopped run exit 130, a sweep stopped by its ``--until`` 124; a bad
    option or argument exits 2 (click)."""
    from sar.deadline import DeadlineReached
    from sar.errors import RunInterrupted

    try:
        app()
    except DeadlineReached as exc:  # as timeout(1): the time ran out, the work did not
        typer.echo(f"sar: stopped: {exc}", err=True)
        raise SystemExit(124) from None
    except RunInterrupted as exc:
        typer.echo(f"sar: interrupted: {exc}", err=True)
        raise SystemExit(130) from None
    except KeyboardInterrupt:
        typer.echo("sar: interrupted", err=True)
        raise SystemExit(130) from None
    except SystemExit as exc:  # typer (0.29 measured) turns Ctrl-C into a silent exit 130
        if exc.code == 130 and _from_ctrl_c(exc):
            typer.echo("sar: interrupted", err=True)
        raise
    except Exception as exc:
        line = user_error(exc)
        if line is None:
            raise
        typer.echo(f"sar: error: {line}", err=True)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
