"""The random-policy floor of the reorient evaluations: uniform random muscle commands, same episode count.

Usage: python examples/random_floor.py OUT.json [--episodes 500] [--seed 1000]

Evaluates `"random"` (uniform actions from the env's 39-dimensional action space) on the reorient
experiment's evaluation envs with the same rules as `sar eval` (success at any step and at the final step,
unstable episodes kept out of the rates) and writes one JSON object: env id -> summary. The
`solved`-at-any-step rule is lenient, so this floor is what every method must clear before it has learned.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from sar.evaluate import evaluate
from sar.experiments import get_recipe


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=1000)
    args = parser.parse_args()
    recipe = get_recipe("reorient")
    envs = (recipe.train_env, *recipe.zero_shot)
    results = {}
    for env in envs:
        result = evaluate("random", env, args.episodes, seed=args.seed, progress=True)
        results[env] = result.summary()
        print(env, json.dumps(result.summary()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "results": results}, indent=1))
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
