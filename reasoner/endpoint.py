"""A store of scenes on a triple store that runs elsewhere (Oxigraph server, Apache Jena Fuseki, GraphDB, Virtuoso):
the same operations as reasoner.store, spoken over HTTP. Queries go by the SPARQL 1.1 Protocol (POST
application/sparql-query, answers in SPARQL JSON or N-Triples, read by rdflib's parsers), scenes and the ontology by
the SPARQL 1.1 Graph Store HTTP Protocol (PUT, HEAD and DELETE of ``?graph=<IRI>``): a graph's IRI reaches the server
as a URL parameter, never inside SPARQL text. Everything the server does wrong ends in a StoreError.

    endpoint = Endpoint("http://127.0.0.1:7878/query")     # its graph store: http://127.0.0.1:7878/store
    seen = endpoint.add(kb, scene)
    print(endpoint.query(text, form="csv"))
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from datetime import datetime
from io import BytesIO
from urllib.error import HTTPError, URLError
from urllib.parse import urlencode, urlsplit, urlunsplit
from urllib.request import Request, urlopen

import pyoxigraph as ox
from rdflib import Graph
from rdflib.query import Result

from .errors import StoreError
from .inputs import first_line, shown
from .knowledge import KnowledgeBase
from .queries import parse_user_query, query_form, query_text
from .result_formats import check_format, short_term, write_answer
from .scene import Scene
from .store import (ONTOLOGY_GRAPH, Observation, already_stored, graph_name, observation_iri,
                    observation_triples, time_stamp)
from .vocabulary import AFF

#: Seconds an endpoint may take to answer one request.
DEFAULT_TIMEOUT = 30.0
_N_TRIPLES = "application/n-triples"
_SPARQL_JSON = "application/sparql-results+json"


@dataclass(frozen=True)
class Answer:
    """What a server answered: the HTTP status, the media type and the body."""

    status: int
    media_type: str
    body: bytes


class Endpoint:
    """A store of scenes behind a SPARQL endpoint (``query_url``) and its Graph Store (``store_url``; by default
    the ``store`` beside the query endpoint, as Oxigraph server lays them out: Fuseki's is ``.../data``)."""

    def __init__(self, query_url: str, store_url: str | None = None, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.query_url = _http_url(query_url, "--endpoint")
        self.store_url = _http_url(store_url, "--graph-store") if store_url else _beside(self.query_url, "store")
        self.timeout = timeout
        self.location = self.query_url

    def add(self, kb: KnowledgeBase, scene: Scene, observed: datetime | None = None,
            all_bindings: bool = False) -> Observation:
        """Record ``scene`` as one named graph (one PUT: the server writes it whole or not at all), the ontology's
        graph first when the server has none; StoreError when it holds that observation already."""
        graph, stamp = observation_iri(scene.name, observed)
        if self._has_graph(graph):
            raise already_stored(self.location, scene.name, stamp, graph)
        triples = [ox.Triple(*triple) for triple in observation_triples(kb, scene, graph, stamp, all_bindings)]
        if not self._has_graph(ONTOLOGY_GRAPH.value):
            self._put(ONTOLOGY_GRAPH.value, kb.oxigraph_triples)
        self._put(graph, triples)
        return Observation(graph, scene.name, stamp, len(triples))

    def observations(self) -> tuple[Observation, ...]:
        """The scenes the server holds, by the time they were observed."""
        sizes = {str(row["graph"]): int(row["triples"]) for row in self._select(query_text("graph_sizes"))}
        found = [Observation(str(row["graph"]), str(row["name"]), time_stamp(row["observed"].toPython()),
                             sizes.get(str(row["graph"]), 0)) for row in self._select(query_text("observations"))]
        return tuple(sorted(found, key=lambda o: (o.observed, o.graph)))

    def remove(self, graph: str) -> Observation:
        """Remove the scene in the named graph ``graph``; StoreError for no IRI or a graph the server lacks."""
        name = graph_name(graph).value
        found = [o for o in self.observations() if o.graph == name]
        if not found:
            raise StoreError(f"{shown(self.location)}: holds no scene in a graph <{shown(graph)}> (afford store "
                             "list shows what it holds)")
        self._request("DELETE", self._graph_url(name), expect=(200, 204))
        return found[0]

    def query(self, text: str, source: str = "query", form: str | None = None) -> str:
        """The answer of the SPARQL query ``text`` as ``afford sparql`` writes it; the query is checked here first
        (no update, no SERVICE), as for a local store."""
        query = parse_user_query(text, source)
        kind = query_form(query)
        form = check_format(kind, form, source)
        graph = kind not in ("SELECT", "ASK")
        answer = self._request("POST", self.query_url, text.encode("utf-8"), "application/sparql-query",
                               _N_TRIPLES if graph else _SPARQL_JSON)
        try:
            if graph:
                result = Result(kind)
                result.graph = Graph().parse(data=answer.body.decode("utf-8"), format="nt")
            else:
                result = Result.parse(BytesIO(answer.body), format="json")
        except Exception as error:  # noqa: BLE001  (rdflib's parsers raise many types for what is no result)
            raise StoreError(f"{shown(self.location)}: answered what is no SPARQL result ({first_line(error)})") from None
        names = Graph(bind_namespaces="core")
        names.bind("aff", AFF)
        return write_answer(result, query.algebra, form, names.namespaces(), lambda term: short_term(term, names))

    def _select(self, text: str) -> list:
        answer = self._request("POST", self.query_url, text.encode("utf-8"), "application/sparql-query",
                               _SPARQL_JSON)
        try:
            return list(Result.parse(BytesIO(answer.body), format="json"))
        except Exception as error:  # noqa: BLE001
            raise StoreError(f"{shown(self.location)}: answered what is no SPARQL result ({first_line(error)})") from None

    def _has_graph(self, graph: str) -> bool:
        return self._request("HEAD", self._graph_url(graph), expect=(200, 204, 404)).status != 404

    def _put(self, graph: str, triples) -> None:
        body = ox.serialize(triples, format=ox.RdfFormat.N_TRIPLES)
        self._request("PUT", self._graph_url(graph), body, _N_TRIPLES, expect=(200, 201, 204))

    def _graph_url(self, graph: str) -> str:
        return f"{self.store_url}?{urlencode({'graph': graph})}"

    def _request(self, method: str, url: str, data: bytes | None = None, content_type: str | None = None,
                 accept: str | None = None, expect=(200,)) -> Answer:
        """One HTTP request; StoreError when the server refuses, does not answer in time or answers an error."""
        headers = {key: value for key, value in (("Content-Type", content_type), ("Accept", accept)) if value}
        where = shown(self.location)
        try:
            with urlopen(Request(url, data=data, headers=headers, method=method), timeout=self.timeout) as response:
                answer = Answer(response.status, response.headers.get_content_type(), response.read())
        except HTTPError as error:
            answer = Answer(error.code, "", error.read()[:300])
        except (TimeoutError, socket.timeout):
            raise StoreError(f"{where}: no answer within {self.timeout:g} s") from None
        except URLError as error:
            reason = error.reason
            if isinstance(reason, (TimeoutError, socket.timeout)):
                raise StoreError(f"{where}: no answer within {self.timeout:g} s") from None
            if isinstance(reason, ConnectionRefusedError):
                raise StoreError(f"{where}: refuses connections (is the server running?)") from None
            raise StoreError(f"{where}: cannot be reached ({first_line(reason)})") from None
        except (OSError, ValueError) as error:  # a reset connection, a broken answer
            raise StoreError(f"{where}: the connection failed ({first_line(error)})") from None
        if answer.status not in expect:
            detail = first_line(answer.body.decode("utf-8", "replace")) if answer.body else "no text"
            raise StoreError(f"{where}: answered HTTP {answer.status} to {method} ({shown(detail)})")
        return answer


def _http_url(url: str, option: str) -> str:
    """``url`` if it is an http(s) URL with a host; StoreError saying what it is not."""
    parts = urlsplit(url) if isinstance(url, str) else None
    if parts is None or parts.scheme not in ("http", "https") or not parts.netloc or any(c in url for c in " \n\t"):
        raise StoreError(f"{option}: not an http(s) URL: {shown(url)!r}")
    return url


def _beside(url: str, name: str) -> str:
    """The URL ``name`` in the same folder as ``url`` (http://host/query -> http://host/store)."""
    parts = urlsplit(url)
    folder = parts.path.rsplit("/", 1)[0]
    return urlunsplit((parts.scheme, parts.netloc, f"{folder}/{name}", "", ""))
