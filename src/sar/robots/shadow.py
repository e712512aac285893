"""Shadow Hand tasks (gymnasium-robotics): capsule and cylinder variants of the egg task, and the Reorient8 /
Reorient100 analogs with a new geometry every episode.

Paper, Sec. "SAR enables robotic skill transfer in Shadow Hand". gymnasium-robotics ships egg, block and pen
objects only, so every variant loads the egg task's own model file into a :class:`mujoco.MjSpec`, changes
the object's and the target's geom there, and compiles it; nothing of the library is copied, and the task,
reward, goal sampling and ``is_success`` are the egg task's.

- ``sarShadowCapsuleRotate-v0`` / ``sarShadowCylinderRotate-v0``: the egg's bounding box (6 x 6 x 8 cm) as a
  capsule of radius 3 cm and half-length 1 cm, or a cylinder of radius 3 cm and half-height 4 cm, with the
  egg's mass.
- ``sarShadowReorient8-v0`` / ``sarShadowReorient100-v0``: each episode draws one of MyoSuite's 2 x 4 or
  25 x 4 reorientation objects (ellipsoid, box, capsule, cylinder; the sizes of the paper's appendix table,
  as MyoSuite ships them) scaled by :data:`SCALE`, and changes the geom in the compiled model with
  MyoSuite's own ``refresh_geom_derived_fields`` (bounding volumes, inertia, ``mj_setConst``), as
  MyoSuite's Reorient envs do. Every object has the egg's mass (:data:`EGG_MASS`).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from sar.errors import SarError
from sar.robots.compat import import_gymnasium_robotics

import_gymnasium_robotics()

from gymnasium.utils.ezpickle import EzPickle  # noqa: E402
from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate_egg import MujocoHandEggEnv  # noqa: E402

GEOMETRIES: dict[str, tuple[int, tuple[float, float, float]]] = {
    "capsule": (int(mujoco.mjtGeom.mjGEOM_CAPSULE), (0.03, 0.01, 0.0)),
    "cylinder": (int(mujoco.mjtGeom.mjGEOM_CYLINDER), (0.03, 0.04, 0.0)),
}
"""Geom type and MuJoCo size (radius, half-length) of each fixed variant's object and target."""

SCALE = 1.25
"""MyoHand object sizes -> Shadow Hand: the Shadow Hand's own block (2.5 cm half-size) over the middle of
the paper's in-domain box range (1.5-2.5 cm, so 2.0 cm)."""

EGG_MASS = 4.0 / 3.0 * np.pi * 0.03 * 0.03 * 0.04 * 1000.0
"""The egg's mass (0.151 kg: its ellipsoid at MuJoCo's default density), given to every object, as
MyoSuite gives every Reorient object 1.2 kg."""

_KINDS = {"caps": mujoco.mjtGeom.mjGEOM_CAPSULE, "ellips": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
          "cyl": mujoco.mjtGeom.mjGEOM_CYLINDER, "box": mujoco.mjtGeom.mjGEOM_BOX}  # fmt: skip


def reorient_objects(count: str) -> list[tuple[int, np.ndarray]]:
    """(geom type, size x :data:`SCALE`) of MyoSuite's 8 or 100 reorientation objects, in its order."""
    from myosuite.envs.myo.tasks.basic.arm.reorient_sar_geometries import GEOMETRIES_8, GEOMETRIES_100

    variant = {"8": GEOMETRIES_8, "100": GEOMETRIES_100}[count]
    return [
        (int(_KINDS[kind]), SCALE * np.asarray(size, dtype=np.float64))
        for kind, entries in variant.items()
        for size, _rgba in entries.values()
    ]


