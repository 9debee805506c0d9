"""The SPARQL queries: standard SPARQL 1.1 that a second, independent engine (Oxigraph) answers alike, user
queries over the inferred affordances, and names that reach SPARQL only as bound values."""

import re
from collections import Counter
from decimal import Decimal

import pyoxigraph
import pytest
from rdflib import Literal, URIRef

from conftest import ROOT, SCENES
from reasoner import queries
from reasoner.affordance_graph import full_graph
from reasoner.errors import QueryError
from reasoner.scene import read_scene, scene_to_graph

QUERY_FILES = sorted((ROOT / "queries").rglob("*.rq"))


@pytest.fixture(scope="module")
def graphs(kb):
    """For scene 2: the rdflib graph of ontology, scene and affordances, and the same triples in Oxigraph."""
    graph = full_graph(kb, read_scene(SCENES / "scene2.json"))
    store = pyoxigraph.Store()
    store.load(graph.serialize(format="nt").encode("utf-8"), format=pyoxigraph.RdfFormat.N_TRIPLES)
    return graph, store


def _rdflib_text(term) -> str:
    """A term's value as text; numbers by their value, since engines write 0.10 and 0.1 alike."""
    if term is None:
        return ""
    if isinstance(term, Literal):
        value = term.toPython()
        if isinstance(value, (int, float, Decimal)) and not isinstance(value, bool):
            return repr(float(value))
        return str(value)
    return str(term)


def _oxigraph_text(term) -> str:
    if term is None:
        return ""
    if isinstance(term, pyoxigraph.Literal):
        return _rdflib_text(Literal(term.value, lang=term.language, datatype=None if term.language else
                                    URIRef(term.datatype.value)))
    return term.value


def test_every_shipped_query_file_is_found():
    names = {path.stem for path in QUERY_FILES}
    assert {"actions", "event_chains", "topologies", "primitives", "role_bindings", "scene_objects", "touching",
            "topology"} <= names


@pytest.mark.parametrize("path", QUERY_FILES, ids=[p.stem for p in QUERY_FILES])
def test_a_second_engine_gives_the_same_rows(graphs, path):
    graph, store = graphs
    text = path.read_text(encoding="utf-8")
    mine = Counter(tuple(_rdflib_text(value) for value in row) for row in graph.query(text))
    solutions = store.query(text)
    names = [v.value for v in solutions.variables]
    theirs = Counter(tuple(_oxigraph_text(solution[name]) for name in names) for solution in solutions)
    assert mine and mine == theirs


def test_user_query_objects_that_afford_grasping(graphs):
    graph, _ = graphs
    text = (ROOT / "queries/examples/objects_that_afford_grasping.rq").read_text()
    # scene 2: the yellow pedestal carries the jar (topology 3), the plates and board hold objects likewise,
    # the table rests on nothing; the apple, the jar and the blue plate can be grasped
    assert [str(row.object) for row in graph.query(text)] == ["apple", "blue_plate", "jar"]


def test_user_query_permitted_actions_on_the_apple(graphs):
    graph, _ = graphs
    text = (ROOT / "queries/examples/permitted_actions_on_the_apple.rq").read_text()
    actions = {str(row.action) for row in graph.query(text)}
    assert {"push", "grasp", "push_apart", "put_on_top"} <= actions
    assert not actions & {"cut", "take_down", "stir"}


def test_names_reach_sparql_only_as_bound_values():
    graph = scene_to_graph(read_scene(SCENES / "scene1.json"))
    assert [str(r.neighbour) for r in queries.run("topology", graph, main=Literal("cup"))] == ["box",
                                                                                             "red_pedestal"]
    hostile = Literal('cup" } UNION { ?m ?p ?s } #')
    assert queries.run("topology", graph, main=hostile) == []

    keywords = re.compile(r"\b(SELECT|ASK|CONSTRUCT|DESCRIBE|PREFIX|FILTER|VALUES|WHERE)\b")
    for path in (ROOT / "reasoner").glob("*.py"):  # no query text is written in the code: all is in queries/
        for number, line in enumerate(path.read_text().splitlines(), 1):
            text = line.split("#")[0]
            if keywords.search(text) and ('"' in text or "'" in text):
                assert '"SELECT"' in text or '"ASK"' in text, f"{path.name}:{number}: {line.strip()}"


def test_a_query_file_that_does_not_parse_is_a_query_error(tmp_path):
    with pytest.raises(QueryError, match="not a valid SPARQL query"):
        queries.run_text("SELECT ?x WHERE { ?x", scene_to_graph(read_scene(SCENES / "scene1.json")), "bad.rq")


@pytest.mark.parametrize("text, reason", [
    ('SELECT ?x WHERE { ?x ?p ?o FILTER(REGEX(?o, "(")) }', "missing ), unterminated subpattern"),
    ('SELECT ?y WHERE { BIND(REPLACE("abc", "(", "x") AS ?y) }', "missing ), unterminated subpattern"),
    # SUM meets an IRI or a string first, as the graph's order has it, and rdflib's reason says which
    ("SELECT (SUM(?o) AS ?s) WHERE { ?x ?p ?o }", "(has no attribute 'datatype'|does not have a numeric datatype)"),
    ('SELECT ?y WHERE { BIND(YEAR("2020-13-45"^^<http://www.w3.org/2001/XMLSchema#date>) AS ?y) }',
     "'Literal' object has no attribute 'year'"),
    ("SELECT ?o FROM NAMED <urn:g> WHERE { GRAPH ?g { ?s ?p ?o } }", "You performed a query operation requiring"),
])
def test_an_error_while_the_rows_are_evaluated_is_a_query_error_with_rdflibs_reason(caplog, text, reason):
    with pytest.raises(QueryError) as error:
        queries.run_text(text, scene_to_graph(read_scene(SCENES / "scene1.json")), "q.rq")
    pattern = ".*" + reason if reason.startswith("(") else re.escape(reason)  # a group: one of several reasons
    assert re.match(r"q\.rq: the query failed \(" + pattern, str(error.value)) and "\n" not in str(error.value)
    assert not caplog.records  # nor does rdflib log a traceback for the date "2020-13-45"


@pytest.mark.parametrize("text", [
    "SELECT ?x WHERE { SERVICE <http://127.0.0.1:9/sparql> { ?x ?p ?o } }",
    "SELECT ?x WHERE { ?x ?p ?o OPTIONAL { SERVICE SILENT <http://127.0.0.1:9/sparql> { ?x ?q ?r } } }",
    "ASK { FILTER EXISTS { SERVICE <file:///etc/passwd> { ?s ?p ?o } } }",
])
def test_a_query_that_calls_another_endpoint_is_refused_before_it_runs(monkeypatch, text):
    import rdflib.plugins.sparql.evaluate as evaluate

    monkeypatch.setattr(evaluate, "evalServiceQuery", lambda *_: pytest.fail("SERVICE was run"))
    with pytest.raises(QueryError, match=r"q.rq: the query calls another endpoint \(SERVICE\)"):
        queries.run_text(text, scene_to_graph(read_scene(SCENES / "scene1.json")), "q.rq")
