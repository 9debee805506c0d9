"""Inferred affordances as OWL individuals, added to one RDF graph with the ontology and the scene, so that a
user's own SPARQL query can ask, say, which objects afford grasping.

The graph grows with what it says: one aff:Affordance per main object and action, with its verdict over all the
bindings of the action's roles, the bindings under which it is permitted (aff:permittedBinding, each an aff:Binding
with its role assignments, the main and the hand left out, one node per action and role assignments shared by the
affordances of every main) and the reasons of the others grouped (aff:hasDenial: one aff:Denial per reason, with
the number of bindings that fail for it). Role assignments are shared: one node per role and object of the scene.
A permitted binding of an action that object knowledge decided is the affordance's own and carries what held
(aff:knowledgeUsed, in words). Every binding with its own verdict, reasons and bound movement primitives
(aff:hasBinding) on request (``all_bindings``), and the affordances of one main only with ``main``."""

from __future__ import annotations

from itertools import chain, groupby, repeat
from typing import Iterable, Iterator

from rdflib import Graph, Namespace
from rdflib.namespace import RDF, RDFS

from .analysis import Analysis, AnalysisSummary, analyse, analyse_all, check_arguments, summarise
from .engine import OXIGRAPH_TERMS, RDFLIB_TERMS, Terms, new_graph
from .knowledge import KnowledgeBase
from .object_knowledge import has_knowledge, knowledge_graph
from .results import ActionVerdict
from .scene import Scene, scene_namespace, scene_node, scene_statements
from .vocabulary import AFF, FIXED_KINDS, PERMITTED

#: The roles every binding of an affordance gives the same object (the fixed roles): no binding asserts them.
SHARED_ROLES = tuple(FIXED_KINDS)


def affordance_triples(kb: KnowledgeBase, scene: Scene, summaries: Iterable[AnalysisSummary],
                       analyses: Iterable[Analysis] | None = None, terms: Terms = RDFLIB_TERMS) -> Iterator[tuple]:
    """The triples asserting the verdicts of ``summaries`` (their permitted bindings listed: reasoner.analysis.
    summarise with ``list_permitted``; see the module's text), made of ``terms`` (rdflib's by default): per main and
    action an aff:Affordance ``<scene>#affordance/<main>/<action>`` with aff:ofAction, aff:actionId, aff:forMain,
    aff:affordanceInScene, aff:hasVerdict (the summary), aff:bindingCount, aff:permittedBinding
    (``<scene>#binding/<action>/<role>/<object>/...``, or ``<affordance>/binding/<n>``, the n-th binding judged, for
    one that object knowledge decided) and aff:hasDenial (``.../denial/<k>``, aff:reason and aff:deniedBindings).
    With ``analyses`` (the same mains' analyses, in the same order) also aff:hasBinding for every binding
    (``<affordance>/binding/<n>``), each with its role assignments, aff:hasVerdict, aff:reason and, when permitted,
    one aff:BoundStep per movement primitive."""
    ns = str(scene_namespace(scene.name))
    scene_iri = terms.iri(str(scene_node(scene.name)))
    a, label, aff = terms.iri(str(RDF.type)), terms.iri(str(RDFS.label)), terms.aff
    assigned: dict[tuple[str, str], object] = {}  # the role assignments asserted so far
    shared: dict[tuple, object] = {}  # the permitted bindings asserted so far, by action and role assignments
    for summary, analysis in zip(summaries, repeat(None) if analyses is None else analyses):
        main = terms.iri(ns + summary.main)
        listed = None if analysis is None else groupby(analysis.actions, key=lambda entry: entry.action)
        for counted in summary.actions:
            action = kb.action(counted.action)
            name = f"{ns}affordance/{summary.main}/{counted.action}"
            node = terms.iri(name)
            yield node, a, aff("Affordance")
            yield node, label, terms.text(f"{counted.label} of {summary.main}: {counted.verdict}")
            yield node, aff("ofAction"), terms.iri(action.iri)
            yield node, aff("actionId"), terms.text(counted.action)
            yield node, aff("forMain"), main
            yield node, aff("affordanceInScene"), scene_iri
            yield node, aff("hasVerdict"), aff(counted.verdict)
            yield node, aff("bindingCount"), terms.count(counted.bindings)
            for permitted in counted.permitted_bindings:
                if permitted.knowledge:  # the affordance's own: the knowledge that held is about its main
                    binding = terms.iri(f"{name}/binding/{permitted.index}")
                    yield from _binding_triples(binding, permitted.bindings, permitted.knowledge, ns, assigned, terms)
                else:
                    binding = yield from _shared_binding(counted.action, permitted.bindings, ns, shared, assigned,
                                                         terms)
                yield node, aff("permittedBinding"), binding
            if listed is not None:
                for number, entry in enumerate(next(listed)[1], 1):
                    judged = f"{name}/binding/{number}"
                    yield node, aff("hasBinding"), terms.iri(judged)
                    if not (entry.verdict == PERMITTED and entry.knowledge):  # else asserted above
                        yield from _binding_triples(terms.iri(judged), entry.bindings, entry.knowledge, ns, assigned,
                                                    terms)
                    yield from _judged_binding_triples(judged, entry, action, ns, terms)
            for number, (reason, count) in enumerate(counted.denials, 1):
                denial = terms.iri(f"{name}/denial/{number}")
                yield node, aff("hasDenial"), denial
                yield denial, a, aff("Denial")
                yield denial, aff("reason"), terms.text(reason)
                yield denial, aff("deniedBindings"), terms.count(count)


