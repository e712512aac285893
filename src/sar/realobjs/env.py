"""MyoHand reorientation of real objects, built on MyoSuite's Reorient env family.

:class:`RealObjectsReorientEnv` subclasses MyoSuite's ``ReorientSAREnvV0`` (the class behind
myoHandReorient100-v0) and changes only the model and the per-episode geometry, so observations (200),
actions (39), reward, ``solved`` and the 50-step episodes are the Reorient family's. The model is MyoSuite's
``hand_sar`` recipe plus, for each object, a child body of the free ``Object`` body holding the convex hull
(collides, carries the mass) and the visual mesh, and a visual copy under the ``target`` body; the
primitive ``obj`` / ``target`` geoms are kept but neither collide nor show. At each reset one object is
switched on (contacts, colour, mass 1.2 kg as every Reorient object) and the others off (no contacts,
invisible, massless), the orientation markers move to the object's long axis, the target orientation is
drawn by MyoSuite's own sampler, and the object starts raised where it would otherwise start deeper inside
the hand than MyoSuite's own objects do. MyoSuite's reset then recomputes the derived model constants
(``refresh_geom_derived_fields``) as for its own objects.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import mujoco
import numpy as np
from myosuite.core.model_builder import ModelBuilder, get_recipe, model_recipe
from myosuite.envs.myo.tasks.basic.arm.reorient_sar import ReorientSAREnvV0
from myosuite.envs.myo.tasks.basic.arm.reorient_sar_geometries import sample_geometry_100
from myosuite.physics.quat_math import euler2quat

from sar.realobjs.catalog import MASS, REAL_OBJECTS, get_object
from sar.realobjs.meshes import load_meshes

_HOLDER_MASS = 1e-3
"""kg left on the ``Object`` body itself (its hidden primitive); the active object's body carries MASS."""
_TARGET_ALPHA = 0.35
_START_DEPTH = 0.012
"""m: the deepest a myoHandReorient100-v0 object starts inside the hand (1.2 cm, 40 seeds measured); a real
object that would start deeper is raised to this depth."""


def recipe_name(objects: Sequence[str]) -> str:
    """The MyoSuite model recipe of the hand with ``objects`` (registered on first use)."""
    name = "sar_hand_realobjs:" + ",".join(objects)
    try:
        get_recipe(name)
    except KeyError:
        base = get_recipe("hand_sar")

        def _recipe(builder: ModelBuilder) -> ModelBuilder:
            return base(builder).apply_transform(partial(_add_objects, tuple(objects)))

        model_recipe(name)(_recipe)
    return name


def _add_objects(objects: tuple[str, ...], spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Spec edit: each object's hull and visual mesh under ``Object``, its visual copy under ``target``."""
    holder, target = spec.body("Object"), spec.body("target")
    primitive = spec.geom("obj")
    for name in ("obj", "target"):  # kept (MyoSuite's reset refreshes them) but never touched or seen
        geom = spec.geom(name)
        geom.contype = geom.conaffinity = 0
        geom.rgba = [0.0, 0.0, 0.0, 0.0]
    for name in objects:
        meshes = load_meshes(name)
        rgba = list(meshes.obj.rgba)
        for suffix, vertices, faces in (
            ("hull", meshes.hull_vertices, meshes.hull_faces),
            ("visual", meshes.visual_vertices, meshes.visual_faces),
        ):
            spec.add_mesh(name=f"real_{name}_{suffix}", uservert=vertices.ravel(), userface=faces.ravel())
        body = holder.add_body(name=f"real_{name}")
        body.add_geom(
            name=f"real_{name}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=f"real_{name}_hull",
            contype=1,
            conaffinity=1,
            condim=3,  # as myoHandReorient100-v0 sets for its objects
            friction=primitive.friction,
            solref=primitive.solref,
            solimp=primitive.solimp,
            margin=primitive.margin,
            group=3,  # collision shape: hidden in the default render groups
            rgba=rgba,
            mass=MASS,
        )
        _add_visual(body, f"real_{name}_visual", f"real_{name}_visual", rgba)
        ghost = target.add_body(name=f"real_{name}_target")
        _add_visual(ghost, f"real_{name}_target", f"real_{name}_visual", [*rgba[:3], _TARGET_ALPHA])
    return spec


def _add_visual(body: mujoco.MjsBody, name: str, mesh: str, rgba: list[float]) -> None:
    """A mesh geom that is only seen: no contacts, no mass."""
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=mesh,
        contype=0,
        conaffinity=0,
        group=1,
        density=0.0,
        rgba=rgba,
    )


@dataclass(frozen=True)
class _ObjectIds:
    name: str
    body: int
    hull: int
    visual: int
    target: int
    inertia: np.ndarray
    """Principal moments (kg m^2) at MASS, as compiled."""
    half_length: float
    lift: float = 0.0
    """Metres the object starts above MyoSuite's start position: no deeper inside the hand than MyoSuite's
    primitives start (:data:`_START_DEPTH`); some real objects would otherwise start 2 cm in."""


