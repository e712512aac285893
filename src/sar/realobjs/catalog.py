"""The RealWorldObjs substitute set: which 8 real objects, from which files, at which size.

The paper (Sec. "Datasets") used 8 ContactDB objects, which MyoSuite never released and which no package
here ships (../shared/REFERENCE.md). These 8 come from the data folder of the ``pybullet`` wheel on PyPI
(``pybullet_data``, zlib licence as a whole); four are the same kinds of object as in ContactDB (mug, rubber
duck, Stanford bunny, torus). Pure data: importing this module loads nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

from sar.errors import SarError

MASS = 1.2
"""kg, the mass every Reorient object gets at each episode (MyoSuite's reorient_sar envs)."""

EXTENT_RANGE = (0.037, 0.136)
"""Largest extent (m) of the myoHandReorient100-v0 objects, smallest and largest (from MyoSuite's
GEOMETRIES_100 table; capsules counted with their caps). Every real object is scaled into it."""


@dataclass(frozen=True)
class RealObject:
    """One object: its mesh in ``pybullet_data``, the size it is scaled to, and where it comes from."""

    name: str
    """Short name, e.g. ``mug``."""
    env_name: str
    """CamelCase name in its env id, ``sarHandReorient<env_name>-v0``."""
    file: str
    """Mesh file, relative to ``pybullet_data.getDataPath()``."""
    extent: float
    """Largest extent (m) after scaling: about the real object's size, inside :data:`EXTENT_RANGE`."""
    rgba: tuple[float, float, float, float]
    origin: str
    """Provenance as far as the package states it."""
    contactdb: str = ""
    """The ContactDB object of the same kind, if there is one."""
    axis: str = "z"
    """The mesh file's axis that becomes the object's long axis (body z, where MyoSuite's orientation
    markers lie): the object's natural up or long direction, fixed here rather than computed, so that
    the task is the same with every numerical library."""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Non-uniform scale the package's URDF applies to the mesh (only the jenga block has one)."""

    @property
    def env_id(self) -> str:
        return f"sarHandReorient{self.env_name}-v0"


_PYBULLET = "pybullet_data (PyPI package pybullet 3.2, zlib licence)"

REAL_OBJECTS: tuple[RealObject, ...] = (
    RealObject("mug", "Mug", "objects/mug.obj", 0.10, (0.93, 0.93, 0.90, 1.0),
               f"{_PYBULLET}: objects/mug.urdf", contactdb="mug", axis="z"),
    RealObject("duck", "Duck", "duck.obj", 0.09, (1.0, 0.82, 0.10, 1.0),
               f"{_PYBULLET}: duck_vhacd.urdf; the COLLADA sample duck (Sony Computer Entertainment, SCEA "
               "Shared Source License)", contactdb="rubber_duck", axis="x"),
    RealObject("bunny", "Bunny", "bunny.obj", 0.09, (0.85, 0.75, 0.62, 1.0),
               f"{_PYBULLET}: the Stanford bunny (Stanford 3D Scanning Repository, a scanned figurine)",
               contactdb="stanford_bunny", axis="z"),
    RealObject("torus", "Torus", "torus/torus_textured.obj", 0.08, (0.95, 0.50, 0.15, 1.0),
               f"{_PYBULLET}: torus_deform.urdf (mesh made in Blender by Erwin Coumans)", contactdb="torus",
               axis="y"),
    RealObject("teddy", "Teddy", "teddy2_VHACD_CHs.obj", 0.11, (0.55, 0.35, 0.20, 1.0),
               f"{_PYBULLET}: teddy_vhacd.urdf (a teddy bear as its convex decomposition)", axis="y"),
    RealObject("lego", "Lego", "lego/lego.obj", 0.064, (0.85, 0.10, 0.10, 1.0),
               f"{_PYBULLET}: lego/lego.urdf (a 2 x 2 brick)", axis="y"),
    RealObject("soccerball", "SoccerBall", "soccerball.obj", 0.075, (0.97, 0.97, 0.97, 1.0),
               f"{_PYBULLET}: soccerball.urdf (a toy ball)", axis="z"),
    RealObject("jenga", "Jenga", "jenga/jenga.obj", 0.075, (0.86, 0.68, 0.45, 1.0),
               f"{_PYBULLET}: jenga/jenga.urdf (a unit cube the URDF scales to a 15 x 5 x 3 block)",
               scale=(0.15, 0.05, 0.03), axis="x"),
)  # fmt: skip

SET_ENV_ID = "sarHandReorientRealObjs-v0"
"""All 8 objects, one drawn at random per episode."""

BY_NAME: dict[str, RealObject] = {o.name: o for o in REAL_OBJECTS}


def get_object(name: str) -> RealObject:
    """The object called ``name``, or a SarError listing the set."""
    if name not in BY_NAME:
        raise SarError(f"unknown real object {name!r}; choose from {', '.join(BY_NAME)}")
    return BY_NAME[name]
