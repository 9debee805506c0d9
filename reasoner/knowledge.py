"""The knowledge base: the action ontology parsed into one RDF graph and read, by the queries of ``queries/``,
into :class:`~reasoner.model.ActionDefinition` values. Nothing about actions is written in this code.

Reading checks the graph (a value of the wrong kind, several values of a single-valued property, a missing layer)
and then the definitions it gives (:func:`check_definitions`), which is also the check of a cache entry."""

from __future__ import annotations

import hashlib
import json
import math
import re
import threading
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

from rdflib import Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, XSD

from . import queries
from .bindings import binding_order
from .cache_files import cache_root, content_digest, read_entry, write_entry
from .errors import OntologyError
from .inputs import first_line, input_file, quiet_rdflib, shown
from .model import ActionDefinition, EventChainRow, PrimitiveStep, RoleBinding, Transform, transform_problem
from .rdfxml import read_rdfxml_triples, read_rdfxml
from .vocabulary import (AFF, APPROACHES, BINDING_KINDS, FIXED_KINDS, OFFSET_DIRECTIONS, RELATION_SYMBOLS,
                         RELATIVE_KINDS, TOPOLOGY_TYPES, local_name)

DEFAULT_ONTOLOGY = queries.PROJECT_ROOT / "ontology" / "manipulation.owl"
NOT_IN_IRI = re.compile(r'[\x00-\x20<>"{}|^`\\]')  # what no IRI may hold (RFC 3987), so Turtle cannot write it
_GRAPH_LOCK = threading.Lock()


@dataclass(frozen=True)
class KnowledgeBase:
    """Every action an ontology file defines (sorted by id), where it came from, and its RDF graph on demand."""

    source: str
    actions: tuple[ActionDefinition, ...]
    _graph: list = field(default_factory=list, repr=False, compare=False)
    _triples: list = field(default_factory=list, repr=False, compare=False)

    @property
    def graph(self) -> Graph:
        """The ontology as an RDF graph, parsed on first use (analysis needs only the action definitions)."""
        with _GRAPH_LOCK:  # parsed once, also when several threads ask at once
            if not self._graph:
                self._graph.append(parse_ontology(Path(self.source)))
        return self._graph[0]

    @property
    def oxigraph_triples(self) -> list:
        """The ontology's triples as pyoxigraph's parser reads them (reasoner.rdfxml.read_rdfxml_triples), read on
        first use: what an Oxigraph store of the full graph loads, 25 times faster than :attr:`graph`."""
        with _GRAPH_LOCK:
            if not self._triples:
                self._triples.append(read_rdfxml_triples(Path(self.source), OntologyError))
        return self._triples[0]

    def action(self, action_id: str) -> ActionDefinition:
        """The action with this id; raise KeyError if the ontology has none."""
        for action in self.actions:
            if action.id == action_id:
                return action
        raise KeyError(action_id)


def load_knowledge_base(path: str | Path | None = None, cache: bool = True) -> KnowledgeBase:
    """Read an OWL ontology in RDF/XML (the shipped one by default); raise OntologyError if it is unusable.

    Parsing the ontology and running the queries takes about 0.6 s, so the definitions read from a file are
    cached (keyed by the SHA-256 of the file, of the queries and of the code that reads them) under
    ``$XDG_CACHE_HOME/affordances``; ``cache=False`` reads afresh. A cache entry is used only when the digest it
    carries is that of its content and its definitions pass :func:`check_definitions`; otherwise it is read afresh.
    """
    path = input_file(DEFAULT_ONTOLOGY if path is None else path, "ontology file", OntologyError)
    key = _cache_key(path) if cache else None
    cache_file = _cache_file(key) if key else None
    actions = _read_cache(cache_file, key)
    if actions is not None:
        return KnowledgeBase(str(path), actions)
    graph = parse_ontology(path)
    actions = read_actions(graph, str(path))
    _write_cache(cache_file, key, actions)
    return KnowledgeBase(str(path), actions, [graph])


#: The code whose change changes what is read from an ontology: a cache entry is keyed by it too.
_READING_CODE = ("knowledge.py", "model.py", "vocabulary.py", "rdfxml.py", "bindings.py", "cache_files.py")
CACHE_VERSION = 6  # raise when the cache file's form changes
#: Largest cache entry read, in bytes (the shipped ontology's is about 100 KB).
MAX_CACHE_BYTES = 16 * 2**20


