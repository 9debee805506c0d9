"""A persistent store of scenes: each scene recorded with its affordances as one named graph (an aff:Observation,
whose IRI names the scene and the time it was observed), the ontology in a graph of its own, and SPARQL over all of
them (their union as the default graph). The store is an on-disk Oxigraph store in a folder (pyoxigraph, RocksDB);
rdflib stays the API of its queries (oxrdflib).

    with open_store("observations") as store:
        seen = store.add(kb, scene)                  # one transaction: the whole scene or nothing
        store.observations()                         # what it holds, oldest first
        print(store.query(text, form="csv"))         # the answer as afford sparql writes it
        store.remove(seen.graph)
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from itertools import chain
from datetime import datetime, timezone
from pathlib import Path

import pyoxigraph as ox
from oxrdflib import OxigraphStore
from rdflib import Dataset, Literal, URIRef
from rdflib.namespace import RDF, XSD

from .affordance_graph import scene_triples
from .engine import OXIGRAPH_TERMS, to_oxigraph
from .errors import StoreError
from .inputs import shown
from .knowledge import KnowledgeBase
from .queries import query_text
from .scene import Scene, scene_node
from .vocabulary import AFF, ONTOLOGY_IRI

#: The named graph that holds the ontology.
ONTOLOGY_GRAPH = ox.NamedNode(ONTOLOGY_IRI)
#: The store folder used when none is given: $XDG_DATA_HOME/affordances/store (~/.local/share/...).
DEFAULT_STORE = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share") / "affordances" / "store"


@dataclass(frozen=True)
class Observation:
    """One scene in a store: its named graph's IRI, the scene's name, when it was observed (ISO 8601, UTC) and the
    triples of its graph."""

    graph: str
    scene: str
    observed: str
    triples: int


class SceneStore:
    """An open store of scenes (see the module's text); a context manager that closes it."""

    def __init__(self, store: ox.Store, location: str) -> None:
        self._store = store
        self._view: OxigraphStore | None = None  # the rdflib store made over it, let go of when it closes
        self._dataset: Dataset | None = None
        self.location = location

    def __enter__(self) -> SceneStore:
        return self

    def __exit__(self, *_) -> None:
        self.close()

    def close(self) -> None:
        """Write what is pending and let another process open the store (RocksDB closes it when the last reference
        to it goes: this one's and the rdflib view's)."""
        self._store.flush()
        if self._view is not None:
            self._view.close()
            self._view = self._dataset = None
        del self._store

    def add(self, kb: KnowledgeBase, scene: Scene, observed: datetime | None = None,
            all_bindings: bool = False) -> Observation:
        """Record ``scene`` with its affordances as one named graph, in one transaction, the ontology's graph
        first when the store has none; ``observed``: when (default now, UTC). Raise StoreError when the store holds
        that observation already (the same scene at the same time)."""
        graph, stamp = observation_iri(scene.name, observed)
        name = ox.NamedNode(graph)
        if any(True for _ in self._store.quads_for_pattern(None, None, None, name)):
            raise already_stored(self.location, scene.name, stamp, graph)
        quads = [ox.Quad(*triple, name) for triple in observation_triples(kb, scene, graph, stamp, all_bindings)]
        count = len(quads)
        if not any(True for _ in self._store.quads_for_pattern(None, None, None, ONTOLOGY_GRAPH)):
            quads.extend(ox.Quad(*triple, ONTOLOGY_GRAPH) for triple in kb.oxigraph_triples)
        self._store.extend(quads)  # one transaction: all of it or nothing
        return Observation(graph, scene.name, stamp, count)

    def observations(self) -> tuple[Observation, ...]:
        """The scenes in the store, by the time they were observed (then by graph IRI)."""
        found = []
        for row in self._store.query(query_text("observations")):
            graph = row["graph"].value
            triples = sum(1 for _ in self._store.quads_for_pattern(None, None, None, ox.NamedNode(graph)))
            observed = time_stamp(datetime.fromisoformat(row["observed"].value))
            found.append(Observation(graph, row["name"].value, observed, triples))
        return tuple(sorted(found, key=lambda o: (o.observed, o.graph)))

    def remove(self, graph: str) -> Observation:
        """Remove the scene whose named graph is ``graph`` (an IRI, as ``observations`` gives it); raise StoreError
        for a string that is no IRI, or a graph the store does not hold."""
        name = graph_name(graph)
        found = [o for o in self.observations() if o.graph == name.value]
        if not found:
            raise StoreError(f"{shown(self.location)}: holds no scene in a graph <{shown(graph)}> (afford store list "
                             "shows what it holds)")
        self._store.remove_graph(name)
        return found[0]

    @property
    def dataset(self) -> Dataset:
        """The store as an rdflib Dataset whose default graph is the union of its graphs (for Graph.query), usable
        while the store is open."""
        if self._dataset is None:
            self._view = OxigraphStore(store=self._store)
            self._dataset = Dataset(store=self._view, default_union=True)
            self._dataset.bind("aff", AFF)
        return self._dataset

    def query(self, text: str, source: str = "query", form: str | None = None) -> str:
        """The answer of the SPARQL query ``text`` over every graph of the store (their union as the default graph;
        GRAPH ?g for one observation), written as ``afford sparql`` writes it (see reasoner.result_formats);
        QueryError for a query that is refused or fails (an update among them: the store is only read here)."""
        from .result_formats import sparql_text

        return sparql_text(text, self.dataset, source, form)


def query_store(location, text: str, source: str = "query", form: str | None = None) -> str:
    """Open the store at ``location``, answer the query ``text`` over it (see :meth:`SceneStore.query`), close it."""
    with open_store(location) as store:
        return store.query(text, source, form)


def observation_iri(scene_name: str, observed: datetime | None) -> tuple[str, str]:
    """The IRI of the named graph of a scene observed at ``observed`` (default now),
    ``urn:affordances:scene:<name>/observed/<time>``, and the time as ISO 8601 in UTC (microseconds when any)."""
    stamp = time_stamp(observed or datetime.now(timezone.utc))
    return f"{scene_node(scene_name)}/observed/{stamp}", stamp


def observed_time(given: str | None) -> datetime | None:
    """An --observed option's ISO 8601 time as an aware datetime (UTC when it names no zone), or None; StoreError
    for no ISO 8601 time."""
    if given is None:
        return None
    try:
        when = datetime.fromisoformat(given)
    except ValueError:
        raise StoreError(f"--observed: not an ISO 8601 time, such as 2026-05-01T12:00:00Z: {shown(given)!r}") from None
    return when if when.tzinfo else when.replace(tzinfo=timezone.utc)


def time_stamp(when: datetime) -> str:
    """``when`` in UTC as ISO 8601 with a Z, microseconds only when there are some (2026-05-01T12:00:00Z)."""
    return when.astimezone(timezone.utc).isoformat().replace("+00:00", "Z")


def observation_triples(kb: KnowledgeBase, scene: Scene, graph: str, stamp: str,
                        all_bindings: bool = False) -> list[tuple]:
    """What the named graph ``graph`` of a scene holds: the scene, its affordances (analysed before anything is
    written) and the aff:Observation ``graph`` itself (aff:observedScene, aff:observedAt), as tuples of pyoxigraph
    terms."""
    node = URIRef(graph)
    meta = ((node, RDF.type, AFF.Observation), (node, AFF.observedScene, scene_node(scene.name)),
            (node, AFF.observedAt, Literal(stamp, datatype=XSD.dateTime)))
    meta_triples = ((to_oxigraph(s), to_oxigraph(p), to_oxigraph(o)) for s, p, o in meta)
    # the blank nodes (of the object knowledge) named after their graph: the same name in two graphs of a store
    # would be one node in the union of them
    prefix = hashlib.sha256(graph.encode("utf-8")).hexdigest()[:16]
    return list(chain(scene_triples(kb, scene, None, all_bindings, OXIGRAPH_TERMS, prefix), meta_triples))


def already_stored(location: str, scene_name: str, stamp: str, graph: str) -> StoreError:
    """The error for a scene observed at a time the store holds already."""
    return StoreError(f"{shown(location)}: scene {shown(scene_name)!r} observed at {stamp} is in the store already "
                      f"(graph <{graph}>; afford store remove it first)")


def graph_name(graph: str) -> ox.NamedNode:
    """``graph`` as a named graph's name; StoreError when it is no IRI."""
    if not isinstance(graph, str):
        raise StoreError(f"a graph is named by an IRI (a str), got {type(graph).__name__}")
    try:
        return ox.NamedNode(graph)
    except ValueError as error:
        raise StoreError(f"<{shown(graph)}> is not an IRI ({error})") from None


def open_store(location: str | os.PathLike | None = None) -> SceneStore:
    """Open the store in the folder ``location`` (made when missing; DEFAULT_STORE by default); raise StoreError
    for a path that is a file, a folder that holds other things, one that cannot be made or written, or a store
    another process holds."""
    path = Path(DEFAULT_STORE if location is None else location)
    where = shown(path)
    if path.exists() and not path.is_dir():
        raise StoreError(f"{where}: is a file, not a store folder")
    if path.is_dir() and any(path.iterdir()) and not (path / "CURRENT").is_file():
        raise StoreError(f"{where}: is a folder that holds other files, not a store (give an empty or new folder)")
    try:
        return SceneStore(ox.Store(str(path)), str(path))
    except OSError as error:
        text = str(error)
        if "lock" in text.lower():
            raise StoreError(f"{where}: the store is held by another process (one process at a time can open "
                             "it)") from None
        raise StoreError(f"{where}: the store cannot be opened or written ({text.splitlines()[0] if text else error})"
                         ) from None
