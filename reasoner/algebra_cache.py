"""The algebra of a shipped query kept on disk between processes: rdflib's parser (pyparsing) takes some 80 ms a
query, so the three scene queries cost a quarter of a second in every new process before a fact is read. The
algebra (rdflib's CompValue trees of terms, lists and sets) is written as tagged JSON through reasoner.cache_files,
keyed by the query's text, rdflib's version and this module's form, and read back to the same trees; written by hand
because rdflib's algebra does not pickle (a CompValue needs its name to be made) and has no other serial form."""

from __future__ import annotations

import hashlib

import rdflib
from rdflib import BNode, Literal, URIRef, Variable
from rdflib.plugins.sparql.parserutils import CompValue, Expr

from .cache_files import cache_root, read_entry, write_entry
from .queries import prepared, query_text

FORM = 1  # raise when the form written changes


def query_algebra(name: str, cache: bool = True) -> CompValue:
    """The algebra of the shipped query ``queries/<name>.rq``: from the cache when an entry for its text is there,
    else parsed (reasoner.queries.prepared) and written to the cache (a cache that cannot be written is skipped)."""
    text = query_text(name)
    key = hashlib.sha256(f"{FORM}\n{rdflib.__version__}\n{text}".encode("utf-8")).hexdigest()
    path = cache_root() / f"query-{name}.json" if cache else None
    stored = read_entry(path, key, "algebra")
    if stored is not None:
        try:
            return algebra_from_json(stored)
        except (KeyError, TypeError, ValueError, RecursionError):  # an entry of another form: parse afresh
            pass
    algebra = prepared(name).algebra
    try:
        payload = algebra_to_json(algebra)
    except ValueError:  # a term this form does not write: not cached
        return algebra
    write_entry(path, key, payload, "algebra")
    return algebra


def algebra_to_json(value):
    """An algebra tree as tagged JSON: {"c": name, "x": is an Expr, "f": fields} for a node, {"v"}, {"u"}, {"l", "d",
    "g"} for a variable, an IRI and a literal, {"L"}, {"T"}, {"S"}, {"D"} for a list, tuple, set and dict; strings,
    numbers, booleans and None as they are. ValueError for anything else (a blank node among them)."""
    if isinstance(value, CompValue):
        return {"c": value.name, "x": isinstance(value, Expr),
                "f": {key: algebra_to_json(item) for key, item in value.items()}}
    if isinstance(value, Variable):
        return {"v": str(value)}
    if isinstance(value, URIRef):
        return {"u": str(value)}
    if isinstance(value, Literal):
        return {"l": str(value), "d": value.datatype and str(value.datatype), "g": value.language}
    if isinstance(value, BNode):
        raise ValueError("a blank node in a query's algebra is not cached")
    if isinstance(value, list):
        return {"L": [algebra_to_json(item) for item in value]}
    if isinstance(value, tuple):
        return {"T": [algebra_to_json(item) for item in value]}
    if isinstance(value, (set, frozenset)):
        return {"S": sorted((algebra_to_json(item) for item in value), key=repr)}
    if isinstance(value, dict):
        return {"D": [[algebra_to_json(key), algebra_to_json(item)] for key, item in value.items()]}
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    raise ValueError(f"a {type(value).__name__} in a query's algebra is not cached")


def algebra_from_json(value):
    """The algebra tree :func:`algebra_to_json` wrote."""
    if not isinstance(value, dict):
        return value
    if "c" in value:
        fields = {key: algebra_from_json(item) for key, item in value["f"].items()}
        return Expr(value["c"], None, **fields) if value["x"] else CompValue(value["c"], **fields)
    if "l" in value:
        return Literal(value["l"], datatype=value["d"] and URIRef(value["d"]), lang=value["g"])
    (tag, item), = value.items()
    if tag == "v":
        return Variable(item)
    if tag == "u":
        return URIRef(item)
    if tag in ("L", "T", "S"):
        items = [algebra_from_json(entry) for entry in item]
        return {"L": list, "T": tuple, "S": set}[tag](items)
    if tag == "D":
        return {algebra_from_json(key): algebra_from_json(entry) for key, entry in item}
    raise ValueError(f"an algebra entry of an unknown tag {tag!r}")