def _cache_key(path: Path) -> str | None:
    """The SHA-256 (hex) of the ontology file, the shipped queries and the reading code; None if a file cannot be
    read (the ontology's reader then says why)."""
    digest = hashlib.sha256()
    try:
        with path.open("rb") as file:
            for block in iter(lambda: file.read(2**20), b""):
                digest.update(block)
        for query in sorted(queries.QUERY_DIR.glob("*.rq")):
            digest.update(query.read_bytes())
        here = Path(__file__).resolve().parent
        for name in _READING_CODE:
            digest.update((here / name).read_bytes())
    except OSError:
        return None
    return digest.hexdigest()


def _cache_file(key: str) -> Path:
    return cache_root() / f"actions-{CACHE_VERSION}-{key[:32]}.json"


_content_digest = content_digest  # the digest an entry carries (reasoner.cache_files)


def _read_cache(cache_file: Path | None, key: str | None) -> tuple[ActionDefinition, ...] | None:
    """The actions a cache file holds, or None when there is none or it is not what _write_cache writes: not JSON of
    the right shape, larger than MAX_CACHE_BYTES, a digest that is not its content's, or definitions that fail the
    ontology's checks. Whatever is wrong, the ontology is read afresh."""
    listed = read_entry(cache_file, key, "actions", MAX_CACHE_BYTES)
    if listed is None:
        return None
    try:
        actions = tuple(_action_from_dict(item) for item in _listed(listed))
        check_definitions(actions, str(cache_file))
    except (ValueError, KeyError, TypeError, AttributeError, RecursionError):  # OntologyError included
        return None
    return actions


def _write_cache(cache_file: Path | None, key: str | None, actions: tuple[ActionDefinition, ...]) -> None:
    """Write the cache entry: the actions as lists and dicts (a frozenset as a sorted list) with their digest,
    through reasoner.cache_files (a reader sees a whole entry or none)."""
    listed = json.loads(json.dumps([asdict(action) for action in actions], default=sorted, allow_nan=False))
    write_entry(cache_file, key, listed, "actions")


def _action_from_dict(item: dict) -> ActionDefinition:
    """The action a cache entry holds; TypeError or KeyError if the entry is not what _cache_text writes."""
    if not isinstance(item, dict):
        raise TypeError(f"expected an action, got {type(item).__name__}")
    return ActionDefinition(
        **{**item,
           "rows": tuple(EventChainRow(r["first"], r["second"], tuple(_listed(r["relations"])))
                         for r in _listed(item["rows"])),
           "topologies": frozenset(_listed(item["topologies"])),
           "steps": tuple(PrimitiveStep(s["index"], s["name"], s["role"], _cached_transform(s["transform"]),
                                        s["iri"]) for s in _listed(item["steps"])),
           "bindings": tuple(RoleBinding(**b) for b in _listed(item["bindings"]))})


def _listed(value) -> list:
    """``value`` if it is a list; TypeError otherwise (a string would read as a list of its letters)."""
    if not isinstance(value, list):
        raise TypeError(f"expected a list, got {type(value).__name__}")
    return value


