"""afford sparql's answers in the W3C SPARQL 1.1 Query Results formats, read back by parsers that are not the
writers' (the json module, xml.etree, the csv module, pyoxigraph's N-Triples parser): JSON, XML, CSV and TSV rows,
yes-no answers in each, graphs as Turtle and N-Triples, the order of rows, and the same bytes on every run."""

import csv
import io
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import pyoxigraph
import pytest

from conftest import ROOT, SCENES
from reasoner.affordance_graph import full_graph
from reasoner.cli import main
from reasoner.result_formats import sparql_text
from reasoner.errors import QueryError
from reasoner.scene import make_scene, SceneObject

AFF = "https://w3id.org/manipulation-affordances/ontology#"
XSD = "http://www.w3.org/2001/XMLSchema#"
RESULTS = "{http://www.w3.org/2005/sparql-results#}"
XML_LANG = "{http://www.w3.org/XML/1998/namespace}lang"
COMMENT = 'a "quoted", tabbed\tcomment,\non two lines; é ☃'
SCENE_IRI = "urn:affordances:scene:formats"

ROWS = f"""PREFIX aff: <{AFF}>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
SELECT ?object ?iri ?comment ?length ?tagged ?blank ?unbound WHERE {{
  ?iri aff:objectId ?object .
  FILTER(?object != "hand")
  OPTIONAL {{ ?iri rdfs:comment ?comment }}
  BIND(STRLEN(?object) AS ?length)
  BIND(STRLANG(?object, "en") AS ?tagged)
  BIND(BNODE(?object) AS ?blank)
}} ORDER BY ?object"""
VARIABLES = ["object", "iri", "comment", "length", "tagged", "blank", "unbound"]


@pytest.fixture(scope="module")
def graph(kb):
    """The graph afford sparql queries, for a scene of a table, a box and a cup with a comment full of separators."""
    scene = make_scene("formats", [SceneObject("table"), SceneObject("box", on="table"),
                                   SceneObject("cup", on="table", comment=COMMENT)])
    return full_graph(kb, scene)


def test_json_rows_have_the_specifications_shape(graph):
    answer = json.loads(sparql_text(ROWS, graph, "q", "json"))
    assert list(answer) == ["head", "results"] and answer["head"] == {"vars": VARIABLES}
    bindings = answer["results"]["bindings"]
    assert [row["object"] for row in bindings] == [{"type": "literal", "value": name} for name in ("box", "cup",
                                                                                                   "table")]
    cup = bindings[1]
    assert "unbound" not in cup and "comment" not in bindings[0]  # unbound variables are left out of a binding
    assert cup["iri"] == {"type": "uri", "value": f"{SCENE_IRI}#cup"}
    assert cup["comment"] == {"type": "literal", "value": COMMENT}
    assert cup["length"] == {"type": "literal", "value": "3", "datatype": XSD + "integer"}
    assert cup["tagged"] == {"type": "literal", "value": "cup", "xml:lang": "en"}
    assert [row["blank"] for row in bindings] == [{"type": "bnode", "value": f"b{n}"} for n in (1, 2, 3)]


def test_xml_rows_have_the_specifications_shape(graph):
    root = ElementTree.fromstring(sparql_text(ROWS, graph, "q", "xml").encode("utf-8"))
    assert root.tag == RESULTS + "sparql"
    assert [v.get("name") for v in root.find(RESULTS + "head")] == VARIABLES
    results = root.find(RESULTS + "results").findall(RESULTS + "result")
    assert len(results) == 3
    cup = {binding.get("name"): binding[0] for binding in results[1].findall(RESULTS + "binding")}
    assert set(cup) == set(VARIABLES) - {"unbound"}
    assert (cup["object"].tag, cup["object"].text) == (RESULTS + "literal", "cup")
    assert (cup["iri"].tag, cup["iri"].text) == (RESULTS + "uri", f"{SCENE_IRI}#cup")
    assert cup["comment"].text == COMMENT and not cup["comment"].attrib
    assert cup["length"].get("datatype") == XSD + "integer" and cup["length"].text == "3"
    assert cup["tagged"].get(XML_LANG) == "en"
    assert (cup["blank"].tag, cup["blank"].text) == (RESULTS + "bnode", "b2")


