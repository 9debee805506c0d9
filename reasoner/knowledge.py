"""The knowledge base: the action ontology parsed into one RDF graph and read, by the queries of ``queries/``,
into :class:`~reasoner.model.ActionDefinition` values. Nothing about actions is written in this code."""

from __future__ import annotations

import hashlib
import json
import os
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path
from xml.sax import SAXParseException

from rdflib import Graph
from rdflib.namespace import OWL, RDF

from . import queries
from .errors import OntologyError
from .grounding import APPROACHES
from .model import ActionDefinition, EventChainRow, PrimitiveStep, RoleBinding, Transform
from .rules import BINDING_KINDS, RELATIVE_KINDS
from .vocabulary import local_name

DEFAULT_ONTOLOGY = queries.PROJECT_ROOT / "ontology" / "manipulation.owl"

# Two roles the reasoner's interface fixes: the main object is the one selected, the hand the scene's.
FIXED_KINDS = {"main": "selected", "hand": "the_hand"}
SYMBOLS = {"T", "N", "A"}


@dataclass(frozen=True)
class KnowledgeBase:
    """Every action an ontology file defines (sorted by id), where it came from, and its RDF graph on demand."""

    source: str
    actions: tuple[ActionDefinition, ...]
    _graph: list = field(default_factory=list, repr=False, compare=False)

    @property
    def graph(self) -> Graph:
        """The ontology as an RDF graph, parsed on first use (analysis needs only the action definitions)."""
        if not self._graph:
            self._graph.append(parse_ontology(Path(self.source)))
        return self._graph[0]

    def action(self, action_id: str) -> ActionDefinition:
        """The action with this id; raise KeyError if the ontology has none."""
        for action in self.actions:
            if action.id == action_id:
                return action
        raise KeyError(action_id)


def load_knowledge_base(path: str | Path | None = None, cache: bool = True) -> KnowledgeBase:
    """Read an OWL ontology in RDF/XML (the shipped one by default); raise OntologyError if it is unusable.

    Parsing the ontology and running the queries takes about 0.6 s, so the definitions read from a file are
    cached (keyed by the file's SHA-256) under ``$XDG_CACHE_HOME/affordances``; ``cache=False`` reads afresh.
    """
    path = Path(path) if path is not None else DEFAULT_ONTOLOGY
    if not path.is_file():
        raise OntologyError(f"{path}: no such ontology file" if not path.exists() else f"{path}: not a file")
    cache_file = _cache_file(path) if cache else None
    actions = _read_cache(cache_file)
    if actions is not None:
        return KnowledgeBase(str(path), actions)
    graph = parse_ontology(path)
    actions = read_actions(graph, str(path))
    _write_cache(cache_file, actions)
    return KnowledgeBase(str(path), actions, [graph])


def _cache_file(path: Path) -> Path:
    # keyed by the ontology and by the queries that read it, so that a changed query reads afresh
    digest = hashlib.sha256(path.read_bytes())
    for query in sorted(queries.QUERY_DIR.glob("*.rq")):
        digest.update(query.read_bytes())
    digest = digest.hexdigest()[:32]
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "affordances"
    return root / f"actions-{CACHE_VERSION}-{digest}.json"


CACHE_VERSION = 4  # raise when ActionDefinition changes shape


def _read_cache(cache_file: Path | None) -> tuple[ActionDefinition, ...] | None:
    if cache_file is None or not cache_file.is_file():
        return None
    try:
        return tuple(_action_from_dict(item) for item in json.loads(cache_file.read_text(encoding="utf-8")))
    except (ValueError, KeyError, TypeError):
        return None  # a damaged cache is read afresh


def _write_cache(cache_file: Path | None, actions: tuple[ActionDefinition, ...]) -> None:
    if cache_file is None:
        return
    try:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        temporary = cache_file.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_text(json.dumps([asdict(action) for action in actions], default=sorted), encoding="utf-8")
        temporary.replace(cache_file)
    except OSError:
        pass  # no writable cache directory: every run reads the ontology afresh


def _action_from_dict(item: dict) -> ActionDefinition:
    return ActionDefinition(
        **{**item,
           "rows": tuple(EventChainRow(r["first"], r["second"], tuple(r["relations"])) for r in item["rows"]),
           "topologies": frozenset(item["topologies"]),
           "steps": tuple(PrimitiveStep(s["index"], s["name"], s["role"],
                                        Transform(**s["transform"]) if s["transform"] else None, s["iri"])
                          for s in item["steps"]),
           "bindings": tuple(RoleBinding(**b) for b in item["bindings"])})


