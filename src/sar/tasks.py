"""The task registry: short names, env ids, families and the metric each is judged by.

Paper, Sec. "Task specifications" and "Testing phases"; ids as registered by myosuite 3.x. Families decide
what is recorded (muscle activations vs actions) and how an episode is scored.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from sar.errors import SarError
from sar.realobjs.catalog import REAL_OBJECTS
from sar.robots import dense


class Family(StrEnum):
    """Body family of a task."""

    HAND = "hand"
    LEGS = "legs"
    ROBOT = "robot"


class Metric(StrEnum):
    """What an episode is scored by."""

    SUCCESS = "success"
    """``info['solved']`` at any step (the reference's rule; the final step is reported beside it)."""
    SUCCESS_FINAL = "success-final"
    """``info['solved']`` at the final step: gymnasium-robotics' convention for ``is_success`` (an object
    tumbling through the goal orientation on its way off the hand is not a success)."""
    DISTANCE = "distance"
    """Metres the centre of mass moved along the walking direction over the episode."""
    RETURN = "return"
    """Undiscounted episode return."""

    @property
    def is_success(self) -> bool:
        return self in (Metric.SUCCESS, Metric.SUCCESS_FINAL)

    @property
    def column(self) -> str:
        """The results-table column (and ``eval/<column>`` key) of this metric."""
        return {Metric.SUCCESS: "success_any", Metric.SUCCESS_FINAL: "success_final",
                Metric.DISTANCE: "distance_m", Metric.RETURN: "return"}[self]  # fmt: skip


@dataclass(frozen=True)
class TaskSpec:
    """One task: its env id, family and headline metric."""

    name: str
    env_id: str
    family: Family
    metric: Metric
    description: str


def _spec(name: str, env_id: str, family: Family, metric: Metric, description: str) -> tuple[str, TaskSpec]:
    return name, TaskSpec(name, env_id, family, metric, description)


_SHADOW = (
    ("shadow-egg", "HandManipulateEggRotate-v1", "Shadow Hand play: egg"),
    ("shadow-capsule", "sarShadowCapsuleRotate-v0", "Shadow Hand: capsule (sar.robots)"),
    ("shadow-cylinder", "sarShadowCylinderRotate-v0", "Shadow Hand: cylinder (sar.robots)"),
    ("shadow-reorient8", "sarShadowReorient8-v0", "Shadow Hand play: 2 x 4 objects (sar.robots)"),
    ("shadow-reorient100", "sarShadowReorient100-v0", "Shadow Hand train: 25 x 4 objects (sar.robots)"),
)
"""The Shadow Hand tasks: each with gymnasium-robotics' sparse reward and a ``-dense`` twin (what the robot
recipes train on, :func:`sar.robots.dense`); both scored by ``is_success`` at the final step."""

TASKS: dict[str, TaskSpec] = dict(
    [
        _spec("reorient8", "myoHandReorient8-v0", Family.HAND, Metric.SUCCESS, "play: 2 x 4 geometries"),
        _spec(
            "reorient100", "myoHandReorient100-v0", Family.HAND, Metric.SUCCESS, "train: 25 x 4 geometries"
        ),
        _spec("reorient-id", "myoHandReorientID-v0", Family.HAND, Metric.SUCCESS, "zero-shot, in domain"),
        _spec(
            "reorient-ood", "myoHandReorientOOD-v0", Family.HAND, Metric.SUCCESS, "zero-shot, out of domain"
        ),
        _spec(
            "reorient-real",
            "sarHandReorientRealObjs-v0",
            Family.HAND,
            Metric.SUCCESS,
            "zero-shot / few-shot, 8 real objects (sar.realobjs)",
        ),
        _spec("walk", "myoLegWalk-v0", Family.LEGS, Metric.DISTANCE, "play and train: flat ground"),
        _spec(
            "walk-rough", "myoLegRoughTerrainWalk-v0", Family.LEGS, Metric.DISTANCE, "zero-shot / transfer"
        ),
        _spec("walk-hilly", "myoLegHillyTerrainWalk-v0", Family.LEGS, Metric.DISTANCE, "transfer"),
        _spec("walk-stairs", "myoLegStairTerrainWalk-v0", Family.LEGS, Metric.DISTANCE, "transfer"),
        _spec(
            "walk-diagonal",
            "sarLegWalkDiagonal-v0",
            Family.LEGS,
            Metric.DISTANCE,
            "transfer: target velocity at 45 degrees (sar.legs)",
        ),
        *(
            spec
            for name, env_id, description in _SHADOW
            for spec in (
                _spec(name, env_id, Family.ROBOT, Metric.SUCCESS_FINAL, f"{description}, sparse reward"),
                _spec(f"{name}-dense", dense(env_id), Family.ROBOT, Metric.SUCCESS_FINAL, description),
            )
        ),
        _spec("humanoid", "Humanoid-v5", Family.ROBOT, Metric.RETURN, "play and train (the paper's v2)"),
    ]
)
_BY_ENV_ID = {spec.env_id: spec for spec in TASKS.values()}
_BY_ENV_ID.update(  # one id per real object: found by env id, not listed among the paper's tasks
    {
        o.env_id: TaskSpec(f"reorient-{o.name}", o.env_id, Family.HAND, Metric.SUCCESS, f"real {o.name}")
        for o in REAL_OBJECTS
    }
)


def get_task(name: str) -> TaskSpec:
    """The spec of a registered task name or env id.

    Raises:
        ValueError: unknown name, with the list of valid ones.
    """
    spec = TASKS.get(name) or _BY_ENV_ID.get(name)
    if spec is None:
        raise SarError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
    return spec


def task_for_env(env_id: str) -> TaskSpec:
    """The spec of ``env_id``; an env the registry does not know is a robot task scored by return."""
    return _BY_ENV_ID.get(env_id) or TaskSpec(env_id, env_id, Family.ROBOT, Metric.RETURN, "unregistered env")
