"""Object knowledge in RDF (docs/knowledge.md, "Turtle" and "A knowledge file"): every fact form of the JSON scene has
an OWL form in Turtle that reads back to the same knowledge; a separate knowledge file adds to a scene; the exported
graph and the store hold the knowledge a scene states; bad knowledge files are a one-line error."""

from __future__ import annotations

import json
import subprocess
import sys
from datetime import datetime, timezone

import pytest
from rdflib import Graph
from rdflib.namespace import OWL, RDF

from conftest import ROOT, SCENES
from reasoner.analysis import analyse
from reasoner.errors import SceneError
from reasoner.knowledge_file import read_knowledge
from reasoner.object_knowledge import _resolved, knowledge_graph, knowledge_layer
from reasoner.scene import read_scene, scene_from_dict, scene_namespace, scene_to_graph
from reasoner.store import open_store
from reasoner.vocabulary import AFF, PERMITTED

KITCHEN = SCENES / "knowledge" / "kitchen.json"
PREFIXES = ("@prefix aff: <https://w3id.org/manipulation-affordances/ontology#> .\n"
            "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n@prefix : <urn:mine:> .\n")


@pytest.fixture(autouse=True)
def own_cache(tmp_path_factory, monkeypatch):
    """One classification cache for this module's tests, in a temporary folder."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "knowledge-rdf-cache"))


def every_form():
    """The kitchen with each of the four fact forms and a category given by its label and by its local name."""
    data = json.loads(KITCHEN.read_text())
    extra = {"mug": {"category": ["mug", "RigidObject"], "facts": [["not", "contains", "cup"],
                                                                   ["contains", {"some": "liquid"}],
                                                                   ["not", "contains", {"some": "loose material"}]]}}
    for item in data["objects"]:
        item.update(extra.get(item["id"], {}))
    return scene_from_dict(data)


def resolved(kb, scene):
    types, facts, _ = _resolved(knowledge_layer(kb), scene, False)
    return {obj: iris for obj, iris in types.items() if iris}, facts


def afford(*args):
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)
    return done.returncode, done.stdout, done.stderr


def test_every_fact_form_reads_back_from_turtle_as_the_same_knowledge(kb, tmp_path):
    scene = every_form()
    graph = scene_to_graph(scene) + knowledge_graph(kb, scene)
    path = tmp_path / "kitchen.ttl"
    graph.serialize(path, format="turtle")
    again = read_scene(path)
    assert resolved(kb, again) == resolved(kb, scene)
    forms = {(fact.negated, fact.some) for fact in again.object("mug").facts}
    assert forms == {(True, False), (False, True), (True, True)}
    assert analyse(kb, again, "cup").entries("stir") == analyse(kb, scene, "cup").entries("stir")


def test_the_knowledge_graph_is_the_same_document_on_every_run(kb):
    scene = every_form()
    texts = {knowledge_graph(kb, scene).serialize(format="nt") for _ in range(2)}
    assert len(texts) == 1 and "NegativePropertyAssertion" in texts.pop()


def test_a_knowledge_file_adds_its_knowledge_to_the_scene(kb, tmp_path):
    path = tmp_path / "knowledge.ttl"
    path.write_text(PREFIXES + ":cup a aff:Cup ; a [ a owl:Restriction ; owl:onProperty aff:contains ; "
                    "owl:someValuesFrom aff:Liquid ] .\n"
                    ":hand a [ a owl:Restriction ; owl:onProperty aff:holds ; owl:someValuesFrom aff:Spoon ] .\n"
                    "<urn:other:x> aff:objectId \"box\" ; a aff:Box .\n")
    plain = read_scene(SCENES / "scene1.json")
    known = read_knowledge(path, plain)
    assert known.object("cup").categories == ("Cup",) and known.object("box").categories == ("Box",)
    assert analyse(kb, plain, "cup").verdict("stir") != PERMITTED
    assert analyse(kb, known, "cup").verdict("stir") == PERMITTED
    code, out, err = afford("analyze", SCENES / "scene1.json", "--main", "cup", "--knowledge", path, "--json")
    assert code == 0, err
    stir = next(e for e in json.loads(out)["actions"] if e["action"] == "stir")
    assert stir["verdict"] == PERMITTED and "the hand holds a stirring tool" in stir["knowledge"]


def test_a_knowledge_file_in_rdf_xml_or_n_triples_says_the_same(kb, tmp_path):
    scene = read_scene(KITCHEN)
    stated = knowledge_graph(kb, scene)
    bare = scene_from_dict({**json.loads(KITCHEN.read_text()), "objects": [
        {key: value for key, value in item.items() if key not in ("category", "facts")}
        for item in json.loads(KITCHEN.read_text())["objects"]]})
    for suffix, syntax in ((".owl", "xml"), (".nt", "nt")):
        path = tmp_path / f"knowledge{suffix}"
        path.write_text(stated.serialize(format=syntax, encoding="utf-8").decode("utf-8"))
        assert resolved(kb, read_knowledge(path, bare)) == resolved(kb, scene)


@pytest.mark.parametrize("name, text, message", [
    ("k.ttl", "this is : not turtle", "not valid Turtle"),
    ("k.owl", "<rdf:RDF", "not valid RDF/XML"),
    ("k.nt", "<urn:a> <urn:b> .", "not valid N-Triples"),
    ("k.json", "{}", "a knowledge file is RDF"),
    ("k.ttl", PREFIXES + ":ghost a aff:Cup .", "states knowledge about 'ghost'"),
    ("k.ttl", PREFIXES + ":cup a [ a owl:Restriction ; owl:onProperty aff:contains ; owl:allValuesFrom aff:Liquid ] .",
     "a type expression the scene format does not read"),
    ("k.ttl", PREFIXES + "[] a owl:NegativePropertyAssertion ; owl:sourceIndividual :cup .",
     "a negative property assertion needs"),
    ("k.ttl", PREFIXES + ":cup <urn:paints> :box .", "which the scene format does not define"),
    ("k.ttl", PREFIXES + ":cup a aff:Spaceship .", "names the category 'Spaceship', which the ontology lacks"),
])
def test_a_bad_knowledge_file_is_a_one_line_error(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    code, out, err = afford("analyze", SCENES / "scene1.json", "--main", "cup", "--knowledge", path)
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err, err


def test_the_exported_graph_holds_the_knowledge_the_scene_states(kb, tmp_path):
    path = tmp_path / "denied.json"
    path.write_text((SCENES / "knowledge" / "kitchen_denied.json").read_text())
    runs = [afford("export", path, "--format", "turtle") for _ in range(2)]
    assert runs[0][0] == 0 and runs[0] == runs[1]  # the same document twice, its blank nodes included
    graph = Graph().parse(data=runs[0][1], format="turtle")
    ns = scene_namespace(read_scene(path).name)
    assert (ns["lid"], RDF.type, AFF.Lid) in graph and (ns["lid"], AFF.covers, ns["pot"]) in graph
    negated = [node for node in graph.subjects(OWL.complementOf, None) if (ns["hand"], RDF.type, node) in graph]
    assert len(negated) == 1


def test_the_store_keeps_each_observations_knowledge_apart(kb, tmp_path):
    when = datetime(2026, 5, 1, 12, 0, tzinfo=timezone.utc)
    scene = every_form()
    with open_store(tmp_path / "store") as store:
        for hour in (12, 13):
            store.add(kb, scene, when.replace(hour=hour))
        text = store.query(f"PREFIX owl: <http://www.w3.org/2002/07/owl#> SELECT ?g (COUNT(DISTINCT ?r) AS ?n) "
                           f"WHERE {{ GRAPH ?g {{ ?g a <{AFF.Observation}> . ?r owl:someValuesFrom ?c }} }} GROUP BY ?g",
                           "query", "json")
    counts = [int(row["n"]["value"]) for row in json.loads(text)["results"]["bindings"]]
    assert counts == [2, 2]  # in each graph its own two restrictions, not one node shared by both
    with pytest.raises(SceneError):
        read_knowledge(tmp_path / "none.ttl", scene)