def test_csv_writes_iris_whole_and_values_plain_with_crlf_line_ends(graph):
    text = sparql_text(ROWS, graph, "q", "csv")
    assert text.startswith(",".join(VARIABLES) + "\r\n") and text.endswith("\r\n")
    rows = list(csv.reader(io.StringIO(text, newline="")))
    assert rows[0] == VARIABLES and len(rows) == 4
    assert rows[2] == ["cup", f"{SCENE_IRI}#cup", COMMENT, "3", "cup", "_:b2", ""]
    assert rows[1][2] == "" and rows[1][1] == f"{SCENE_IRI}#box"


def test_tsv_writes_terms_in_ntriples_form_one_line_per_row(graph):
    text = sparql_text(ROWS, graph, "q", "tsv")
    lines = text.split("\n")
    assert lines[-1] == "" and len(lines) == 5  # a header, three rows, the last line's end
    assert lines[0].split("\t") == [f"?{name}" for name in VARIABLES]
    cup = lines[2].split("\t")  # a tab or line break inside a literal is escaped
    assert cup[:2] == ['"cup"', f"<{SCENE_IRI}#cup>"]
    assert cup[2] == '"a \\"quoted\\", tabbed\\tcomment,\\non two lines; é ☃"'
    assert cup[3:] == [f'"3"^^<{XSD}integer>', '"cup"@en', "_:b2", ""]
    for field in cup[:6]:  # each term reads back as what the JSON answer says it is
        pyoxigraph.parse(f"<urn:s> <urn:p> {field} .", format=pyoxigraph.RdfFormat.N_TRIPLES)


@pytest.mark.parametrize("form, expected", [("json", None), ("xml", None), ("csv", "true\r\n"), ("tsv", "true\n"),
                                            ("table", "true\n")])
def test_an_ask_query_answers_a_boolean_in_each_format(graph, form, expected):
    text = sparql_text(f"ASK {{ ?cup <{AFF}objectId> \"cup\" }}", graph, "q", form)
    no = sparql_text(f"ASK {{ ?cup <{AFF}objectId> \"mug\" }}", graph, "q", form)
    if form == "json":
        assert json.loads(text) == {"head": {}, "boolean": True} and json.loads(no)["boolean"] is False
    elif form == "xml":
        root = ElementTree.fromstring(text.encode("utf-8"))
        assert root.find(RESULTS + "head") is not None and root.find(RESULTS + "boolean").text == "true"
        assert ElementTree.fromstring(no.encode("utf-8")).find(RESULTS + "boolean").text == "false"
    else:
        assert text == expected and no == expected.replace("true", "false")


CONSTRUCT = f"""PREFIX aff: <{AFF}>
CONSTRUCT {{ ?o aff:seenAs [ aff:name ?id ] }} WHERE {{ ?o aff:objectId ?id FILTER(?id != "hand") }}"""


@pytest.mark.parametrize("form, syntax", [("turtle", pyoxigraph.RdfFormat.TURTLE),
                                          ("ntriples", pyoxigraph.RdfFormat.N_TRIPLES)])
def test_a_construct_query_answers_rdf(graph, form, syntax):
    text = sparql_text(CONSTRUCT, graph, "q", form)
    triples = list(pyoxigraph.parse(text, format=syntax))
    names = sorted(t.object.value for t in triples if t.predicate.value == AFF + "name")
    assert len(triples) == 6 and names == ["box", "cup", "table"]
    if form == "ntriples":
        assert text.splitlines() == sorted(text.splitlines()) and "_:n1 " in text


def test_a_describe_query_answers_rdf(graph):
    text = sparql_text(f"DESCRIBE <{SCENE_IRI}#cup>", graph, "q", "ntriples")
    subjects = {t.subject.value for t in pyoxigraph.parse(text, format=pyoxigraph.RdfFormat.N_TRIPLES)}
    assert subjects == {f"{SCENE_IRI}#cup"}


