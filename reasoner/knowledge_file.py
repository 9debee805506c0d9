"""A knowledge file: the object knowledge about a scene's objects in RDF, kept apart from the scene (docs/knowledge.md,
"A knowledge file"), in the OWL forms a scene's Turtle uses (reasoner.scene.knowledge_from_graph).

An object is named by an IRI whose last part (after ``#``, ``/`` or ``:``) is its id, or by any IRI with an
``aff:objectId``; what the file states is added to what the scene states of the same object.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from rdflib import Graph, URIRef
from rdflib.namespace import OWL, RDF

from .errors import SceneError
from .inputs import input_file, shown
from .scene import Scene, iri_tail, knowledge_from_graph, make_scene, read_rdf_file
from .vocabulary import AFF

#: The RDF syntaxes a knowledge file may be written in, by suffix (rdflib's format names).
SYNTAXES = {".ttl": "turtle", ".turtle": "turtle", ".nt": "nt", ".owl": "xml", ".rdf": "xml"}


def read_knowledge(path: str | Path, scene: Scene) -> Scene:
    """``scene`` with the object knowledge of the RDF file at ``path`` added to its objects' own; SceneError for a
    file that is missing, not valid RDF of its suffix's syntax, or about an object the scene lacks."""
    path = input_file(path, "knowledge file", SceneError)
    syntax = SYNTAXES.get(path.suffix.lower())
    if syntax is None:
        raise SceneError(f"{shown(path)}: a knowledge file is RDF, named .ttl (Turtle), .nt (N-Triples), or .owl or "
                         f".rdf (RDF/XML), not {path.suffix or 'without a suffix'}")
    graph = read_rdf_file(path, syntax)
    return with_knowledge(scene, knowledge_in_graph(graph, scene, shown(path)))


def knowledge_in_graph(graph: Graph, scene: Scene, source: str) -> dict:
    """The knowledge ``graph`` states about the objects of ``scene``, as {id: (categories, facts)}; SceneError for a
    node that names no object of the scene, or what the scene format does not read."""
    named = {node for node in graph.subjects() if isinstance(node, URIRef)}
    named |= {value for predicate, value in graph.predicate_objects()
              if isinstance(value, URIRef) and predicate != RDF.type and str(predicate).startswith(str(AFF))}
    named |= {value for predicate in (OWL.sourceIndividual, OWL.targetIndividual)
              for value in graph.objects(None, predicate)}
    ids = {}
    for node in sorted(named):
        given = graph.value(node, AFF.objectId)
        object_id = str(given) if given is not None else iri_tail(node)
        if object_id not in scene.ids:
            raise SceneError(f"{source}: states knowledge about {shown(object_id)!r} (<{shown(node)}>), which is not "
                             f"an object of scene {shown(scene.name)!r}")
        ids[node] = object_id
    return knowledge_from_graph(graph, ids, source, {RDF.type, AFF.objectId})


def with_knowledge(scene: Scene, knowledge: dict, source: str = "scene") -> Scene:
    """``scene`` with ``knowledge`` ({id: (categories, facts)}) added to its objects' categories and facts (each
    once), checked as make_scene checks a scene."""
    objects = []
    for obj in scene.objects:
        categories, facts = knowledge.get(obj.id, ((), ()))
        objects.append(dataclasses.replace(obj, categories=tuple(dict.fromkeys(obj.categories + tuple(categories))),
                                           facts=tuple(dict.fromkeys(obj.facts + tuple(facts)))))
    return make_scene(scene.name, objects, scene.touching, scene.comment, scene.clouds, source)
