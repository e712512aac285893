"""RealWorldObjs against the Reorient family: MuJoCo instability, drops and env speed under random actions.

For myoHandReorient100-v0 and each real-object env: episodes of uniformly random actions (the env's action
space, seeded), counting episodes with MuJoCo's "Nan, Inf or huge value in QACC" warning, episodes ended
by a drop, and env steps per second. Prints JSON.

    python benchmarks/realobjs_stability.py --episodes 40 --out docs/realobjs/stability.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from throughput import emit, machine  # the benchmarks' machine description and JSON output

from sar.provenance import measured_with


def measure(env_id: str, episodes: int) -> dict[str, float | int]:
    import mujoco

    from sar.envs import make_env

    env = make_env(env_id)
    unstable = dropped = steps = 0
    start = time.perf_counter()
    for seed in range(episodes):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for _ in range(env.spec.max_episode_steps):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            steps += 1
            if terminated or truncated:
                dropped += int(terminated)
                break
        unstable += int(env.unwrapped.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0)
    seconds = time.perf_counter() - start
    env.close()
    return {
        "episodes": episodes,
        "unstable_episodes": unstable,
        "dropped_episodes": dropped,
        "steps": steps,
        "steps_per_s": round(steps / seconds, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    import mujoco

    import sar  # noqa: F401  (registers the ids)
    from sar.envs import route_mujoco_warnings
    from sar.realobjs import REAL_OBJECTS, SET_ENV_ID

    route_mujoco_warnings()
    mujoco.set_mju_user_warning(lambda _message: None)  # counted from data.warning instead of printed
    ids = ["myoHandReorient100-v0", SET_ENV_ID, *(o.env_id for o in REAL_OBJECTS)]
    result = {
        "machine": machine(),
        "provenance": measured_with(Path(__file__).parent),
        "command": "python benchmarks/realobjs_stability.py " + " ".join(sys.argv[1:]),
        "action": "uniform random in the action space, seeded per episode",
        "envs": {env_id: measure(env_id, args.episodes) for env_id in ids},
    }
    emit(result, args.out)


if __name__ == "__main__":
    main()
