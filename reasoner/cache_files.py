"""Cache entries on disk: JSON that carries the digest of its own content, read only when that digest checks out and
written through a temporary file of its own, so that a reader sees a whole entry or none. Under
``$XDG_CACHE_HOME/affordances`` (``~/.cache/affordances`` by default)."""

from __future__ import annotations

import hashlib
import json
import os
import stat
import tempfile
from pathlib import Path

#: Largest cache file read (bytes); a larger one is ignored and its content computed afresh.
MAX_CACHE_BYTES = 16 * 2**20


def cache_root() -> Path:
    """The project's cache directory."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "affordances"


def content_digest(key: str, payload) -> str:
    """The digest an entry carries: of its key and of its payload in canonical JSON."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return hashlib.sha256((key + "\n" + text).encode("utf-8")).hexdigest()


def read_entry(path: Path | None, key: str | None, name: str = "payload", max_bytes: int = MAX_CACHE_BYTES):
    """The content (under ``name``) of the entry at ``path`` written for ``key``, or None when there is none or it is
    not what write_entry writes (not JSON of the right shape, larger than ``max_bytes``, a digest that is not its
    content's)."""
    if path is None or key is None:
        return None
    try:
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO put in its place must not block
        with os.fdopen(handle, "rb") as file:
            status = os.fstat(handle)
            if not stat.S_ISREG(status.st_mode) or status.st_size > max_bytes:
                return None
            data = json.loads(file.read(max_bytes + 1).decode("utf-8"))
        if not isinstance(data, dict) or set(data) != {"digest", name}:
            return None
        if data["digest"] != content_digest(key, data[name]):
            return None
    except (OSError, ValueError, RecursionError):
        return None
    return data[name]


def write_entry(path: Path | None, key: str | None, payload, name: str = "payload") -> None:
    """Write the entry (``payload`` under ``name``, with its digest) through a temporary file created exclusively
    (never through a link another user left), then put it in place in one step; without a writable cache directory
    nothing is written."""
    if path is None or key is None:
        return
    temporary = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        with os.fdopen(handle, "w", encoding="utf-8") as file:
            json.dump({"digest": content_digest(key, payload), name: payload}, file, ensure_ascii=False,
                      allow_nan=False)
        os.replace(temporary, path)
        temporary = None
    except (OSError, ValueError):
        pass
    finally:
        if temporary is not None:
            try:
                os.unlink(temporary)
            except OSError:
                pass
