"""Inferred affordances as OWL individuals, added to one RDF graph with the ontology and the scene, so that a
user's own SPARQL query can ask, say, which objects afford grasping.

The graph grows with what it says: one aff:Affordance per main object and action, with its verdict over all the
bindings of the action's roles, the bindings under which it is permitted (aff:permittedBinding, each an aff:Binding
with its role assignments, the main and the hand left out) and the reasons of the others grouped (aff:hasDenial: one aff:Denial per reason, with the
number of bindings that fail for it). Role assignments are shared: one node per role and object of the scene.
Every binding with its own verdict, reasons and bound movement primitives (aff:hasBinding) on request
(``all_bindings``), and the affordances of one main only with ``main``."""

from __future__ import annotations

from itertools import chain, groupby
from typing import Iterable, Iterator

from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.namespace import RDF, RDFS, XSD

from .analysis import Analysis, analyse, analyse_all, check_arguments
from .engine import new_graph
from .knowledge import KnowledgeBase
from .results import ActionVerdict, summary_verdict
from .scene import Scene, scene_namespace, scene_node, scene_to_graph
from .vocabulary import AFF, FIXED_KINDS, PERMITTED

#: The roles every binding of an affordance gives the same object (the fixed roles): no binding asserts them.
SHARED_ROLES = tuple(FIXED_KINDS)


def affordance_triples(kb: KnowledgeBase, scene: Scene, analyses: Iterable[Analysis],
                       all_bindings: bool = False) -> Iterator[tuple]:
    """The triples asserting the verdicts of ``analyses`` (see the module's text): per main and action an
    aff:Affordance ``<scene>#affordance/<main>/<action>`` with aff:ofAction, aff:actionId, aff:forMain,
    aff:affordanceInScene, aff:hasVerdict (the summary), aff:bindingCount, aff:permittedBinding
    (``.../binding/<n>``, the n-th binding judged) and aff:hasDenial (``.../denial/<k>``, aff:reason and
    aff:deniedBindings); with ``all_bindings`` also aff:hasBinding for every binding, each with aff:hasVerdict,
    aff:reason and, when permitted, one aff:BoundStep per movement primitive."""
    ns = scene_namespace(scene.name)
    scene_iri = scene_node(scene.name)
    assigned: set[tuple[str, str]] = set()  # the role assignments asserted so far
    for analysis in analyses:
        for action_id, group in groupby(analysis.actions, key=lambda entry: entry.action):
            entries = list(group)
            action = kb.action(action_id)
            name = f"affordance/{analysis.main}/{action_id}"
            node = ns[name]
            verdict = summary_verdict(entries)
            yield node, RDF.type, AFF.Affordance
            yield node, RDFS.label, Literal(f"{entries[0].label} of {analysis.main}: {verdict}")
            yield node, AFF.ofAction, URIRef(action.iri)
            yield node, AFF.actionId, Literal(action_id)
            yield node, AFF.forMain, ns[analysis.main]
            yield node, AFF.affordanceInScene, scene_iri
            yield node, AFF.hasVerdict, AFF[verdict]
            yield node, AFF.bindingCount, Literal(len(entries), datatype=XSD.positiveInteger)
            denials: dict[str, int] = {}  # reason -> bindings failing for it, in the order first met
            for number, entry in enumerate(entries, 1):
                binding = ns[f"{name}/binding/{number}"]
                permitted = entry.verdict == PERMITTED
                for reason in dict.fromkeys(entry.reasons):
                    denials[reason] = denials.get(reason, 0) + 1
                if permitted:
                    yield node, AFF.permittedBinding, binding
                if all_bindings:
                    yield node, AFF.hasBinding, binding
                if permitted or all_bindings:
                    yield from _binding_triples(binding, entry, ns, assigned)
                if all_bindings:
                    yield from _judged_binding_triples(binding, entry, action, ns)
            for number, (reason, count) in enumerate(denials.items(), 1):
                denial = ns[f"{name}/denial/{number}"]
                yield node, AFF.hasDenial, denial
                yield denial, RDF.type, AFF.Denial
                yield denial, AFF.reason, Literal(reason)
                yield denial, AFF.deniedBindings, Literal(count, datatype=XSD.positiveInteger)


