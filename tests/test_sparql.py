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

#: The queries of a store of scenes (named graphs); the others query one graph.
STORE_QUERIES = {"observations", "graph_sizes"}
QUERY_FILES = sorted(path for path in (ROOT / "queries").rglob("*.rq") if path.stem not in STORE_QUERIES)
STORE_QUERY_FILES = sorted(ROOT / "queries" / f"{name}.rq" for name in STORE_QUERIES)


#: The scene a query is tried on where scene 2 gives it no rows (scene 2 states no object knowledge).
QUERY_SCENES = {"decided_by_knowledge": "knowledge/kitchen.json"}


def _both_stores(kb, name: str):
    """The graph of ontology, scene and affordances of a scene in rdflib's store, and the same triples in a store of
    pyoxigraph's own."""
    graph = full_graph(kb, read_scene(SCENES / name), engine="rdflib")
    store = pyoxigraph.Store()
    store.load(graph.serialize(format="nt").encode("utf-8"), format=pyoxigraph.RdfFormat.N_TRIPLES)
    return graph, store


@pytest.fixture(scope="module")
def graphs(kb):
    """For scene 2: :func:`_both_stores`."""
    return _both_stores(kb, "scene2.json")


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
def test_a_second_engine_gives_the_same_rows(graphs, kb, path):
    graph, store = graphs if path.stem not in QUERY_SCENES else _both_stores(kb, QUERY_SCENES[path.stem])
    text = path.read_text(encoding="utf-8")
    mine = Counter(tuple(_rdflib_text(value) for value in row) for row in graph.query(text))
    solutions = store.query(text)
    names = [v.value for v in solutions.variables]
    theirs = Counter(tuple(_oxigraph_text(solution[name]) for name in names) for solution in solutions)
    assert mine and mine == theirs


@pytest.fixture(scope="module")
def datasets(kb, tmp_path_factory):
    """Scenes 1 and 2 in a store of scenes (pyoxigraph, on disk), and the same quads in an rdflib Dataset."""
    from rdflib import Dataset

    from reasoner.store import open_store

    store = open_store(tmp_path_factory.mktemp("store") / "scenes")
    for name in ("scene1.json", "scene2.json"):
        store.add(kb, read_scene(SCENES / name))
    dataset = Dataset()
    dataset.parse(data=store._store.dump(format=pyoxigraph.RdfFormat.N_QUADS), format="nquads")
    yield dataset, store._store
    store.close()


@pytest.mark.parametrize("path", STORE_QUERY_FILES, ids=[p.stem for p in STORE_QUERY_FILES])
def test_a_second_engine_gives_the_same_rows_over_a_store(datasets, path):
    dataset, store = datasets
    text = path.read_text(encoding="utf-8")
    mine = Counter(tuple(_rdflib_text(value) for value in row) for row in dataset.query(text))
    solutions = store.query(text)
    names = [v.value for v in solutions.variables]
    theirs = Counter(tuple(_oxigraph_text(solution[name]) for name in names) for solution in solutions)
    assert len(mine) >= 2 and mine == theirs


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


@pytest.mark.parametrize("text", [
    "PREFIX aff: <https://w3id.org/manipulation-affordances/ontology#> INSERT DATA { aff:cup aff:touches aff:box }",
    "DELETE WHERE { ?s ?p ?o }",
    "LOAD <http://127.0.0.1:9/data.ttl>",
    "CLEAR ALL",
])
def test_an_update_is_refused_and_the_graph_keeps_what_it_had(kb, text):
    graph = full_graph(kb, read_scene(SCENES / "scene1.json"))
    before = len(graph)
    with pytest.raises(QueryError, match=r"^u.rq: a SPARQL update \(it would change the graph\), which afford does "
                                         "not run: it only reads$"):
        queries.run_text(text, graph, "u.rq")
    assert len(graph) == before


EXAMPLES = sorted((ROOT / "queries/examples").glob("*.rq"))


@pytest.fixture(scope="module")
def both_engines(kb):
    """The full graph of scene 2 in Oxigraph (the default) and in rdflib's store."""
    scene = read_scene(SCENES / "scene2.json")
    return full_graph(kb, scene), full_graph(kb, scene, engine="rdflib")


def test_the_full_graph_is_kept_in_oxigraph_by_default(both_engines):
    from oxrdflib import OxigraphStore
    from rdflib.plugins.stores.memory import SimpleMemory

    oxigraph, rdflib = both_engines
    assert isinstance(oxigraph.store, OxigraphStore) and isinstance(rdflib.store, SimpleMemory)
    assert len(oxigraph) == len(rdflib) > 10_000


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
@pytest.mark.parametrize("form", ["table", "json", "xml", "csv", "tsv"])
def test_oxigraph_and_rdflib_print_the_same_answer_to_each_example(both_engines, path, form):
    from reasoner.result_formats import sparql_text

    text = path.read_text(encoding="utf-8")
    oxigraph, rdflib = (sparql_text(text, graph, path.name, form) for graph in both_engines)
    # the one difference: Oxigraph's store keeps numbers in canonical form (the keyframes' xsd:nonNegativeInteger
    # become xsd:integer of the same value)
    canonical = re.sub(r"XMLSchema#(nonNegative|positive)Integer", "XMLSchema#integer", rdflib)
    assert oxigraph == canonical and len(oxigraph) > 20  # an answer with rows


@pytest.mark.parametrize("form", ["turtle", "xml"])
def test_export_writes_the_triples_of_the_full_graph_as_given(kb, form):
    from rdflib import BNode, Graph

    from reasoner.affordance_graph import full_triples, graph_namespaces
    from reasoner.engine import serialize

    scene = read_scene(SCENES / "scene2.json")
    text = serialize(full_triples(kb, scene), form, graph_namespaces(scene))
    exported = Graph().parse(data=text, format=form)
    built = full_graph(kb, scene, engine="rdflib")
    named = [{t for t in graph if not any(isinstance(term, BNode) for term in t)} for graph in (exported, built)]
    assert len(exported) == len(built) and named[0] == named[1]  # the ontology's datatypes kept
    assert text == serialize(reversed(list(full_triples(kb, scene))), form, graph_namespaces(scene))  # sorted