def _cached_transform(value) -> Transform | None:
    """A cached step's transform (a dict, or None for none); TypeError otherwise."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise TypeError(f"expected a transform, got {type(value).__name__}")
    return Transform(**value)


def parse_ontology(path: Path) -> Graph:
    """Parse an RDF/XML file into a graph (reasoner.rdfxml: bounded, blank nodes labelled in document order) and
    check that it declares an OWL ontology whose IRIs are all valid."""
    try:
        with quiet_rdflib():
            graph = read_rdfxml(path, OntologyError)
    except OntologyError:
        raise
    except Exception as error:  # rdflib's RDF/XML parser raises many unrelated types (ParserError, LookupError ...)
        raise OntologyError(f"{path}: not an OWL ontology in RDF/XML ({first_line(error)})") from None
    if (None, RDF.type, OWL.Ontology) not in graph:
        raise OntologyError(f"{path}: not an OWL ontology (it declares no owl:Ontology)")
    _check_iris(graph, str(path))
    return graph


def _check_iris(graph: Graph, source: str) -> None:
    """Raise OntologyError naming the first IRI of the graph that is no valid IRI (a space, a quote, '<' ...)."""
    for triple in graph:
        for term in triple:
            if isinstance(term, URIRef) and (found := NOT_IN_IRI.search(term)):
                raise OntologyError(f"{source}: {shown(str(term))!r} is not a valid IRI (it holds {found.group()!r})")


def read_actions(graph: Graph, source: str) -> tuple[ActionDefinition, ...]:
    """Read every action's three layers and role bindings with the shipped queries, and check them."""
    found = _actions(graph, source)
    rows = _event_chains(graph, source)
    topologies = _topologies(graph, source)
    steps = _primitive_steps(graph, source)
    defaults, overrides = _role_bindings(graph, source)
    _check_role_names(graph, source)
    for layer, owners in (("an event chain", rows), ("permitted topologies", topologies),
                          ("movement primitives", steps), ("role bindings", overrides)):
        for iri in owners:
            if iri not in found:
                raise OntologyError(f"{source}: class {local_name(iri)} has {layer} but is no subclass of aff:Action, "
                                    "so it is no action; put it under a category of aff:Action")
    actions = []
    for iri, results in found.items():
        action_id = local_name(iri)
        result = results[0]  # an action under two categories keeps the first (sorted) one
        approaches = {_text(r.approachFrom, f"the approachFrom of action {action_id}", source)
                      for r in results if r.approachFrom is not None}
        if len(approaches) > 1 or not approaches <= set(APPROACHES):
            raise OntologyError(f"{source}: action {action_id} approaches from "
                                f"{', '.join(sorted(approaches))}; give one of {', '.join(APPROACHES)}")
        if all(r.chain is None for r in results):
            raise OntologyError(f"{source}: action {action_id} has no event chain (layer 1 missing)")
        if iri not in topologies:
            raise OntologyError(f"{source}: action {action_id} permits no topology (layer 2 missing)")
        if iri not in steps:
            raise OntologyError(f"{source}: action {action_id} has no movement primitives (layer 3 missing)")
        action_rows = rows.get(iri, ())
        if not action_rows:
            raise OntologyError(f"{source}: action {action_id}: its event chain has no rows with cells (layer 1)")
        bindings = _bindings_for(action_id, action_rows, steps[iri], defaults, overrides.get(iri, {}), source)
        label = _text(result.label, f"the label of action {action_id}", source, line=True)
        paper_name = _text(result.paperName, f"the paperName of action {action_id}", source, line=True)
        knowledge = _text(result.knowledge, f"the requiresKnowledge of action {action_id}", source, line=True)
        actions.append(ActionDefinition(
            id=action_id,
            label=label or action_id,
            paper_name=paper_name or label or action_id,
            comment=_text(result.comment, f"the comment of action {action_id}", source) or "",
            category=local_name(result.category) if result.category else "Action",
            rows=action_rows,
            topologies=frozenset(topologies[iri]),
            steps=steps[iri],
            bindings=bindings,
            knowledge=knowledge,
            iri=iri,
            approach=approaches.pop() if approaches else APPROACHES[0],  # the first is the default
        ))
    if not actions:
        raise OntologyError(f"{source}: the ontology defines no actions (no class under aff:Action has an event chain)")
    actions = tuple(sorted(actions, key=lambda action: action.id))
    check_definitions(actions, source)
    return actions


def _actions(graph: Graph, source: str) -> dict[str, list]:
    """The rows of queries/actions.rq by action IRI. The action's id is the IRI's last part: raise OntologyError
    when that is empty, no valid name, or another action's id too."""
    found: dict[str, list] = defaultdict(list)
    for result in queries.run("actions", graph):
        if not isinstance(result.action, URIRef):
            raise OntologyError(f"{source}: an action is a blank node; give each action class an IRI")
        found[str(result.action)].append(result)
    named: dict[str, str] = {}
    for iri in found:
        action_id = local_name(iri)
        if not action_id:  # any other IRI's last part will do: _check_iris has refused what no IRI may hold
            raise OntologyError(f"{source}: action <{iri}> has an empty id (its IRI ends in '/' or '#'); give the "
                                "action class a name")
        if action_id in named:
            raise OntologyError(f"{source}: two actions have the id {action_id}: <{named[action_id]}> and <{iri}>; "
                                "give them different names")
        named[action_id] = iri
    return found