class RealObjectsReorientEnv(ReorientSAREnvV0):
    """MyoHand reorientation of real objects (the paper's RealWorldObjs test; see the module docstring).

    Args:
        objects: Object names (:data:`sar.realobjs.catalog.REAL_OBJECTS`); one is drawn per episode with
            the env's ``np_random``, so a seed fixes the sequence. Default: all 8.
        *args, **kwargs: As MyoSuite's Reorient envs (``model_recipe`` becomes the hand with the objects).
    """

    def __init__(self, *args: Any, objects: Sequence[str] | None = None, **kwargs: Any) -> None:
        names = tuple(objects) if objects else tuple(o.name for o in REAL_OBJECTS)
        for name in names:
            get_object(name)
        kwargs["model_recipe"] = recipe_name(names)
        super().__init__(*args, **kwargs)
        self._ezpickle_kwargs = {**self._ezpickle_kwargs, "objects": names}  # rebuilt with the same set
        self.objects = names
        self.object_name: str = names[0]
        model = self.model
        self._ids = []
        for name in names:
            body = model.body(f"real_{name}").id
            self._ids.append(
                _ObjectIds(
                    name=name,
                    body=body,
                    hull=model.geom(f"real_{name}").id,
                    visual=model.geom(f"real_{name}_visual").id,
                    target=model.geom(f"real_{name}_target").id,
                    inertia=model.body_inertia[body] * (MASS / model.body_mass[body]),
                    half_length=max(load_meshes(name).half_length, 0.01),
                )
            )
        self._lift_qpos = self._object_slide("z")
        own = {ids.body for ids in self._ids} | {self.obj_bid}
        model = self.model
        hand = [g for g in range(model.ngeom) if model.geom_contype[g] and model.geom_bodyid[g] not in own]
        data = mujoco.MjData(model)  # scratch: the env's own data is left as MyoSuite set it
        self._ids = [replace(ids, lift=self._start_lift(ids.hull, hand, data)) for ids in self._ids]
        self._switch(0)  # a consistent model before the first reset: only the first object present

    def _object_slide(self, axis: str) -> int:
        """qpos address of the object's slide joint along world ``axis`` (MyoSuite's object has 3 + 3)."""
        model, want = self.model, np.eye(3)["xyz".index(axis)]
        first = int(model.body_jntadr[self.obj_bid])
        for j in range(first, first + int(model.body_jntnum[self.obj_bid])):
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and np.allclose(model.jnt_axis[j], want):
                return int(model.jnt_qposadr[j])
        raise RuntimeError(f"MyoSuite's Object body has no slide joint along {axis}; the model changed")

    def _start_lift(self, hull: int, hand: list[int], data: mujoco.MjData) -> float:
        """Metres (>= 0) to raise hull ``hull`` from the start pose so it starts no deeper in the ``hand``
        geoms than :data:`_START_DEPTH`: raised by the excess depth until none is left (the palm is
        tilted). ``data`` is scratch space."""
        model = self.model
        lift = 0.0
        for _ in range(20):
            data.qpos[:] = self._init_qpos
            data.qpos[self._lift_qpos] += lift
            mujoco.mj_forward(model, data)
            gap = np.linalg.norm(data.geom_xpos[hand] - data.geom_xpos[hull], axis=1)
            near = [
                g
                for g, d in zip(hand, gap, strict=True)
                if d < model.geom_rbound[g] + model.geom_rbound[hull]
            ]
            depth = -min(
                (mujoco.mj_geomDistance(model, data, hull, g, 0.05, None) for g in near), default=0.0
            )
            if depth <= _START_DEPTH:
                break
            lift += depth - _START_DEPTH
        return lift

    def _switch(self, chosen: int) -> None:
        """Object ``chosen`` present (contacts, colour, mass), every other absent."""
        model = self.model
        for i, ids in enumerate(self._ids):
            on = i == chosen
            model.geom_contype[ids.hull] = model.geom_conaffinity[ids.hull] = int(on)
            model.geom_rgba[[ids.hull, ids.visual], 3] = 1.0 if on else 0.0
            model.geom_rgba[ids.target, 3] = _TARGET_ALPHA if on else 0.0
            model.body_mass[ids.body] = MASS if on else 0.0
            model.body_inertia[ids.body] = ids.inertia if on else 0.0
        self._active = self._ids[chosen]
        self.object_name = self._active.name

    def _apply_episode_geometry(self, rng: np.random.Generator) -> None:
        """Switch on one object (drawn with ``rng``), place the markers, draw the target orientation."""
        model = self.model
        self._switch(int(rng.integers(len(self._ids))) if len(self._ids) > 1 else 0)
        active = self._active
        model.body_mass[self.obj_bid] = _HOLDER_MASS
        half = np.array([0.0, 0.0, active.half_length])
        for top, bot in ((self.obj_t_gid, self.obj_b_gid), (self.tar_t_gid, self.tar_b_gid)):
            model.geom_pos[top], model.geom_pos[bot] = half, -half
        self.pen_length = self.tar_length = 2 * active.half_length
        # The Reorient family's target orientation: MyoSuite's sampler, of which only the angles are used.
        desired_euler = sample_geometry_100(rng)[5]
        model.body_quat[self.target_obj_bid] = euler2quat(desired_euler)

    def reset_task(self, np_random: np.random.Generator) -> dict[str, Any]:
        """After MyoSuite has set the start pose: raise the object by its lift (see :meth:`_start_lift`)."""
        if self._active.lift:
            self.data.qpos[self._lift_qpos] += self._active.lift
            mujoco.mj_forward(self.model, self.data)
        return super().reset_task(np_random)
