"""The random-policy floor of a recipe's evaluations: uniform random actions, the same episode set.

Usage: python examples/random_floor.py OUT.json [--recipe reorient] [--episodes 500] [--seed 1000]

Evaluates `"random"` (uniform actions from the env's action space: 39 muscle commands for the MyoHand,
20 joint targets for the Shadow Hand) on a recipe's evaluation envs (its training env and zero-shot
envs) with the same rules as `sar eval` (success at any step and at the final step, unstable episodes
kept out of the rates) and writes one JSON object: env id -> summary. The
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
    parser.add_argument("--recipe", default="reorient", help="e.g. reorient, shadowhand-reorient")
    args = parser.parse_args()
    recipe = get_recipe(args.recipe)
    envs = (recipe.train_env, *recipe.zero_shot)
    results = {}
    for env in envs:
        result = evaluate("random", env, args.episodes, seed=args.seed, progress=True)
        results[env] = result.summary()
        print(env, json.dumps(result.summary()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    record = {"recipe": args.recipe, "episodes": args.episodes, "seed": args.seed, "results": results}
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