def _one_value_each(results: list, key: str, properties: dict[str, str], kind: str, source: str) -> None:
    """Raise OntologyError naming the node and the property when a node of the column ``key`` of query results has
    several values in one of the columns ``properties`` ({column: the property it reads}), each of which is
    single-valued (a query repeats its node for every value)."""
    values: dict[tuple, set] = defaultdict(set)
    for result in results:
        node = getattr(result, key)
        for column in properties:
            if node is not None and getattr(result, column) is not None:
                values[(node, column)].add(getattr(result, column))
    for (node, column), found in values.items():
        if len(found) > 1:
            listed = ", ".join(sorted(local_name(v) if isinstance(v, URIRef) else shown(v) for v in found))
            raise OntologyError(f"{source}: {kind} {local_name(node)} has {len(found)} values of {properties[column]} "
                                f"({listed}); give one")


#: The XML Schema datatypes of whole numbers, and of numbers (RDF 1.1 and OWL 2 name no others).
WHOLE_TYPES = frozenset(XSD[name] for name in (
    "integer", "int", "long", "short", "byte", "nonNegativeInteger", "positiveInteger", "nonPositiveInteger",
    "negativeInteger", "unsignedLong", "unsignedInt", "unsignedShort", "unsignedByte"))
NUMBER_TYPES = WHOLE_TYPES | {XSD.decimal, XSD.double, XSD.float}
# Their lexical forms, in ASCII digits (Python's int() and float() also read other scripts' digits).
WHOLE_FORM = re.compile(r"[+-]?[0-9]+\Z")
NUMBER_FORM = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?\Z")


def _number(value, what: str, source: str, whole: bool = False) -> float | int:
    """``value`` (an RDF literal or None) as a finite float, or as an int when ``whole``; raise OntologyError naming
    ``what`` and the value otherwise: missing, no literal of a numeric XML Schema datatype (a string, a boolean:
    true is no 1), a form that is no number in ASCII digits, 0.5 for a whole number, NaN, inf."""
    if value is None:
        raise OntologyError(f"{source}: {what} is missing")
    number = math.nan
    if isinstance(value, Literal) and value.datatype in (WHOLE_TYPES if whole else NUMBER_TYPES):
        form = str(value).strip()
        if (WHOLE_FORM if whole else NUMBER_FORM).match(form):
            number = int(form) if whole else float(form)
    if whole and isinstance(number, int):
        return number
    if whole or not math.isfinite(number):
        raise OntologyError(f"{source}: {what} must be a {'whole' if whole else 'finite'} number, got {shown(value)}")
    return number


def _text(value, what: str, source: str, line: bool = False) -> str | None:
    """``value`` (an RDF literal or None) as a str, or None for None; raise OntologyError naming ``what`` unless it
    is a plain literal (a string, with or without a language tag: not an IRI, a number, a date), or, with ``line``,
    unless it is one line of printable text."""
    if value is None:
        return None
    if not isinstance(value, Literal) or value.datatype not in (None, XSD.string):
        kind = "an IRI" if isinstance(value, URIRef) else "a blank node" if not isinstance(value, Literal) else \
            f"a literal of type {local_name(value.datatype)}"
        raise OntologyError(f"{source}: {what} must be a text literal, got {kind} ({shown(value)})")
    text = str(value)
    if line and not text.isprintable():
        raise OntologyError(f"{source}: {what} must be one line of printable text, got {text!r}"[:400])
    return text


def _role(value, what: str, source: str) -> str:
    """The id of the role ``value`` names (an IRI's last part), or OntologyError unless it is an IRI."""
    if not isinstance(value, URIRef):
        raise OntologyError(f"{source}: {what} must be a role (an IRI such as aff:main), got {shown(value)!r}")
    return local_name(value)


#: The roles the reasoner's interface fixes (the main the user selects, the hand of the scene), by IRI.
FIXED_ROLES = {role: str(AFF[role]) for role in FIXED_KINDS}


