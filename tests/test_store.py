"""The persistent store of scenes (reasoner.store, afford store): scenes recorded as named graphs with the time they
were observed, the ontology in a graph of its own, queries over the union, and bad input that ends in one line and
leaves the store as it was."""

import json
import subprocess
import sys
import time
from datetime import datetime, timezone

import pytest

from conftest import ROOT, SCENES
from reasoner.errors import OntologyError, QueryError, StoreError
from reasoner.scene import read_scene
from reasoner.store import ONTOLOGY_GRAPH, open_store

AFF = "https://w3id.org/manipulation-affordances/ontology#"
GRASPED = (ROOT / "queries/examples/objects_that_afford_grasping.rq").read_text()
WHEN = datetime(2026, 5, 1, 12, 0, tzinfo=timezone.utc)


def afford(*args):
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)
    return done.returncode, done.stdout, done.stderr


def one_line_error(code, out, err, message):
    return code == 2 and out == "" and err.count("\n") == 1 and err.startswith("afford: error: ") and message in err


@pytest.fixture
def filled(tmp_path, kb):
    """A store holding scene 1 (observed twice) and scene 2."""
    path = tmp_path / "store"
    with open_store(path) as store:
        store.add(kb, read_scene(SCENES / "scene1.json"), WHEN)
        store.add(kb, read_scene(SCENES / "scene1.json"), WHEN.replace(hour=13))
        store.add(kb, read_scene(SCENES / "scene2.json"), WHEN.replace(hour=14))
    return path


def test_scenes_are_recorded_as_named_graphs_with_the_time_they_were_observed(filled):
    with open_store(filled) as store:
        seen = store.observations()
    assert [(o.scene, o.observed) for o in seen] == [("scene 1", "2026-05-01T12:00:00Z"),
                                                     ("scene 1", "2026-05-01T13:00:00Z"),
                                                     ("scene 2", "2026-05-01T14:00:00Z")]
    assert seen[0].graph == "urn:affordances:scene:scene%201/observed/2026-05-01T12:00:00Z"
    assert seen[0].triples == seen[1].triples > 1000


def test_a_query_runs_over_the_union_of_the_scenes_and_graph_picks_one(filled):
    with open_store(filled) as store:
        assert store.query(GRASPED, "q", "csv").split() == ["object", "apple", "blue_plate", "box", "cup", "jar"]
        per_scene = f"""PREFIX aff: <{AFF}>
        SELECT ?observed (COUNT(DISTINCT ?main) AS ?grasped) WHERE {{
          GRAPH ?g {{ ?g aff:observedAt ?observed .
                     ?a aff:actionId "grasp" ; aff:hasVerdict aff:permitted ; aff:forMain ?main }}
        }} GROUP BY ?observed ORDER BY ?observed"""
        rows = [line.split(",") for line in store.query(per_scene, "q", "csv").split()[1:]]
    # (rdflib writes a dateTime's zone as +00:00 where Oxigraph keeps Z: the answers' terms are rdflib's)
    assert rows == [[f"2026-05-01T{hour}:00:00+00:00", "3"] for hour in (12, 13, 14)]


def test_the_ontology_is_in_a_graph_of_its_own(filled):
    with open_store(filled) as store:
        own = store.query(f"ASK {{ GRAPH <{ONTOLOGY_GRAPH.value}> {{ <{AFF}push> a ?class }} }}", "q", "csv")
        scene = store.query(f"ASK {{ GRAPH ?g {{ <{AFF}push> a ?class }} FILTER(?g != <{ONTOLOGY_GRAPH.value}>) }}",
                            "q", "csv")
        assert (own, scene) == ("true\r\n", "false\r\n")
        assert store.query(f"ASK {{ <{AFF}push> a ?class }}", "q", "csv") == "true\r\n"  # in the union too


def test_remove_takes_one_scene_out(filled):
    with open_store(filled) as store:
        first = store.observations()[0]
        assert store.remove(first.graph) == first
        assert [o.observed for o in store.observations()] == ["2026-05-01T13:00:00Z", "2026-05-01T14:00:00Z"]
        with pytest.raises(StoreError, match="holds no scene in a graph <urn:affordances:scene:scene%201/observed/"):
            store.remove(first.graph)
        with pytest.raises(StoreError, match=r"^<no iri> is not an IRI \(Invalid IRI code point"):
            store.remove("no iri")


