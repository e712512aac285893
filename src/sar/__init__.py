"""SAR: Synergistic Action Representation (Berg, Caggiano, Kumar, RSS 2023).

Fit muscle synergies on activations recorded from a "play" policy (:class:`SynergyBasis`), then let RL act
in synergy space (:class:`SynergyActionWrapper`). Importing ``sar`` does one thing beyond defining names: it
registers gymnasium ids, the RealWorldObjs (:mod:`sar.realobjs`), the Shadow Hand's capsule and cylinder
tasks (:mod:`sar.robots`) and the diagonal walk (:mod:`sar.legs`); nothing is loaded until an env is made.
"""

from sar import legs as _legs
from sar import realobjs as _realobjs
from sar import robots as _robots
from sar.activations import ActivationSet, Probe, probe_for, record_activations
from sar.actuation import ActionTransform, probe_transform
from sar.export import ExportedPolicy, load_policy
from sar.synergies import Decoding, Space, SynergyBasis, n_for_vaf, vaf_curve
from sar.wrappers import SynergyActionWrapper, blend

_realobjs.register()
_robots.register()
_legs.register()

__version__ = "0.1.0"

__all__ = [
    "ActionTransform",
    "ActivationSet",
    "Decoding",
    "ExportedPolicy",
    "Probe",
    "Space",
    "SynergyActionWrapper",
    "SynergyBasis",
    "__version__",
    "blend",
    "load_policy",
    "n_for_vaf",
    "probe_for",
    "probe_transform",
    "record_activations",
    "vaf_curve",
]