def _check_role_names(graph: Graph, source: str) -> None:
    """Raise OntologyError when two role IRIs share a name (their last part, which is the role's id), when a role's
    name is empty, or when a role of another namespace is named like a fixed role (main, hand)."""
    properties = (AFF.firstRole, AFF.secondRole, AFF.targetRole, AFF.bindsRole, AFF.relativeTo)
    named: dict[str, str] = {}
    for predicate in properties:
        for role in sorted(set(graph.objects(None, predicate)), key=str):
            if not isinstance(role, URIRef):
                continue  # named by the reader of its property
            name = local_name(role)
            if not is_id(name):
                raise OntologyError(f"{source}: role <{role}> has an empty name (its IRI ends in '/' or '#'); give "
                                    "the role a name")
            if name in FIXED_ROLES and str(role) != FIXED_ROLES[name]:
                raise OntologyError(f"{source}: role <{role}> is named {name}, like the reasoner's fixed role "
                                    f"aff:{name} <{FIXED_ROLES[name]}>, but is another IRI; rename it")
            if named.setdefault(name, str(role)) != str(role):
                raise OntologyError(f"{source}: two roles have the name {name}: <{named[name]}> and <{role}>; "
                                    "give them different names")


def _event_chains(graph: Graph, source: str) -> dict[str, tuple[EventChainRow, ...]]:
    """Every action's event chain rows, by action IRI."""
    results = queries.run("event_chains", graph)
    _one_value_each(results, "action", {"chain": "aff:hasEventChain"}, "action", source)
    _one_value_each(results, "row", {"firstRole": "aff:firstRole", "secondRole": "aff:secondRole"}, "row", source)
    _one_value_each(results, "cell", {"keyframe": "aff:keyframe", "symbol": "aff:hasRelation"}, "cell", source)
    cells: dict[str, dict[str, dict]] = defaultdict(dict)
    for result in results:
        action_id = local_name(result.action)
        row_name = local_name(result.row)
        if result.firstRole is None or result.secondRole is None:
            raise OntologyError(f"{source}: action {action_id}, row {row_name}: a row needs a firstRole and a "
                                "secondRole")
        where = f"action {action_id}, row {row_name}"
        row = cells[str(result.action)].setdefault(str(result.row), {
            "roles": (_role(result.firstRole, f"{where}: the firstRole", source),
                      _role(result.secondRole, f"{where}: the secondRole", source)), "cells": {}})
        if result.cell is None:
            raise OntologyError(f"{source}: action {action_id}, row {row_name} has no cells")
        symbol = None
        if result.symbol is not None:
            symbol = _text(result.symbol, f"{where}: the symbol of the relation of cell {local_name(result.cell)}",
                           source)
        if symbol not in RELATION_SYMBOLS:
            raise OntologyError(f"{source}: action {action_id}, row {row_name}: cell {local_name(result.cell)} "
                                + ("has no relation with a symbol" if symbol is None else
                                   f"has a relation whose symbol is {shown(symbol)!r}") + ", not T, N or A")
        keyframe = _number(result.keyframe, f"the keyframe of a cell of {action_id}, row {row_name}", source,
                           whole=True)
        if keyframe in row["cells"]:
            raise OntologyError(f"{source}: action {action_id}, row {row_name} has two cells at keyframe {keyframe}")
        row["cells"][keyframe] = symbol
    chains = {}
    for iri, action_rows in cells.items():
        built = []
        for row in action_rows.values():
            keyframes = sorted(row["cells"])
            if keyframes != list(range(len(keyframes))):
                raise OntologyError(f"{source}: action {local_name(iri)}, row {'-'.join(row['roles'])}: keyframes "
                                    f"{shown(keyframes)} are not 0, 1, 2, ...")
            built.append(EventChainRow(*row["roles"], tuple(row["cells"][k] for k in keyframes)))
        if len({len(row.relations) for row in built}) != 1:
            raise OntologyError(f"{source}: action {local_name(iri)}: the rows of its event chain differ in length")
        chains[iri] = tuple(sorted(built, key=lambda row: (row.first, row.second)))
    return chains


