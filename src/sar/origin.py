"""Where a run directory was made, so that loading one from elsewhere warns before it unpickles anything.

A run's ``model.zip`` is SB3's format, whose ``data`` member holds cloudpickled objects (schedules, spaces)
that SB3 unpickles on load: a run directory from someone else can execute code on ``sar eval``,
``sar video``, ``--resume`` or ``init_from``. Each run ``sar`` starts gets ``origin.json`` (host, user,
when, a random id) and a keyed hash of it, an HMAC-SHA256 under a key of this user's kept in
``~/.config/sar/origin-key`` (mode 0600, made on first use; ``$XDG_CONFIG_HOME`` moves it). A run whose
record is missing, altered, or made under another key (another user, another machine without this home
folder) is loaded with a one-line warning pointing to ``sar export``, the pickle-free way to share a
policy (:mod:`sar.export`). ``sar trust RUN`` adopts a run its user has checked (runs made before ``sar``
kept origins, say). A warning, not a refusal: the files may be what the user means to open.
"""

from __future__ import annotations

import functools
import getpass
import hashlib
import hmac
import json
import os
import socket
import sys
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sar.errors import SarError
from sar.files import write_json_atomically

ORIGIN = "origin.json"
KEY_FILE = "origin-key"


def key_path() -> Path:
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "sar" / KEY_FILE


def _key() -> bytes:
    """This user's key, made (32 random bytes, readable by the user only) the first time it is needed."""
    path = key_path()
    try:
        return bytes.fromhex(path.read_text().strip())
    except FileNotFoundError:
        pass
    except ValueError:
        raise SarError(f"{path} is not a sar origin key; remove it (sar makes a new one)") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another process made it meanwhile
        return bytes.fromhex(path.read_text().strip())
    with os.fdopen(fd, "w") as f:
        f.write(os.urandom(32).hex() + "\n")
    return bytes.fromhex(path.read_text().strip())


def _mac(record: dict[str, Any]) -> str:
    fields = {k: v for k, v in record.items() if k != "hmac"}
    message = json.dumps(fields, sort_keys=True).encode()
    return hmac.new(_key(), message, hashlib.sha256).hexdigest()


def stamp(run_dir: str | Path) -> Path:
    """Record that this user made ``run_dir`` here (a new run, or one its user adopts)."""
    record: dict[str, Any] = {
        "id": uuid.uuid4().hex,
        "host": socket.gethostname(),
        "user": getpass.getuser(),
        "made": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    record["hmac"] = _mac(record)
    return write_json_atomically(Path(run_dir) / ORIGIN, record, indent=1)


def is_mine(run_dir: str | Path) -> bool:
    """Whether ``run_dir``'s origin record verifies under this user's key."""
    path = Path(run_dir) / ORIGIN
    try:
        record = json.loads(path.read_text())
        return isinstance(record, dict) and hmac.compare_digest(str(record.get("hmac", "")), _mac(record))
    except (OSError, ValueError):
        return False


def run_root(directory: str | Path) -> Path:
    """The run directory that holds ``directory`` (``final/``, ``checkpoint/``, ...): the nearest of it and
    its parent with a ``config.yaml``, else ``directory`` itself."""
    directory = Path(directory)
    for candidate in (directory, directory.parent):
        if (candidate / "config.yaml").is_file():
            return candidate
    return directory


_SILENT = False


def silence() -> None:
    """No warnings from this process: a worker of a pool whose parent has warned already
    (:mod:`sar.evalpool`), so that a run is named once, not once per worker."""
    global _SILENT
    _SILENT = True


def check_before_unpickling(directory: str | Path) -> None:
    """Warn (one line, once per run) when the run holding ``directory`` was not made by this user here."""
    if not _SILENT:
        _warn_once(run_root(directory).resolve())


@functools.cache
def _warn_once(root: Path) -> None:
    if is_mine(root):
        return
    why = "has no origin record" if not (root / ORIGIN).is_file() else "was made by another user or machine"
    print(
        f"warning: {root} {why}; its model.zip holds pickles that can execute code when loaded: load only "
        f"runs you trust (`sar trust {root}` once you have checked it), and share policies with `sar export`",
        file=sys.stderr,
    )
