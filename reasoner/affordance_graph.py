"""Inferred affordances as OWL individuals, added to one RDF graph with the ontology and the scene, so that a
user's own SPARQL query can ask, say, which objects afford grasping."""

from __future__ import annotations

from itertools import chain
from typing import Iterable, Iterator

from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.namespace import RDF, RDFS, XSD

from .analysis import Analysis, analyse_all, check_arguments
from .knowledge import KnowledgeBase
from .engine import new_graph
from .scene import Scene, scene_namespace, scene_node, scene_to_graph
from .vocabulary import AFF


def affordance_triples(kb: KnowledgeBase, scene: Scene, analyses: Iterable[Analysis]) -> Iterator[tuple]:
    """The triples asserting every verdict of ``analyses`` as an aff:Affordance individual.

    Each affordance has aff:ofAction (the action class), aff:actionId, aff:forMain, aff:hasVerdict
    (aff:permitted, aff:denied or aff:needs_knowledge), aff:reason literals, one aff:RoleAssignment per bound role
    and, when permitted, one aff:BoundStep per movement primitive.
    """
    ns = scene_namespace(scene.name)
    scene_iri = scene_node(scene.name)
    for analysis in analyses:
        counts: dict[str, int] = {}
        for entry in analysis.actions:
            counts[entry.action] = counts.get(entry.action, 0) + 1
            name = f"affordance/{analysis.main}/{entry.action}/{counts[entry.action]}"
            node = ns[name]
            yield node, RDF.type, AFF.Affordance
            yield node, RDFS.label, Literal(f"{entry.label} of {analysis.main}: {entry.verdict}")
            action = kb.action(entry.action)
            yield node, AFF.ofAction, URIRef(action.iri)
            yield node, AFF.actionId, Literal(entry.action)
            yield node, AFF.forMain, ns[analysis.main]
            yield node, AFF.affordanceInScene, scene_iri
            yield node, AFF.hasVerdict, AFF[entry.verdict]
            for reason in entry.reasons:
                yield node, AFF.reason, Literal(reason)
            for role, obj in sorted(entry.bindings.items()):
                assignment = ns[f"{name}/{role}"]
                yield assignment, RDF.type, AFF.RoleAssignment
                yield assignment, AFF.assignedRole, AFF[role]
                yield assignment, AFF.assignedObject, ns[obj]
                yield node, AFF.hasRoleAssignment, assignment
            for primitive in entry.primitives:
                step = ns[f"{name}/step/{primitive.index}"]
                yield step, RDF.type, AFF.BoundStep
                yield step, AFF.ofStep, URIRef(action.steps[primitive.index - 1].iri)
                yield step, AFF.boundIndex, Literal(primitive.index, datatype=XSD.positiveInteger)
                yield step, RDFS.label, Literal(primitive.text)
                if primitive.object is not None:
                    yield step, AFF.boundObject, ns[primitive.object]
                yield node, AFF.hasBoundStep, step


def add_affordances(graph: Graph, kb: KnowledgeBase, scene: Scene, analyses: Iterable[Analysis]) -> Graph:
    """Assert every verdict of ``analyses`` in ``graph`` (see :func:`affordance_triples`); return the graph."""
    graph.addN([(s, p, o, graph) for s, p, o in affordance_triples(kb, scene, analyses)])
    return graph


def full_graph(kb: KnowledgeBase, scene: Scene, engine: str = "oxigraph") -> Graph:
    """One graph holding the ontology, the scene and the affordances of every object of the scene as main, in the
    store of ``engine`` (Oxigraph by default, or rdflib's own: see reasoner.engine.ENGINES)."""
    return new_graph(full_triples(kb, scene), engine, graph_namespaces(scene))


def full_triples(kb: KnowledgeBase, scene: Scene) -> Iterator[tuple]:
    """The triples of :func:`full_graph` (rdflib terms), in the order they are built."""
    check_arguments(kb, scene)
    analyses = analyse_all(kb, scene)
    return chain(kb.graph, scene_to_graph(scene), affordance_triples(kb, scene, analyses))


def graph_namespaces(scene: Scene) -> tuple[tuple[str, Namespace], ...]:
    """The prefixes a full graph binds: aff: and scene: (the scene's own namespace)."""
    return ("aff", AFF), ("scene", scene_namespace(scene.name))
