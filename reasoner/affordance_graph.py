"""Inferred affordances as OWL individuals, added to one RDF graph with the ontology and the scene, so that a
user's own SPARQL query can ask, say, which objects afford grasping.

The graph grows with what it says: one aff:Affordance per main object and action, with its verdict over all the
bindings of the action's roles, the bindings under which it is permitted (aff:permittedBinding, each an aff:Binding
with its role assignments, the main and the hand left out) and the reasons of the others grouped (aff:hasDenial: one aff:Denial per reason, with the
number of bindings that fail for it). Role assignments are shared: one node per role and object of the scene.
A permitted binding of an action that object knowledge decided carries what held (aff:knowledgeUsed, in words).
Every binding with its own verdict, reasons and bound movement primitives (aff:hasBinding) on request
(``all_bindings``), and the affordances of one main only with ``main``."""

from __future__ import annotations

from itertools import chain, groupby
from typing import Iterable, Iterator

from rdflib import Graph, Namespace
from rdflib.namespace import RDF, RDFS

from .analysis import Analysis, analyse, analyse_all, check_arguments
from .engine import OXIGRAPH_TERMS, RDFLIB_TERMS, Terms, new_graph
from .knowledge import KnowledgeBase
from .object_knowledge import has_knowledge, knowledge_graph
from .results import ActionVerdict, summary_verdict
from .scene import Scene, scene_namespace, scene_node, scene_statements
from .vocabulary import AFF, FIXED_KINDS, PERMITTED

#: The roles every binding of an affordance gives the same object (the fixed roles): no binding asserts them.
SHARED_ROLES = tuple(FIXED_KINDS)


def affordance_triples(kb: KnowledgeBase, scene: Scene, analyses: Iterable[Analysis], all_bindings: bool = False,
                       terms: Terms = RDFLIB_TERMS) -> Iterator[tuple]:
    """The triples asserting the verdicts of ``analyses`` (see the module's text), made of ``terms`` (rdflib's by
    default): per main and action an aff:Affordance ``<scene>#affordance/<main>/<action>`` with aff:ofAction,
    aff:actionId, aff:forMain, aff:affordanceInScene, aff:hasVerdict (the summary), aff:bindingCount,
    aff:permittedBinding (``.../binding/<n>``, the n-th binding judged) and aff:hasDenial (``.../denial/<k>``,
    aff:reason and aff:deniedBindings); with ``all_bindings`` also aff:hasBinding for every binding, each with
    aff:hasVerdict, aff:reason and, when permitted, one aff:BoundStep per movement primitive."""
    ns = str(scene_namespace(scene.name))
    scene_iri = terms.iri(str(scene_node(scene.name)))
    a, label, aff = terms.iri(str(RDF.type)), terms.iri(str(RDFS.label)), terms.aff
    assigned: dict[tuple[str, str], object] = {}  # the role assignments asserted so far
    for analysis in analyses:
        main = terms.iri(ns + analysis.main)
        for action_id, group in groupby(analysis.actions, key=lambda entry: entry.action):
            entries = list(group)
            action = kb.action(action_id)
            name = f"{ns}affordance/{analysis.main}/{action_id}"
            node = terms.iri(name)
            verdict = summary_verdict(entries)
            yield node, a, aff("Affordance")
            yield node, label, terms.text(f"{entries[0].label} of {analysis.main}: {verdict}")
            yield node, aff("ofAction"), terms.iri(action.iri)
            yield node, aff("actionId"), terms.text(action_id)
            yield node, aff("forMain"), main
            yield node, aff("affordanceInScene"), scene_iri
            yield node, aff("hasVerdict"), aff(verdict)
            yield node, aff("bindingCount"), terms.count(len(entries))
            denials: dict[str, int] = {}  # reason -> bindings failing for it, in the order first met
            for number, entry in enumerate(entries, 1):
                binding = f"{name}/binding/{number}"
                binding_node = terms.iri(binding)
                permitted = entry.verdict == PERMITTED
                for reason in dict.fromkeys(entry.reasons):
                    denials[reason] = denials.get(reason, 0) + 1
                if permitted:
                    yield node, aff("permittedBinding"), binding_node
                if all_bindings:
                    yield node, aff("hasBinding"), binding_node
                if permitted or all_bindings:
                    yield from _binding_triples(binding_node, entry, ns, assigned, terms)
                if all_bindings:
                    yield from _judged_binding_triples(binding, entry, action, ns, terms)
            for number, (reason, count) in enumerate(denials.items(), 1):
                denial = terms.iri(f"{name}/denial/{number}")
                yield node, aff("hasDenial"), denial
                yield denial, a, aff("Denial")
                yield denial, aff("reason"), terms.text(reason)
                yield denial, aff("deniedBindings"), terms.count(count)