def _binding_triples(binding: URIRef, entry: ActionVerdict, ns: Namespace, assigned: set) -> Iterator[tuple]:
    """A binding and its role assignments (``<scene>#role/<role>/<object>``, asserted once per scene), but for the
    main and the hand, which every binding of an affordance shares (its aff:forMain, the scene's aff:Hand)."""
    yield binding, RDF.type, AFF.Binding
    for role, obj in sorted(entry.bindings.items()):
        if role in SHARED_ROLES:
            continue
        assignment = ns[f"role/{role}/{obj}"]
        if (role, obj) not in assigned:
            assigned.add((role, obj))
            yield assignment, RDF.type, AFF.RoleAssignment
            yield assignment, AFF.assignedRole, AFF[role]
            yield assignment, AFF.assignedObject, ns[obj]
        yield binding, AFF.hasRoleAssignment, assignment


def _judged_binding_triples(binding: URIRef, entry: ActionVerdict, action, ns: Namespace) -> Iterator[tuple]:
    """A binding's own verdict, reasons and bound steps (``.../binding/<n>/step/<i>``)."""
    yield binding, AFF.hasVerdict, AFF[entry.verdict]
    for reason in entry.reasons:
        yield binding, AFF.reason, Literal(reason)
    for primitive in entry.primitives:
        step = URIRef(f"{binding}/step/{primitive.index}")
        yield step, RDF.type, AFF.BoundStep
        yield step, AFF.ofStep, URIRef(action.steps[primitive.index - 1].iri)
        yield step, AFF.boundIndex, Literal(primitive.index, datatype=XSD.positiveInteger)
        yield step, RDFS.label, Literal(primitive.text)
        if primitive.object is not None:
            yield step, AFF.boundObject, ns[primitive.object]
        yield binding, AFF.hasBoundStep, step


def add_affordances(graph: Graph, kb: KnowledgeBase, scene: Scene, analyses: Iterable[Analysis],
                    all_bindings: bool = False) -> Graph:
    """Assert the verdicts of ``analyses`` in ``graph`` (see :func:`affordance_triples`); return the graph."""
    graph.addN([(s, p, o, graph) for s, p, o in affordance_triples(kb, scene, analyses, all_bindings)])
    return graph


def full_graph(kb: KnowledgeBase, scene: Scene, engine: str = "oxigraph", main: str | None = None,
               all_bindings: bool = False) -> Graph:
    """One graph holding the ontology, the scene and the affordances of every object of the scene as main (of
    ``main`` only, when given), every binding enumerated with ``all_bindings``, in the store of ``engine``
    (Oxigraph by default, or rdflib's own: see reasoner.engine.ENGINES). Raise SelectionError for a ``main`` that
    is not an object of the scene."""
    if engine != "oxigraph":
        return new_graph(full_triples(kb, scene, main, all_bindings), engine, graph_namespaces(scene))
    # Oxigraph reads the ontology itself (pyoxigraph's RDF/XML parser, 25 times faster than rdflib's)
    return new_graph(scene_triples(kb, scene, main, all_bindings), engine, graph_namespaces(scene),
                     kb.oxigraph_triples)


def full_triples(kb: KnowledgeBase, scene: Scene, main: str | None = None,
                 all_bindings: bool = False) -> Iterator[tuple]:
    """The triples of :func:`full_graph` (rdflib terms), in the order they are built."""
    rest = scene_triples(kb, scene, main, all_bindings)
    return chain(kb.graph, rest)


def scene_triples(kb: KnowledgeBase, scene: Scene, main: str | None, all_bindings: bool) -> Iterator[tuple]:
    """The scene's triples and its affordances' (the arguments checked and the scene analysed first), without the
    ontology's."""
    check_arguments(kb, scene)
    analyses = analyse_all(kb, scene) if main is None else (analyse(kb, scene, main),)
    return chain(scene_to_graph(scene), affordance_triples(kb, scene, analyses, all_bindings))


def graph_namespaces(scene: Scene) -> tuple[tuple[str, Namespace], ...]:
    """The prefixes a full graph binds: aff: and scene: (the scene's own namespace)."""
    return ("aff", AFF), ("scene", scene_namespace(scene.name))
