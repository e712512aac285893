"""How closely the muscles follow a decoded synergy pattern, under each decoding convention.

For frames recorded from random play, hold the wrapper's action for SAR(encode(frame)) for ``--steps`` env
steps from a reset, then compare the muscle activations ``data.act`` with the decoded pattern (clipped to
what the env can reach). 'inverse' (sar's default) sends the action that reproduces the pattern through
the env's action -> control map; 'direct' sends the decoded activations as actions (the MyoSuite tutorial).
Prints one JSON object (last line).

    python benchmarks/decoding_fidelity.py [--steps 8] [--frames 20]
"""

from __future__ import annotations

import argparse
import json
import platform
import warnings
from pathlib import Path

import numpy as np

from sar import SynergyActionWrapper, SynergyBasis, record_activations
from sar.envs import make_env
from sar.provenance import measured_with
from sar.synergies import SynergyFitWarning

ENVS = {"myoHandReorient8-v0": 60, "myoLegWalk-v0": 4}  # random-play episodes to record


def hold_error(env_id: str, basis: SynergyBasis, frames: np.ndarray, decoding: str, steps: int) -> float:
    env = SynergyActionWrapper(make_env(env_id), basis, 1.0, decoding=decoding)
    probe = SynergyActionWrapper(make_env(env_id), basis, 1.0, decoding="inverse").transform
    errors = []
    for i, frame in enumerate(frames):
        z = basis.encode(frame)
        target = np.clip(basis.decode(z), probe.control_low, probe.control_high)
        env.reset(seed=i)
        for _ in range(steps):
            env.step(z)
        errors.append(float(np.abs(env.unwrapped.data.act - target).mean()))
    env.close()
    return float(np.mean(errors))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args()
    result: dict[str, object] = {
        "steps_held": args.steps,
        "machine": platform.platform(),
        "provenance": measured_with(Path(__file__).parent),
    }
    for env_id, episodes in ENVS.items():
        acts = record_activations(env_id, "random", episodes=episodes, seed=0, progress=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SynergyFitWarning)
            basis = SynergyBasis.fit(acts.frames, 20, seed=0)
        frames = acts.frames[np.linspace(0, len(acts.frames) - 1, args.frames).astype(int)]
        result[env_id] = {
            decoding: hold_error(env_id, basis, frames, decoding, args.steps)
            for decoding in ("inverse", "direct")
        }
        print(env_id, result[env_id])
    print(json.dumps(result))


if __name__ == "__main__":
    main()
