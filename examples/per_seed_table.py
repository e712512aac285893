"""Per-seed success of one method in two experiment folders, side by side, as docs/results.md's tables.

Usage: python examples/per_seed_table.py A B --method sar [--labels "SAC (quick)" "CrossQ/4 (fast)"]

A and B are experiment folders (e.g. docs/results/reorient-quick-campaign and docs/results/reorient-fast)
holding ``seed<k>/<method>/eval/<env>.json`` (`sar eval`'s records). Prints one markdown row per seed and
env that either side has: success at the final step / at any step over the record's episodes, and each
run's precision as its config.yaml records it (``auto`` there: a run made before the resolved precision
was recorded). A seed or env that one side lacks shows "-". The numbers are the ones `sar claims` reads
(the claims block lists the same per-seed means); this prints both measures at once, with the precision
that the claims table does not show.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import yaml

from sar.evaluate import EvalResult
from sar.tasks import task_for_env

Cell = tuple[str, str]  # (final / any, precision)


def _cells(root: Path, method: str) -> dict[tuple[int, str], Cell]:
    """(seed, env) -> the run's two success rates as text, and its precision."""
    cells: dict[tuple[int, str], Cell] = {}
    for seed_dir in sorted(root.glob("seed*")):
        match = re.fullmatch(r"seed(\d+)", seed_dir.name)
        run = seed_dir / method
        if not match or not (run / "eval").is_dir():
            continue
        config = yaml.safe_load((run / "config.yaml").read_text()) if (run / "config.yaml").is_file() else {}
        precision = str((config.get("agent") or {}).get("precision", "fp32"))
        for record in sorted((run / "eval").glob("*.json")):
            result = EvalResult.load(record)
            rates = f"{result.success_final:.3f} / {result.success_any:.3f}"
            cells[(int(match.group(1)), result.env_id)] = (rates, precision)
    return cells


def table(a: Path, b: Path, method: str, labels: tuple[str, str]) -> list[str]:
    """The markdown lines: header, rule, one row per (seed, env), by seed and then env id."""
    left, right = _cells(a, method), _cells(b, method)
    keys = sorted(set(left) | set(right))  # by seed, then env id
    lines = [
        f"| seed | env | {labels[0]} | precision | {labels[1]} | precision |",
        "|---|---|---|---|---|---|",
    ]
    for seed, env in keys:
        l_rates, l_prec = left.get((seed, env), ("-", "-"))
        r_rates, r_prec = right.get((seed, env), ("-", "-"))
        lines.append(f"| {seed} | {task_for_env(env).name} | {l_rates} | {l_prec} | {r_rates} | {r_prec} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--method", default="sar", help="sar, e2e or curr (the run folder's name)")
    parser.add_argument("--labels", nargs=2, default=None, help="column titles (default: the folders' names)")
    args = parser.parse_args()
    for folder in (args.a, args.b):
        if not folder.is_dir():
            parser.error(
                f"{folder} is not a folder: pass two experiment folders, e.g. docs/results/reorient-fast"
            )
    labels = tuple(args.labels) if args.labels else (args.a.name, args.b.name)
    print("\n".join(table(args.a, args.b, args.method, labels)))  # type: ignore[arg-type]


if __name__ == "__main__":
    main()
