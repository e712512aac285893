"""examples/per_seed_table.py: docs/results.md's per-seed tables, printed from the committed eval records."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[1] / "examples" / "per_seed_table.py"
RESULTS = Path(__file__).parents[1] / "docs" / "results"


def _table(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_the_table_holds_each_seeds_rates_and_precision_with_gaps_marked(tmp_path):
    sac, fast = RESULTS / "reorient-quick-campaign", RESULTS / "reorient-fast"
    if not (sac / "seed0" / "e2e" / "eval").is_dir() or not (fast / "seed0" / "e2e" / "eval").is_dir():
        pytest.skip("the campaign's reorient folders are not in this checkout")
    lines = _table(str(sac), str(fast), "--method", "e2e", "--labels", "SAC", "CrossQ").stdout.splitlines()
    assert lines[0] == "| seed | env | SAC | precision | CrossQ | precision |"
    # seed 0's RL-E2E on Reorient100, as docs/results.md's item 7 and the claims block give it
    assert "| 0 | reorient100 | 0.498 / 0.596 | fp32 | 0.532 / 0.578 | bf16 |" in lines
    assert len(lines) == 2 + 3 * 4  # three seeds, four envs each
    # a seed that one side lacks: its cells read "-"
    one = tmp_path / "one-seed"
    shutil.copytree(fast / "seed0" / "e2e", one / "seed0" / "e2e")
    lines = _table(str(sac), str(one), "--method", "e2e").stdout.splitlines()
    assert "| 1 | reorient100 | 0.378 / 0.526 | fp32 | - | - |" in lines


def test_a_folder_that_is_not_there_is_refused_in_one_line(tmp_path):
    done = _table(str(tmp_path / "nope"), str(tmp_path))
    assert done.returncode == 2 and "nope is not a folder" in done.stderr and "Traceback" not in done.stderr
