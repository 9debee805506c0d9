"""What every public entry point checks of what a user gives it: the type of an argument, a path to an input
file, a JSON file; and rdflib's warnings kept quiet while the project checks itself (RDF/XML is checked in
reasoner.rdfxml)."""

from __future__ import annotations

import json
import logging
import os
import stat
import threading
from contextlib import contextmanager
from pathlib import Path

from .errors import AffordanceError, OutputError

SHOWN = 120  # characters of a path or value that a message shows


def check_type(value, expected: type, what: str, error: type[AffordanceError], hint: str = "") -> None:
    """Raise ``error`` unless ``value`` is an ``expected``, e.g. "the scene must be of type Scene (...), got str"."""
    if not isinstance(value, expected):
        raise error(f"{what} must be of type {expected.__name__}{hint}, got {type(value).__name__}")


def shown(value) -> str:
    """A path or value as a one-line message shows it: escaped if it is not printable, shortened if it is long."""
    text = str(value)
    if not text.isprintable():
        text = repr(text)[1:-1]
    return text if len(text) <= SHOWN else f"{text[:SHOWN // 2]}...{text[-SHOWN // 3:]}"


def listed(first, total: int) -> str:
    """Names as a message lists them: the ``first`` few given, then how many more of ``total`` there are
    ("a, b, c and 767 more")."""
    first = list(first)
    more = total - len(first)
    return ", ".join(first) + (f" and {more:,} more" if more > 0 else "")


def first_line(reason) -> str:
    """The first line of an error's message (or of any text), or the error's type name when it has none."""
    lines = str(reason).strip().splitlines()
    return lines[0] if lines else type(reason).__name__


def input_file(path, kind: str, error: type[AffordanceError]) -> Path:
    """``path`` (a str or Path) as a Path to a regular file that exists; raise ``error`` saying why it is not one
    ("no such scene file", "is a directory", a name too long or with a null byte ...). ``kind``: "scene file"."""
    if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes):
        raise error(f"the {kind} must be given as a path (str or pathlib.Path), got {type(path).__name__}")
    if not str(path):
        raise error(f"no {kind} given (the path is empty)")
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        raise error(f"{shown(path)}: no such {kind}") from None
    except OSError as failure:
        raise error(f"{shown(path)}: cannot be read ({failure.strerror})") from None
    except ValueError as failure:  # an embedded null byte, or a name the file system cannot encode
        raise error(f"{shown(path)}: not a valid file name ({failure})") from None
    article = "an" if kind[0] in "aeiou" else "a"
    if stat.S_ISDIR(mode):
        raise error(f"{shown(path)}: is a directory, not {article} {kind}")
    if not stat.S_ISREG(mode):
        raise error(f"{shown(path)}: not a regular file, so not {article} {kind}")
    return path


def output_file(path, what: str) -> Path:
    """``path`` (given as ``what``, e.g. "--out") as a Path to which a file can be written, or raise OutputError
    saying why not: an empty name, a directory, a directory that does not exist, a name too long."""
    if str(path) == "":
        raise OutputError(f"{what}: the file name is empty")
    path = Path(path)
    try:
        if path.is_dir():
            raise OutputError(f"{shown(path)}: is a directory; {what} names the file to write")
        if not path.parent.is_dir():
            raise OutputError(f"{shown(path)}: cannot be written: no such directory {shown(path.parent)}")
    except (OSError, ValueError) as failure:  # a name too long, an embedded null byte
        raise OutputError(f"{shown(path)}: cannot be written ({getattr(failure, 'strerror', None) or failure})"
                          ) from None
    return path


class _DuplicateKey(ValueError):
    """Raised while JSON is read at an object that gives one key twice (json keeps the last value silently)."""


def _unique_keys(pairs: list) -> dict:
    """json's object_pairs_hook: the object as a dict, or _DuplicateKey naming the first key given twice."""
    found = dict(pairs)
    if len(found) != len(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(f"the key {shown(key)!r} is given twice in one object")
            seen.add(key)
    return found


def read_json(path: Path, what: str, error: type[AffordanceError]):
    """The JSON value in the file at ``path`` (UTF-8, with or without a byte order mark), or raise ``error`` saying
    why it is not ``what`` (e.g. "valid JSON", "an open3d intrinsic JSON file"). An object that gives a key twice
    is refused: JSON leaves it undefined, and Python's reader would keep the last value without a word."""
    try:
        return json.loads(path.read_text(encoding="utf-8-sig"), object_pairs_hook=_unique_keys)
    except RecursionError:
        raise error(f"{shown(path)}: not {what} (nested too deeply)") from None
    except (ValueError, UnicodeDecodeError) as failure:
        raise error(f"{shown(path)}: not {what} ({failure})") from None
    except OSError as failure:
        raise error(f"{shown(path)}: cannot be read ({failure.strerror or failure})") from None


_QUIET_LOCK = threading.Lock()
_quiet = {"depth": 0, "level": logging.NOTSET}  # how many threads are inside quiet_rdflib, and the level before


@contextmanager
def quiet_rdflib():
    """Keep rdflib's warnings ("does not look like a valid URI", "Failed to convert Literal", with a traceback)
    off the terminal while a user's file or query is read: the project reports what is wrong in one line. Counted,
    so that threads reading at once leave the logger as they found it."""
    logger = logging.getLogger("rdflib.term")
    with _QUIET_LOCK:
        if _quiet["depth"] == 0:
            _quiet["level"] = logger.level
            logger.setLevel(logging.ERROR)
        _quiet["depth"] += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _quiet["depth"] -= 1
            if _quiet["depth"] == 0:
                logger.setLevel(_quiet["level"])
