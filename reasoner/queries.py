"""The SPARQL 1.1 queries of ``queries/``: read once, prepared once, run with values bound by ``initBindings``."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rdflib import Graph
from rdflib.namespace import OWL, RDF, RDFS
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.parserutils import CompValue
from rdflib.plugins.sparql.sparql import Query

from .errors import QueryError
from .inputs import first_line, quiet_rdflib
from .vocabulary import AFF

NAMESPACES = {"aff": AFF, "owl": OWL, "rdf": RDF, "rdfs": RDFS}


# ontology/, queries/ and scenes/ sit beside reasoner/ both in a checkout and in an installed wheel.
PROJECT_ROOT = Path(__file__).resolve().parent.parent
QUERY_DIR = PROJECT_ROOT / "queries"


def query_text(name: str) -> str:
    """Return the text of the shipped query ``queries/<name>.rq``."""
    return (QUERY_DIR / f"{name}.rq").read_text(encoding="utf-8")


@lru_cache(maxsize=None)
def prepared(name: str) -> Query:
    """Return the shipped query ``name`` parsed and prepared (rdflib's first parse is slow, so only once)."""
    return prepareQuery(query_text(name), initNs=NAMESPACES)


def run(name: str, graph: Graph, **bindings) -> list:
    """Run the shipped query ``name`` over ``graph`` with the given variables bound; return its rows."""
    return list(graph.query(prepared(name), initBindings=bindings))


def run_text(text: str, graph: Graph, source: str = "query"):
    """Parse and run a user's SPARQL query text over ``graph``, all its rows fetched; raise QueryError naming the
    problem. A query with a SERVICE clause is refused: it would send requests to whatever endpoint it names."""
    with quiet_rdflib():  # rdflib would log a traceback for a literal such as "2020-13-45"^^xsd:date
        try:
            query = prepareQuery(text, initNs=NAMESPACES)
        except Exception as error:  # pyparsing raises its own exception types
            raise QueryError(f"{source}: not a valid SPARQL query ({first_line(error)})") from None
        if _calls_a_service(query.algebra):
            raise QueryError(f"{source}: the query calls another endpoint (SERVICE), which afford does not do; it "
                             "queries the scene's own graph")
        try:
            result = graph.query(query)
            if result.type == "SELECT":
                # rdflib evaluates rows lazily: fetch them here, where their errors are caught (the result keeps
                # them; not list(result), whose len() turns an error inside rdflib into "no attribute 'bindings'")
                for _ in result:
                    pass
            return result
        except Exception as error:  # a bad regular expression, a date out of range, a FROM graph not loaded ...
            raise QueryError(f"{source}: the query failed ({first_line(error)})") from None


def _calls_a_service(node) -> bool:
    """Whether a part of a query's algebra (rdflib's CompValue nodes, and lists of them) holds a SERVICE clause."""
    if isinstance(node, CompValue):
        return node.name == "ServiceGraphPattern" or any(_calls_a_service(value) for value in node.values())
    if isinstance(node, (list, tuple)):
        return any(_calls_a_service(value) for value in node)
    return False
