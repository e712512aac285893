"""Meshes of the real objects: read from the installed ``pybullet`` package, simplified with trimesh.

Each object becomes two meshes in its own body frame: a visual mesh (the package's mesh, decimated to at
most :data:`VISUAL_FACES` faces) and a convex collision hull (trimesh's convex hull, decimated to about
:data:`HULL_FACES` faces, re-hulled so it stays convex, rescaled to the same largest extent). The frame is
the hull's centre of mass with the catalog's long axis as z (as z is the long axis of MyoSuite's capsules
and cylinders: the orientation markers lie on it), then the mesh is scaled uniformly so its largest extent
is the catalog's. trimesh does the geometry; this module only chooses the steps.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from sar.errors import SarError
from sar.realobjs.catalog import RealObject, get_object

VISUAL_FACES = 2000
HULL_FACES = 200


@dataclass(frozen=True)
class ObjectMeshes:
    """One object's meshes, in metres, in its body frame (see the module docstring)."""

    obj: RealObject
    visual_vertices: np.ndarray
    visual_faces: np.ndarray
    hull_vertices: np.ndarray
    hull_faces: np.ndarray

    @property
    def extents(self) -> np.ndarray:
        """Axis-aligned extents (m) of the visual mesh."""
        return np.ptp(self.visual_vertices, axis=0)

    @property
    def half_length(self) -> float:
        """Half the hull's extent along z: where the orientation markers go (as MyoSuite's top/bot)."""
        return float(np.ptp(self.hull_vertices[:, 2]) / 2)


def data_root() -> Path:
    """``pybullet_data``'s folder in the installed ``pybullet`` wheel, found without importing pybullet."""
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise SarError(
            "the real objects need the 'realobjs' extra (pybullet's meshes, trimesh), which is not "
            "installed; install it with: pip install -e '.[realobjs]' in your clone of sar"
        )
    return Path(next(iter(spec.submodule_search_locations)))


def mesh_path(obj: RealObject) -> Path:
    """Where ``obj``'s mesh is in the installed package (a SarError naming it if missing)."""
    path = data_root() / obj.file
    if not path.is_file():
        raise SarError(f"{obj.name}: {path} is missing from the installed pybullet package")
    return path


def _decimated(mesh: Any, faces: int) -> Any:  # trimesh.Trimesh in, trimesh.Trimesh out
    return mesh.simplify_quadric_decimation(face_count=faces) if len(mesh.faces) > faces else mesh


@cache
def load_meshes(name: str) -> ObjectMeshes:
    """The processed meshes of object ``name`` (deterministic; cached per process)."""
    try:
        import fast_simplification  # noqa: F401  (trimesh's quadric decimation backend)
        import trimesh
    except ImportError as exc:
        raise SarError(
            f"the real objects need the 'realobjs' extra ({exc.name} is missing); install it with: "
            "pip install -e '.[realobjs]' in your clone of sar"
        ) from None

    obj = get_object(name)
    mesh = trimesh.load(mesh_path(obj), force="mesh", process=True)
    mesh.apply_scale(obj.scale)
    # Body frame: origin at the convex hull's centre of mass, the catalog's long axis as z (a cyclic
    # permutation of the file's axes, so the frame stays right-handed and involves no numerics).
    order = {"x": [1, 2, 0], "y": [2, 0, 1], "z": [0, 1, 2]}[obj.axis]
    transform = np.eye(4)
    transform[:3, :3] = np.eye(3)[order]
    transform[:3, 3] = -transform[:3, :3] @ mesh.convex_hull.center_mass
    mesh.apply_transform(transform)
    mesh.apply_scale(obj.extent / float(np.max(mesh.extents)))
    collision = _decimated(mesh.convex_hull, HULL_FACES).convex_hull
    collision.apply_scale(obj.extent / float(np.max(collision.extents)))  # decimation may bulge it (<4%)
    visual = _decimated(mesh, VISUAL_FACES)
    return ObjectMeshes(
        obj=obj,
        visual_vertices=np.asarray(visual.vertices, dtype=np.float64),
        visual_faces=np.asarray(visual.faces, dtype=np.int32),
        hull_vertices=np.asarray(collision.vertices, dtype=np.float64),
        hull_faces=np.asarray(collision.faces, dtype=np.int32),
    )
