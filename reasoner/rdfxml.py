"""Reading an ontology file in RDF/XML into an rdflib graph, in bounded time and memory, with the same graph on
every run.

rdflib's RDF/XML parser is the one used, but fed differently: rdflib appends each piece of an element's text to a
string (``current.data += data``), which is quadratic when a literal arrives in many pieces (expat hands over text
piece by piece at every entity reference, ``&amp;`` included: 8.6 MB of comment took 104 s), and builds an XML
literal (``rdf:parseType="Literal"``) by re-parsing it as XML at every child element (32 KB took 85 s). So:

- a scan with expat (C, linear) first refuses what could expand or take long: a DTD entity that is external, a
  parameter entity, made of other entities or longer than ENTITY_LENGTH; an XML literal holding elements (one
  of plain text is read: its text comes in one piece); a literal longer than
  MAX_LITERAL characters, or more than MAX_TEXT characters of text in all, entities expanded; a file larger than
  MAX_ONTOLOGY_BYTES is refused before it is read;
- then rdflib's own RDF/XML handler reads the document from an expat parser that hands over each element's text
  in pieces of up to BUFFER characters (expat's ``buffer_text``), so that its appending stays linear;
- blank nodes (OWL restrictions) are labelled n1, n2, ... in the order the document gives them, so that
  ``afford export`` and ``afford sparql`` print the same labels on every run (rdflib draws random ones).
"""

from __future__ import annotations

import re
from io import BytesIO
from pathlib import Path
from xml.parsers import expat
from xml.sax import handler
from xml.sax.expatreader import ExpatParser
from xml.sax.xmlreader import InputSource

import pyoxigraph
from rdflib import BNode, Graph
from rdflib.plugins.parsers.rdfxml import ErrorHandler, RDFXMLHandler

from .errors import AffordanceError
from .inputs import first_line, shown

#: Largest ontology file read, in bytes (the shipped ontology has 0.7 MB; rdflib takes about 1 s per MB).
MAX_ONTOLOGY_BYTES = 16 * 2**20
#: Longest text of one element (a literal), in characters, entities expanded.
MAX_LITERAL = 2**20
#: Most text of a whole document, in characters, entities expanded.
MAX_TEXT = 64 * 2**20
#: Longest entity value read, in characters: an abbreviated namespace IRI is far shorter.
ENTITY_LENGTH = 1000
#: Characters of text expat hands over at once (its buffer, allocated once per parser).
BUFFER = 2**20

RDF_NS = "http://www.w3.org/1999/02/22-rdf-syntax-ns#"
XSD_NS = "http://www.w3.org/2001/XMLSchema#"
# The lexical forms of XML Schema's numeric datatypes, in ASCII digits: rdflib reads "\u0661"^^xsd:integer (an
# Arabic-Indic 1) as 1 and normalises the form away, so the form is checked here, where the text is still as given.
_WHOLE = re.compile(r"[+-]?[0-9]+\Z")
_DECIMAL = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)\Z")
# (infinities and NaN as XML Schema writes them and as rdflib does: "inf"; they are refused where a finite number is
# needed, with a message that says so)
_FLOATING = re.compile(r"([+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?|[+-]?(?i:inf|infinity)|(?i:nan))\Z")
NUMERIC_FORMS = {XSD_NS + name: _WHOLE for name in (
    "integer", "int", "long", "short", "byte", "nonNegativeInteger", "positiveInteger", "nonPositiveInteger",
    "negativeInteger", "unsignedLong", "unsignedInt", "unsignedShort", "unsignedByte")}
NUMERIC_FORMS.update({XSD_NS + "decimal": _DECIMAL, XSD_NS + "double": _FLOATING, XSD_NS + "float": _FLOATING,
                      XSD_NS + "boolean": re.compile(r"(true|false|1|0)\Z")})
_DATATYPE = RDF_NS + " datatype"
_PARSE_TYPE = RDF_NS + " parseType"  # an attribute's name as expat gives it with namespace_separator " "
_RDF_ROOT = RDF_NS + " RDF"


class _Stop(Exception):
    """Raised by a scan handler to stop reading, with what is wrong in words."""