def _binding_triples(binding, entry: ActionVerdict, ns: str, assigned: dict, terms: Terms) -> Iterator[tuple]:
    """A binding and its role assignments (``<scene>#role/<role>/<object>``, asserted once per scene), but for the
    main and the hand, which every binding of an affordance shares (its aff:forMain, the scene's aff:Hand)."""
    aff = terms.aff
    yield binding, terms.iri(str(RDF.type)), aff("Binding")
    for role, obj in sorted(entry.bindings.items()):
        if role in SHARED_ROLES:
            continue
        assignment = assigned.get((role, obj))
        if assignment is None:
            assignment = assigned[role, obj] = terms.iri(f"{ns}role/{role}/{obj}")
            yield assignment, terms.iri(str(RDF.type)), aff("RoleAssignment")
            yield assignment, aff("assignedRole"), aff(role)
            yield assignment, aff("assignedObject"), terms.iri(ns + obj)
        yield binding, aff("hasRoleAssignment"), assignment
    for text in entry.knowledge:  # what object knowledge contributed (reasoner.object_knowledge)
        yield binding, aff("knowledgeUsed"), terms.text(text)


def _judged_binding_triples(binding: str, entry: ActionVerdict, action, ns: str, terms: Terms) -> Iterator[tuple]:
    """A binding's own verdict, reasons and bound steps (``.../binding/<n>/step/<i>``)."""
    aff, node = terms.aff, terms.iri(binding)
    yield node, aff("hasVerdict"), aff(entry.verdict)
    for reason in entry.reasons:
        yield node, aff("reason"), terms.text(reason)
    for primitive in entry.primitives:
        step = terms.iri(f"{binding}/step/{primitive.index}")
        yield step, terms.iri(str(RDF.type)), aff("BoundStep")
        yield step, aff("ofStep"), terms.iri(action.steps[primitive.index - 1].iri)
        yield step, aff("boundIndex"), terms.count(primitive.index)
        yield step, terms.iri(str(RDFS.label)), terms.text(primitive.text)
        if primitive.object is not None:
            yield step, aff("boundObject"), terms.iri(ns + primitive.object)
        yield node, aff("hasBoundStep"), step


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
    # Oxigraph reads the ontology itself (pyoxigraph's RDF/XML parser, 25 times faster than rdflib's), and the
    # affordances are made as pyoxigraph's terms directly
    triples = scene_triples(kb, scene, main, all_bindings, OXIGRAPH_TERMS)
    return new_graph((), engine, graph_namespaces(scene), chain(kb.oxigraph_triples, triples))


def full_triples(kb: KnowledgeBase, scene: Scene, main: str | None = None,
                 all_bindings: bool = False) -> Iterator[tuple]:
    """The triples of :func:`full_graph` (rdflib terms), in the order they are built."""
    rest = scene_triples(kb, scene, main, all_bindings)
    return chain(kb.graph, rest)


def scene_triples(kb: KnowledgeBase, scene: Scene, main: str | None, all_bindings: bool,
                  terms: Terms = RDFLIB_TERMS, blank_prefix: str = "") -> Iterator[tuple]:
    """The scene's triples (its object knowledge included: reasoner.object_knowledge.knowledge_graph, its blank
    nodes named from ``blank_prefix``) and its affordances', without the ontology's, made of ``terms`` (the
    arguments checked and the scene analysed first)."""
    check_arguments(kb, scene)
    analyses = analyse_all(kb, scene) if main is None else (analyse(kb, scene, main),)
    scene_part = scene_statements(scene, terms)
    if has_knowledge(scene):
        knowledge = knowledge_graph(kb, scene, blank_prefix)
        scene_part = chain(scene_part, (tuple(terms.convert(term) for term in triple) for triple in knowledge))
    return chain(scene_part, affordance_triples(kb, scene, analyses, all_bindings, terms))


def graph_namespaces(scene: Scene) -> tuple[tuple[str, Namespace], ...]:
    """The prefixes a full graph binds: aff: and scene: (the scene's own namespace)."""
    return ("aff", AFF), ("scene", scene_namespace(scene.name))