def _topologies(graph: Graph, source: str) -> dict[str, set[int]]:
    """The topologies each action permits, by action IRI."""
    results = queries.run("topologies", graph)
    _one_value_each(results, "topology", {"number": "aff:topologyNumber"}, "topology", source)
    permitted: dict[str, set[int]] = defaultdict(set)
    for result in results:
        name = local_name(result.topology)
        number = _number(result.number, f"the topologyNumber of {name} (permitted by {local_name(result.action)})",
                         source, whole=True)
        if number not in TOPOLOGY_TYPES:
            raise OntologyError(f"{source}: {name} has topologyNumber {shown(number)}, but the topologies of Fig. 4 "
                                f"are {', '.join(map(str, TOPOLOGY_TYPES))}")
        permitted[str(result.action)].add(number)
    return permitted


def _primitive_steps(graph: Graph, source: str) -> dict[str, tuple[PrimitiveStep, ...]]:
    """Every action's movement primitives in order, by action IRI."""
    results = queries.run("primitives", graph)
    _one_value_each(results, "step", {"stepIndex": "aff:stepIndex", "command": "aff:primitive",
                                      "role": "aff:targetRole", "transform": "aff:transform"}, "step", source)
    _one_value_each(results, "transform", {"direction": "aff:offsetDirection", "offset": "aff:offsetMetres"},
                    "transform", source)
    steps: dict[str, list[PrimitiveStep]] = defaultdict(list)
    for result in results:
        action_id, step_name = local_name(result.action), local_name(result.step)
        if result.command is None:
            raise OntologyError(f"{source}: action {action_id}, step {step_name} names no primitive with a command")
        command = _text(result.command, f"the command of the primitive of step {step_name}", source)
        if not is_id(command):
            raise OntologyError(f"{source}: step {step_name}: the primitive's command {shown(command)!r} is no name "
                                "(one word of printable characters)")
        transform = None
        if result.transform is not None:
            transform = _transform(result.transform, result.direction, result.offset, source)
        role = None if result.role is None else _role(result.role, f"the targetRole of step {step_name}", source)
        steps[str(result.action)].append(PrimitiveStep(
            _number(result.stepIndex, f"the stepIndex of {step_name}", source, whole=True), command, role, transform,
            str(result.step)))
    for iri, action_steps in steps.items():
        indices = [step.index for step in action_steps]
        if sorted(indices) != list(range(1, len(indices) + 1)):
            raise OntologyError(f"{source}: action {local_name(iri)}: primitive step indices {shown(sorted(indices))} "
                                "are not 1, 2, 3, ...")
    return {iri: tuple(sorted(s, key=lambda step: step.index)) for iri, s in steps.items()}


def _transform(node, direction, offset, source: str) -> Transform:
    """A move's transform T: a known offsetDirection and a finite offsetMetres, or OntologyError."""
    name = local_name(node)
    if direction is None:
        raise OntologyError(f"{source}: transform {name} lacks offsetDirection")
    direction = _text(direction, f"the offsetDirection of transform {name}", source)
    if direction not in OFFSET_DIRECTIONS:
        raise OntologyError(f"{source}: transform {name} has offsetDirection {shown(direction)!r}; give one of "
                            f"{', '.join(OFFSET_DIRECTIONS)}")
    return Transform(name, direction, _number(offset, f"offsetMetres of {name}", source))


def _binding_kind(value, role: str, source: str) -> str:
    """The id of the binding kind ``value`` names: one of the aff:BindingKind individuals the reasoner implements
    (an IRI in the ontology's namespace), or OntologyError."""
    kind = local_name(value)
    in_namespace = isinstance(value, URIRef) and str(value) == str(AFF[kind])
    if not in_namespace or kind not in BINDING_KINDS:
        named = kind if in_namespace else f"<{value}>" if isinstance(value, URIRef) else repr(shown(value))
        raise OntologyError(f"{source}: role {role} has binding kind {named}, which the reasoner does not know "
                            f"(known: aff: {', '.join(BINDING_KINDS)})")
    return kind


