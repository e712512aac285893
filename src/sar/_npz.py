"""Portable artefacts: one ``.npz`` of plain arrays plus a small JSON header, never a pickle.

Both synergy bases and activation sets are stored this way, so that a file written today loads with any
numpy and any scikit-learn, unlike the reference tutorial's three sklearn pickles.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from sar.errors import SarError

HEADER_KEY = "header_json"


class ArtefactError(SarError):
    """A file that is missing, truncated, of another kind, of a newer format, or lacks arrays."""


def write_npz(path: str | Path, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` and ``header`` (JSON-serialisable) to ``path`` atomically; return the path."""
    path = Path(path)
    if HEADER_KEY in arrays:
        raise ValueError(f"array name {HEADER_KEY!r} is reserved for the header")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **{HEADER_KEY: np.array(json.dumps(header, sort_keys=True))}, **arrays)
    tmp.replace(path)
    return path


def read_npz(
    path: str | Path,
    *,
    kind: str,
    max_version: int,
    required: tuple[str, ...],
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file written by :func:`write_npz`, checking its kind, format version and arrays.

    Raises:
        ArtefactError: with a one-line message naming the problem and the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ArtefactError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise ArtefactError(f"{path}: not a .npz archive (truncated or corrupt)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (zipfile.BadZipFile, EOFError, OSError) as exc:
        raise ArtefactError(f"{path}: not a readable .npz file (truncated or corrupt: {exc})") from exc
    except ValueError as exc:  # object arrays need pickles, which we refuse
        raise ArtefactError(f"{path}: holds pickled objects, which sar never writes ({exc})") from exc
    if HEADER_KEY not in arrays:
        raise ArtefactError(f"{path}: no '{HEADER_KEY}' entry; not a sar {kind} file")
    try:
        header = json.loads(str(arrays.pop(HEADER_KEY)))
    except json.JSONDecodeError as exc:
        raise ArtefactError(f"{path}: header is not valid JSON ({exc})") from exc
    if header.get("kind") != kind:
        raise ArtefactError(f"{path}: is a sar {header.get('kind')!r} file, expected {kind!r}")
    version = header.get("format_version")
    if not isinstance(version, int):
        raise ArtefactError(f"{path}: header has no integer format_version")
    if version > max_version:
        raise ArtefactError(
            f"{path}: format version {version} is newer than this sar reads ({max_version}); upgrade sar-rl"
        )
    missing = [key for key in required if key not in arrays]
    if missing:
        raise ArtefactError(f"{path}: missing arrays {', '.join(missing)}; the file is incomplete")
    return header, arrays