@pytest.mark.parametrize("query, form, message", [
    (CONSTRUCT, "json", "this CONSTRUCT query's answer is a graph, written as turtle or ntriples, not json"),
    (ROWS, "turtle", "--format turtle writes RDF, the answer of a construct or describe query; this SELECT query"),
    ("ASK {}", "ntriples", "this ASK query's answer is written as table, json, xml, csv or tsv"),
])
def test_a_format_of_the_other_kind_of_answer_is_refused(graph, query, form, message):
    with pytest.raises(QueryError, match="^q: .*" + message.replace("(", r"\(").replace(")", r"\)")):
        sparql_text(query, graph, "q", form)


def test_the_command_line_refuses_a_format_of_the_other_kind_with_exit_2(tmp_path, capsys):
    query = tmp_path / "c.rq"
    query.write_text(CONSTRUCT)
    assert main(["sparql", str(SCENES / "scene1.json"), str(query), "--format", "csv"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "not csv" in captured.err


def test_rows_keep_the_queries_order_and_are_sorted_when_it_gives_none(graph):
    ids = f"SELECT ?id WHERE {{ ?o <{AFF}objectId> ?id }}"
    assert sparql_text(ids, graph, "q", "csv").split() == ["id", "box", "cup", "hand", "table"]
    assert sparql_text(ids + " ORDER BY DESC(?id)", graph, "q", "csv").split() == ["id", "table", "hand", "cup",
                                                                                  "box"]
    limited = f"SELECT DISTINCT ?id WHERE {{ ?o <{AFF}objectId> ?id }} ORDER BY DESC(?id) LIMIT 2"
    assert sparql_text(limited, graph, "q", "tsv").split() == ["?id", '"table"', '"hand"']
    inner = f"SELECT ?id WHERE {{ {{ SELECT ?id WHERE {{ ?o <{AFF}objectId> ?id }} ORDER BY DESC(?id) }} }}"
    assert sparql_text(inner, graph, "q", "csv").split() == ["id", "box", "cup", "hand", "table"]


RUNS = """import sys
from reasoner.affordance_graph import full_graph
from reasoner.result_formats import sparql_text
from reasoner.knowledge import load_knowledge_base
from reasoner.scene import read_scene
graph = full_graph(load_knowledge_base(), read_scene("scenes/scene2.json"))
rows = open("queries/examples/permitted_actions_on_the_apple.rq").read()
unordered = "SELECT ?s ?o WHERE { ?s <http://www.w3.org/2000/01/rdf-schema#subClassOf> ?o }"
construct = "CONSTRUCT { _:x <urn:about> ?a } WHERE { ?a a <%sAffordance> }"
for form in ("table", "json", "xml", "csv", "tsv"):
    sys.stdout.write(sparql_text(rows, graph, "q", form) + sparql_text(unordered, graph, "q", form))
for form in ("turtle", "ntriples"):
    sys.stdout.write(sparql_text(construct, graph, "q", form))
""" % AFF


def test_every_format_gives_the_same_bytes_on_every_run():
    outputs = {subprocess.run([sys.executable, "-c", RUNS], capture_output=True, cwd=ROOT, check=True,
                              env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")}
    assert len(outputs) == 1 and b"_:b1" in outputs.pop()


@pytest.mark.parametrize("form", ["xml", "json", "csv", "tsv"])
def test_a_literal_whose_value_is_false_keeps_its_text(graph, form):
    # rdflib's own XML writer writes 0 and false as empty elements (its literals are false in Python)
    text = sparql_text("SELECT ?zero ?no WHERE { BIND(0 AS ?zero) BIND(false AS ?no) }", graph, "q", form)
    if form == "xml":
        literals = ElementTree.fromstring(text.encode("utf-8")).iter(RESULTS + "literal")
        assert [(e.text, e.get("datatype")) for e in literals] == [("0", XSD + "integer"), ("false", XSD + "boolean")]
    elif form == "json":
        assert [v["value"] for v in json.loads(text)["results"]["bindings"][0].values()] == ["0", "false"]
    else:
        assert text.splitlines()[1] in ("0,false", f'"0"^^<{XSD}integer>\t"false"^^<{XSD}boolean>')