def _role_bindings(graph: Graph, source: str):
    """The default binding of each role, and the bindings actions override them with (by action IRI). The fixed
    roles keep their kinds (main: selected, hand: the_hand), by default and in every action."""
    defaults: dict[str, RoleBinding] = {}
    overrides: dict[str, dict[str, RoleBinding]] = defaultdict(dict)
    results = queries.run("role_bindings", graph)
    _one_value_each(results, "binding", {"role": "aff:bindsRole", "kind": "aff:bindingKind",
                                         "relativeTo": "aff:relativeTo"}, "binding", source)
    for result in results:
        where = f"binding {local_name(result.binding)}"
        role = _role(result.role, f"the bindsRole of {where}", source)
        binding = RoleBinding(role, _binding_kind(result.kind, role, source),
                              _role(result.relativeTo, f"the relativeTo of {where}", source)
                              if result.relativeTo is not None else None)
        if (binding.kind in RELATIVE_KINDS) != (binding.relative_to is not None):
            raise OntologyError(f"{source}: a {binding.kind} binding of role {binding.role} "
                                + ("needs relativeTo" if binding.kind in RELATIVE_KINDS else "takes no relativeTo"))
        owner = "" if result.action is None else f"action {local_name(result.action)}: "
        fixed = FIXED_KINDS.get(binding.role)
        if fixed is not None and binding.kind != fixed:
            raise OntologyError(f"{source}: {owner}role {binding.role} must be bound by {fixed} (the reasoner takes "
                                "the main from the selection and the hand from the scene)")
        table = defaults if result.action is None else overrides[str(result.action)]
        if binding.role in table and table[binding.role] != binding:
            raise OntologyError(f"{source}: {owner}role {binding.role} has two different bindings; give one")
        table[binding.role] = binding
    return defaults, overrides


def _bindings_for(action_id, rows, steps, defaults, overrides, source) -> tuple[RoleBinding, ...]:
    """The binding of every role the action needs (``overrides``: the action's own, by role) and of the roles those
    derive from, in binding order (reasoner.bindings.binding_order), which also finds a cycle among them."""
    def rule(role: str) -> RoleBinding:
        binding = overrides.get(role) or defaults.get(role)
        if binding is None:
            raise OntologyError(f"{source}: action {action_id} uses role {role}, which has no binding rule")
        return binding

    needed = {role for row in rows for role in (row.first, row.second)}
    needed |= {step.role for step in steps if step.role is not None}
    if "main" not in needed:
        raise OntologyError(f"{source}: action {action_id}: neither its event chain nor its primitives name the "
                            "role main, the object the user selects")
    chosen: dict[str, RoleBinding] = {}
    pending = sorted(needed)
    while pending:  # the needed roles and those they derive from (each role once, so this ends)
        role = pending.pop()
        if role not in chosen:
            chosen[role] = rule(role)
            if chosen[role].relative_to is not None:
                pending.append(chosen[role].relative_to)
    try:
        ordered = binding_order(chosen.values())
    except ValueError as error:
        raise OntologyError(f"{source}: action {action_id}: {error}") from None
    for row in rows:
        for role in (row.first, row.second):
            if chosen[role].kind == "created_by_action" and row.precondition != "A":
                raise OntologyError(f"{source}: action {action_id}: role {role} is created by the action, so its "
                                    f"precondition with {row.second if role == row.first else row.first} must be A")
    return ordered


# ---------------------------------------------------------------- the check of the definitions

def check_definitions(actions, source: str) -> None:
    """Raise OntologyError unless ``actions`` are what reading an ontology gives: a non-empty tuple of
    ActionDefinition values sorted by unique valid ids, each with rows of valid roles and T, N, A cells of one
    length, permitted topologies among 1, 2, 3, steps indexed 1, 2, ... with valid transforms, the bindings of
    every role it names in binding order (main by selected, hand by the_hand), a known approach. The one check of
    definitions: run on what the graph gave (whose readers name a problem more closely first) and on a cache
    entry, so that an entry that differs from what its ontology allows is read afresh."""
    if not isinstance(actions, tuple) or not actions:
        raise OntologyError(f"{source}: the ontology defines no actions")
    ids = [getattr(action, "id", None) for action in actions]
    if ids != sorted(set(ids), key=str):
        raise OntologyError(f"{source}: the actions are not sorted by unique ids")
    for action in actions:
        problem = _definition_problem(action)
        if problem:
            raise OntologyError(f"{source}: action {shown(getattr(action, 'id', '?'))}: {problem}")


def _is_text(value, line: bool = False) -> bool:
    return isinstance(value, str) and (not line or value.isprintable())


