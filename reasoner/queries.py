"""The SPARQL 1.1 queries of ``queries/``: read once, prepared once, run with values bound by ``initBindings``."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rdflib import Graph
from rdflib.namespace import OWL, RDF, RDFS
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.sparql import Query

from .errors import QueryError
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
    """Parse and run a user's SPARQL query text over ``graph``; raise QueryError naming the problem."""
    try:
        query = prepareQuery(text, initNs=NAMESPACES)
    except Exception as error:  # pyparsing raises its own exception types
        raise QueryError(f"{source}: not a valid SPARQL query ({_first_line(error)})") from None
    try:
        return graph.query(query)
    except Exception as error:
        raise QueryError(f"{source}: the query failed ({_first_line(error)})") from None


def _first_line(error: Exception) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
