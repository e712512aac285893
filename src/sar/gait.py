"""Gait of a walking policy from its foot contacts: cadence, step length, stance and swing, posture.

Paper, Sec. "SAR efficiently yields robust humanoid locomotion": SAR-RL "yields a significantly more
natural gait compared to baseline approaches (e.g., consistent cadence and step length; presence of stance
and swing phases; arm swinging and upright posture)". The paper shows this in videos; here each of those
words is a number measured from deterministic rollouts:

- a *step* is a touchdown (a foot's contact with the floor beginning); cadence is steps per minute;
- step length is the forward distance the centre of mass travels between successive touchdowns (robust to
  feet that slide or shuffle), and its coefficient of variation says how consistent it is;
- alternation is the fraction of successive touchdowns made by the other foot (1 for walking or running,
  near 0 for hopping or dragging one foot);
- stance is the fraction of time a foot is on the floor, flight the fraction with neither foot on it;
- tilt is the torso's angle from vertical; arm swing the peak-to-peak range of the shoulders' flexion joints.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sar.errors import SarError
from sar.policies import Policy
from sar.rollout import run_episode


@dataclass(frozen=True)
class GaitModel:
    """Names in a MuJoCo model that gait analysis reads."""

    feet: tuple[str, str]  # geoms (left, right) whose floor contact makes a stance
    floor: str  # the floor geom
    trunk: str  # body whose z axis should point up
    arms: tuple[str, ...] = ()  # shoulder flexion joints (arm swing)
    forward: int = 0  # world axis of forward progress (gymnasium's Humanoid rewards +x velocity)


GAIT_MODELS = {
    "Humanoid": GaitModel(
        feet=("left_foot", "right_foot"),
        floor="floor",
        trunk="torso",
        arms=("left_shoulder1", "right_shoulder1"),
    ),
}


def gait_model(env_id: str) -> GaitModel:
    """The gait names for ``env_id`` (gymnasium's Humanoid-v*)."""
    family = env_id.split("-")[0]
    if family not in GAIT_MODELS:
        known = ", ".join(f"{name}-v*" for name in GAIT_MODELS)
        raise SarError(f"gait analysis knows {known}; {env_id} is not one of them")
    return GAIT_MODELS[family]


MIN_OFF_S = 0.045
"""A foot must be off the floor this long (3 Humanoid steps) before its next contact counts as a step:
shorter lifts are bounces or scuffs, and count as stance."""

SETTLE_S = 1.0
"""Arm swing is measured after this much time on the floor (the arms settle from the start pose)."""


@dataclass(frozen=True)
class GaitEpisode:
    """One episode's gait summary, and its contact pattern for a footfall diagram.

    Everything but ``length``, ``fell``, ``unstable`` and ``contacts`` is measured from the first floor
    contact on (the body starts in the air and drops for about 10 steps).
    """

    length: int
    fell: bool  # the env terminated it (the humanoid's torso left its healthy height), not a time limit
    unstable: bool  # stopped at a MuJoCo instability (sar.rollout)
    steps: int
    cadence_spm: float
    step_length_m: float
    step_length_cv: float
    speed_mps: float
    alternation: float
    stance: tuple[float, float]  # left, right
    flight: float
    tilt_deg: float
    arm_swing_rad: tuple[float, ...]
    contacts: tuple[tuple[bool, ...], tuple[bool, ...]]  # per step, left and right

    def summary(self) -> dict[str, Any]:
        data = asdict(self)
        data.pop("contacts")
        return data


def debounce(on: np.ndarray, min_off: int) -> np.ndarray:
    """``on`` (T,) with every off-run shorter than ``min_off`` steps between two contacts filled in."""
    on = on.copy()
    hits = np.flatnonzero(on)
    for a, b in itertools.pairwise(hits):
        if 1 < b - a <= min_off:
            on[a:b] = True
    return on


def touchdowns(contacts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and feet of the touchdowns in ``contacts`` (T, 2): a foot on the floor at t, off at t - 1.

    Two feet landing in one step are one touchdown, with foot -1 (both): neither foot alternated.
    """
    touch = contacts[1:] & ~contacts[:-1]
    times = np.flatnonzero(touch.any(axis=1))
    feet = np.where(touch[times].all(axis=1), -1, np.argmax(touch[times], axis=1))
    return times + 1, feet


def _summarise(
    contacts: np.ndarray,
    progress: np.ndarray,
    tilt: np.ndarray,
    arms: np.ndarray,
    dt: float,
    *,
    fell: bool,
    unstable: bool = False,
) -> GaitEpisode:
    """``contacts`` (T, 2) bools after each step, ``progress`` (T,) forward CoM position after each step,
    ``tilt`` (T,) torso angle from vertical in radians, ``arms`` (T, J) shoulder angles."""
    length = len(progress)
    raw = contacts
    min_off = max(1, round(MIN_OFF_S / dt))
    contacts = np.stack([debounce(contacts[:, k], min_off) for k in range(2)], axis=1)
    landed = np.flatnonzero(contacts.any(axis=1))
    first = int(landed[0]) if len(landed) else length
    window = slice(first, length)
    times, feet = touchdowns(contacts[window])
    times = times + first
    nan = float("nan")
    gaps = np.diff(progress[times])
    step = float(np.mean(gaps)) if len(gaps) else nan
    measured = contacts[window]
    span = (length - 1 - first) * dt
    settled = arms[min(length, first + round(SETTLE_S / dt)) :]
    changes = [a != b and a >= 0 and b >= 0 for a, b in itertools.pairwise(feet)]

    def share(on: np.ndarray) -> float:
        return float(on.mean()) if len(on) else nan

    return GaitEpisode(
        length=length,
        fell=fell,
        unstable=unstable,
        steps=len(times),
        cadence_spm=60.0 * (len(times) - 1) / ((times[-1] - times[0]) * dt) if len(times) > 1 else nan,
        step_length_m=step,
        step_length_cv=float(np.std(gaps) / abs(step)) if len(gaps) > 1 and step else nan,
        speed_mps=float((progress[-1] - progress[first]) / span) if span > 0 else nan,
        alternation=float(np.mean(changes)) if changes else nan,
        stance=(share(measured[:, 0]), share(measured[:, 1])),
        flight=share(~measured.any(axis=1)),
        tilt_deg=float(np.degrees(np.mean(tilt[window]))) if len(measured) else nan,
        arm_swing_rad=tuple(
            float(np.subtract(*np.percentile(settled[:, j], [95, 5]))) if len(settled) > 1 else nan
            for j in range(arms.shape[1])
        ),
        contacts=(tuple(raw[:, 0].tolist()), tuple(raw[:, 1].tolist())),
    )


def _ids(model: Any, spec: GaitModel) -> dict[str, Any]:
    import mujoco

    def lookup(kind: Any, name: str, what: str) -> int:
        index = mujoco.mj_name2id(model, kind, name)
        if index < 0:
            raise SarError(f"the model has no {what} named {name!r} (gait names: {spec})")
        return int(index)

    geom, body, joint = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
    return {
        "feet": [lookup(geom, name, "geom") for name in spec.feet],
        "floor": lookup(geom, spec.floor, "geom"),
        "trunk": lookup(body, spec.trunk, "body"),
        "arms": [int(model.jnt_qposadr[lookup(joint, name, "joint")]) for name in spec.arms],
    }


def _on_floor(data: Any, foot: int, floor: int) -> bool:
    for k in range(data.ncon):
        pair = (int(data.contact[k].geom1), int(data.contact[k].geom2))
        if pair in ((foot, floor), (floor, foot)):
            return True
    return False


def analyse_gait(
    act: Policy, env: gym.Env, episodes: int, seed: int = 0, spec: GaitModel | None = None
) -> list[GaitEpisode]:
    """Roll out ``act`` on ``env`` (wrapped as the policy expects) for ``episodes`` and measure each gait."""
    if episodes < 1:
        raise SarError(f"episodes must be at least 1; got {episodes}")
    base = env.unwrapped
    spec = spec or gait_model(base.spec.id if base.spec else type(base).__name__)
    ids = _ids(base.model, spec)
    out = []
    for episode in range(episodes):
        rows: dict[str, list[Any]] = {"contacts": [], "progress": [], "tilt": [], "arms": []}

        def on_step(_action: np.ndarray, _info: dict, rows: dict = rows) -> bool:
            data = base.data
            rows["contacts"].append([_on_floor(data, foot, ids["floor"]) for foot in ids["feet"]])
            rows["progress"].append(float(data.subtree_com[0][spec.forward]))
            rows["tilt"].append(math.acos(max(-1.0, min(1.0, float(data.xmat[ids["trunk"]][8])))))
            rows["arms"].append([float(data.qpos[a]) for a in ids["arms"]])
            return True

        outcome = run_episode(env, act, seed=seed if episode == 0 else None, on_step=on_step)
        if outcome.length < 2:
            why = "a MuJoCo instability" if outcome.unstable else "the env ended it"
            raise SarError(f"episode {episode} lasted {outcome.length} steps ({why}): no gait to measure")
        n = outcome.length
        out.append(
            _summarise(
                np.asarray(rows["contacts"][:n], bool),
                np.asarray(rows["progress"][:n], float),
                np.asarray(rows["tilt"][:n], float),
                np.asarray(rows["arms"][:n], float).reshape(n, len(ids["arms"])),
                float(base.dt),
                fell=outcome.terminated and not outcome.unstable,
                unstable=outcome.unstable,
            )
        )
    return out


def _mean(values: Sequence[float]) -> float:
    """Mean of the defined values (nan, without a warning, when none is)."""
    kept = [v for v in values if not math.isnan(v)]
    return float(np.mean(kept)) if kept else float("nan")


SCALARS = (
    "length", "steps", "cadence_spm", "step_length_m", "step_length_cv", "speed_mps", "alternation",
    "flight", "tilt_deg",
)  # fmt: skip


def gait_table(results: dict[str, list[GaitEpisode]]) -> list[dict[str, Any]]:
    """Each label's gait: the mean over its episodes that neither fell nor went unstable (``averaged``
    says how many), or over all of them when every one did (a gait cut short is still a gait)."""
    rows = []
    for label, every in results.items():
        whole = [e for e in every if not (e.fell or e.unstable)]
        eps = whole or every
        row: dict[str, Any] = {
            "run": label,
            "episodes": len(every),
            "fell": sum(e.fell for e in every),
            "unstable": sum(e.unstable for e in every),
            "averaged": len(eps),
        }
        row.update({key: _mean([float(getattr(e, key)) for e in eps]) for key in SCALARS})
        row["stance"] = _mean([float(np.mean(e.stance)) for e in eps])
        row["arm_swing_rad"] = _mean([float(np.mean(e.arm_swing_rad)) for e in eps if e.arm_swing_rad])
        rows.append(row)
    return rows


def plot_gait(
    results: dict[str, list[GaitEpisode]], out: str | Path, *, dt: float, seconds: float = 4.0
) -> Path:
    """Footfall diagrams (each label's first episode that did not fall, else its first; its first
    ``seconds``) beside the label's gait numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    if out.suffix not in (".png", ".pdf", ".svg"):
        raise SarError(f"{out}: name the figure .png, .pdf or .svg")
    labels: Sequence[str] = list(results)
    fig, axes = plt.subplots(len(labels), 1, figsize=(9, 1.6 * len(labels) + 0.6), squeeze=False)
    for ax, label, row in zip(axes[:, 0], labels, gait_table(results), strict=True):
        every = results[label]
        shown_at = next((k for k, e in enumerate(every) if not (e.fell or e.unstable)), 0)
        first = every[shown_at]
        shown = min(first.length, int(seconds / dt))
        for lane, (name, contact) in enumerate(zip(("left", "right"), first.contacts, strict=True)):
            on = np.asarray(contact[:shown], bool)
            edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
            spans = [(a * dt, (b - a) * dt) for a, b in zip(edges[::2], edges[1::2], strict=True)]
            ax.broken_barh(spans, (lane - 0.35, 0.7), color="0.2" if name == "left" else "tab:orange")
        ax.set_yticks([0, 1], ["left", "right"])
        ax.set_xlim(0, shown * dt)
        ax.set_title(
            f"{label}, episode {shown_at + 1} shown; mean of {row['averaged']}: {row['cadence_spm']:.0f} "
            f"steps/min, step {row['step_length_m']:.2f} m (CV {row['step_length_cv']:.2f}), "
            f"{row['speed_mps']:.2f} m/s, alternation {row['alternation']:.2f}, "
            f"tilt {row['tilt_deg']:.0f} deg, fell {row['fell']}/{row['episodes']}",
            fontsize=8,
            loc="left",
        )
    axes[-1, 0].set_xlabel("time (s); bars: foot on the floor")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