def _shared_binding(action: str, bindings: dict[str, str], ns: str, shared: dict, assigned: dict, terms: Terms):
    """The node of a permitted binding that object knowledge did not decide, ``<scene>#binding/<action>/<role>/
    <object>/...`` (its role assignments, sorted by role, the main and the hand left out): one per action and role
    assignments, shared by the affordances of every main permitted under it, its triples yielded the first time
    (a generator's return value)."""
    roles = tuple((role, obj) for role, obj in sorted(bindings.items()) if role not in SHARED_ROLES)
    node = shared.get((action, roles))
    if node is None:
        node = shared[action, roles] = terms.iri(f"{ns}binding/{action}" + "".join(f"/{r}/{o}" for r, o in roles))
        yield from _binding_triples(node, bindings, (), ns, assigned, terms)
    return node


def _binding_triples(binding, bindings: dict[str, str], knowledge: tuple[str, ...], ns: str, assigned: dict,
                     terms: Terms) -> Iterator[tuple]:
    """A binding and its role assignments (``<scene>#role/<role>/<object>``, asserted once per scene), but for the
    main and the hand, which every binding of an affordance shares (its aff:forMain, the scene's aff:Hand), and the
    object ``knowledge`` that held for it (aff:knowledgeUsed: reasoner.object_knowledge)."""
    aff = terms.aff
    yield binding, terms.iri(str(RDF.type)), aff("Binding")
    for role, obj in sorted(bindings.items()):
        if role in SHARED_ROLES:
            continue
        assignment = assigned.get((role, obj))
        if assignment is None:
            assignment = assigned[role, obj] = terms.iri(f"{ns}role/{role}/{obj}")
            yield assignment, terms.iri(str(RDF.type)), aff("RoleAssignment")
            yield assignment, aff("assignedRole"), aff(role)
            yield assignment, aff("assignedObject"), terms.iri(ns + obj)
        yield binding, aff("hasRoleAssignment"), assignment
    for text in knowledge:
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
    if main is None:
        summaries = analyse_all(kb, scene, summarised=True, list_permitted=True)
        analyses = analyse_all(kb, scene) if all_bindings else None
    else:
        summaries = (summarise(kb, scene, main, list_permitted=True),)
        analyses = (analyse(kb, scene, main),) if all_bindings else None
    scene_part = scene_statements(scene, terms)
    if has_knowledge(scene):
        knowledge = knowledge_graph(kb, scene, blank_prefix)
        scene_part = chain(scene_part, (tuple(terms.convert(term) for term in triple) for triple in knowledge))
    return chain(scene_part, affordance_triples(kb, scene, summaries, analyses, terms))


def graph_namespaces(scene: Scene) -> tuple[tuple[str, Namespace], ...]:
    """The prefixes a full graph binds: aff: and scene: (the scene's own namespace)."""
    return ("aff", AFF), ("scene", scene_namespace(scene.name))
