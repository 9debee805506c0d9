"""The SPARQL 1.1 queries of ``queries/``: read once, prepared once, run with values bound by ``initBindings``; and
a user's query, run in a process of its own under a time limit.

rdflib's SPARQL is not thread-safe: its parser (pyparsing) keeps state between parses, and a prepared query keeps
the context of its evaluation on its own expressions (``Expr.eval`` sets ``self.ctx``), so two threads running one
prepared query read each other's bindings. Every preparation and every evaluation of a shared query therefore
holds one lock (the GIL lets only one thread run Python at a time anyway)."""

from __future__ import annotations

import os
import pickle
import select
import signal
import threading
import time
from pathlib import Path
from typing import Callable

from rdflib import Graph
from rdflib.namespace import OWL, RDF, RDFS
from rdflib.plugins.sparql import prepareQuery, prepareUpdate
from rdflib.plugins.sparql.parserutils import CompValue
from rdflib.plugins.sparql.sparql import Query

from .engine import oxigraph_store
from .errors import AffordanceError, QueryError
from .inputs import first_line, quiet_rdflib
from .vocabulary import AFF

NAMESPACES = {"aff": AFF, "owl": OWL, "rdf": RDF, "rdfs": RDFS}
#: The same prefixes as text, for Oxigraph.
PREFIXES = {prefix: str(namespace) for prefix, namespace in NAMESPACES.items()}


# ontology/, queries/ and scenes/ sit beside reasoner/ both in a checkout and in an installed wheel.
PROJECT_ROOT = Path(__file__).resolve().parent.parent
QUERY_DIR = PROJECT_ROOT / "queries"

#: Held while rdflib parses a query or evaluates a shared prepared one (see the module's text).
SPARQL_LOCK = threading.RLock()
_PREPARED: dict[str, Query] = {}


def query_text(name: str) -> str:
    """Return the text of the shipped query ``queries/<name>.rq``."""
    return (QUERY_DIR / f"{name}.rq").read_text(encoding="utf-8")


def prepared(name: str) -> Query:
    """Return the shipped query ``name`` parsed and prepared (rdflib's first parse is slow, so only once)."""
    with SPARQL_LOCK:
        query = _PREPARED.get(name)
        if query is None:
            query = _PREPARED[name] = prepareQuery(query_text(name), initNs=NAMESPACES)
        return query


def run(name: str, graph: Graph, **bindings) -> list:
    """Run the shipped query ``name`` over ``graph`` with the given variables bound; return its rows (all fetched
    while the lock is held). A graph in Oxigraph runs the query's text in Oxigraph's engine (oxrdflib takes no
    query parsed by rdflib), the values still bound as values (Oxigraph's substitutions)."""
    if oxigraph_store(graph) is not None:
        return list(graph.query(query_text(name), initNs=PREFIXES, initBindings=bindings))
    with SPARQL_LOCK:
        return list(graph.query(prepared(name), initBindings=bindings))


def run_text(text: str, graph: Graph, source: str = "query"):
    """Parse and run a user's SPARQL query text over ``graph``, all its rows fetched; raise QueryError naming the
    problem. A query with a SERVICE clause is refused: it would send requests to whatever endpoint it names. No time
    limit here: see :func:`with_time_limit`."""
    return evaluate(parse_user_query(text, source), graph, source, text)


def parse_user_query(text: str, source: str = "query") -> Query:
    """A user's SPARQL query text parsed (rdflib's algebra); raise QueryError when it does not parse or calls
    another endpoint (SERVICE)."""
    with quiet_rdflib(), SPARQL_LOCK:
        try:
            query = prepareQuery(text, initNs=NAMESPACES)
        except Exception as error:  # pyparsing raises its own exception types
            if _is_update(text):
                raise QueryError(f"{source}: a SPARQL update (it would change the graph), which afford does not run: "
                                 "it only reads") from None
            raise QueryError(f"{source}: not a valid SPARQL query ({first_line(error)})") from None
    if _calls_a_service(query.algebra):
        raise QueryError(f"{source}: the query calls another endpoint (SERVICE), which afford does not do; it "
                         "queries the scene's own graph")
    return query


def query_form(query: Query) -> str:
    """The form of a parsed query in capitals, as rdflib's Result.type names it (from its algebra's SelectQuery,
    AskQuery, ConstructQuery, DescribeQuery)."""
    return query.algebra.name.replace("Query", "").upper()


def _is_update(text: str) -> bool:
    """Whether ``text`` parses as a SPARQL 1.1 update (INSERT, DELETE, LOAD, CLEAR ...)."""
    try:
        prepareUpdate(text, initNs=NAMESPACES)
    except Exception:  # noqa: BLE001  (pyparsing's exceptions: no update either)
        return False
    return True