def is_id(value) -> bool:
    """Whether ``value`` can be the id of an action, a role or a primitive: an IRI's last part, so a non-empty str
    of printable characters that no IRI's last part lacks ('#', '/', spaces, quotes ... excluded), in any script."""
    return isinstance(value, str) and value.isprintable() and bool(value) and not NOT_IN_IRI.search(value) \
        and "#" not in value and "/" not in value


def _definition_problem(action) -> str | None:
    """What is wrong with one definition, in words, or None (see check_definitions)."""
    if type(action) is not ActionDefinition:
        return "not an action definition"
    if not is_id(action.id):
        return "its id is no valid id"
    if not (all(_is_text(v, line=True) for v in (action.label, action.paper_name, action.category))
            and _is_text(action.comment) and _is_text(action.iri)
            and (action.knowledge is None or _is_text(action.knowledge, line=True))):
        return "a label, name, comment, category, knowledge or IRI is no text"
    if action.approach not in APPROACHES:
        return f"approach {shown(action.approach)!r} is not one of {', '.join(APPROACHES)}"
    rows = action.rows
    if not (isinstance(rows, tuple) and rows and all(type(row) is EventChainRow for row in rows)):
        return "its event chain has no rows"
    for row in rows:
        if not all(is_id(role) for role in (row.first, row.second)):
            return "a row's role is no valid name"
        if not (isinstance(row.relations, tuple) and row.relations
                and all(isinstance(r, str) and r in RELATION_SYMBOLS for r in row.relations)):
            return "a row's cells are not T, N or A"
    if len({len(row.relations) for row in rows}) != 1 or list(rows) != sorted(rows, key=lambda r: (r.first, r.second)):
        return "the rows of its event chain differ in length or are out of order"
    if not (type(action.topologies) is frozenset and action.topologies
            and all(type(n) is int and n in TOPOLOGY_TYPES for n in action.topologies)):
        return f"its permitted topologies must be some of {', '.join(map(str, TOPOLOGY_TYPES))}"
    steps = action.steps
    if not (isinstance(steps, tuple) and steps and all(type(step) is PrimitiveStep for step in steps)):
        return "it has no movement primitives"
    if [step.index for step in steps] != list(range(1, len(steps) + 1)) \
            or not all(type(step.index) is int for step in steps):
        return "its primitive steps are not indexed 1, 2, 3, ..."
    for step in steps:
        if not (is_id(step.name) and _is_text(step.iri) and (step.role is None or is_id(step.role))):
            return f"step {step.index} has no valid primitive name or role"
        if step.transform is not None:
            transform = step.transform
            if type(transform) is not Transform or not _is_text(transform.name, line=True):
                return f"step {step.index} has no valid transform"
            problem = transform_problem(transform.direction, transform.offset)
            if problem or not isinstance(transform.direction, str):
                return f"step {step.index}: {problem or 'no valid transform direction'}"
    bindings = action.bindings
    if not (isinstance(bindings, tuple) and all(type(b) is RoleBinding for b in bindings)):
        return "its role bindings are not role bindings"
    by_role = {b.role: b for b in bindings}
    if len(by_role) != len(bindings):
        return "a role has two bindings"
    for binding in bindings:
        if not (is_id(binding.role) and binding.kind in BINDING_KINDS):
            return f"role {shown(binding.role)!r} has no valid binding"
        if (binding.kind in RELATIVE_KINDS) != (binding.relative_to is not None) \
                or (binding.relative_to is not None and binding.relative_to not in by_role):
            return f"role {binding.role}'s binding derives from no bound role"
        fixed = FIXED_KINDS.get(binding.role)
        if fixed is not None and binding.kind != fixed:
            return f"role {binding.role} must be bound by {fixed}"
    needed = {role for row in rows for role in (row.first, row.second)} | {s.role for s in steps if s.role}
    if "main" not in needed or not needed <= set(by_role):
        return "a role it names has no binding, or it does not name the main"
    try:
        if binding_order(bindings) != bindings:
            return "its role bindings are not in binding order"
    except (ValueError, KeyError, TypeError) as error:
        return f"its role bindings cannot be ordered ({first_line(error)})"
    for row in rows:
        for role in (row.first, row.second):
            if by_role[role].kind == "created_by_action" and row.precondition != "A":
                return f"role {role} is created by the action, so its precondition must be A"
    return None
