"""Where a run directory was made, so that loading one from elsewhere warns before it unpickles anything.

A run's ``model.zip`` is SB3's format, whose ``data`` member holds cloudpickled objects (schedules, spaces)
that SB3 unpickles on load: a run directory from someone else can execute code on ``sar eval``,
``sar video``, ``--resume`` or ``init_from``. Each run ``sar`` starts gets ``origin.json`` (host, user,
when, a random id) and a keyed hash of it, an HMAC-SHA256 under a key of this user's kept in
``~/.config/sar/origin-key`` (mode 0600, made on first use; ``$XDG_CONFIG_HOME`` moves it); the hash
covers the run's path too. A run whose record is missing, altered, copied or moved, or made under another
key (another user, another machine without this home folder) is loaded with a one-line warning pointing
to ``sar export``, the pickle-free way to share a policy (:mod:`sar.export`). ``sar trust RUN`` adopts a
run its user has checked (runs made before ``sar`` kept origins, say). A warning, not a refusal: the
files may be what the user means to open.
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
    """``$XDG_CONFIG_HOME/sar/origin-key``, or ``~/.config/...``; a relative XDG_CONFIG_HOME is ignored, as
    the XDG spec says (it would put the key in whatever folder a command runs from)."""
    base = os.environ.get("XDG_CONFIG_HOME", "")
    if not os.path.isabs(base):
        base = str(Path(os.path.expanduser("~")) / ".config")
    return Path(base) / "sar" / KEY_FILE


KEY_BYTES = 32


def _read_key(path: Path) -> bytes:
    try:
        key = bytes.fromhex(path.read_text().strip())
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise SarError(f"{path} is not a sar origin key; remove it (sar makes a new one)")
    return key


def _key() -> bytes:
    """This user's key, made (32 random bytes, readable by the user only) the first time it is needed:
    written whole to a private temporary file and linked into place, so a second process never reads a
    half-written key."""
    path = key_path()
    if path.is_file():
        return _read_key(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{KEY_FILE}.{uuid.uuid4().hex}")
    fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(os.urandom(KEY_BYTES).hex() + "\n")
            f.flush()
            os.fsync(f.fileno())
        try:
            os.link(temp, path)
        except FileExistsError:  # another process made it meanwhile: use theirs
            pass
    finally:
        temp.unlink(missing_ok=True)
    return _read_key(path)


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # a container without a passwd entry
        return f"uid {os.getuid()}"


def _mac(record: dict[str, Any], run_dir: Path) -> str:
    """HMAC-SHA256 of the record and the run's resolved path: a record copied into another folder, or a
    run moved, no longer verifies (``sar trust`` it again)."""
    fields = {k: v for k, v in record.items() if k != "hmac"}
    message = json.dumps({"record": fields, "path": str(Path(run_dir).resolve())}, sort_keys=True).encode()
    return hmac.new(_key(), message, hashlib.sha256).hexdigest()


def stamp(run_dir: str | Path) -> Path:
    """Record that this user made ``run_dir`` here (a new run, or one its user adopts)."""
    record: dict[str, Any] = {
        "id": uuid.uuid4().hex,
        "host": socket.gethostname(),
        "user": _user(),
        "made": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    record["hmac"] = _mac(record, Path(run_dir))
    return write_json_atomically(Path(run_dir) / ORIGIN, record, indent=1)


MAX_RECORD_BYTES = 4096


def is_mine(run_dir: str | Path) -> bool:
    """Whether ``run_dir``'s origin record verifies under this user's key, for this folder.

    Raises:
        SarError: this user's key file is damaged (one line: remove it).
    """
    path = Path(run_dir) / ORIGIN
    try:
        if not path.is_file() or path.stat().st_size > MAX_RECORD_BYTES:  # not a FIFO, not a huge file
            return False
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    if not isinstance(record, dict) or not isinstance(record.get("hmac"), str):
        return False
    return hmac.compare_digest(record["hmac"].encode(), _mac(record, Path(run_dir)).encode())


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
    why = (
        "has no origin record"
        if not (root / ORIGIN).is_file()
        else "was made by another user or machine (or moved since)"
    )
    print(
        f"warning: {root} {why}; its model.zip holds pickles that can execute code when loaded: load only "
        f"runs you trust (`sar trust {root}` once you have checked it), and share policies with `sar export`",
        file=sys.stderr,
    )