class _Scan:
    """expat handlers that count the document's text and refuse what rdflib cannot read in bounded time."""

    def __init__(self) -> None:
        self.text = 0  # characters of text so far
        self.run = 0  # characters of the current element's text since its last child
        self.inside: list[str] = []  # what the children of each open element are: node, property or literal
        self.number: tuple[str, list[str]] | None = None  # the datatype and text of an open numeric literal

    def entity(self, name: str, parameter: bool, value: str | None, *_) -> None:
        if parameter or value is None or "&" in value or "%" in value or len(value) > ENTITY_LENGTH:
            raise _Stop(f"declares the DTD entity {shown(name)!r}, which is external, a parameter entity, made of "
                        f"other entities or longer than {ENTITY_LENGTH} characters: such entities can expand without "
                        "bound, so the reasoner does not read them")

    def start(self, name: str, attributes: dict) -> None:
        """Follow RDF/XML's striping (node elements hold property elements, which hold a node element, or property
        elements with rdf:parseType="Resource", or an XML literal with any other rdf:parseType), and stop at an
        element inside an XML literal."""
        self.run = 0
        kind = self.inside[-1] if self.inside else "rdf" if name == _RDF_ROOT else "node"
        if kind == "literal":
            raise _Stop("holds an XML literal (rdf:parseType=\"Literal\") with elements in it, which the reasoner "
                        "does not read (rdflib takes time quadratic in the elements to read one): give the text as a "
                        "plain literal")
        parse_type = attributes.get(_PARSE_TYPE)
        datatype = attributes.get(_DATATYPE)
        self.number = (datatype, []) if kind == "property" and datatype in NUMERIC_FORMS else None
        if kind == "property":
            self.inside.append("node" if parse_type in (None, "Collection") else
                               "property" if parse_type == "Resource" else "literal")
        else:
            self.inside.append("property" if kind == "node" else "node")

    def end(self, *_) -> None:
        self.run = 0
        self.inside.pop()
        if self.number is not None:
            datatype, pieces = self.number
            self.number = None
            text = "".join(pieces).strip()
            if not NUMERIC_FORMS[datatype].match(text):
                raise _Stop(f"holds the literal {shown(text)!r}^^xsd:{datatype[len(XSD_NS):]}, which is not of that "
                            "datatype's form (ASCII digits, as XML Schema writes numbers)")

    def characters(self, data: str) -> None:
        if self.number is not None:
            self.number[1].append(data)
        self.run += len(data)
        self.text += len(data)
        if self.run > MAX_LITERAL:
            raise _Stop(f"holds a literal longer than {MAX_LITERAL:,} characters (entities expanded), more than an "
                        "ontology's text needs")
        if self.text > MAX_TEXT:
            raise _Stop(f"holds more than {MAX_TEXT:,} characters of text (entities expanded)")


def scan(data: bytes, source: str, error: type[AffordanceError]) -> None:
    """Raise ``error`` if the XML document ``data`` declares an entity that could expand without bound, holds an XML
    literal with elements in it, or holds more text than MAX_LITERAL (one element) or MAX_TEXT (all). Plain abbreviations, such as the
    ``<!ENTITY owl "http://www.w3.org/2002/07/owl#">`` that Protégé writes, are read. XML that expat cannot read
    is left to the RDF/XML parser to report."""
    checks = _Scan()
    parser = expat.ParserCreate(namespace_separator=" ")
    parser.buffer_text = True
    parser.EntityDeclHandler = checks.entity
    parser.StartElementHandler = checks.start
    parser.EndElementHandler = checks.end
    parser.CharacterDataHandler = checks.characters
    try:
        parser.Parse(data, True)
    except _Stop as stopped:
        raise error(f"{source}: {stopped}") from None
    except (expat.ExpatError, LookupError, ValueError):  # not XML, or an encoding Python does not know
        pass


class _BufferingParser(ExpatParser):
    """xml.sax's expat reader with expat's text buffer on: each element's text comes in pieces of up to BUFFER
    characters, not one piece per entity reference or line (see the module's text)."""

    def reset(self) -> None:
        super().reset()
        self._parser.buffer_text = True
        self._parser.buffer_size = BUFFER


