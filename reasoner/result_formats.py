"""The answer of a user's SPARQL query as ``afford sparql`` prints it: rows in the W3C SPARQL 1.1 Query Results
formats (JSON, XML, CSV, TSV) or as a table for people, a yes-no answer in each of them, and the graph of a
CONSTRUCT or DESCRIBE query as RDF (Turtle, N-Triples). The same answer gives the same bytes on every run:

- rows keep the engine's order when the query orders them (ORDER BY at its top); otherwise they are sorted by
  their terms (SPARQL leaves their order open), blank nodes counting alike;
- blank nodes are labelled b1, b2, ... in the order they are written (engines draw their labels at random);
- a graph's blank nodes are labelled by its structure (rdflib's canonical labelling), its triples sorted.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from xml.sax.saxutils import XMLGenerator
from xml.sax.xmlreader import AttributesNSImpl

import pyoxigraph
from rdflib import BNode, Graph, Literal, URIRef, Variable
from rdflib.compare import to_canonical_graph
from rdflib.plugins.sparql.parserutils import CompValue
from rdflib.plugins.sparql.results.jsonresults import termToJSON
from rdflib.query import Result

from .errors import QueryError
from .format_names import FORMATS, GRAPH_FORMATS, ROW_FORMATS
from .rdfxml import relabel_blank_nodes
from .text_table import format_table

_RDFLIB_GRAPH_FORMATS = {"turtle": "turtle", "ntriples": "nt"}
_XSD_STRING = "http://www.w3.org/2001/XMLSchema#string"
RESULTS_NAMESPACE = "http://www.w3.org/2005/sparql-results#"
XML_NAMESPACE = "http://www.w3.org/XML/1998/namespace"


@dataclass(frozen=True)
class Rows:
    """The rows of a select answer: variable names, and per row one term or None (unbound) per variable."""

    variables: tuple[str, ...]
    rows: tuple[tuple[object, ...], ...]


def check_format(kind: str, form: str | None, source: str) -> str:
    """The format to write an answer of ``kind`` in (the query's form in capitals, as rdflib's ``Result.type``):
    ``form``, or table (rows, yes-no) or turtle (graphs) when none is given; raise QueryError for a format of the
    other kind."""
    rows = kind in ("SELECT", "ASK")
    if form is None:
        return "table" if rows else "turtle"
    if form not in FORMATS:
        raise QueryError(f"--format: unknown format {form!r} (one of {', '.join(FORMATS)})")
    if rows and form in GRAPH_FORMATS:
        raise QueryError(f"{source}: --format {form} writes RDF, the answer of a construct or describe query; this "
                         f"{kind} query's answer is written as {', '.join(ROW_FORMATS[:-1])} or {ROW_FORMATS[-1]}")
    if not rows and form not in GRAPH_FORMATS:
        raise QueryError(f"{source}: this {kind} query's answer is a graph, written as {' or '.join(GRAPH_FORMATS)}, "
                         f"not {form}")
    return form


def write_answer(result: Result, algebra, form: str, namespaces=(), shorten=str) -> str:
    """rdflib's ``result`` of the query whose parsed algebra is ``algebra`` in the format ``form`` (checked by
    :func:`check_format`): a boolean, a graph (Turtle with the prefixes of ``namespaces``) or rows (``shorten``: how
    the table writes a term)."""
    if result.type == "ASK":
        return write_boolean(bool(result.askAnswer), form)
    if result.type != "SELECT":
        return write_graph(result.graph, form, namespaces)
    return write_rows(rows_of(result, orders_its_rows(algebra)), form, shorten)


def orders_its_rows(algebra) -> bool:
    """Whether a parsed query (rdflib's algebra) orders its rows: an ORDER BY under its slice, DISTINCT and
    projection (one inside a subquery orders nothing of the answer)."""
    node = algebra
    while isinstance(node, CompValue) and node.name in ("SelectQuery", "Slice", "Distinct", "Reduced", "Project"):
        node = node.get("p")
    return isinstance(node, CompValue) and node.name == "OrderBy"


def rows_of(result: Result, ordered: bool) -> Rows:
    """The rows of rdflib's select ``result``: in its order when ``ordered``, else sorted by their terms; blank nodes
    relabelled b1, b2, ... in the order they come."""
    variables = tuple(str(v) for v in result.vars)
    rows = [tuple(row) for row in result]
    if not ordered:
        rows.sort(key=lambda row: tuple(_sort_key(term) for term in row))
    labels: dict = {}

    def label(term):
        if isinstance(term, BNode):
            return labels.setdefault(term, BNode(f"b{len(labels) + 1}"))
        return plain(term)

    return Rows(variables, tuple(tuple(label(term) for term in row) for row in rows))


def plain(term):
    """``term``, a literal of datatype xsd:string written as the simple literal it is (RDF 1.1: the same term; Oxigraph
    gives the datatype, rdflib leaves it out, and the formats write the simple form)."""
    if isinstance(term, Literal) and term.datatype is not None and str(term.datatype) == _XSD_STRING:
        return Literal(str(term))
    return term


def _sort_key(term) -> tuple:
    """A total order on terms (unbound, blank node, IRI, literal), blank nodes all equal: their labels are drawn at
    random."""
    if term is None:
        return (0, "", "", "")
    if isinstance(term, BNode):
        return (1, "", "", "")
    if isinstance(term, URIRef):
        return (2, str(term), "", "")
    return (3, str(term), str(term.datatype or ""), term.language or "")


def write_rows(rows: Rows, form: str, shorten=str) -> str:
    """``rows`` in the row format ``form``; ``shorten`` writes a term for the table (prefixed names)."""
    if form == "table":
        cells = [tuple("" if term is None else shorten(term) for term in row) for row in rows.rows]
        return format_table(rows.variables, cells) + "\n"
    if form == "json":
        bindings = [{name: termToJSON(None, term) for name, term in zip(rows.variables, row) if term is not None}
                    for row in rows.rows]
        return _json({"head": {"vars": list(rows.variables)}, "results": {"bindings": bindings}})
    if form == "xml":
        return _xml(rows.variables, [[(name, term) for name, term in zip(rows.variables, row) if term is not None]
                                     for row in rows.rows])
    if form == "csv":
        return _rdflib_result(rows).serialize(format="csv", encoding="utf-8").decode("utf-8")
    if form == "tsv":
        lines = ["\t".join(f"?{name}" for name in rows.variables)]
        lines += ["\t".join("" if term is None else _ntriples(term) for term in row) for row in rows.rows]
        return "\n".join(lines) + "\n"
    raise QueryError(f"--format {form}: not a format of rows")


def write_boolean(answer: bool, form: str) -> str:
    """The answer of an ask query in the row format ``form``: the W3C's JSON and XML forms; ``true`` or ``false``
    on one line in CSV, TSV and the table (the CSV and TSV specifications define no yes-no form; Oxigraph writes
    the word too)."""
    word = "true" if answer else "false"
    if form == "json":
        return _json({"head": {}, "boolean": answer})
    if form == "xml":
        return _xml((), None, word)
    return word + ("\r\n" if form == "csv" else "\n")


def write_graph(graph: Graph, form: str, namespaces=()) -> str:
    """The graph of a construct or describe answer as Turtle or N-Triples, blank nodes labelled by the graph's
    structure and triples sorted (N-Triples: line by line), so that the same graph gives the same text; Turtle with the prefixes of
    ``namespaces`` ((prefix, namespace) pairs)."""
    simple = Graph()
    simple += ((s, p, plain(o)) for s, p, o in graph)
    found = relabel_blank_nodes(to_canonical_graph(simple), ordered=True)
    for prefix, namespace in namespaces:
        found.bind(prefix, namespace, override=False)
    text = found.serialize(format=_RDFLIB_GRAPH_FORMATS[form])
    return "".join(sorted(text.splitlines(keepends=True))) if form == "ntriples" else text


def short_term(value, graph: Graph) -> str:
    """A term as the table shows it: IRIs as prefixed names where ``graph`` binds a prefix, literals as their lexical
    form, blank nodes as _:b1, _:b2, ... (as labelled in order)."""
    if isinstance(value, BNode):
        return f"_:{value}"
    if isinstance(value, URIRef):
        try:
            return graph.namespace_manager.normalizeUri(value)
        except ValueError:
            return str(value)
    return str(value)


def _json(value) -> str:
    return json.dumps(value, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def _xml(variables, results, boolean: str | None = None) -> str:
    """The SPARQL Query Results XML document of ``variables`` and ``results`` (per row its (name, term) pairs), or of
    a ``boolean``; written with the standard library's XMLGenerator, not rdflib's writer, which writes a literal
    whose value is false (0, false) as an empty element."""
    out = io.StringIO()
    writer = XMLGenerator(out, encoding="utf-8", short_empty_elements=True)
    writer.startDocument()
    writer.startPrefixMapping(None, RESULTS_NAMESPACE)

    def element(name: str, attributes: dict | None = None, text: str | None = None, end: bool = True) -> None:
        names = {key: key[1] if key[0] is None else f"xml:{key[1]}" for key in attributes or {}}
        writer.startElementNS((RESULTS_NAMESPACE, name), name, AttributesNSImpl(attributes or {}, names))
        if text:
            writer.characters(text)
        if end:
            writer.endElementNS((RESULTS_NAMESPACE, name), name)

    element("sparql", end=False)
    element("head", end=False)
    for name in variables:
        element("variable", {(None, "name"): name})
    writer.endElementNS((RESULTS_NAMESPACE, "head"), "head")
    if boolean is not None:
        element("boolean", text=boolean)
    else:
        element("results", end=False)
        for row in results:
            element("result", end=False)
            for name, term in row:
                element("binding", {(None, "name"): name}, end=False)
                if isinstance(term, URIRef):
                    element("uri", text=str(term))
                elif isinstance(term, BNode):
                    element("bnode", text=str(term))
                elif term.language:
                    element("literal", {(XML_NAMESPACE, "lang"): term.language}, str(term))
                else:
                    element("literal", {(None, "datatype"): str(term.datatype)} if term.datatype else {}, str(term))
                writer.endElementNS((RESULTS_NAMESPACE, "binding"), "binding")
            writer.endElementNS((RESULTS_NAMESPACE, "result"), "result")
        writer.endElementNS((RESULTS_NAMESPACE, "results"), "results")
    writer.endElementNS((RESULTS_NAMESPACE, "sparql"), "sparql")
    writer.endDocument()
    return out.getvalue() + "\n"


def _rdflib_result(rows: Rows) -> Result:
    """``rows`` as rdflib's Result, for its W3C CSV serializer (IRIs whole, CRLF line ends)."""
    result = Result("SELECT")
    result.vars = [Variable(name) for name in rows.variables]
    result.bindings = [{Variable(name): term for name, term in zip(rows.variables, row) if term is not None}
                       for row in rows.rows]
    return result


def _ntriples(term) -> str:
    """A term in N-Triples form (IRIs in <>, literals quoted with escapes, typed or tagged), as TSV writes it."""
    if isinstance(term, BNode):
        return f"_:{term}"
    if isinstance(term, URIRef):
        return str(pyoxigraph.NamedNode(str(term)))
    if isinstance(term, Literal):
        if term.language:
            return str(pyoxigraph.Literal(str(term), language=term.language))
        datatype = str(term.datatype or _XSD_STRING)
        return str(pyoxigraph.Literal(str(term), datatype=pyoxigraph.NamedNode(datatype)))
    raise QueryError(f"a term of unknown kind in the answer: {type(term).__name__}")


def sparql_text(text: str, graph, source: str, form: str | None = None) -> str:
    """What ``afford sparql`` prints for the query ``text`` over ``graph`` in the format ``form`` (see
    reasoner.result_formats: rows as a table, JSON, XML, CSV or TSV; a yes-no answer in each; a graph as Turtle or
    N-Triples; None: table, or Turtle for a graph). The same query over the same graph prints the same bytes on
    every run."""
    from .queries import evaluate, parse_user_query, query_form

    query = parse_user_query(text, source)
    form = check_format(query_form(query), form, source)  # before the work
    result = evaluate(query, graph, source, text)
    # a graph is written with the queried graph's prefixes, a table's IRIs shortened by them
    return write_answer(result, query.algebra, form, graph.namespaces(),
                                lambda term: short_term(term, graph))