def evaluate(query: Query, graph: Graph, source: str = "query", text: str | None = None):
    """Run the user query ``query`` (parsed from ``text``) over ``graph``, all its rows fetched; raise QueryError
    when it fails. A graph in an Oxigraph store (oxrdflib) runs the query's ``text`` in Oxigraph's engine; any other
    runs the parsed query in rdflib's."""
    native = text is not None and oxigraph_store(graph) is not None
    with quiet_rdflib(), SPARQL_LOCK:  # rdflib would log a traceback for a literal such as "2020-13-45"^^xsd:date
        try:
            result = graph.query(text, initNs=PREFIXES) if native else graph.query(query)
            if result.type == "SELECT":
                # rdflib evaluates rows lazily: fetch them here, where their errors are caught (the result keeps
                # them; not list(result), whose len() turns an error inside rdflib into "no attribute 'bindings'")
                for _ in result:
                    pass
            return result
        except RecursionError:
            raise QueryError(f"{source}: the query failed (it is nested too deeply for rdflib)") from None
        except SyntaxError as error:  # Oxigraph's parser is stricter than rdflib's (SELECT * with GROUP BY)
            raise QueryError(f"{source}: not a valid SPARQL query ({first_line(error)})") from None
        except Exception as error:  # a bad regular expression, a date out of range, a FROM graph not loaded ...
            raise QueryError(f"{source}: the query failed ({first_line(error)})") from None


def _calls_a_service(node) -> bool:
    """Whether a part of a query's algebra (rdflib's CompValue nodes, and lists of them) holds a SERVICE clause."""
    if isinstance(node, CompValue):
        return node.name == "ServiceGraphPattern" or any(_calls_a_service(value) for value in node.values())
    if isinstance(node, (list, tuple)):
        return any(_calls_a_service(value) for value in node)
    return False


#: The time limit of ``afford sparql`` by default, in seconds.
DEFAULT_TIME_LIMIT = 60.0


def with_time_limit(work: Callable[[], str], seconds: float | None, source: str) -> str:
    """The text ``work()`` returns, computed in a child process that is ended after ``seconds`` (None or 0: no
    limit); raise QueryError when it runs longer, or what it raised when that is an AffordanceError.

    A process, not a thread or an alarm: the longest queries spend their time inside C code that holds the GIL and
    checks no signal (a regular expression such as ``^(a+)+$``), which only ending the process stops. The child is
    a fork, so it has the graph without copying it; where there is no fork, the work runs here, unlimited."""
    if not seconds or not hasattr(os, "fork"):
        return work()
    read_end, write_end = os.pipe()
    child = os.fork()
    if child == 0:  # the child: do the work, send (kind, value) back, and end without Python's clean-up
        os.close(read_end)
        code = 0
        try:
            signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends the child at once; the parent says so
            try:
                answer = ("text", work())
            except AffordanceError as error:
                answer = ("error", type(error).__name__, str(error))
            except RecursionError:
                answer = ("error", "QueryError", f"{source}: the query failed (it is nested too deeply for rdflib)")
            except MemoryError:
                answer = ("error", "QueryError", f"{source}: the query failed (it needs more memory than there is)")
            data = pickle.dumps(answer)
            view = memoryview(data)
            while view:
                view = view[os.write(write_end, view):]
        except BaseException:  # noqa: BLE001  (whatever happens, the child must not return into the parent's code)
            code = 1
        finally:
            os._exit(code)
    os.close(write_end)
    chunks, deadline = [], time.monotonic() + seconds
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise QueryError(f"{source}: the query ran longer than {seconds:g} s, the time limit (--timeout "
                                 "SECONDS changes it, 0 for none)")
            ready, _, _ = select.select([read_end], [], [], left)
            if ready:
                chunk = os.read(read_end, 2**20)
                if not chunk:
                    break
                chunks.append(chunk)
    finally:
        os.close(read_end)
        try:
            os.kill(child, signal.SIGKILL)  # nothing when it has ended already
        except ProcessLookupError:
            pass
        os.waitpid(child, 0)
    try:
        answer = pickle.loads(b"".join(chunks))
    except Exception:  # the child ended before it could answer (killed from outside, out of memory)
        raise QueryError(f"{source}: the query failed (the process running it ended without an answer)") from None
    if answer[0] == "error":
        kinds = {cls.__name__: cls for cls in (QueryError, *AffordanceError.__subclasses__())}
        raise kinds.get(answer[1], QueryError)(answer[2])
    return answer[1]
