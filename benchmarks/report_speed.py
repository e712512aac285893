"""`sar report` with rliable's aggregate functions against sar.report.stats' own, side by side.

Builds the same report twice from one results folder: first with rliable's ``aggregate_iqm`` and
``probability_of_improvement`` inside the stratified bootstraps (as before 2026-12-17), then with
``sar.report.stats.aggregate_iqm`` and ``improvement_probability``, and checks that the two reports are the
same files byte for byte (the figures' SVGs are reproducible: ``sar.report.figures``; index.html but for
the minute it was made). Prints JSON: the
seconds of each, their ratio, and whether the files match.

    python benchmarks/report_speed.py docs/results --out docs/performance/report_speed.json
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import tempfile
import time
from pathlib import Path

from sar.provenance import measured_with


def _files(root: Path) -> dict[str, bytes]:
    """Every file's bytes; index.html without the minute it was made."""
    files = {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
    files["index.html"] = re.sub(rb"made \d{4}-\d\d-\d\d \d\d:\d\d UTC", b"made", files["index.html"])
    return files


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("results", type=Path, help="a results folder, as `sar report` takes")
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = parser.parse_args()

    from rliable import metrics

    from sar.report import stats
    from sar.report.page import build_report

    ours = stats.aggregate_iqm, stats.improvement_probability
    legs = {"rliable": (metrics.aggregate_iqm, metrics.probability_of_improvement), "sar": ours}
    seconds, files = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (iqm, improvement) in legs.items():
            stats.aggregate_iqm, stats.improvement_probability = iqm, improvement
            out = Path(tmp) / name
            start = time.perf_counter()
            try:
                build_report(args.results, out)
            finally:
                stats.aggregate_iqm, stats.improvement_probability = ours
            seconds[name] = round(time.perf_counter() - start, 2)
            files[name] = _files(out)
            shutil.rmtree(out)
    result = {
        "results": str(args.results),
        "provenance": measured_with(Path(__file__).parent),
        "seconds": seconds,
        "speedup": round(seconds["rliable"] / seconds["sar"], 2),
        "files": len(files["sar"]),
        "same_files": files["rliable"] == files["sar"],
        "differing": sorted(k for k in files["sar"] if files["rliable"].get(k) != files["sar"][k])[:10],
    }
    text = json.dumps(result, indent=1)
    if args.out:
        args.out.write_text(text + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
