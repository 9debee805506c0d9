"""The stores a graph of the reasoner can be kept in, rdflib staying the API: Oxigraph (pyoxigraph behind rdflib's
Store interface, through oxrdflib), whose SPARQL engine answers a user's queries one to three orders faster than
rdflib's, or rdflib's own in-memory store (SimpleMemory, the same order on every run)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

import pyoxigraph as ox
from oxrdflib import OxigraphStore
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.graph import DATASET_DEFAULT_GRAPH_ID

from .rdfxml import ordered_graph
from .vocabulary import AFF

#: The engines a full graph can be built for; the first is the default.
ENGINES = ("oxigraph", "rdflib")
#: rdflib's names of RDF serialisations, and Oxigraph's formats.
OXIGRAPH_FORMATS = {"turtle": ox.RdfFormat.TURTLE, "xml": ox.RdfFormat.RDF_XML, "nt": ox.RdfFormat.N_TRIPLES}


@dataclass(frozen=True)
class Terms:
    """How the graph builders make RDF terms for one engine: rdflib's, or pyoxigraph's directly (four times faster
    to make than rdflib's, and no conversion after)."""

    iri: Callable[[str], object]
    text: Callable[[str], object]
    count: Callable[[int], object]  # an xsd:positiveInteger
    convert: Callable[[object], object]  # an rdflib term as one of these
    _vocabulary: dict = field(default_factory=dict, compare=False, repr=False)

    def aff(self, name: str):
        """The ontology's term ``aff:<name>`` (made once)."""
        found = self._vocabulary.get(name)
        if found is None:
            found = self._vocabulary[name] = self.iri(AFF + name)
        return found


_POSITIVE = "http://www.w3.org/2001/XMLSchema#positiveInteger"
RDFLIB_TERMS = Terms(URIRef, Literal, lambda n: Literal(n, datatype=URIRef(_POSITIVE)), lambda term: term)
OXIGRAPH_TERMS = Terms(ox.NamedNode, ox.Literal, lambda n: ox.Literal(str(n), datatype=ox.NamedNode(_POSITIVE)),
                       lambda term: to_oxigraph(term))


def new_graph(triples: Iterable[tuple], engine: str = "oxigraph", namespaces: Iterable[tuple] = (),
              oxigraph_triples: Iterable[ox.Triple] = ()) -> Graph:
    """An rdflib graph of ``triples`` (rdflib terms) in the store of ``engine`` (one of ENGINES), with the prefixes
    of ``namespaces`` ((prefix, namespace) pairs) bound. Oxigraph's store is filled from a stream of converted
    quads (oxrdflib's own conversion, made for single terms, takes four times longer), and from
    ``oxigraph_triples``, triples of pyoxigraph's own (only for Oxigraph)."""
    if engine == "rdflib":
        graph = ordered_graph()
        for triple in triples:
            graph.add(triple)
    elif engine == "oxigraph":
        store = ox.Store()
        store.extend(ox.Quad(s, p, o) for s, p, o in oxigraph_triples)
        store.extend(ox.Quad(to_oxigraph(s), to_oxigraph(p), to_oxigraph(o)) for s, p, o in triples)
        graph = Graph(store=OxigraphStore(store=store), identifier=DATASET_DEFAULT_GRAPH_ID, bind_namespaces="core")
    else:
        raise ValueError(f"unknown engine {engine!r} (one of {', '.join(ENGINES)})")
    for prefix, namespace in namespaces:
        graph.bind(prefix, namespace)
    return graph


def to_oxigraph(term):
    """An rdflib term (IRI, blank node, literal) as pyoxigraph's (one of pyoxigraph's as it is); a blank node keeps
    its label."""
    if isinstance(term, (ox.NamedNode, ox.BlankNode, ox.Literal)):
        return term
    if isinstance(term, URIRef):
        return ox.NamedNode(term)
    if isinstance(term, BNode):
        return ox.BlankNode(term)
    if isinstance(term, Literal):
        if term.language:
            return ox.Literal(str(term), language=term.language)
        return ox.Literal(str(term), datatype=ox.NamedNode(term.datatype) if term.datatype else None)
    raise ValueError(f"not an RDF term: {term!r}")


def oxigraph_store(graph: Graph) -> ox.Store | None:
    """The pyoxigraph store behind ``graph``, or None when it is kept elsewhere."""
    return graph.store._inner if isinstance(graph.store, OxigraphStore) else None  # oxrdflib names it so


def serialize(triples: Iterable[tuple], form: str, namespaces: Iterable[tuple] = ()) -> str:
    """``triples`` (rdflib terms) as an RDF document in the format ``form`` (rdflib's names: turtle, xml, nt), written
    by Oxigraph's serializer with the prefixes of ``namespaces``, each triple once and all sorted by their N-Triples
    form (a subject's triples stay together), so that the same triples give the same text on every run. The terms
    are written as given: they pass through no store (Oxigraph's stores keep numbers in canonical form, a
    nonNegativeInteger as an xsd:integer)."""
    unique = {ox.Triple(to_oxigraph(s), to_oxigraph(p), to_oxigraph(o)) for s, p, o in triples}
    prefixes = {prefix: str(namespace) for prefix, namespace in namespaces if prefix != "xml"}
    return ox.serialize(sorted(unique, key=str), format=OXIGRAPH_FORMATS[form], prefixes=prefixes).decode("utf-8")
