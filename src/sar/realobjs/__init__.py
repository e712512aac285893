"""RealWorldObjs: MyoHand reorientation of 8 real-object meshes (paper, Sec. "SAR manipulation zero-shot
generalization" and "SAR transfer learning on Real World Objects").

``import sar`` registers the gymnasium ids below and nothing else (no MuJoCo, no meshes): the env module
(:mod:`sar.realobjs.env`) and the meshes load when an env is made.

- ``sarHandReorientRealObjs-v0``: all 8 objects, one drawn at random per episode.
- ``sarHandReorient<Object>-v0``: one object, e.g. ``sarHandReorientMug-v0``.
"""

from __future__ import annotations

from sar.realobjs.catalog import REAL_OBJECTS, SET_ENV_ID, RealObject, get_object

ENTRY_POINT = "sar.realobjs.env:RealObjectsReorientEnv"
_REORIENT_KWARGS = {"model_recipe": "hand_sar", "normalize_act": True, "frame_skip": 5}
"""myoHandReorient100-v0's registration kwargs (max_episode_steps 50)."""


def env_objects() -> dict[str, tuple[str, ...]]:
    """Every registered id and the objects its episodes draw from."""
    ids = {SET_ENV_ID: tuple(o.name for o in REAL_OBJECTS)}
    ids.update({o.env_id: (o.name,) for o in REAL_OBJECTS})
    return ids


def register() -> None:
    """Register the ids with gymnasium (idempotent)."""
    import gymnasium as gym

    for env_id, objects in env_objects().items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=ENTRY_POINT,
                max_episode_steps=50,
                kwargs={**_REORIENT_KWARGS, "objects": objects},
            )


__all__ = ["REAL_OBJECTS", "SET_ENV_ID", "RealObject", "env_objects", "get_object", "register"]
