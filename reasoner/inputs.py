"""What every public entry point checks of what a user gives it: the type of an argument, a path to an input
file, and an RDF file's text (no DTD entities); and rdflib's warnings kept quiet while the project checks itself."""

from __future__ import annotations

import json
import logging
import os
import stat
from contextlib import contextmanager
from pathlib import Path
from xml.parsers import expat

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


def read_json(path: Path, what: str, error: type[AffordanceError]):
    """The JSON value in the file at ``path`` (UTF-8, with or without a byte order mark), or raise ``error`` saying
    why it is not ``what`` (e.g. "valid JSON", "an open3d intrinsic JSON file")."""
    try:
        return json.loads(path.read_text(encoding="utf-8-sig"))
    except RecursionError:
        raise error(f"{shown(path)}: not {what} (nested too deeply)") from None
    except (ValueError, UnicodeDecodeError) as failure:
        raise error(f"{shown(path)}: not {what} ({failure})") from None
    except OSError as failure:
        raise error(f"{shown(path)}: cannot be read ({failure.strerror or failure})") from None


#: Longest entity value read, in characters: an abbreviated namespace IRI is far shorter.
ENTITY_LENGTH = 1000


class _Stop(Exception):
    """Raised by an expat handler to stop reading: at an entity that could expand (argument: its name) or at the
    first element (no argument)."""


def _check_entity(name: str, parameter: bool, value: str | None, *_) -> None:
    """An expat entity-declaration handler that stops at an entity which could make the document expand: a parameter
    or external entity, or one whose value refers to other entities or is longer than ENTITY_LENGTH."""
    if parameter or value is None or "&" in value or "%" in value or len(value) > ENTITY_LENGTH:
        raise _Stop(name)


def _first_element(*_) -> None:
    raise _Stop()


def refuse_entities(data: bytes, source: str, error: type[AffordanceError]) -> None:
    """Raise ``error`` if an XML document declares a DTD entity that could expand without bound ("billion laughs":
    entities made of entities), or one that is external or a parameter entity. Plain abbreviations, such as the
    ``<!ENTITY owl "http://www.w3.org/2002/07/owl#">`` that Protégé writes, are read. Expat reads the document
    only up to its first element (the DTD comes before it), in whatever encoding the document declares; XML it
    cannot read is left to the RDF parser to report."""
    parser = expat.ParserCreate()
    parser.EntityDeclHandler = _check_entity
    parser.StartElementHandler = _first_element
    try:
        parser.Parse(data, True)
    except _Stop as stopped:
        if stopped.args:
            raise error(f"{source}: declares the DTD entity {shown(stopped.args[0])!r}, which is external, a "
                        f"parameter entity, made of other entities or longer than {ENTITY_LENGTH} characters: "
                        "such entities can expand without bound, so the reasoner does not read them") from None
    except (expat.ExpatError, LookupError):  # not XML, or an encoding Python does not know
        pass


@contextmanager
def quiet_rdflib():
    """Keep rdflib's warnings ("does not look like a valid URI", "Failed to convert Literal", with a traceback)
    off the terminal while a user's file or query is read: the project reports what is wrong in one line."""
    logger = logging.getLogger("rdflib.term")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)