class _EditedEggEnv(MujocoHandEggEnv):
    """The egg task compiled from an edited spec (the spec is kept for runtime geometry edits)."""

    def _edit(self, spec: mujoco.MjSpec) -> None:
        raise NotImplementedError

    def _initialize_simulation(self) -> None:
        """The library's MujocoRobotEnv._initialize_simulation, with the model compiled from an edited spec
        instead of read from the file directly."""
        self._spec = mujoco.MjSpec.from_file(self.fullpath)
        self._edit(self._spec)
        self.model = self._spec.compile()
        self.data = self._mujoco.MjData(self.model)
        self._model_names = self._utils.MujocoModelNames(self.model)
        self.model.vis.global_.offwidth = self.width
        self.model.vis.global_.offheight = self.height
        self._env_setup(initial_qpos=self.initial_qpos)
        self.initial_time = self.data.time
        self.initial_qpos = self.data.qpos.copy()
        self.initial_qvel = self.data.qvel.copy()

    def _set_geometry_spec(self, spec: mujoco.MjSpec, geom_type: int, size: Any) -> None:
        """Object and target as ``geom_type`` of ``size`` with the egg's mass; the egg-shaped
        ``object_hidden`` (a visual inside the egg that the library shows at each goal) goes, since it would
        poke through other shapes."""
        for name in ("object", "target"):
            geom = spec.geom(name)
            geom.type = mujoco.mjtGeom(geom_type)
            geom.size = list(size)
            geom.mass = EGG_MASS
        spec.delete(spec.geom("object_hidden"))


class ShadowGeometryEnv(_EditedEggEnv):
    """HandManipulateEggRotate with the egg replaced by another geometry (``geometry``: capsule, cylinder)."""

    def __init__(self, geometry: str, **kwargs: Any) -> None:
        if geometry not in GEOMETRIES:
            raise SarError(f"unknown geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")
        self.geometry = geometry
        super().__init__(**kwargs)
        EzPickle.__init__(self, geometry, **kwargs)  # the library's records only its own arguments

    def _edit(self, spec: mujoco.MjSpec) -> None:
        self._set_geometry_spec(spec, *GEOMETRIES[self.geometry])


class ShadowReorientEnv(_EditedEggEnv):
    """HandManipulateEggRotate with one of MyoSuite's ``objects`` ('8' or '100') drawn every episode from
    the env's ``np_random``; ``self.object_index`` says which.

    The library's reset calls ``_reset_sim`` until the object rests on the palm; the object is drawn once per
    reset and kept through those retries (a shape that settles less often is not drawn less often), and
    drawn again only after :data:`REDRAW_AFTER` failed tries (``self.redraws`` counts those)."""

    REDRAW_AFTER = 10

    def __init__(self, objects: str, **kwargs: Any) -> None:
        if objects not in ("8", "100"):
            raise SarError(f"objects must be '8' or '100'; got {objects!r}")
        self.objects = reorient_objects(objects)
        self.object_index, self.redraws, self._tries = 0, 0, 0
        super().__init__(**kwargs)
        EzPickle.__init__(self, objects, **kwargs)  # the library's records only its own arguments

    def _edit(self, spec: mujoco.MjSpec) -> None:
        self._set_geometry_spec(spec, *self.objects[0])  # compiled with the first; reset draws

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self._tries = 0
        return super().reset(seed=seed, options=options)

    def _reset_sim(self) -> bool:
        from myosuite.utils.mujoco_geom_utils import refresh_geom_derived_fields

        if self._tries % self.REDRAW_AFTER == 0:
            self.object_index = int(self.np_random.integers(len(self.objects)))
            self.redraws += int(self._tries > 0)
        self._tries += 1
        geom_type, size = self.objects[self.object_index]
        bodies = []
        for name in ("object", "target"):
            gid = self.model.geom(name).id
            self.model.geom_type[gid] = geom_type
            self.model.geom_size[gid] = size
            bodies.append(int(self.model.geom_bodyid[gid]))
        self.model.body_mass[bodies] = EGG_MASS
        refresh_geom_derived_fields(self.model, self._spec, bodies)
        return bool(super()._reset_sim())