def read_rdfxml(path: Path, error: type[AffordanceError]) -> Graph:
    """The RDF graph of the RDF/XML file at ``path``, its blank nodes labelled in document order; raise ``error``
    for a file too large or holding what :func:`scan` refuses. rdflib's own errors (a file that is no RDF/XML)
    pass through: the caller says what the file is not."""
    data = checked_bytes(path, error)
    graph = Graph(store="SimpleMemory")  # dicts only: its triples come in the order parsed (Memory's come from a set)
    source = InputSource(path.resolve().as_uri())  # the base of relative IRIs, as rdflib's own parse has it
    source.setByteStream(BytesIO(data))  # the bytes scanned, not the file again
    parser = _BufferingParser()
    parser.setFeature(handler.feature_namespaces, 1)
    parser.setContentHandler(RDFXMLHandler(graph))
    parser.setErrorHandler(ErrorHandler())
    parser.parse(source)
    return relabel_blank_nodes(graph)


def read_rdfxml_triples(path: Path, error: type[AffordanceError]) -> list:
    """The triples of the RDF/XML file at ``path`` as pyoxigraph reads them (its parser, in Rust, takes some 30 ms
    for the shipped ontology where rdflib's takes 0.8 s), blank nodes labelled n1, n2, ... in the order they come;
    the same checks first as :func:`read_rdfxml`; ``error`` for a file that is no RDF/XML."""
    data = checked_bytes(path, error)
    try:
        triples = pyoxigraph.parse(data, format=pyoxigraph.RdfFormat.RDF_XML, base_iri=path.resolve().as_uri())
        labels: dict[str, pyoxigraph.BlankNode] = {}

        def label(term):
            if isinstance(term, pyoxigraph.BlankNode):
                found = labels.get(term.value)
                if found is None:
                    found = labels[term.value] = pyoxigraph.BlankNode(f"n{len(labels) + 1}")
                return found
            return term

        return [pyoxigraph.Triple(label(t.subject), t.predicate, label(t.object)) for t in triples]
    except SyntaxError as failure:
        raise error(f"{shown(path)}: not RDF/XML ({first_line(failure)})") from None


def checked_bytes(path: Path, error: type[AffordanceError]) -> bytes:
    """The bytes of the RDF/XML file at ``path``, read once; raise ``error`` for a file too large or holding what
    :func:`scan` refuses."""
    try:
        size = path.stat().st_size
        if size > MAX_ONTOLOGY_BYTES:
            raise error(f"{shown(path)}: {size:,} bytes, more than the {MAX_ONTOLOGY_BYTES:,} an ontology file may have")
        with path.open("rb") as file:
            data = file.read(MAX_ONTOLOGY_BYTES + 1)
    except OSError as failure:
        raise error(f"{shown(path)}: cannot be read ({failure.strerror or failure})") from None
    if len(data) > MAX_ONTOLOGY_BYTES:  # it grew since
        raise error(f"{shown(path)}: more than the {MAX_ONTOLOGY_BYTES:,} bytes an ontology file may have")
    scan(data, shown(path), error)
    return data


def relabel_blank_nodes(graph: Graph, ordered: bool = False) -> Graph:
    """``graph`` with its blank nodes labelled n1, n2, ... in the order its triples come (for a graph parsed into
    rdflib's SimpleMemory store: the document's order), namespace bindings kept, in rdflib's default store."""
    labels: dict[BNode, BNode] = {}

    def label(term):
        if isinstance(term, BNode):
            found = labels.get(term)
            if found is None:
                found = labels[term] = BNode(f"n{len(labels) + 1}")
            return found
        return term

    triples = [(label(s), p, label(o)) for s, p, o in (sorted(graph) if ordered else graph)]
    relabelled = ordered_graph()
    for prefix, namespace in graph.namespaces():
        relabelled.bind(prefix, namespace, override=False)
    for triple in triples:
        relabelled.add(triple)
    return relabelled


def ordered_graph() -> Graph:
    """An empty rdflib graph whose triples come back in the order they were added, on every run: rdflib's default
    store (Memory) keeps the triples of its default context in a set, whose order follows Python's string hashing,
    which differs from run to run, and the RDF/XML serializer writes them in that order."""
    return Graph(store="SimpleMemory")