def test_the_store_keeps_its_scenes_between_processes(filled):
    code, out, err = afford("store", "list", "--store", filled)
    assert code == 0 and err == "" and out.count("<urn:affordances:scene:scene%20") == 3
    code, out, err = afford("sparql", ROOT / "queries/examples/objects_that_afford_grasping.rq", "--store", filled,
                            "--format", "json")
    assert code == 0 and [b["object"]["value"] for b in json.loads(out)["results"]["bindings"]] == [
        "apple", "blue_plate", "box", "cup", "jar"]


def _unchanged(path, before):
    with open_store(path) as store:
        return store.observations() == before


def test_a_scene_added_twice_is_refused_and_the_store_keeps_what_it_had(filled, kb):
    with open_store(filled) as store:
        before = store.observations()
        with pytest.raises(StoreError, match="scene 'scene 1' observed at 2026-05-01T12:00:00Z is in the store "
                                             "already"):
            store.add(kb, read_scene(SCENES / "scene1.json"), WHEN)
        with pytest.raises(OntologyError):  # a scene that cannot be analysed: nothing is written
            store.add("kb", read_scene(SCENES / "scene3.json"), WHEN)
    assert _unchanged(filled, before)
    code, out, err = afford("store", "add", SCENES / "scene1.json", "--store", filled, "--observed",
                            "2026-05-01T12:00:00Z")
    assert one_line_error(code, out, err, "is in the store already") and _unchanged(filled, before)


def test_an_update_through_sparql_is_refused_and_the_store_keeps_what_it_had(filled, tmp_path):
    with open_store(filled) as store:
        before = store.observations()
        with pytest.raises(QueryError, match="a SPARQL update"):
            store.query("CLEAR ALL", "u.rq")
    update = tmp_path / "u.rq"
    update.write_text("DROP ALL")
    assert one_line_error(*afford("sparql", update, "--store", filled), "a SPARQL update (it would change the graph)")
    assert _unchanged(filled, before)


def test_a_store_path_that_is_a_file_or_a_folder_of_other_files_is_refused(tmp_path):
    path = tmp_path / "file"
    path.write_text("x")
    with pytest.raises(StoreError, match="is a file, not a store folder"):
        open_store(path)
    assert path.read_text() == "x"
    assert one_line_error(*afford("store", "list", "--store", ROOT / "reasoner"), "is a folder that holds other files")


def test_a_store_folder_that_cannot_be_made_or_written_is_refused():
    # /sys refuses new folders even to root (a chmod does not stop root)
    assert one_line_error(*afford("store", "list", "--store", "/sys/afford-store"),
                          "/sys/afford-store: the store cannot be opened or written (")


def test_a_store_another_process_holds_is_refused(filled):
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from reasoner.store import open_store; "
                               "s = open_store(sys.argv[1]); print('open', flush=True); time.sleep(60)", str(filled)],
                              cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "open\n"
        with pytest.raises(StoreError, match="the store is held by another process"):
            open_store(filled)
        assert one_line_error(*afford("store", "add", SCENES / "scene3.json", "--store", filled),
                              "the store is held by another process")
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.1)
    with open_store(filled) as store:
        assert len(store.observations()) == 3


def test_the_command_line_checks_its_arguments(filled):
    assert one_line_error(*afford("store", "add", SCENES / "scene1.json", "--store", filled, "--observed", "soon"),
                          "--observed: not an ISO 8601 time")
    assert one_line_error(*afford("store", "remove", "not an iri", "--store", filled), "<not an iri> is not an IRI")
    assert one_line_error(*afford("sparql", SCENES / "scene1.json", ROOT / "queries/examples/why_denied.rq",
                                  "--store", filled), "or a query file alone with --store or --endpoint (got 2 files)")
    code, out, err = afford("store", "remove", "urn:affordances:scene:scene%202/observed/2026-05-01T14:00:00Z",
                            "--store", filled)
    assert code == 0 and out.startswith("removed scene 'scene 2' observed at 2026-05-01T14:00:00Z")