def parse_ontology(path: Path) -> Graph:
    """Parse an RDF/XML file into a graph and check that it declares an OWL ontology."""
    graph = Graph()
    try:
        graph.parse(path, format="xml")
    except OSError as error:
        raise OntologyError(f"{path}: cannot be read ({error.strerror})") from None
    except (SAXParseException, ValueError, TypeError, AttributeError, UnicodeDecodeError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise OntologyError(f"{path}: not an OWL ontology in RDF/XML ({message})") from None
    if (None, RDF.type, OWL.Ontology) not in graph:
        raise OntologyError(f"{path}: not an OWL ontology (it declares no owl:Ontology)")
    return graph


def read_actions(graph: Graph, source: str) -> tuple[ActionDefinition, ...]:
    """Read every action's three layers and role bindings with the shipped queries, and check them."""
    rows = _event_chains(graph, source)
    topologies = _topologies(graph, source)
    steps = _primitive_steps(graph, source)
    defaults, overrides = _role_bindings(graph, source)
    results = defaultdict(list)
    for result in queries.run("actions", graph):
        results[local_name(result.action)].append(result)
    actions = []
    for action_id, found in results.items():
        result = found[0]  # an action under two categories keeps the first (sorted) one
        approaches = {str(r.approachFrom) for r in found if r.approachFrom is not None}
        if len(approaches) > 1 or not approaches <= set(APPROACHES):
            raise OntologyError(f"{source}: action {action_id} approaches from {', '.join(sorted(approaches))}; give "
                                f"one of {', '.join(APPROACHES)}")
        if action_id not in topologies:
            raise OntologyError(f"{source}: action {action_id} permits no topology (layer 2 missing)")
        if action_id not in steps:
            raise OntologyError(f"{source}: action {action_id} has no movement primitives (layer 3 missing)")
        action_rows = rows.get(action_id, ())
        if not action_rows:
            raise OntologyError(f"{source}: action {action_id}: its event chain has no rows with cells (layer 1)")
        bindings = _bindings_for(action_id, action_rows, steps[action_id], defaults, overrides, source)
        actions.append(ActionDefinition(
            id=action_id,
            label=str(result.label or action_id),
            paper_name=str(result.paperName or result.label or action_id),
            comment=str(result.comment or ""),
            category=local_name(result.category) if result.category else "Action",
            rows=action_rows,
            topologies=frozenset(topologies[action_id]),
            steps=steps[action_id],
            bindings=bindings,
            knowledge=str(result.knowledge) if result.knowledge is not None else None,
            iri=str(result.action),
            approach=approaches.pop() if approaches else APPROACHES[0],  # the first is the default
        ))
    if not actions:
        raise OntologyError(f"{source}: the ontology defines no actions (no class under aff:Action has an event chain)")
    return tuple(sorted(actions, key=lambda action: action.id))


def _number(value, kind, what: str, source: str):
    """``value`` (an RDF literal or None) as an int or float; raise OntologyError naming ``what`` otherwise."""
    try:
        if value is None:
            raise ValueError
        return kind(value)
    except (ValueError, TypeError):
        raise OntologyError(f"{source}: {what} must be a number, got {value!r}") from None


def _event_chains(graph: Graph, source: str) -> dict[str, tuple[EventChainRow, ...]]:
    cells: dict[str, dict[str, dict]] = defaultdict(dict)
    for result in queries.run("event_chains", graph):
        action_id = local_name(result.action)
        row_name = local_name(result.row)
        if result.firstRole is None or result.secondRole is None:
            raise OntologyError(f"{source}: action {action_id}, row {row_name}: a row needs a firstRole and a "
                                "secondRole")
        row = cells[action_id].setdefault(str(result.row), {
            "roles": (local_name(result.firstRole), local_name(result.secondRole)), "cells": {}})
        if result.cell is None:
            raise OntologyError(f"{source}: action {action_id}, row {row_name} has no cells")
        symbol = str(result.symbol) if result.symbol is not None else None
        if symbol not in SYMBOLS:
            raise OntologyError(f"{source}: action {action_id}, row {row_name} has a cell whose relation is "
                                f"{symbol!r}, not T, N or A")
        keyframe = _number(result.keyframe, int, f"the keyframe of a cell of {action_id}, row {row_name}", source)
        if keyframe in row["cells"]:
            raise OntologyError(f"{source}: action {action_id}, row {row_name} has two cells at keyframe {keyframe}")
        row["cells"][keyframe] = symbol
    chains = {}
    for action_id, action_rows in cells.items():
        built = []
        for row in action_rows.values():
            keyframes = sorted(row["cells"])
            if keyframes != list(range(len(keyframes))):
                raise OntologyError(f"{source}: action {action_id}, row {'-'.join(row['roles'])}: keyframes "
                                    f"{keyframes} are not 0, 1, 2, ...")
            built.append(EventChainRow(*row["roles"], tuple(row["cells"][k] for k in keyframes)))
        if len({len(row.relations) for row in built}) != 1:
            raise OntologyError(f"{source}: action {action_id}: the rows of its event chain differ in length")
        chains[action_id] = tuple(sorted(built, key=lambda row: (row.first, row.second)))
    return chains


def _topologies(graph: Graph, source: str) -> dict[str, set[int]]:
    permitted: dict[str, set[int]] = defaultdict(set)
    for result in queries.run("topologies", graph):
        action_id = local_name(result.action)
        permitted[action_id].add(_number(result.number, int, f"the topologyNumber of {local_name(result.topology)} "
                                         f"(permitted by {action_id})", source))
    return permitted


def _primitive_steps(graph: Graph, source: str) -> dict[str, tuple[PrimitiveStep, ...]]:
    steps: dict[str, list[PrimitiveStep]] = defaultdict(list)
    for result in queries.run("primitives", graph):
        action_id, step_name = local_name(result.action), local_name(result.step)
        if result.command is None:
            raise OntologyError(f"{source}: action {action_id}, step {step_name} names no primitive with a command")
        transform = None
        if result.transform is not None:
            if result.direction is None:
                raise OntologyError(f"{source}: transform {local_name(result.transform)} lacks offsetDirection")
            transform = Transform(local_name(result.transform), str(result.direction),
                                  _number(result.offset, float, f"offsetMetres of {local_name(result.transform)}",
                                          source))
        steps[action_id].append(PrimitiveStep(
            _number(result.stepIndex, int, f"the stepIndex of {step_name}", source), str(result.command),
            local_name(result.role) if result.role is not None else None, transform, str(result.step)))
    for action_id, action_steps in steps.items():
        indices = [step.index for step in action_steps]
        if sorted(indices) != list(range(1, len(indices) + 1)):
            raise OntologyError(f"{source}: action {action_id}: primitive step indices {sorted(indices)} are not "
                                "1, 2, 3, ...")
    return {action_id: tuple(sorted(s, key=lambda step: step.index)) for action_id, s in steps.items()}


def _role_bindings(graph: Graph, source: str):
    defaults: dict[str, RoleBinding] = {}
    overrides: dict[str, dict[str, RoleBinding]] = defaultdict(dict)
    for result in queries.run("role_bindings", graph):
        binding = RoleBinding(local_name(result.role), local_name(result.kind),
                              local_name(result.relativeTo) if result.relativeTo is not None else None)
        if binding.kind not in BINDING_KINDS:
            raise OntologyError(f"{source}: role {binding.role} has binding kind {binding.kind}, which the reasoner "
                                f"does not know (known: {', '.join(BINDING_KINDS)})")
        if (binding.kind in RELATIVE_KINDS) != (binding.relative_to is not None):
            raise OntologyError(f"{source}: a {binding.kind} binding of role {binding.role} "
                                + ("needs relativeTo" if binding.kind in RELATIVE_KINDS else "takes no relativeTo"))
        where = defaults if result.action is None else overrides[local_name(result.action)]
        if binding.role in where and where[binding.role] != binding:
            owner = "" if result.action is None else f"action {local_name(result.action)}: "
            raise OntologyError(f"{source}: {owner}role {binding.role} has two different bindings; give one")
        where[binding.role] = binding
    for role, kind in FIXED_KINDS.items():
        if role in defaults and defaults[role].kind != kind:
            raise OntologyError(f"{source}: role {role} must be bound by {kind} (the reasoner takes the main from "
                                "the selection and the hand from the scene)")
    return defaults, overrides


def _bindings_for(action_id, rows, steps, defaults, overrides, source) -> tuple[RoleBinding, ...]:
    """The binding of every role the action needs, ordered so that each comes after the role it derives from."""
    def rule(role: str) -> RoleBinding:
        binding = overrides[action_id].get(role) or defaults.get(role)
        if binding is None:
            raise OntologyError(f"{source}: action {action_id} uses role {role}, which has no binding rule")
        return binding

    needed = {role for row in rows for role in (row.first, row.second)}
    needed |= {step.role for step in steps if step.role is not None}
    ordered: list[RoleBinding] = []
    visiting: set[str] = set()

    def visit(role: str) -> None:
        if role in (binding.role for binding in ordered):
            return
        if role in visiting:
            raise OntologyError(f"{source}: action {action_id}: the bindings of its roles form a cycle at {role}")
        visiting.add(role)
        binding = rule(role)
        if binding.relative_to is not None:
            visit(binding.relative_to)
        ordered.append(binding)
        visiting.discard(role)

    for role in sorted(needed):
        visit(role)
    for row in rows:
        for role in (row.first, row.second):
            if rule(role).kind == "created_by_action" and row.precondition != "A":
                raise OntologyError(f"{source}: action {action_id}: role {role} is created by the action, so its "
                                    f"precondition with {row.second if role == row.first else row.first} must be A")
    return tuple(ordered)
